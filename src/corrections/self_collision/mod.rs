//! Self-collision: parts of the cloth that are not mesh neighbours are kept `thickness` apart and never pass
//! through each other, whatever the integrator.
//!
//! | quantity            | symbol | unit | where                                                        |
//! |---------------------|--------|------|--------------------------------------------------------------|
//! | thickness           | d      | m    | [`SelfCollision::thickness`]                                 |
//! | friction            | mu     | 1    | [`SelfCollision::friction`]                                  |
//! | skin of node i      | s_i    | m    | [`SelfCollision::skins`], chosen at each detection           |
//! | reach of node i     | R_i    | m    | d + s_i                                                      |
//! | start of the step   | x0_i   | m    | positions before the integrator ran                          |
//! | anchor              | xa_i   | m    | x0 of the step of the last detection                         |
//! | frame               | c_k    | m    | k f: where the list's frame is k steps after the detection   |
//! | frame's step        | f      | m    | h vf, vf the nodes' typical (per-axis median) velocity       |
//! | node's step         | l_i    | m    | h &#124;v_i - vf&#124;: its step in the frame                        |
//!
//! A Verlet list with a skin per node (as in molecular dynamics, Verlet 1967), in a frame that moves with the
//! cloth: detection finds every primitive closer than its reach at the anchor; the list then serves every
//! step, with no new detection, while every node stays within `s_i / 2` of its anchor position carried
//! along by the frame, `xa_i + c_k`. Only the listed primitives are evaluated and responded to.
//!
//! ```text
//! detection (when a node may leave s_i / 2 in the coming step: |x_i - xa_i - c_(k+1)| + 2 l_i > T_i):
//!   skin     s_i = max(min(K l_i, 0.6 e - d), 4 l_i, d / 4)        e: the shortest rest edge
//!            K = 2 SKIN_STEPS, or 4 when 4 max_j l_j > 0.6 e - d (the fastest node ends the list anyway)
//!   primitive reach  R = d + (S_1 + S_2) / 2, S the largest skin of each side's nodes
//!   patches  grid cloths' patches that provably hold nothing within reach are left out (patches.rs)
//!   pairs    the other triangles sharing no node whose boxes, each grown by (d + S_t) / 2, overlap
//!            (grid.rs: no O(n^2)) and that no diagonal (x +- y, x +- z, y +- z) / sqrt(2) separates by R,
//!            nor the line through their centroids, nor either one's normal (`separated`)
//!   list     their 6 node-triangle and 9 edge-edge primitives (primitives.rs) closer than R, sorted, unique
//! every step, on the start-of-step positions x0:
//!   each listed primitive at distance D:  g(x) = n . sum_k w_k x_k
//!            node p against triangle abc:  w = (1, -u, -v, -w)      edge ab against edge cd:  w = (1-s, s, -(1-t), -t)
//!            n = the unit direction of sum_k w_k x0_k (from the second primitive to the first)
//! response, `PASSES` Jacobi passes, each contact's push gathered per node (Bridson et al. 2002):
//!   if g < d:  delta = d - g,  W = sum_k w_k^2 / m_k
//!              dx_k  = (delta / W) (w_k / m_k) n                     the gap opens to d
//!              r_t   = tangential part of sum_k w_k (x_k - x0_k)     the layers' slide in the step
//!              dx_k -= min(1, mu delta / |r_t|) (w_k / m_k) r_t / W   Coulomb: slide cut by at most mu delta
//!   x_i += (sum of its contacts' dx) / (its number of active contacts)
//! motion bound (what makes tunnelling impossible), each free node moved back:
//!   towards xa_i + c_k until |x_i - xa_i - c_k| <= H_i = 0.45 R_i
//!   then towards x0_i until |x_i - x0_i| <= min over listed primitives containing i of (0.45 D - P)
//!                                                                        P: largest pinned motion
//!   v_i += (x_i - x_i before self-collision) / h
//! ```
//!
//! Why the bound is enough: two triangles start to cross only where a node meets a triangle or an edge meets
//! an edge, and a point of a primitive is a convex combination of its nodes, so it moves no more than its
//! fastest node. Each step moves a node along a straight line from x0 to x, and a ball holds the whole line
//! when it holds both ends.
//! - A listed primitive D apart at x0 whose nodes each stay within 0.45 D of x0 cannot close in the step.
//! - A primitive not listed was at least R = d + (S_1 + S_2) / 2 apart at the anchor. Any vector c may be
//!   taken from every node's motion: p - q = (pa - qa) + (p - pa - c) - (q - qa - c), and a point of a
//!   primitive moves, less c, by a convex combination of its nodes' motions less c (the weights sum to 1).
//!   So while every node stays within `delta_i` of xa_i + c, the two are at least R - D_1 - D_2 apart, D the
//!   largest delta of each side's nodes. With delta_i <= s_i / 2 that is at least d (no response needed);
//!   with delta_i <= H_i = 0.45 R_i it is at least 0.1 R (they cannot cross).
//!
//! So if no triangles cross at the anchor, none cross until the next detection. The frame c_k = k f is
//! fixed at the detection, so the coming step's ball is known when a step ends: the start of every step lies
//! inside its ball (the trigger keeps it within T_i = min(s_i / 2, 0.4 R_i) < H_i), and the second bound,
//! towards x0, keeps a node in it. A cloth falling or carried as a whole moves with the frame and keeps its
//! list; only its deformation uses up the skins. Detection reruns before a node would pass T_i (from its
//! step, twice over), so the hard bound only bites on a sudden jerk. Pinned nodes cannot be held back; their
//! motion is taken out of their pairs' budget and counts towards the next detection.
//!
//! Everything is a serial loop over sorted lists: contacts are in a total order (kind, then node indices) and
//! every node sums its contacts' pushes in that order, so the result is the same bits on any thread count
//! (the frame's velocity is a median, which does not depend on an order either).

