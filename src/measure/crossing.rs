//! Counting triangles that pass through each other, independently of the self-collision code: the check the
//! tests apply to every recorded frame and the recorder's "first crossing" warning.
//!
//! Two triangles that share no node *cross* when an edge of one passes through the other (for triangles in
//! general position, two triangles intersect exactly when that happens for some edge of either). An edge
//! `pq` passes through triangle `abc` when p and q lie strictly on opposite sides of its plane and the line
//! pq passes strictly inside the three edges, all decided by the signs of orientation determinants:
//!
//! ```text
//! orient(a, b, c, d) = (b - a) . ((c - a) x (d - a))            six times the signed volume, m^3
//! pq crosses abc  <=>  orient(a,b,c,p) orient(a,b,c,q) < 0  and  orient(p,q,a,b), orient(p,q,b,c),
//!                      orient(p,q,c,a) are all > 0 or all < 0
//! ```
//!
//! Each determinant is computed in f64 and its sign is trusted beyond the forward error bound of
//! Shewchuk (1997, "Adaptive precision floating-point arithmetic and fast robust geometric predicates",
//! `o3derrboundA`); within it, the determinant is summed exactly as a floating-point expansion (two-sum,
//! two-product, Grow-Expansion from the same paper), so every sign is exact. Touching (a zero determinant)
//! is not crossing. Candidate pairs come from this module's own uniform grid over the triangles' boxes
//! ([`count`]), not from the collision code's.
//!
//! The simulation's per-frame check ([`Counter::count_cloth`], behind the recorder's warning) first leaves out
//! the parts of grid cloths that provably cannot cross: the patches of self-collision's detection
//! ([`crate::corrections::self_collision::patches`]) certified at reach zero. Where a rectangle of patches
//! has sigma_min(M) - eps > 0, the cloth's map f is one to one on it, |f(w) - f(u)| >= (sigma_min(M) - eps)
//! |w - u| > 0, so two of its triangles that share no node (disjoint in grid coordinates) share no point
//! either. Only hot triangles (in a patch not certified alone, or whose box overlaps one it is not certified
//! with) enter the grid; a crossing pair always has both of its triangles hot. The tests count with [`count`]
//! alone, which shares no code with the collision response, and a unit test checks that both counts agree.

use crate::cloth::Cloth;
use crate::corrections::self_collision::patches::Patches;
use glam::DVec3;
use rayon::prelude::*;

/// Entries of the grid per rayon task.
const ENTRIES_PER_TASK: usize = 4096;

/// The result of a count.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Crossings {
    /// Pairs of triangles that certainly cross.
    pub pairs: usize,
    /// The first crossing pair (lowest triangle indices), if any.
    pub first: Option<(u32, u32)>,
}

#[derive(Clone, Copy, PartialEq)]
enum Sign {
    Neg,
    Zero,
    Pos,
}

/// The sign of orient(a, b, c, d): the f64 determinant when it is beyond its error bound, else exactly.
fn orient(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> Sign {
    let (ba, ca, da) = (b - a, c - a, d - a);
    let det = ba.dot(ca.cross(da));
    let perm = ba.x.abs() * ((ca.y * da.z).abs() + (ca.z * da.y).abs())
        + ba.y.abs() * ((ca.z * da.x).abs() + (ca.x * da.z).abs())
        + ba.z.abs() * ((ca.x * da.y).abs() + (ca.y * da.x).abs());
    let eps = f64::EPSILON / 2.0;
    // Shewchuk's o3derrboundA is (7 + 56 eps) eps; the room up to 16 covers the rounded differences.
    let bound = (16.0 + 64.0 * eps) * eps * perm;
    if det > bound {
        Sign::Pos
    } else if det < -bound {
        Sign::Neg
    } else if perm == 0.0 {
        // Every product has a zero factor, and a difference of doubles is zero only when they are equal.
        Sign::Zero
    } else {
        exact_orient(a, b, c, d)
    }
}

/// x + y = a + b exactly (Knuth's two-sum).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    let bv = x - a;
    let av = x - bv;
    (x, (a - av) + (b - bv))
}

/// x + y = a b exactly (with a fused multiply-add).
fn two_product(a: f64, b: f64) -> (f64, f64) {
    let x = a * b;
    (x, a.mul_add(b, -x))
}

