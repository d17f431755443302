//! Self-collision: parts of the cloth that are not mesh neighbours are kept `thickness` apart and never pass
//! through each other, whatever the integrator.
//!
//! | quantity            | symbol | unit | where                                   |
//! |---------------------|--------|------|-----------------------------------------|
//! | thickness           | d      | m    | [`SelfCollision::thickness`]            |
//! | friction            | mu     | 1    | [`SelfCollision::friction`]             |
//! | start of the step   | x0_i   | m    | positions before the integrator ran     |
//! | anchor              | xa_i   | m    | x0 of the window's first step           |
//! | last step's motion  | l_i    | m    | &#124;x0_i - x_i(previous step start)&#124; |
//!
//! Detection runs every `K` = [`WINDOW`] steps, on the positions `xa` of that step's start (the anchor);
//! its contacts and motion bound serve the `K` steps that follow. One step, after the integrator and the
//! other corrections moved the nodes from `x0` to `x`:
//!
//! ```text
//! detection on xa (every K steps):
//!   margin   m_T = max over T's nodes of (d / 2 + 2 K l_i)        covers the window's motion
//!   pairs    triangles T1, T2 sharing no node whose boxes grown by m_T overlap   (grid.rs: no O(n^2))
//!   primitives of each pair: 6 node-triangle and 9 edge-edge (primitives.rs), each evaluated once (by the
//!            first pair of triangles that reaches it), skipped when their boxes are m_1 + m_2 apart
//!   contacts the primitives closer than m_1 + m_2, at distance D:  g(x) = n . sum_k w_k x_k
//!            node p against triangle abc:  w = (1, -u, -v, -w)      edge ab against edge cd:  w = (1-s, s, -(1-t), -t)
//!            n = the unit direction of sum_k w_k xa_k (from the second primitive to the first)
//! response, `PASSES` Jacobi passes, each contact's push gathered per node (Bridson et al. 2002):
//!   if g < d:  delta = d - g,  W = sum_k w_k^2 / m_k
//!              dx_k  = (delta / W) (w_k / m_k) n                     the gap opens to d
//!              r_t   = tangential part of sum_k w_k (x_k - x0_k)     the layers' slide in the step
//!              dx_k -= min(1, mu delta / |r_t|) (w_k / m_k) r_t / W   Coulomb: slide cut by at most mu delta
//!   x_i += (sum of its contacts' dx) / (its number of active contacts)
//! motion bound (what makes tunnelling impossible):
//!   b_i = min( min over T containing i of 0.9 m_T,  min over contacts containing i of 0.45 D - P )
//!   |x_i - xa_i| <= b_i, by moving x_i back towards xa_i            P: largest pinned motion since xa
//!   v_i += (x_i - x_i before self-collision) / h
//! ```
//!
//! Why the bound is enough: two triangles start to cross only where a node meets a triangle or an edge meets
//! an edge, and a point of a primitive is a convex combination of its nodes, so it moves no more than its
//! fastest node. A primitive D apart at the anchor whose nodes each stay within D / 2 of their anchor
//! positions cannot close (each step moves along a straight line from x0 to x, and both ends lie in that
//! ball, so the whole line does); a primitive not evaluated is at least m_1 + m_2 apart and its two sides
//! stay within 0.9 m_1 and 0.9 m_2. So if no triangles cross at the anchor, none cross in the window. Pinned nodes cannot be held back; their motion is taken out of their pairs' budget.
//!
//! Everything is a serial loop over sorted lists: contacts are in a total order (kind, then node indices) and
//! every node sums its contacts' pushes in that order, so the result is the same bits on any thread count.

pub mod grid;
pub mod neighbours;
pub mod primitives;

use crate::cloth::Cloth;
use glam::DVec3;
use grid::{Aabb, Grid};
use neighbours::share_vertex;
use primitives::{edge_edge, point_triangle};

/// Jacobi passes of the contact push per step.
pub const PASSES: u32 = 4;

/// Steps per detection (see [`SelfCollision::window`]).
pub const WINDOW: u32 = 1;