pub mod grid;
pub mod neighbours;
pub mod patches;
pub mod primitives;

use crate::cloth::{Cloth, SpringKind};
use crate::corrections::Journal;
use glam::DVec3;
use grid::{Aabb, Grid};
use patches::Patches;
use primitives::{edge_edge, point_triangle};
use rayon::prelude::*;

/// Triangle pairs per rayon task of the narrow phase.
const NARROW_CHUNK: usize = 256;

/// Nodes per block of the per-step bound and trigger.
const NODE_BLOCK: usize = 64;

/// Jacobi passes of the contact push per step.
pub const PASSES: u32 = 4;

/// The skin covers this many of the fastest node's steps (each side of a pair moving towards the other).
pub const SKIN_STEPS: f64 = 16.0;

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
    /// Unit normal from the second primitive to the first, at the start of the step (zero: no direction,
    /// the contact pushes nothing).
    pub n: DVec3,
    /// Its distance at the start of the step, m.
    pub distance: f64,
}

/// What self-collision found in one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SelfReport {
    /// Pairs of non-neighbour triangles within reach of each other at the last detection (the broad
    /// phase's output).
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
    /// Per node, its skin in the current list, m (see the module docs).
    pub skins: Vec<f64>,
    /// Detections run so far.
    pub detections: u64,
    /// True when the next [`SelfCollision::detect`] must rebuild the list.
    stale: bool,
    /// The shortest rest edge, m (0 until the first detection).
    shortest: f64,
    /// Per node, h |v - vf| at the start of the detection's step, m: its step in the list's frame, from which
    /// its skin is chosen.
    fastest: Vec<f64>,
    /// The list's frame: it moves `frame` (m) each step from the anchor, and `since` steps have passed
    /// since the detection (see the module docs).
    frame: DVec3,
    since: u64,
    /// The step, s (from [`SelfCollision::begin`]).
    h: f64,
    /// Per node, the squared bounds of its quick per-step test (see [`SelfCollision::respond`]), a little
    /// short: |x - xa - c_(k+1)|, |v - vf| and |x - xa - c_k| (infinite for a pinned node).
    quick: Vec<[f64; 3]>,
    /// Per hot triangle of the last detection, the largest skin of its nodes, m (others: stale).
    tri_skin: Vec<f64>,
    /// Positions at the start of the step, m, at the listed primitives' nodes (at a detection every node's,
    /// until the detection makes them the anchor).
    start: Vec<DVec3>,
    /// Positions at the last detection, m.
    anchor: Vec<DVec3>,
    grid: Grid,
    /// The cloth's grid patches, which leave provably contact-free triangles out of detection.
    patches: Patches,
    boxes: Vec<Aabb>,
    /// The hot triangles' nodes, in the order of `boxes`.
    hot_nodes: Vec<[u32; 3]>,
    diagonals: Vec<Diagonals>,
    /// Candidate triangle pairs of the last detection.
    pairs: Vec<(u32, u32)>,
    /// The listed primitives: (kind, nodes), sorted and unique.
    list: Vec<(u8, [u32; 4])>,
    /// The listed primitives evaluated at the start of the step, in the list's order.
    contacts: Vec<Contact>,
    /// The nodes of the listed primitives, ascending, and per such node `node_start[k]..node_start[k + 1]`
    /// of `node_items`: (contact * 4 + slot), ascending.
    touched: Vec<u32>,
    node_start: Vec<u32>,
    node_items: Vec<u32>,
    /// Scratch: per contact slot, its push; per contact its motion budget; per touched node its position
    /// before the response.
    push: Vec<DVec3>,
    budget: Vec<f64>,
    before: Vec<DVec3>,
}