/// Adds `b` to the nonoverlapping expansion `e` (Shewchuk's Grow-Expansion), keeping it nonoverlapping.
fn grow(e: &mut Vec<f64>, b: f64) {
    let mut q = b;
    for h in e.iter_mut() {
        let (s, r) = two_sum(q, *h);
        *h = r;
        q = s;
    }
    e.push(q);
}

/// The sign of the orientation determinant in exact arithmetic (expansions; only reached when the f64
/// value is within its error bound). Exact unless a product under- or overflows.
fn exact_orient(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> Sign {
    let diff = |p: DVec3, q: DVec3| -> [[f64; 2]; 3] {
        let (x, y, z) = (two_sum(p.x, -q.x), two_sum(p.y, -q.y), two_sum(p.z, -q.z));
        [[x.0, x.1], [y.0, y.1], [z.0, z.1]]
    };
    let (ba, ca, da) = (diff(b, a), diff(c, a), diff(d, a));
    let mut e: Vec<f64> = Vec::with_capacity(256);
    // ba . (ca x da) = sum over the even and odd permutations (i, j, k) of +- ba_i ca_j da_k.
    for (i, j, k, sign) in
        [(0, 1, 2, 1.0), (1, 2, 0, 1.0), (2, 0, 1, 1.0), (0, 2, 1, -1.0), (1, 0, 2, -1.0), (2, 1, 0, -1.0)]
    {
        for &p in &ba[i] {
            for &q in &ca[j] {
                let (x, y) = two_product(p, q);
                for &r in &da[k] {
                    for part in [x, y] {
                        let (u, w) = two_product(part, r);
                        grow(&mut e, sign * u);
                        grow(&mut e, sign * w);
                    }
                }
            }
        }
    }
    match e.iter().rev().find(|&&h| h != 0.0) {
        Some(&h) if h > 0.0 => Sign::Pos,
        Some(_) => Sign::Neg,
        None => Sign::Zero,
    }
}

/// Whether segment `pq` passes strictly through the inside of triangle `abc`.
fn segment_crosses(p: DVec3, q: DVec3, a: DVec3, b: DVec3, c: DVec3) -> bool {
    match (orient(a, b, c, p), orient(a, b, c, q)) {
        (Sign::Pos, Sign::Neg) | (Sign::Neg, Sign::Pos) => {}
        _ => return false,
    }
    let s = [orient(p, q, a, b), orient(p, q, b, c), orient(p, q, c, a)];
    s.iter().all(|&x| x == Sign::Pos) || s.iter().all(|&x| x == Sign::Neg)
}

/// True when the three points lie strictly on one side of the plane of `abc`.
fn one_side(a: DVec3, b: DVec3, c: DVec3, p: [DVec3; 3]) -> bool {
    let s = p.map(|p| orient(a, b, c, p));
    s.iter().all(|&x| x == Sign::Pos) || s.iter().all(|&x| x == Sign::Neg)
}

/// Whether triangles `t` and `u` (sharing no vertex) cross: an edge of one passes through the other.
pub fn triangles_cross(t: [DVec3; 3], u: [DVec3; 3]) -> bool {
    if one_side(t[0], t[1], t[2], u) || one_side(u[0], u[1], u[2], t) {
        return false;
    }
    [(t, u), (u, t)].iter().any(|(s, o)| (0..3).any(|k| segment_crosses(s[k], s[(k + 1) % 3], o[0], o[1], o[2])))
}

/// True when the boxes `[lo, hi]` and `[lo2, hi2]` share no inner point: they are apart, or touch only along
/// a plane x, y or z = c. Two triangles in such boxes cannot cross: one lies in {x <= c}, the other in
/// {x >= c}, so a point where an edge of one passes strictly through the inside of the other lies on x = c;
/// the inside of a triangle in {x <= c} meets that plane only when the whole triangle lies in it, and then
/// the edge's ends cannot lie strictly on opposite sides of its plane. (This keeps a flat cloth's touching
/// neighbours, whose orientations are exactly zero and take the slow exact path, out of the test.)
#[inline(always)]
fn apart(lo: DVec3, hi: DVec3, lo2: DVec3, hi2: DVec3) -> bool {
    lo2.x >= hi.x || lo.x >= hi2.x || lo2.y >= hi.y || lo.y >= hi2.y || lo2.z >= hi.z || lo.z >= hi2.z
}

/// Counts the pairs of triangles of `triangles` (node indices into `x`) that share no node and cross
/// (a fresh [`Counter`]; one kept from frame to frame reuses its buffers).
pub fn count(x: &[DVec3], triangles: &[[u32; 3]]) -> Crossings {
    Counter::default().count(x, triangles)
}

/// The buffers of [`Counter::count`], kept between counts.
#[derive(Clone, Debug, Default)]
pub struct Counter {
    boxes: Vec<(DVec3, DVec3)>,
    extents: Vec<f64>,
    /// (cube, triangle, home axes): a triangle in a cube (its packed coordinates), and on which axes that
    /// cube is the one of the triangle's lowest corner (bits 0, 1, 2: x, y, z).
    entries: Vec<(u64, u32, u8)>,
    sorted: Vec<(u64, u32, u8)>,
    start: Vec<u32>,
    fill: Vec<u32>,
    /// [`Counter::count_cloth`]: the patches at reach zero, a zero skin per node, the hot triangles' nodes.
    patches: Patches,
    zeros: Vec<f64>,
    hot: Vec<[u32; 3]>,
}

/// Bits per axis of a packed cube (a cloth spanning more cubes than that along an axis is swept instead).
const CUBE_BITS: u32 = 21;

impl Counter {
    /// Counts the pairs of triangles of `triangles` (node indices into `x`) that share no node and cross.
    ///
    /// Candidates come from a uniform grid of cubes of side `c`, twice the median of the triangles' largest box
    /// extents (of up to 4,096 triangles evenly spaced; and at least a quarter of the largest, so that no
    /// triangle covers more than 5^3 cubes): each triangle is entered in every cube its box touches, the
    /// entries are sorted by counting into buckets (one per cube of the cubes' block when that is at most 8
    /// cubes a triangle, numbered x fastest, so neighbouring buckets read neighbouring memory; else a hash of
    /// the cube), and two triangles are tested in the one cube that holds the lowest corner of
    /// their boxes' overlap, max(lo_1, lo_2) (a point of both boxes, so both are entered there; floor being
    /// monotone, that cube is max(cube(lo_1), cube(lo_2)): on every axis it is one of the two's own lowest
    /// cube, which each entry carries as a bit). Each pair whose boxes overlap is tested exactly once; the
    /// found pairs are sorted, so the result needs no order.
    pub fn count(&mut self, x: &[DVec3], triangles: &[[u32; 3]]) -> Crossings {
        let found = self.pairs(x, triangles);
        Crossings { pairs: found.len(), first: found.first().copied() }
    }

    /// The same count for `cloth`'s triangles at positions `x`, leaving out the triangles of its grid cloths
    /// that their patches prove cannot cross (see the module docs): the same result as [`Counter::count`].
    pub fn count_cloth(&mut self, x: &[DVec3], cloth: &Cloth) -> Crossings {
        let found = self.pairs_cloth(x, cloth);
        Crossings { pairs: found.len(), first: found.first().copied() }
    }

    /// The crossing pairs of [`Counter::count_cloth`], (lower index, higher), sorted.
    fn pairs_cloth(&mut self, x: &[DVec3], cloth: &Cloth) -> Vec<(u32, u32)> {
        let triangles = &cloth.triangles;
        self.zeros.resize(x.len(), 0.0);
        // Reach zero: thickness 0, no skins, nothing sweeps.
        self.patches.classify(cloth, x, &[], 0.0, &self.zeros);
        let hot = std::mem::take(&mut self.patches.hot);
        if hot.len() == triangles.len() {
            self.patches.hot = hot;
            return self.pairs(x, triangles);
        }
        let mut nodes = std::mem::take(&mut self.hot);
        nodes.clear();
        nodes.extend(hot.iter().map(|&t| triangles[t as usize]));
        let mut found = self.pairs(x, &nodes);
        // Back to the cloth's triangle ids: `hot` ascends, so the pairs stay (lower, higher) and sorted.
        for pair in &mut found {
            *pair = (hot[pair.0 as usize], hot[pair.1 as usize]);
        }
        (self.patches.hot, self.hot) = (hot, nodes);
        found
    }

    /// The crossing pairs of [`Counter::count`], (lower index, higher), sorted.
    fn pairs(&mut self, x: &[DVec3], triangles: &[[u32; 3]]) -> Vec<(u32, u32)> {
        let corners = |t: &[u32; 3]| t.map(|i| x[i as usize]);
        self.boxes.clear();
        self.boxes.extend(triangles.iter().map(|t| {
            let [a, b, c] = corners(t);
            (a.min(b).min(c), a.max(b).max(c))
        }));
        let boxes = &self.boxes;
        if boxes.is_empty() || boxes.iter().any(|(lo, hi)| !lo.is_finite() || !hi.is_finite()) {
            return pairs_by_sweep(x, triangles, boxes);
        }
        // The median extent from at most 4,096 triangles evenly spaced (any side is correct; this one keeps
        // a typical triangle within a few cubes).
        let every = boxes.len().div_ceil(4096);
        self.extents.clear();
        self.extents.extend(boxes.iter().step_by(every).map(|(lo, hi)| (*hi - *lo).max_element()));
        let largest = boxes.iter().map(|(lo, hi)| (*hi - *lo).max_element()).fold(0.0, f64::max);
        let mid = self.extents.len() / 2;
        let median = *self.extents.select_nth_unstable_by(mid, f64::total_cmp).1;
        let side = (2.0 * median).max(0.25 * largest);
        let origin = boxes.iter().fold(DVec3::INFINITY, |m, (lo, _)| m.min(*lo));
        let top = boxes.iter().fold(DVec3::NEG_INFINITY, |m, (_, hi)| m.max(*hi));
        if side <= 0.0 || ((top - origin) / side).max_element() >= (1u64 << CUBE_BITS) as f64 - 2.0 {
            return pairs_by_sweep(x, triangles, boxes);
        }
        let inv = 1.0 / side;
        // Coordinates are at least 0 here, so truncation is the floor (and needs no call to libm).
        let cube = |p: DVec3| {
            let c = (p - origin) * inv;
            [c.x as u64, c.y as u64, c.z as u64]
        };
        // Cubes are numbered in their block, x fastest, when it holds at most 8 per triangle (neighbouring
        // buckets then hold neighbouring cubes, whose triangles lie near each other in memory); else packed
        // and hashed below.
        let dims = cube(top).map(|c| c + 1);
        let block = dims[0].checked_mul(dims[1]).and_then(|c| c.checked_mul(dims[2]));
        let dense = block.filter(|&c| c <= 8 * triangles.len() as u64 + 64);
        let key = |[i, j, k]: [u64; 3]| match dense {
            Some(_) => i + dims[0] * (j + dims[1] * k),
            None => i | (j << CUBE_BITS) | (k << (2 * CUBE_BITS)),
        };
        // Every (cube, triangle, home axes) entry.
        self.entries.clear();
        for (t, (lo, hi)) in boxes.iter().enumerate() {
            let (a, b) = (cube(*lo), cube(*hi));
            for k in a[2]..=b[2] {
                for j in a[1]..=b[1] {
                    for i in a[0]..=b[0] {
                        let home = (i == a[0]) as u8 | ((j == a[1]) as u8) << 1 | ((k == a[2]) as u8) << 2;
                        self.entries.push((key([i, j, k]), t as u32, home));
                    }
                }
            }
        }
        // Counting sort into buckets: one per cube of the block, or a hash of the cube (then a bucket may
        // hold several cubes); entries keep their order in a bucket.
        let buckets = dense.map_or(self.entries.len().next_power_of_two(), |c| c as usize);
        let bucket = |c: u64| match dense {
            Some(_) => c as usize,
            None => {
                let h = c.wrapping_mul(0x9e37_79b9_7f4a_7c15);
                ((h ^ (h >> 31)) & (buckets as u64 - 1)) as usize
            }
        };
        self.start.clear();
        self.start.resize(buckets + 1, 0);
        for e in &self.entries {
            self.start[bucket(e.0) + 1] += 1;
        }
        for k in 0..buckets {
            self.start[k + 1] += self.start[k];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.start);
        self.sorted.clear();
        self.sorted.resize(self.entries.len(), (0, 0, 0));
        for &e in &self.entries {
            let b = bucket(e.0);
            self.sorted[self.fill[b] as usize] = e;
            self.fill[b] += 1;
        }
        let (sorted, start) = (&self.sorted, &self.start);
        // The pairs of the buckets `range`. A bucket's boxes are copied beside each other first, so that its
        // pairs read them in order, and sorted by their lower x, so that each meets only those that start
        // before it ends along x.
        let test = |range: std::ops::Range<usize>| {
            let mut found: Vec<(u32, u32)> = Vec::new();
            let mut near: Vec<(DVec3, DVec3, u64, u32, u8)> = Vec::new();
            for b in range {
                let items = &sorted[start[b] as usize..start[b + 1] as usize];
                if items.len() < 2 {
                    continue;
                }
                near.clear();
                near.extend(items.iter().map(|&(cell, i, home)| {
                    let (lo, hi) = boxes[i as usize];
                    (lo, hi, cell, i, home)
                }));
                near.sort_unstable_by(|p, q| p.0.x.total_cmp(&q.0.x));
                for (k, &(lo, hi, cell, i, home)) in near.iter().enumerate() {
                    for &(lo2, hi2, other, j, home2) in &near[k + 1..] {
                        // Sorted by their lower x: the rest start where this one ends or beyond (apart).
                        if lo2.x >= hi.x {
                            break;
                        }
                        // The same cube, and on every axis one of the two is at home in it.
                        if other != cell || home | home2 != 7 || apart(lo, hi, lo2, hi2) {
                            continue;
                        }
                        if pair_crosses(x, triangles, i, j) {
                            found.push((i.min(j), i.max(j)));
                        }
                    }
                }
            }
            found
        };
        // In runs of buckets of about `ENTRIES_PER_TASK` entries on rayon's pool (a small cloth on this
        // thread: waking the pool costs more); the pairs are sorted after, so the result needs no order.
        let mut runs = Vec::new();
        let mut from = 0;
        for b in 0..buckets {
            if (start[b + 1] - start[from]) as usize >= ENTRIES_PER_TASK || b + 1 == buckets {
                runs.push(from..b + 1);
                from = b + 1;
            }
        }
        let mut found = if runs.len() <= 1 {
            test(0..buckets)
        } else {
            let parts: Vec<Vec<(u32, u32)>> = runs.into_par_iter().map(test).collect();
            parts.concat()
        };
        found.sort_unstable();
        found
    }
}

/// Whether triangles `i` and `j` of `triangles` share no node and cross.
fn pair_crosses(x: &[DVec3], triangles: &[[u32; 3]], i: u32, j: u32) -> bool {
    let (ti, tj) = (triangles[i as usize], triangles[j as usize]);
    let corners = |t: [u32; 3]| t.map(|k| x[k as usize]);
    !ti.iter().any(|n| tj.contains(n)) && triangles_cross(corners(ti), corners(tj))
}

/// The same pairs by a sort-and-sweep along x over the boxes (for a degenerate or non-finite cloth, where
/// no grid fits).
fn pairs_by_sweep(x: &[DVec3], triangles: &[[u32; 3]], boxes: &[(DVec3, DVec3)]) -> Vec<(u32, u32)> {
    let mut order: Vec<u32> = (0..triangles.len() as u32).collect();
    order.sort_unstable_by(|&i, &j| boxes[i as usize].0.x.total_cmp(&boxes[j as usize].0.x).then(i.cmp(&j)));
    let mut found: Vec<(u32, u32)> = Vec::new();
    for (k, &i) in order.iter().enumerate() {
        let (lo, hi) = boxes[i as usize];
        for &j in &order[k + 1..] {
            let (lo2, hi2) = boxes[j as usize];
            if lo2.x > hi.x {
                break;
            }
            if apart(lo, hi, lo2, hi2) {
                continue;
            }
            if pair_crosses(x, triangles, i, j) {
                found.push((i.min(j), i.max(j)));
            }
        }
    }
    found.sort_unstable();
    found
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::uniform;

    fn v(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }

    #[test]
    fn a_triangle_through_another_crosses_one_beside_it_does_not() {
        let flat = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 0.0, 1.0)];
        let through = [v(0.2, -0.5, 0.2), v(0.2, 0.5, 0.2), v(0.3, 0.5, 0.3)];
        assert!(triangles_cross(flat, through));
        let beside = [v(2.2, -0.5, 0.2), v(2.2, 0.5, 0.2), v(2.3, 0.5, 0.3)];
        assert!(!triangles_cross(flat, beside));
        let above = flat.map(|p| p + v(0.0, 0.01, 0.0));
        assert!(!triangles_cross(flat, above));
        // Crossing with no vertex of either inside the other: two triangles linked like chain links.
        let a = [v(-1.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 2.0, 0.0)];
        let b = [v(0.0, 1.0, -1.0), v(0.0, 1.0, 1.0), v(0.0, -1.0, 0.0)];
        assert!(triangles_cross(a, b));
    }

    /// Every pair sharing no node, tested: what the grid must find.
    fn brute_force(x: &[DVec3], tris: &[[u32; 3]]) -> Vec<(u32, u32)> {
        let mut found = Vec::new();
        for i in 0..tris.len() {
            for j in i + 1..tris.len() {
                let (a, b) = (tris[i], tris[j]);
                if !a.iter().any(|n| b.contains(n))
                    && triangles_cross(a.map(|k| x[k as usize]), b.map(|k| x[k as usize]))
                {
                    found.push((i as u32, j as u32));
                }
            }
        }
        found
    }

    /// The grid finds exactly the crossing pairs that testing every pair finds: on a soup of random
    /// triangles of many sizes (a few large ones among them), and on a grid cloth folded through itself.
    #[test]
    fn the_grid_finds_what_testing_every_pair_finds() {
        let mut random = uniform(0x2545_f491_4f6c_dd1d);
        let mut x = Vec::new();
        let mut tris = Vec::new();
        for t in 0..400u32 {
            let size = if t % 50 == 0 { 0.8 } else { 0.05 + 0.25 * random() };
            let c = v(random(), random(), random());
            for _ in 0..3 {
                x.push(c + size * v(random() - 0.5, random() - 0.5, random() - 0.5));
            }
            tris.push([3 * t, 3 * t + 1, 3 * t + 2]);
        }
        let expected = brute_force(&x, &tris);
        assert!(expected.len() > 50, "{} crossings", expected.len());
        assert_eq!(Counter::default().pairs(&x, &tris), expected);
        // The same soup twice, 1 km apart: far too many cubes for their block, so hashed buckets.
        let n = x.len() as u32;
        let far: Vec<DVec3> = x
            .iter()
            .chain(&x)
            .enumerate()
            .map(|(k, p)| if k < x.len() { *p } else { *p + v(1000.0, 0.0, 0.0) })
            .collect();
        let both: Vec<[u32; 3]> = tris.iter().copied().chain(tris.iter().map(|t| t.map(|i| i + n))).collect();
        let expected_both = brute_force(&far, &both);
        assert_eq!(expected_both.len(), 2 * expected.len());
        assert_eq!(Counter::default().pairs(&far, &both), expected_both);
        let mesh = crate::mesh::Mesh::grid([1.0, 1.0], [20, 20]);
        let x: Vec<DVec3> = mesh
            .vertices
            .iter()
            .map(|p| if p.x < 0.0 { v(p.x, 0.0, p.z) } else { v(-0.8 * p.x, 0.05 * (15.0 * p.z).sin(), p.z) })
            .collect();
        let expected = brute_force(&x, &mesh.triangles);
        assert!(!expected.is_empty());
        assert_eq!(Counter::default().pairs(&x, &mesh.triangles), expected);
        assert_eq!(pairs_by_sweep(&x, &mesh.triangles, &boxes_of(&x, &mesh.triangles)), expected);
    }

    /// The cloth's count, which leaves certified patches out, finds exactly the pairs of the plain count: on
    /// a grid with a strip folded back through itself, the same crumpled by a random offset of its nodes (a
    /// third of a cell), and the two side by side joined into one cloth; and it does leave triangles out
    /// (else it tests nothing).
    #[test]
    fn the_cloth_count_finds_what_the_plain_count_finds() {
        use crate::cloth::{Cloth, SpringKind};
        let mut next = uniform(0x9e37_79b9_7f4a_7c15);
        let mut random = || next() - 0.5;
        let mesh = crate::mesh::Mesh::grid([1.0, 1.0], [24, 24]);
        // The strip x > 0.25 folded back over x in 0.05..0.25, waving through the flat part.
        let folded: Vec<DVec3> = mesh
            .vertices
            .iter()
            .map(|p| {
                if p.x < 0.25 {
                    v(p.x, 0.0, p.z)
                } else {
                    v(0.25 - 0.8 * (p.x - 0.25), 0.05 * (15.0 * p.z).sin(), p.z)
                }
            })
            .collect();
        let cell = 1.0 / 24.0;
        let crumpled: Vec<DVec3> = folded.iter().map(|p| *p + (cell / 3.0) * v(random(), random(), random())).collect();
        let cloth_of = |x: &[DVec3]| {
            Cloth::from_parts(vec![1.0; x.len()], vec![(0, 1, SpringKind::Structural, 1.0)], x, mesh.triangles.clone())
        };
        // The crumpled one 2 m along x beside the folded one.
        let beside: Vec<DVec3> = crumpled.iter().map(|p| *p + v(2.0, 0.0, 0.0)).collect();
        let both = Cloth::join(&[("a".into(), cloth_of(&folded), &folded), ("b".into(), cloth_of(&beside), &beside)]);
        let x_both: Vec<DVec3> = folded.iter().chain(&beside).copied().collect();
        for (name, x, cloth) in [
            ("folded", &folded, cloth_of(&folded)),
            ("crumpled", &crumpled, cloth_of(&crumpled)),
            ("both", &x_both, both),
        ] {
            let expected = Counter::default().pairs(x, &cloth.triangles);
            assert!(!expected.is_empty(), "{name}: nothing crosses");
            let mut counter = Counter::default();
            assert_eq!(counter.pairs_cloth(x, &cloth), expected, "{name}");
            let hot = counter.patches.hot.len();
            assert!(hot < cloth.triangles.len(), "{name}: every triangle hot, nothing left out");
            // Kept buffers give the same again.
            assert_eq!(counter.pairs_cloth(x, &cloth), expected, "{name}, again");
        }
    }

    fn boxes_of(x: &[DVec3], tris: &[[u32; 3]]) -> Vec<(DVec3, DVec3)> {
        tris.iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| x[i as usize]);
                (a.min(b).min(c), a.max(b).max(c))
            })
            .collect()
    }

    #[test]
    fn counts_pairs_and_skips_neighbours() {
        let x = vec![
            v(0.0, 0.0, 0.0),
            v(1.0, 0.0, 0.0),
            v(0.0, 0.0, 1.0),
            v(0.2, -0.5, 0.2),
            v(0.2, 0.5, 0.2),
            v(0.3, 0.5, 0.3),
            v(0.3, -0.5, 0.2),
        ];
        // Triangle 1 crosses 0; triangle 2 shares nodes 3 and 4 with triangle 1 and also crosses 0.
        let tris = [[0, 1, 2], [3, 4, 5], [3, 4, 6]];
        let c = count(&x, &tris);
        assert_eq!((c.pairs, c.first), (2, Some((0, 1))));
        // Exactly coplanar, overlapping in the plane: touching is not crossing, and the exact path decides it.
        // (The plane x + y + z = 1 with dyadic coordinates, so the points are exactly on it.)
        let flat = [v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0), v(0.0, 0.0, 1.0)];
        let near = [v(0.75, 0.25, 0.0), v(0.0, 0.75, 0.25), v(0.25, 0.0, 0.75)];
        assert!(!triangles_cross(flat, near));
        assert!(exact_orient(flat[0], flat[1], flat[2], v(0.25, 0.25, 0.5)) == Sign::Zero);
        assert!(orient(flat[0], flat[1], flat[2], v(0.25, 0.25, 0.5 + f64::EPSILON)) == Sign::Pos);
        // A triangle through its own neighbour's plane is not counted (they share a node).
        let c = count(&x, &[[0, 1, 2], [0, 4, 3]]);
        assert_eq!(c.pairs, 0);
    }
}