/// One contact: a node against a triangle (`nodes = [p, a, b, c]`) or an edge against an edge
/// (`nodes = [a, b, c, d]`), with the weights of its gap `g = n . sum_k w_k x_k`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// 0: node against triangle, 1: edge against edge (the first part of the total order).
    pub kind: u8,
    /// Its four nodes.
    pub nodes: [u32; 4],
    /// The weights of the gap.
    pub w: [f64; 4],
    /// Unit normal from the second primitive to the first, at the start of the step.
    pub n: DVec3,
}

/// What self-collision found in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SelfReport {
    /// Pairs of non-neighbour triangles within reach of each other (the broad phase's output).
    pub pairs: usize,
    /// Contacts closer than the thickness after the integrator's step (before the push).
    pub contacts: usize,
}

/// Self-collision's parameters and the buffers it keeps between steps.
#[derive(Clone, Debug, Default)]
pub struct SelfCollision {
    /// The distance kept between parts of the cloth that are not neighbours, m.
    pub thickness: f64,
    /// Coulomb friction coefficient between layers.
    pub friction: f64,
    /// Steps per detection: the contacts and the motion bound found at an *anchor* serve this many steps.
    pub window: u32,
    /// Steps since the last detection (0: detect at this step).
    since: u32,
    /// Positions at the start of the step, m.
    start: Vec<DVec3>,
    /// Positions at the last detection, m.
    anchor: Vec<DVec3>,
    /// How far each node moved in the previous step, m.
    last_move: Vec<f64>,
    grid: Grid,
    boxes: Vec<Aabb>,
    /// Per triangle: its margin m_T, m.
    margin: Vec<f64>,
    /// Candidate triangle pairs.
    pairs: Vec<(u32, u32)>,
    /// The primitives within reach: their nodes and distance D at the anchor.
    bounds: Vec<([u32; 4], f64)>,
    /// The contacts, sorted and unique.
    contacts: Vec<Contact>,
    /// Per node, `start[i]..start[i + 1]` of `items`: (contact * 4 + slot), ascending.
    node_start: Vec<u32>,
    node_items: Vec<u32>,
    /// Per node: the motion budget b_i from the anchor, m: its margin part (fixed per window), then with
    /// its pairs' part (each step).
    base: Vec<f64>,
    budget: Vec<f64>,
    /// Scratch: per contact slot, its push; positions before the response.
    push: Vec<DVec3>,
    before: Vec<DVec3>,
}

fn edges_of(t: [u32; 3]) -> [(u32, u32); 3] {
    let e = |a: u32, b: u32| if a < b { (a, b) } else { (b, a) };
    [e(t[0], t[1]), e(t[1], t[2]), e(t[2], t[0])]
}

impl SelfCollision {
    /// Self-collision with this thickness (m) and friction coefficient.
    pub fn new(thickness: f64, friction: f64) -> SelfCollision {
        SelfCollision { thickness, friction, window: WINDOW, ..SelfCollision::default() }
    }

    /// Remembers the positions at the start of a step (call before the integrator).
    pub fn begin(&mut self, x: &[DVec3]) {
        if self.last_move.len() != x.len() {
            self.last_move = vec![0.0; x.len()];
        }
        self.start.clear();
        self.start.extend_from_slice(x);
        if self.since == 0 {
            self.anchor.clear();
            self.anchor.extend_from_slice(x);
        }
    }