fn edges_of(t: [u32; 3]) -> [(u32, u32); 3] {
    let e = |a: u32, b: u32| if a < b { (a, b) } else { (b, a) };
    [e(t[0], t[1]), e(t[1], t[2]), e(t[2], t[0])]
}

impl SelfCollision {
    /// Self-collision with this thickness (m) and friction coefficient.
    pub fn new(thickness: f64, friction: f64) -> SelfCollision {
        SelfCollision { thickness, friction, stale: true, ..SelfCollision::default() }
    }

    /// The largest reach d + s_i over the nodes of the current list, m.
    pub fn reach(&self) -> f64 {
        self.thickness + self.skins.iter().copied().fold(0.0, f64::max)
    }

    /// Remembers the positions at the start of a step of `h` (s) (call before the integrator), and decides
    /// whether this step detects anew; at a detection, the list's frame takes the nodes' typical velocity
    /// from `v` (m/s).
    pub fn begin(&mut self, x: &[DVec3], v: &[DVec3], h: f64) {
        // (The end of the previous step's response decided whether a node may leave its skin in this one.)
        if self.anchor.len() != x.len() {
            self.stale = true;
        }
        self.h = h;
        if self.stale {
            self.start.clear();
            self.start.extend_from_slice(x);
            self.since = 0;
            let vf = typical(v);
            self.frame = h * vf;
            self.fastest.clear();
            self.fastest.extend(v.iter().map(|&v| h * (v - vf).length()));
        } else {
            self.since += 1;
            // Only the listed primitives' nodes need their start (the rest is bounded from the anchor).
            for &i in &self.touched {
                self.start[i as usize] = x[i as usize];
            }
        }
    }

    /// Triangles that entered the last detection's broad phase (the rest were certified: patches.rs).
    pub fn hot_triangles(&self) -> usize {
        self.patches.hot.len()
    }

    /// Makes the next step rebuild the list (benchmarks; a changed cloth): call before [`SelfCollision::begin`].
    pub fn invalidate(&mut self) {
        self.stale = true;
    }

    /// The listed primitives evaluated at the start of the last step, in their total order.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// The broad and narrow phase on the start-of-step positions when the list is stale, then the listed
    /// primitives evaluated at the start of the step.
    pub fn detect(&mut self, cloth: &Cloth) {
        if self.stale {
            self.rebuild(cloth);
        }
        let x0 = &self.start;
        self.contacts.clear();
        self.contacts.extend(self.list.iter().map(|&(kind, nodes)| evaluate(kind, nodes, x0)));
    }