    /// The contacts of the last detection, in their total order.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// The broad and narrow phase on the start-of-step positions: pairs, their distances, contacts and the
    /// per-node motion budget.
    pub fn detect(&mut self, cloth: &Cloth) {
        if self.since != 0 {
            return;
        }
        let x0 = &self.anchor;
        let ahead = 2.0 * self.window as f64;
        let tris = &cloth.triangles;
        let half = 0.5 * self.thickness;
        self.margin.clear();
        self.boxes.clear();
        for t in tris {
            let m = t.iter().map(|&i| half + ahead * self.last_move[i as usize]).fold(0.0, f64::max);
            self.margin.push(m);
            self.boxes.push(Aabb::of_triangle(x0[t[0] as usize], x0[t[1] as usize], x0[t[2] as usize], m));
        }
        self.grid.pairs(&self.boxes, |i, j| !share_vertex(tris[i as usize], tris[j as usize]), &mut self.pairs);
        self.bounds.clear();
        self.contacts.clear();
        let p = |i: u32| x0[i as usize];
        let boxes = &self.boxes;
        let valid = |a: u32, b: u32| {
            boxes[a as usize].overlaps(&boxes[b as usize]) && !share_vertex(tris[a as usize], tris[b as usize])
        };
        let of = |i: u32| cloth.adjacency.triangles.of(i as usize);
        let of_edge = |e: (u32, u32)| of(e.0).iter().copied().filter(move |&t| tris[t as usize].contains(&e.1));
        for &(i, j) in &self.pairs {
            let (ti, tj) = (tris[i as usize], tris[j as usize]);
            let reach = self.margin[i as usize] + self.margin[j as usize];
            for (node_t, node_tri, t, tri) in [(i, ti, j, tj), (j, tj, i, ti)] {
                let (lo, hi) = (p(tri[0]).min(p(tri[1])).min(p(tri[2])), p(tri[0]).max(p(tri[1])).max(p(tri[2])));
                for &q in &node_tri {
                    // Farther than the reach from the triangle's box: farther from the triangle.
                    if box_gap(p(q), p(q), lo, hi) >= reach {
                        continue;
                    }
                    // Node q against triangle t is reached from every pair (T, t) with T around q: only the
                    // first such pair evaluates it.
                    if of(q).iter().copied().find(|&other| valid(other, t)) != Some(node_t) {
                        continue;
                    }
                    let r = point_triangle(p(q), p(tri[0]), p(tri[1]), p(tri[2]));
                    if r.distance < reach {
                        let nodes = [q, tri[0], tri[1], tri[2]];
                        self.bounds.push((nodes, r.distance));
                        let w = [1.0, -r.bary[0], -r.bary[1], -r.bary[2]];
                        let face = (p(tri[1]) - p(tri[0])).cross(p(tri[2]) - p(tri[0]));
                        if let Some(n) = normal(p(q) - r.point, face) {
                            self.contacts.push(Contact { kind: 0, nodes, w, n });
                        }
                    }
                }
            }
            for e1 in edges_of(ti) {
                for e2 in edges_of(tj) {
                    let (a, b, c, d) = (p(e1.0), p(e1.1), p(e2.0), p(e2.1));
                    if box_gap(a.min(b), a.max(b), c.min(d), c.max(d)) >= reach {
                        continue;
                    }
                    // The first pair of triangles around the two edges evaluates them.
                    let first = of_edge(e1)
                        .flat_map(|a| of_edge(e2).map(move |b| (a.min(b), a.max(b))))
                        .filter(|&(a, b)| valid(a, b))
                        .min();
                    if first != Some((i, j)) {
                        continue;
                    }
                    let (e1, e2) = if e1 < e2 { (e1, e2) } else { (e2, e1) };
                    let (a, b, c, d) = (p(e1.0), p(e1.1), p(e2.0), p(e2.1));
                    let r = edge_edge(a, b, c, d);
                    if r.distance < reach {
                        let nodes = [e1.0, e1.1, e2.0, e2.1];
                        self.bounds.push((nodes, r.distance));
                        let w = [1.0 - r.s, r.s, -(1.0 - r.t), -r.t];
                        if let Some(n) = normal(r.c1 - r.c2, (b - a).cross(d - c)) {
                            self.contacts.push(Contact { kind: 1, nodes, w, n });
                        }
                    }
                }
            }
        }
        // Each primitive is evaluated once; the total order is by kind, then nodes.
        self.contacts.sort_unstable_by_key(|c| (c.kind, c.nodes));
        // Per-node lists by counting sort, contacts ascending within a node.
        let n = x0.len();
        self.node_start.clear();
        self.node_start.resize(n + 1, 0);
        for c in &self.contacts {
            for &i in &c.nodes {
                self.node_start[i as usize + 1] += 1;
            }
        }
        for i in 0..n {
            self.node_start[i + 1] += self.node_start[i];
        }
        self.node_items.clear();
        self.node_items.resize(self.node_start[n] as usize, 0);
        let mut fill = self.node_start[..n].to_vec();
        for (c, contact) in self.contacts.iter().enumerate() {
            for (k, &i) in contact.nodes.iter().enumerate() {
                self.node_items[fill[i as usize] as usize] = (c * 4 + k) as u32;
                fill[i as usize] += 1;
            }
        }
        self.base.clear();
        self.base.resize(n, f64::INFINITY);
        for (t, tri) in tris.iter().enumerate() {
            for &i in tri {
                let b = &mut self.base[i as usize];
                *b = b.min(0.9 * self.margin[t]);
            }
        }
    }