    /// Detection: the list of primitives within reach at the anchor (the start of this step).
    fn rebuild(&mut self, cloth: &Cloth) {
        self.stale = false;
        self.detections += 1;
        // The start of this step becomes the anchor (swapped, not copied: `start` is read only at the listed
        // primitives' nodes, refilled below).
        std::mem::swap(&mut self.anchor, &mut self.start);
        let tris = &cloth.triangles;
        if self.shortest == 0.0 {
            let structural = cloth.springs.kind.iter().zip(&cloth.springs.rest);
            let rest = structural.filter(|(k, _)| **k == SpringKind::Structural).map(|(_, &r)| r);
            self.shortest = rest.fold(f64::INFINITY, f64::min);
            if !self.shortest.is_finite() {
                let x = &self.anchor;
                let edges = tris.iter().flat_map(|t| edges_of(*t));
                self.shortest = edges.map(|(a, b)| x[a as usize].distance(x[b as usize])).fold(f64::INFINITY, f64::min);
            }
        }
        let d = self.thickness;
        let floor = 0.25 * d;
        let cap = (0.6 * self.shortest - d).max(floor);
        // Each node's skin covers at least its coming step twice over (so the list serves it), however fast:
        // the cap only keeps a resting cloth's own neighbourhood (non-neighbour triangles about 0.7 e apart)
        // out of the list.
        // When the fastest node's own two steps already pass the cap, the list cannot outlive the coming step
        // (that node alone ends it), and larger skins elsewhere would only lengthen it: then every node takes
        // just its own coming step twice over.
        let fastest = self.fastest.iter().copied().fold(0.0, f64::max);
        let steps = if 4.0 * fastest > cap { 4.0 } else { 2.0 * SKIN_STEPS };
        self.skins.clear();
        self.skins.extend(self.fastest.iter().map(|&l| (steps * l).min(cap).max(4.0 * l).max(floor)));
        // The quick test's bounds, squared: a node with |x - xa - c_(k+1)| <= T / 2 and |v - vf| <= T / (4 h)
        // ends no list ([`surely_stays`]); a free one with |x - xa - c_k| <= H needs no bound. Each is
        // shrunk by 1e-9 against rounding: a node the exact test would act on is always flagged.
        let h = self.h;
        let im = &cloth.inv_mass;
        let down = |b: f64| b * b * (1.0 - 1e-9);
        self.quick.clear();
        self.quick.extend(self.skins.iter().zip(im).map(|(&s, &im)| {
            let t = (0.5 * s).min(0.4 * (d + s));
            let speed = if h > 0.0 { down(t / (4.0 * h)) } else { 0.0 };
            let hard = if im != 0.0 { down(0.45 * (d + s)) } else { f64::INFINITY };
            [down(0.5 * t), speed, hard]
        }));
        let skins = &self.skins;
        let top = |nodes: &[u32]| nodes.iter().map(|&i| skins[i as usize]).fold(0.0, f64::max);
        let x0 = &self.anchor;
        let p = |i: u32| x0[i as usize];
        // Only the hot triangles (patches.rs: the rest provably holds no primitive within reach) enter the
        // broad phase, and a pair of them inside one certified rectangle of patches is dropped.
        self.patches.classify(cloth, x0, d, skins);
        // Per hot triangle, the largest skin of its nodes (only hot triangles are read below).
        self.tri_skin.resize(tris.len(), 0.0);
        for &t in &self.patches.hot {
            self.tri_skin[t as usize] = top(&tris[t as usize]);
        }
        let (hot, patches, tri_skin) = (&self.patches.hot, &self.patches, &self.tri_skin);
        self.boxes.clear();
        self.boxes.extend(hot.iter().map(|&t| {
            let margin = 0.5 * (d + tri_skin[t as usize]);
            let t = tris[t as usize];
            Aabb::of_triangle(p(t[0]), p(t[1]), p(t[2]), margin)
        }));
        self.diagonals.clear();
        self.diagonals.extend(hot.iter().map(|&t| {
            let t = tris[t as usize];
            Diagonals::of([p(t[0]), p(t[1]), p(t[2])])
        }));
        // A pair of boxes that overlap may still lie R apart along a diagonal (on a grid, triangles of
        // touching cells that share no node are 0.7 cells apart): a separating diagonal drops the pair.
        let diagonals = &self.diagonals;
        let keep = |i: u32, j: u32| {
            let (ti, tj) = (hot[i as usize], hot[j as usize]);
            let reach = d + 0.5 * (tri_skin[ti as usize] + tri_skin[tj as usize]);
            !diagonals[i as usize].apart(&diagonals[j as usize], DIAGONAL_SEPARATION * reach)
                && !patches.certified(ti, tj)
        };
        self.hot_nodes.clear();
        self.hot_nodes.extend(hot.iter().map(|&t| tris[t as usize]));
        self.grid.pairs(&self.boxes, &self.hot_nodes, keep, &mut self.pairs);
        // Back to triangle ids.
        for pair in &mut self.pairs {
            *pair = (hot[pair.0 as usize], hot[pair.1 as usize]);
        }
        // Every primitive of every pair closer than its reach d + (s_1 + s_2) / 2 (s: the largest skin of each
        // side's nodes); one primitive is reached from several pairs (a node from each triangle around it),
        // so the list is sorted and made unique after.
        self.list.clear();
        let narrow = |pairs: &[(u32, u32)], list: &mut Vec<(u8, [u32; 4])>| {
            for &(i, j) in pairs {
                let (ti, tj) = (tris[i as usize], tris[j as usize]);
                let reach = d + 0.5 * (tri_skin[i as usize] + tri_skin[j as usize]);
                if separated(ti.map(p), tj.map(p), reach) {
                    continue;
                }
                for (node_tri, tri) in [(ti, tj), (tj, ti)] {
                    let (lo, hi) = (p(tri[0]).min(p(tri[1])).min(p(tri[2])), p(tri[0]).max(p(tri[1])).max(p(tri[2])));
                    let side = top(&tri);
                    for &q in &node_tri {
                        let reach = d + 0.5 * (skins[q as usize] + side);
                        // Farther than the reach from the triangle's box: farther from the triangle.
                        if box_gap(p(q), p(q), lo, hi) >= reach {
                            continue;
                        }
                        if point_triangle(p(q), p(tri[0]), p(tri[1]), p(tri[2])).distance < reach {
                            list.push((0, [q, tri[0], tri[1], tri[2]]));
                        }
                    }
                }
                for e1 in edges_of(ti) {
                    for e2 in edges_of(tj) {
                        let (e1, e2) = if e1 < e2 { (e1, e2) } else { (e2, e1) };
                        let reach = d + 0.5 * (top(&[e1.0, e1.1]) + top(&[e2.0, e2.1]));
                        let (a, b, c, e) = (p(e1.0), p(e1.1), p(e2.0), p(e2.1));
                        if box_gap(a.min(b), a.max(b), c.min(e), c.max(e)) >= reach {
                            continue;
                        }
                        if edge_edge(a, b, c, e).distance < reach {
                            list.push((1, [e1.0, e1.1, e2.0, e2.1]));
                        }
                    }
                }
            }
        };
        // In chunks on rayon's pool (a pair is heavy enough that a few hundred pay for waking it),
        // concatenated in chunk order and sorted: the same list on any thread count.
        if self.pairs.len() <= NARROW_CHUNK {
            narrow(&self.pairs, &mut self.list);
        } else {
            let parts: Vec<Vec<(u8, [u32; 4])>> = self
                .pairs
                .par_chunks(NARROW_CHUNK)
                .map(|chunk| {
                    let mut part = Vec::new();
                    narrow(chunk, &mut part);
                    part
                })
                .collect();
            for part in parts {
                self.list.extend_from_slice(&part);
            }
        }
        self.list.sort_unstable();
        self.list.dedup();
        // Per touched node, its primitives' slots by counting sort, ascending.
        self.touched.clear();
        self.touched.extend(self.list.iter().flat_map(|(_, nodes)| *nodes));
        self.touched.sort_unstable();
        self.touched.dedup();
        let n = self.touched.len();
        self.node_start.clear();
        self.node_start.resize(n + 1, 0);
        let rank = |i: u32, touched: &[u32]| touched.binary_search(&i).unwrap();
        for (_, nodes) in &self.list {
            for &i in nodes {
                self.node_start[rank(i, &self.touched) + 1] += 1;
            }
        }
        for k in 0..n {
            self.node_start[k + 1] += self.node_start[k];
        }
        self.node_items.clear();
        self.node_items.resize(self.node_start[n] as usize, 0);
        let mut fill = self.node_start[..n].to_vec();
        for (c, (_, nodes)) in self.list.iter().enumerate() {
            for (k, &i) in nodes.iter().enumerate() {
                let r = rank(i, &self.touched);
                self.node_items[fill[r] as usize] = (c * 4 + k) as u32;
                fill[r] += 1;
            }
        }
        self.start.resize(self.anchor.len(), DVec3::ZERO);
        for &i in &self.touched {
            self.start[i as usize] = self.anchor[i as usize];
        }
    }

    /// The response: pushes contacts to `thickness` with friction, then bounds every free node's motion so
    /// nothing tunnels; velocities follow the position changes over `h` (s). Every node it may move is
    /// noted in `journal` first, in ascending order.
    pub fn respond(
        &mut self,
        cloth: &Cloth,
        x: &mut [DVec3],
        v: &mut [DVec3],
        h: f64,
        journal: &mut Journal,
    ) -> SelfReport {
        let (x0, anchor) = (&self.start, &self.anchor);
        let im = &cloth.inv_mass;
        let mut report = SelfReport { pairs: self.pairs.len(), contacts: 0 };
        self.before.clear();
        self.before.extend(self.touched.iter().map(|&i| x[i as usize]));
        for &i in &self.touched {
            journal.note(i as usize, x[i as usize], v[i as usize]);
        }
        let noted = journal.entries.len();
        self.push.clear();
        self.push.resize(self.contacts.len() * 4, DVec3::ZERO);
        for pass in 0..PASSES {
            let mut active = 0;
            for (c, contact) in self.contacts.iter().enumerate() {
                let slots = &mut self.push[c * 4..c * 4 + 4];
                slots.fill(DVec3::ZERO);
                if contact.n == DVec3::ZERO {
                    continue;
                }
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
            for (k, &i) in self.touched.iter().enumerate() {
                let items = &self.node_items[self.node_start[k] as usize..self.node_start[k + 1] as usize];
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
                    x[i as usize] += sum / count as f64;
                }
            }
        }
        for (k, &i) in self.touched.iter().enumerate() {
            v[i as usize] += (x[i as usize] - self.before[k]) / h;
        }
        // The list's bound, from the anchor: moved back towards the anchor position. Then whether a node may
        // leave its skin in the coming step (its drift plus its step twice over past T_i), which makes the
        // next step detect anew.
        let d = self.thickness;
        let skins = &self.skins;
        // The frame now and at the start of the coming step, and its velocity.
        let (frame, next, vf) = (self.since as f64 * self.frame, (self.since + 1) as f64 * self.frame, self.frame / h);
        let mut stale = false;
        // In blocks of nodes: most blocks are told at once by the quick test (`quick`), without a branch per
        // node, to need neither the bound nor a detection; the others take the exact test node by node (the
        // same result either way).
        for block in 0..x.len().div_ceil(NODE_BLOCK) {
            let nodes = block * NODE_BLOCK..((block + 1) * NODE_BLOCK).min(x.len());
            let mut flagged = false;
            for i in nodes.clone() {
                let [drift, speed, hard] = self.quick[i];
                let a = x[i] - anchor[i] - frame;
                let far = (a - self.frame).length_squared() > drift;
                flagged |= far | ((v[i] - vf).length_squared() > speed) | (a.length_squared() > hard);
            }
            if !flagged {
                continue;
            }
            for i in nodes {
                let hard = 0.45 * (d + skins[i]);
                let a = x[i] - anchor[i] - frame;
                let len2 = a.length_squared();
                if im[i] != 0.0 && len2 > hard * hard {
                    journal.note(i, x[i], v[i]);
                    let old = x[i];
                    x[i] = anchor[i] + frame + a * (hard / len2.sqrt());
                    v[i] += (x[i] - old) / h;
                }
                stale = stale || leaves(x[i] - anchor[i] - next, h * (v[i] - vf), d, skins[i]);
            }
        }
        // The listed primitives' bound, from the start of the step (their pinned motion P is known now):
        // moved back towards x0, which is inside the anchor's ball, so the node stays inside it.
        let moved = |i: u32| if im[i as usize] == 0.0 { (x[i as usize] - x0[i as usize]).length() } else { 0.0 };
        self.budget.clear();
        self.budget.extend(self.contacts.iter().map(|c| {
            let pinned = c.nodes.iter().map(|&i| moved(i)).fold(0.0, f64::max);
            (0.45 * c.distance - pinned).max(0.0)
        }));
        for (k, &i) in self.touched.iter().enumerate() {
            let i = i as usize;
            if im[i] != 0.0 {
                let items = &self.node_items[self.node_start[k] as usize..self.node_start[k + 1] as usize];
                let b = items.iter().map(|&item| self.budget[item as usize / 4]).fold(f64::INFINITY, f64::min);
                let d = x[i] - x0[i];
                let len = d.length();
                if len > b {
                    let old = x[i];
                    x[i] = x0[i] + d * (b / len);
                    v[i] += (x[i] - old) / h;
                }
            }
            stale = stale || leaves(x[i] - anchor[i] - next, h * (v[i] - vf), d, self.skins[i]);
        }
        if journal.entries.len() > noted && noted > 0 {
            // The bound's nodes after the listed ones: ascending again (stable, so a node's first note, its
            // state before self-collision, stays first).
            journal.entries.sort_by_key(|e| e.0);
        }
        self.stale |= stale;
        report
    }
}
/// Slightly more than sqrt(2): the diagonals below are not unit vectors, so a gap of sqrt(2) R along one
/// is a gap of R along the unit direction (and the surplus keeps rounding on the safe side).
const DIAGONAL_SEPARATION: f64 = 1.414_22;