    /// The response: pushes contacts to `thickness` with friction, then bounds every free node's motion so
    /// nothing tunnels; velocities follow the position changes over `h` (s).
    pub fn respond(&mut self, cloth: &Cloth, x: &mut [DVec3], v: &mut [DVec3], h: f64) -> SelfReport {
        let (x0, anchor) = (&self.start, &self.anchor);
        let im = &cloth.inv_mass;
        let mut report = SelfReport { pairs: self.pairs.len(), contacts: 0 };
        self.before.clear();
        self.before.extend_from_slice(x);
        self.push.clear();
        self.push.resize(self.contacts.len() * 4, DVec3::ZERO);
        for pass in 0..PASSES {
            let mut active = 0;
            for (c, contact) in self.contacts.iter().enumerate() {
                let slots = &mut self.push[c * 4..c * 4 + 4];
                slots.fill(DVec3::ZERO);
                let mut u = DVec3::ZERO;
                let mut r = DVec3::ZERO;
                let mut weight = 0.0;
                for k in 0..4 {
                    let i = contact.nodes[k] as usize;
                    u += contact.w[k] * x[i];
                    r += contact.w[k] * (x[i] - x0[i]);
                    weight += contact.w[k] * contact.w[k] * im[i];
                }
                let g = u.dot(contact.n);
                if g >= self.thickness || weight == 0.0 {
                    continue;
                }
                active += 1;
                let delta = self.thickness - g;
                let rt = r - r.dot(contact.n) * contact.n;
                let slide = rt.length();
                let cut = if slide > 0.0 { (self.friction * delta / slide).min(1.0) } else { 0.0 };
                let step = (delta * contact.n - cut * rt) / weight;
                for k in 0..4 {
                    slots[k] = step * (contact.w[k] * im[contact.nodes[k] as usize]);
                }
            }
            if pass == 0 {
                report.contacts = active;
            }
            if active == 0 {
                break;
            }
            for (i, xi) in x.iter_mut().enumerate() {
                let items = &self.node_items[self.node_start[i] as usize..self.node_start[i + 1] as usize];
                let mut sum = DVec3::ZERO;
                let mut count = 0u32;
                for &item in items {
                    let d = self.push[item as usize];
                    if d != DVec3::ZERO {
                        sum += d;
                        count += 1;
                    }
                }
                if count > 0 {
                    *xi += sum / count as f64;
                }
            }
        }
        // The motion bound: pairs first (their pinned motion P is known now), then every free node.
        let moved = |i: u32| if im[i as usize] == 0.0 { (x[i as usize] - anchor[i as usize]).length() } else { 0.0 };
        self.budget.clone_from(&self.base);
        for &(nodes, distance) in &self.bounds {
            let pinned = nodes.iter().map(|&i| moved(i)).fold(0.0, f64::max);
            let b = (0.45 * distance - pinned).max(0.0);
            for &i in &nodes {
                let slot = &mut self.budget[i as usize];
                *slot = slot.min(b);
            }
        }
        for i in 0..x.len() {
            if im[i] != 0.0 {
                let d = x[i] - anchor[i];
                let len = d.length();
                if len > self.budget[i] {
                    x[i] = anchor[i] + d * (self.budget[i] / len);
                }
            }
            v[i] += (x[i] - self.before[i]) / h;
            self.last_move[i] = (x[i] - x0[i]).length();
        }
        self.since = (self.since + 1) % self.window.max(1);
        report
    }
}