/// A triangle's extent along the six diagonals x + y, x - y, x + z, x - z, y + z, y - z (with the box, an
/// 18-sided bounding polytope: Klosowski et al. 1998): `lo[k]..hi[k]`, m.
#[derive(Clone, Copy, Debug, Default)]
struct Diagonals {
    lo: [f64; 6],
    hi: [f64; 6],
}

impl Diagonals {
    fn of(p: [DVec3; 3]) -> Diagonals {
        let mut d = Diagonals { lo: [f64::INFINITY; 6], hi: [f64::NEG_INFINITY; 6] };
        for q in p {
            let a = [q.x + q.y, q.x - q.y, q.x + q.z, q.x - q.z, q.y + q.z, q.y - q.z];
            for (k, a) in a.into_iter().enumerate() {
                d.lo[k] = d.lo[k].min(a);
                d.hi[k] = d.hi[k].max(a);
            }
        }
        d
    }

    /// True when some diagonal separates the two by at least `gap` (in its own, unnormalised, units).
    #[inline(always)]
    fn apart(&self, o: &Diagonals, gap: f64) -> bool {
        (0..6).any(|k| o.lo[k] - self.hi[k] >= gap || self.lo[k] - o.hi[k] >= gap)
    }
}

/// True when a node `drift` (m) from its place in the list's frame, stepping `step` (m) in that frame, may
/// leave its skin `s` (m) in the coming step: |drift| + 2 |step| > T = min(s / 2, 0.4 (d + s)) (`d` the
/// thickness, m). Most nodes are told by squares alone ([`surely_stays`]).
#[inline(always)]
fn leaves(drift: DVec3, step: DVec3, d: f64, s: f64) -> bool {
    if surely_stays(drift, step, d, s) {
        return false;
    }
    let t = (0.5 * s).min(0.4 * (d + s));
    drift.length() + 2.0 * step.length() > t
}

/// True when both |drift| and 2 |step| are at most T / 2 (see [`leaves`]), by squares: the node stays.
#[inline(always)]
fn surely_stays(drift: DVec3, step: DVec3, d: f64, s: f64) -> bool {
    let t = (0.5 * s).min(0.4 * (d + s));
    let (q, l2) = (drift.length_squared(), step.length_squared());
    (4.0 * q <= t * t) & (16.0 * l2 <= t * t)
}