/// The distance between the boxes `[lo1, hi1]` and `[lo2, hi2]` (0 when they overlap), m: a lower bound on
/// the distance of anything inside them.
fn box_gap(lo1: DVec3, hi1: DVec3, lo2: DVec3, hi2: DVec3) -> f64 {
    (lo2 - hi1).max(lo1 - hi2).max(DVec3::ZERO).length()
}

/// The unit direction of `d`, or of `fallback` (a face normal or an edge cross product, which fixes the
/// line but not the side) when `d` is too short to have one; `None` when neither has a direction.
fn normal(d: DVec3, fallback: DVec3) -> Option<DVec3> {
    let l = d.length();
    if l > 1e-12 {
        return Some(d / l);
    }
    let f = fallback.length();
    (f > 0.0).then(|| fallback / f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloth::SpringKind;

    /// Two separate triangles, one above the other: a cloth of two layers.
    fn layers(gap: f64) -> (Cloth, Vec<DVec3>) {
        let x = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(0.1, gap, 0.1),
            DVec3::new(1.1, gap, 0.1),
            DVec3::new(0.1, gap, 1.1),
        ];
        let springs = vec![(0, 1, SpringKind::Structural, 1.0)];
        (Cloth::from_parts(vec![1.0; 6], springs, &x, vec![[0, 1, 2], [3, 4, 5]]), x)
    }

    #[test]
    fn a_fast_layer_does_not_tunnel_through_a_still_one() {
        // The upper triangle moves 1 m down in one step (far more than the thickness): it must stop above.
        let (cloth, x0) = layers(0.05);
        let mut sc = SelfCollision::new(0.01, 0.0);
        sc.begin(&x0);
        let mut x = x0.clone();
        let mut v = vec![DVec3::ZERO; 6];
        for p in &mut x[3..6] {
            p.y -= 1.0;
        }
        sc.detect(&cloth);
        sc.respond(&cloth, &mut x, &mut v, 0.01);
        for (i, p) in x.iter().enumerate().skip(3) {
            assert!(p.y > 0.0, "node {i} went through: {p}");
        }
    }

    #[test]
    fn close_layers_are_pushed_to_the_thickness_equally() {
        let (cloth, x0) = layers(0.004);
        let mut sc = SelfCollision::new(0.01, 0.0);
        sc.begin(&x0);
        let mut x = x0.clone();
        let mut v = vec![DVec3::ZERO; 6];
        sc.detect(&cloth);
        let report = sc.respond(&cloth, &mut x, &mut v, 0.01);
        assert!(report.contacts > 0 && report.pairs == 1, "{report:?}");
        let gap = x[3].y - x[0].y;
        assert!(gap > 0.004 && gap <= 0.01 + 1e-12, "gap {gap}");
        // Both layers give way: the lower one down, the upper one up, and the velocities say so.
        assert!(x[0].y < 0.0 && x[3].y > 0.004 && v[0].y < 0.0 && v[3].y > 0.0, "{x:?}");
    }

    #[test]
    fn friction_slows_a_slide_between_layers() {
        let slide = |mu: f64| {
            let (cloth, x0) = layers(0.008);
            let mut sc = SelfCollision::new(0.01, mu);
            sc.begin(&x0);
            let mut x = x0.clone();
            let mut v = vec![DVec3::ZERO; 6];
            for p in &mut x[3..6] {
                p.x += 0.002;
            }
            sc.detect(&cloth);
            sc.respond(&cloth, &mut x, &mut v, 0.01);
            (x[3].x - x[0].x) - 0.1
        };
        let (free, held) = (slide(0.0), slide(1.0));
        assert!((free - 0.002).abs() < 1e-9, "{free}");
        assert!(held < 0.5 * free, "friction {held} vs none {free}");
    }
}