/// The nodes' typical velocity, m/s: per axis the median over at most 256 of them, evenly spaced (any vector
/// is correct, see the module docs; this one moves with the bulk of the cloth and ignores a few pins).
fn typical(v: &[DVec3]) -> DVec3 {
    if v.is_empty() {
        return DVec3::ZERO;
    }
    let stride = v.len().div_ceil(256);
    let mut axis: Vec<f64> = Vec::with_capacity(256);
    let mut median = |k: usize| {
        axis.clear();
        axis.extend(v.iter().step_by(stride).map(|v| v[k]));
        let mid = axis.len() / 2;
        *axis.select_nth_unstable_by(mid, f64::total_cmp).1
    };
    let m = DVec3::new(median(0), median(1), median(2));
    if m.is_finite() {
        m
    } else {
        DVec3::ZERO
    }
}

/// True when the triangles `a` and `b` lie at least `reach` (m) apart along the line through their centroids
/// or along either one's normal, so that none of their primitives is closer than `reach`: every point of a
/// primitive is a convex combination of its triangle's corners, so its projection on a unit axis lies within
/// the corners' projections, and the distance of two points is at least the distance of their projections.
/// (A surplus of 1e-9 of the figures involved keeps rounding on the safe side.)
fn separated(a: [DVec3; 3], b: [DVec3; 3], reach: f64) -> bool {
    let (ca, cb) = ((a[0] + a[1] + a[2]) / 3.0, (b[0] + b[1] + b[2]) / 3.0);
    let slack = 1e-9 * (reach + ca.abs().max_element() + cb.abs().max_element() + (ca - cb).length());
    let gap = |axis: DVec3| {
        let l = axis.length();
        if l == 0.0 || !l.is_finite() {
            return 0.0;
        }
        let u = axis / l;
        let (pa, pb) = (a.map(|q| u.dot(q)), b.map(|q| u.dot(q)));
        let (lo_a, hi_a) = (pa[0].min(pa[1]).min(pa[2]), pa[0].max(pa[1]).max(pa[2]));
        let (lo_b, hi_b) = (pb[0].min(pb[1]).min(pb[2]), pb[0].max(pb[1]).max(pb[2]));
        (lo_b - hi_a).max(lo_a - hi_b)
    };
    let need = reach + slack;
    gap(cb - ca) >= need
        || gap((a[1] - a[0]).cross(a[2] - a[0])) >= need
        || gap((b[1] - b[0]).cross(b[2] - b[0])) >= need
}

/// A listed primitive evaluated at `x`: its weights, normal and distance.
fn evaluate(kind: u8, nodes: [u32; 4], x: &[DVec3]) -> Contact {
    let p = |i: u32| x[i as usize];
    let (w, n, distance) = if kind == 0 {
        let [q, a, b, c] = nodes;
        let r = point_triangle(p(q), p(a), p(b), p(c));
        let face = (p(b) - p(a)).cross(p(c) - p(a));
        ([1.0, -r.bary[0], -r.bary[1], -r.bary[2]], normal(p(q) - r.point, face), r.distance)
    } else {
        let [a, b, c, d] = nodes.map(p);
        let r = edge_edge(a, b, c, d);
        ([1.0 - r.s, r.s, -(1.0 - r.t), -r.t], normal(r.c1 - r.c2, (b - a).cross(d - c)), r.distance)
    };
    Contact { kind, nodes, w, n: n.unwrap_or(DVec3::ZERO), distance }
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
    use super::neighbours::share_vertex;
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

    /// Every primitive of every pair of triangles sharing no node that is closer than its reach, by brute
    /// force over all pairs: what detection must list.
    fn brute_force_list(cloth: &Cloth, x: &[DVec3], d: f64, skins: &[f64]) -> Vec<(u8, [u32; 4])> {
        let tris = &cloth.triangles;
        let top = |nodes: &[u32]| nodes.iter().map(|&i| skins[i as usize]).fold(0.0, f64::max);
        let p = |i: u32| x[i as usize];
        let mut list = Vec::new();
        for (a, ta) in tris.iter().enumerate() {
            for tb in &tris[a + 1..] {
                if share_vertex(*ta, *tb) {
                    continue;
                }
                for (nodes, tri) in [(ta, tb), (tb, ta)] {
                    for &q in nodes {
                        let reach = d + 0.5 * (skins[q as usize] + top(tri));
                        if point_triangle(p(q), p(tri[0]), p(tri[1]), p(tri[2])).distance < reach {
                            list.push((0, [q, tri[0], tri[1], tri[2]]));
                        }
                    }
                }
                for e1 in edges_of(*ta) {
                    for e2 in edges_of(*tb) {
                        let (e1, e2) = if e1 < e2 { (e1, e2) } else { (e2, e1) };
                        let reach = d + 0.5 * (top(&[e1.0, e1.1]) + top(&[e2.0, e2.1]));
                        if edge_edge(p(e1.0), p(e1.1), p(e2.0), p(e2.1)).distance < reach {
                            list.push((1, [e1.0, e1.1, e2.0, e2.1]));
                        }
                    }
                }
            }
        }
        list.sort_unstable();
        list.dedup();
        list
    }

    /// Detection (patches, grid, diagonals, narrow phase) lists exactly what brute force lists, on a flat, a
    /// wavy and a folded grid cloth with skins that differ from node to node, and a second cloth beside it.
    #[test]
    fn detection_lists_what_brute_force_lists() {
        use crate::mesh::Mesh;
        let mesh = Mesh::grid([1.2, 0.8], [24, 16]);
        let shapes: [fn(DVec3) -> DVec3; 3] = [
            |p| p,
            |p| DVec3::new(p.x, 0.08 * (9.0 * p.x).sin() * (7.0 * p.z).cos(), p.z),
            |p| if p.x < 0.1 { p } else { DVec3::new(0.2 - p.x, -0.012, p.z + 0.3 * p.x * p.x) },
        ];
        for (k, shape) in shapes.iter().enumerate() {
            let a: Vec<DVec3> = mesh.vertices.iter().map(|&p| shape(p)).collect();
            let b: Vec<DVec3> = mesh.vertices.iter().map(|&p| shape(p) + DVec3::new(0.3, 0.015, 0.1)).collect();
            let part = |x: &[DVec3]| {
                Cloth::from_parts(
                    vec![1.0; x.len()],
                    vec![(0, 1, SpringKind::Structural, 1.0)],
                    x,
                    mesh.triangles.clone(),
                )
            };
            let cloth = Cloth::join(&[("a".into(), part(&a), &a), ("b".into(), part(&b), &b)]);
            let x: Vec<DVec3> = a.iter().chain(&b).copied().collect();
            // Velocities that give every node its own skin (some at the floor, some at the cap).
            let v: Vec<DVec3> = (0..x.len()).map(|i| DVec3::new(0.0, ((i * 7919) % 13) as f64 * 0.02, 0.0)).collect();
            let mut sc = SelfCollision::new(0.01, 0.3);
            sc.begin(&x, &v, 0.01);
            sc.detect(&cloth);
            let expected = brute_force_list(&cloth, &x, 0.01, &sc.skins);
            assert!(!expected.is_empty() || k == 0, "shape {k}: nothing within reach");
            assert_eq!(sc.list, expected, "shape {k}");
            let spread = sc.skins.iter().copied().fold(0.0, f64::max) - sc.skins.iter().copied().fold(1.0, f64::min);
            assert!(spread > 0.0, "shape {k}: the skins are all one");
        }
    }

    #[test]
    fn a_fast_layer_does_not_tunnel_through_a_still_one() {
        // The upper triangle moves 1 m down in one step (far more than the thickness): it must stop above.
        let (cloth, x0) = layers(0.05);
        let mut sc = SelfCollision::new(0.01, 0.0);
        sc.begin(&x0, &[DVec3::ZERO; 6], 0.01);
        let mut x = x0.clone();
        let mut v = vec![DVec3::ZERO; 6];
        for p in &mut x[3..6] {
            p.y -= 1.0;
        }
        sc.detect(&cloth);
        sc.respond(&cloth, &mut x, &mut v, 0.01, &mut Journal::default());
        for (i, p) in x.iter().enumerate().skip(3) {
            assert!(p.y > 0.0, "node {i} went through: {p}");
        }
    }

    #[test]
    fn close_layers_are_pushed_to_the_thickness_equally() {
        let (cloth, x0) = layers(0.004);
        let mut sc = SelfCollision::new(0.01, 0.0);
        sc.begin(&x0, &[DVec3::ZERO; 6], 0.01);
        let mut x = x0.clone();
        let mut v = vec![DVec3::ZERO; 6];
        sc.detect(&cloth);
        let report = sc.respond(&cloth, &mut x, &mut v, 0.01, &mut Journal::default());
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
            sc.begin(&x0, &[DVec3::ZERO; 6], 0.01);
            let mut x = x0.clone();
            let mut v = vec![DVec3::ZERO; 6];
            for p in &mut x[3..6] {
                p.x += 0.002;
            }
            sc.detect(&cloth);
            sc.respond(&cloth, &mut x, &mut v, 0.01, &mut Journal::default());
            (x[3].x - x[0].x) - 0.1
        };
        let (free, held) = (slide(0.0), slide(1.0));
        assert!((free - 0.002).abs() < 1e-9, "{free}");
        assert!(held < 0.5 * free, "friction {held} vs none {free}");
    }
}
