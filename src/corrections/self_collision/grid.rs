//! The broad phase: which triangles' boxes overlap, found with a uniform grid and a counting sort.
//!
//! ```text
//! s            = min(largest box extent, 1.25 x mean box extent) (1 + 1e-9)  cell size, m
//! cell(b)      = floor(centre(b) / s)                                         one cell per box
//! slot(cell)   = its index in the dense block of occupied cells, or hash(cell) mod 2^k when that block
//!                would be more than 8 cells per box
//! ```
//!
//! Every box is entered once, in the cell of its centre; the entries are counting-sorted by slot, in box
//! order within a slot, so the table is the same bits whatever the thread count or the run. A box no wider
//! than `s` overlaps only boxes whose centres are within `s` of its own along every axis, so in its own
//! cell or one of the 26 around it: each box is compared with the later boxes of its own cell and with
//! every box of the 13 cells of the forward half of that shell, so each pair is met once, giving exactly the
//! set a brute-force search over all pairs gives, at a cost of O(boxes + pairs) when the boxes are of about
//! one size. The pairs come in the table's order (boxes by slot, the queries' chunks in order), which is
//! the same on any thread count; they are not sorted, as no caller needs it (the narrow phase sorts its
//! list). Different cells that hash to one slot are told
//! apart by their coordinates. The few boxes wider than `s` (a triangle stretched by a pin) stay out of the
//! grid: each is compared with the entered boxes of the cells its box grown by `s / 2` covers (with every
//! entered box when that is more than 16 cells along an axis), and with the other big ones by a sweep
//! along x.

use super::neighbours::share_vertex;
use glam::DVec3;
use rayon::prelude::*;

/// The most cells along an axis a big box's query visits; beyond, it is compared with every entered box.
const MAX_CELLS_PER_AXIS: i64 = 16;

/// Boxes per rayon task of the grid's query.
const QUERY_CHUNK: usize = 256;

/// An axis-aligned box, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub lo: DVec3,
    /// Upper corner.
    pub hi: DVec3,
}

impl Aabb {
    /// The box around three points, grown by `margin` on every side.
    pub fn of_triangle(a: DVec3, b: DVec3, c: DVec3, margin: f64) -> Aabb {
        Aabb { lo: a.min(b).min(c) - DVec3::splat(margin), hi: a.max(b).max(c) + DVec3::splat(margin) }
    }

    /// The smallest box holding both.
    pub fn join(&self, o: &Aabb) -> Aabb {
        Aabb { lo: self.lo.min(o.lo), hi: self.hi.max(o.hi) }
    }

    /// True when the boxes share a point.
    #[inline(always)]
    pub fn overlaps(&self, o: &Aabb) -> bool {
        self.lo.cmple(o.hi).all() && o.lo.cmple(self.hi).all()
    }
}

/// The grid's tables, kept between steps so a rebuild allocates nothing once warm.
#[derive(Clone, Debug, Default)]
pub struct Grid {
    /// Start of each slot's run in `entries`, one more than the slots.
    start: Vec<u32>,
    /// `(box, cell)` grouped by slot, boxes ascending within a slot.
    entries: Vec<(u32, [i64; 3])>,
    /// The entered boxes in the order of `entries`, and their triangles' nodes.
    sorted: Vec<Aabb>,
    sorted_nodes: Vec<[u32; 3]>,
    /// Scratch: per box, its slot (`u32::MAX`: a big box) and cell.
    keys: Vec<(u32, [i64; 3])>,
    /// Scratch: the next free place of each slot while filling.
    fill: Vec<u32>,
    /// Boxes too big for the grid.
    big: Vec<u32>,
    /// Where the last table put its cells.
    slots: Slots,
}

#[inline(always)]
fn cell_of(p: DVec3, inv: f64) -> [i64; 3] {
    [floor(p.x * inv), floor(p.y * inv), floor(p.z * inv)]
}

/// `v.floor() as i64` without a call to libm's floor (this build may not assume SSE4.1's rounding): the
/// cast truncates towards zero, then one is taken off where that rounded up. The casts saturate, so a
/// far-away node cannot overflow, it only lands in an extreme cell (NaN: cell 0).
#[inline(always)]
fn floor(v: f64) -> i64 {
    let t = v as i64;
    t.saturating_sub(((t as f64) > v) as i64)
}

#[inline(always)]
fn hash(c: [i64; 3]) -> u64 {
    (c[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (c[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (c[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
}

/// The 13 cells of the forward half of the shell around a cell: the offsets after (0, 0, 0) in
/// lexicographic order.
const FORWARD: [[i64; 3]; 13] = [
    [0, 0, 1],
    [0, 1, -1],
    [0, 1, 0],
    [0, 1, 1],
    [1, -1, -1],
    [1, -1, 0],
    [1, -1, 1],
    [1, 0, -1],
    [1, 0, 0],
    [1, 0, 1],
    [1, 1, -1],
    [1, 1, 0],
    [1, 1, 1],
];

/// Where cells go in the table: a dense block of the occupied cells' range, or hashed slots.
#[derive(Clone, Copy, Debug)]
enum Slots {
    Dense { lo: [i64; 3], dims: [i64; 3] },
    Hashed { mask: u64 },
}

impl Default for Slots {
    fn default() -> Slots {
        Slots::Hashed { mask: 0 }
    }
}

impl Slots {
    #[inline(always)]
    fn of(self, c: [i64; 3]) -> Option<u32> {
        match self {
            Slots::Dense { lo, dims } => {
                let mut index = 0i64;
                for k in 0..3 {
                    let d = c[k].wrapping_sub(lo[k]);
                    if d < 0 || d >= dims[k] {
                        return None;
                    }
                    index = index * dims[k] + d;
                }
                Some(index as u32)
            }
            Slots::Hashed { mask } => Some((hash(c) & mask) as u32),
        }
    }
}

impl Grid {
    /// Every pair `(i, j)`, `i < j`, of overlapping boxes for which `keep(i, j)` holds, into `out`, in the
    /// table's order (see the module docs);
    /// when `nodes` is not empty (the nodes of each box's triangle), pairs whose triangles share a node are
    /// left out before `keep` is asked (the table holds the nodes beside the boxes, so that costs no lookup).
    pub fn pairs(
        &mut self,
        boxes: &[Aabb],
        nodes: &[[u32; 3]],
        keep: impl Fn(u32, u32) -> bool + Sync,
        out: &mut Vec<(u32, u32)>,
    ) {
        let apart = |a: [u32; 3], b: [u32; 3]| nodes.is_empty() || !share_vertex(a, b);
        let node = |i: usize| if nodes.is_empty() { [0; 3] } else { nodes[i] };
        out.clear();
        if boxes.len() < 2 {
            return;
        }
        let extent = |b: &Aabb| (b.hi - b.lo).max_element();
        let mean: f64 = boxes.iter().map(extent).sum::<f64>() / boxes.len() as f64;
        let largest = boxes.iter().map(extent).fold(0.0, f64::max);
        let size = (largest.min(1.25 * mean) * (1.0 + 1e-9)).max(1e-9);
        let inv = 1.0 / size;
        // Boxes wider than a cell (a badly stretched triangle) are not entered in the grid: each is compared
        // with every other box instead. NaN extents are big too (they overlap nothing).
        self.big.clear();
        self.keys.clear();
        let (mut lo, mut hi) = ([i64::MAX; 3], [i64::MIN; 3]);
        for (i, b) in boxes.iter().enumerate() {
            let e = extent(b);
            if e.is_nan() || e > size {
                self.big.push(i as u32);
                self.keys.push((u32::MAX, [0; 3]));
                continue;
            }
            let c = cell_of(0.5 * (b.lo + b.hi), inv);
            for k in 0..3 {
                lo[k] = lo[k].min(c[k]);
                hi[k] = hi[k].max(c[k]);
            }
            self.keys.push((0, c));
        }
        let entered = boxes.len() - self.big.len();
        if entered > 0 {
            // The dense block has a layer of empty cells around the occupied ones, so that every neighbour
            // of an occupied cell is in it: its slot is the cell's plus a fixed offset (see `query`).
            let lo = lo.map(|c| c.saturating_sub(1));
            let dims = [0, 1, 2].map(|k| hi[k].saturating_sub(lo[k]).saturating_add(2));
            let cells = dims.iter().try_fold(1i64, |acc, &d| acc.checked_mul(d));
            self.slots = match cells {
                Some(c) if c <= 8 * entered as i64 + 64 => Slots::Dense { lo, dims },
                _ => Slots::Hashed { mask: (2 * entered).next_power_of_two() as u64 - 1 },
            };
            let slots = self.slots;
            let count = match slots {
                Slots::Dense { .. } => cells.unwrap() as usize,
                Slots::Hashed { mask } => mask as usize + 1,
            };
            self.start.clear();
            self.start.resize(count + 1, 0);
            for key in &mut self.keys {
                if key.0 != u32::MAX {
                    key.0 = slots.of(key.1).unwrap();
                    self.start[key.0 as usize + 1] += 1;
                }
            }
            for k in 0..count {
                self.start[k + 1] += self.start[k];
            }
            self.entries.clear();
            self.entries.resize(entered, (0, [0; 3]));
            self.sorted.clear();
            self.sorted.resize(entered, Aabb { lo: DVec3::ZERO, hi: DVec3::ZERO });
            self.sorted_nodes.clear();
            self.sorted_nodes.resize(entered, [0; 3]);
            self.fill.clear();
            self.fill.extend_from_slice(&self.start[..count]);
            for (i, &(slot, cell)) in self.keys.iter().enumerate() {
                if slot != u32::MAX {
                    let at = self.fill[slot as usize] as usize;
                    self.entries[at] = (i as u32, cell);
                    self.sorted[at] = boxes[i];
                    self.sorted_nodes[at] = node(i);
                    self.fill[slot as usize] += 1;
                }
            }
            let (start, entries, sorted, keys) = (&self.start, &self.entries, &self.sorted, &self.keys);
            let sorted_nodes = &self.sorted_nodes;
            let dense = matches!(slots, Slots::Dense { .. });
            // In the dense block, the slot of the cell d away is the cell's slot plus (d_x dims_y + d_y) dims_z
            // + d_z, so the forward half of the shell is five runs of neighbouring slots: the cell itself with
            // the next one along z, then for each (d_x, d_y) of (0, 1), (1, -1), (1, 0) and (1, 1) the three
            // cells d_z = -1, 0, 1 (`rows` holds where each of those four starts, less d_z).
            let rows = match slots {
                Slots::Dense { dims, .. } => {
                    [[0, 1], [1, -1], [1, 0], [1, 1]].map(|[dx, dy]| (dx * dims[1] + dy) * dims[2])
                }
                Slots::Hashed { .. } => [0; 4],
            };
            // The entries `from..to` against the box `b` (entry `i` of cell `cell`, nodes `t`), into `out`.
            // The boxes of a slot lie side by side in `sorted`, so a query reads memory in order.
            macro_rules! scan {
                ($b:expr, $t:expr, $i:expr, $cell:expr, $from:expr, $to:expr, $out:expr) => {
                    for e in $from..$to {
                        if sorted[e].overlaps(&$b) && apart($t, sorted_nodes[e]) {
                            let (j, other) = entries[e];
                            if dense || other == $cell {
                                let (a, c) = if $i < j { ($i, j) } else { (j, $i) };
                                if keep(a, c) {
                                    $out.push((a, c));
                                }
                            }
                        }
                    }
                };
            }
            // The pairs of the entries `range` (in slot order, so neighbouring queries read neighbouring
            // memory), into `out`. In the dense table a slot is one cell.
            let query = |range: std::ops::Range<usize>, out: &mut Vec<(u32, u32)>| {
                for e in range {
                    let (i, cell) = entries[e];
                    let (b, t) = (sorted[e], sorted_nodes[e]);
                    let slot = keys[i as usize].0 as i64;
                    if dense {
                        // Its own cell's later entries and the next cell along z, then the other four runs.
                        scan!(b, t, i, cell, e + 1, start[slot as usize + 2] as usize, out);
                        for row in rows {
                            let first = (slot + row - 1) as usize;
                            scan!(b, t, i, cell, start[first] as usize, start[first + 3] as usize, out);
                        }
                    } else {
                        scan!(b, t, i, cell, e + 1, start[slot as usize + 1] as usize, out);
                        for d in FORWARD {
                            let near = [0, 1, 2].map(|k| cell[k].wrapping_add(d[k]));
                            let Some(s) = slots.of(near) else { continue };
                            scan!(b, t, i, near, start[s as usize] as usize, start[s as usize + 1] as usize, out);
                        }
                    }
                }
            };
            // In chunks on rayon's pool, concatenated in chunk order: the same pairs in the same order on
            // any thread count.
            let n = entries.len();
            if n <= QUERY_CHUNK {
                query(0..n, out);
            } else {
                let parts: Vec<Vec<(u32, u32)>> = (0..n.div_ceil(QUERY_CHUNK))
                    .into_par_iter()
                    .map(|c| {
                        let mut part = Vec::new();
                        query(c * QUERY_CHUNK..((c + 1) * QUERY_CHUNK).min(n), &mut part);
                        part
                    })
                    .collect();
                for part in parts {
                    out.extend_from_slice(&part);
                }
            }
        }
        // A big box against the entered ones: those overlapping it have their centres within s / 2 of it,
        // so in the cells of the box grown by s / 2 (or, when that is a great many, every entered box).
        let (start, entries, keys, slots) = (&self.start, &self.entries, &self.keys, self.slots);
        for &i in &self.big {
            let b = boxes[i as usize];
            let half = DVec3::splat(0.5 * size);
            let (lo, hi) = (cell_of(b.lo - half, inv), cell_of(b.hi + half, inv));
            let mut test = |j: u32| {
                if boxes[i as usize].overlaps(&boxes[j as usize]) && apart(node(i as usize), node(j as usize)) {
                    let (a, b) = if i < j { (i, j) } else { (j, i) };
                    if keep(a, b) {
                        out.push((a, b));
                    }
                }
            };
            if entered == 0 {
                continue;
            }
            if (0..3).any(|k| hi[k].saturating_sub(lo[k]) >= MAX_CELLS_PER_AXIS) {
                for (j, key) in keys.iter().enumerate() {
                    if key.0 != u32::MAX {
                        test(j as u32);
                    }
                }
                continue;
            }
            for cx in lo[0]..=hi[0] {
                for cy in lo[1]..=hi[1] {
                    for cz in lo[2]..=hi[2] {
                        let cell = [cx, cy, cz];
                        let Some(slot) = slots.of(cell) else { continue };
                        for &(j, other) in &entries[start[slot as usize] as usize..start[slot as usize + 1] as usize] {
                            if other == cell {
                                test(j);
                            }
                        }
                    }
                }
            }
        }
        // Big boxes against each other: a sweep along x.
        self.big.sort_unstable_by(|&a, &b| boxes[a as usize].lo.x.total_cmp(&boxes[b as usize].lo.x).then(a.cmp(&b)));
        for (m, &i) in self.big.iter().enumerate() {
            for &j in &self.big[m + 1..] {
                let (next, end) = (boxes[j as usize].lo.x, boxes[i as usize].hi.x);
                if next.is_nan() || end.is_nan() || next > end {
                    break;
                }
                if boxes[i as usize].overlaps(&boxes[j as usize]) && apart(node(i as usize), node(j as usize)) {
                    let (a, b) = if i < j { (i, j) } else { (j, i) };
                    if keep(a, b) {
                        out.push((a, b));
                    }
                }
            }
        }
    }
}

/// Every overlapping pair by comparing all pairs: what [`Grid::pairs`] must find (tests).
pub fn brute_force_pairs(boxes: &[Aabb], keep: impl Fn(u32, u32) -> bool) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for i in 0..boxes.len() {
        for j in i + 1..boxes.len() {
            if boxes[i].overlaps(&boxes[j]) && keep(i as u32, j as u32) {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;

    fn rng(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    fn boxes_of(x: &[DVec3], tris: &[[u32; 3]], margin: f64) -> Vec<Aabb> {
        tris.iter().map(|t| Aabb::of_triangle(x[t[0] as usize], x[t[1] as usize], x[t[2] as usize], margin)).collect()
    }

    #[test]
    fn random_boxes_give_the_brute_force_pairs() {
        let mut r = rng(7);
        for round in 0..5 {
            let n = 300 + 100 * round;
            let boxes: Vec<Aabb> = (0..n)
                .map(|_| {
                    let c = DVec3::new(r(), r(), r()) * 3.0 - 1.5;
                    let e = DVec3::new(r(), r(), r()) * 0.3 * (round as f64 + 1.0) / 3.0;
                    Aabb { lo: c - e, hi: c + e }
                })
                .collect();
            let mut grid = Grid::default();
            let mut found = Vec::new();
            grid.pairs(&boxes, &[], |_, _| true, &mut found);
            found.sort_unstable();
            let expected = brute_force_pairs(&boxes, |_, _| true);
            assert!(!expected.is_empty());
            assert_eq!(found, expected, "round {round}");
        }
    }

    #[test]
    fn folded_mesh_gives_the_brute_force_pairs_without_neighbours() {
        // A 20 x 20 grid folded three times like a concertina (layers 0.03 apart), plus noise: many close
        // non-neighbour triangles across the folds.
        let mesh = Mesh::grid([2.0, 2.0], [20, 20]);
        let mut r = rng(11);
        let x: Vec<DVec3> = mesh
            .vertices
            .iter()
            .map(|p| {
                let u = (p.x + 1.0) * 2.0; // 0..4 layers of 0.5
                let layer = u.floor().min(3.0);
                let f = u - layer;
                let along = if layer as i64 % 2 == 0 { f } else { 1.0 - f } * 0.5;
                DVec3::new(along, 0.03 * layer, p.z) + DVec3::new(r(), r(), r()) * 1e-3
            })
            .collect();
        let keep = |i: u32, j: u32| !share_vertex(mesh.triangles[i as usize], mesh.triangles[j as usize]);
        for margin in [0.0, 0.01, 0.05] {
            let boxes = boxes_of(&x, &mesh.triangles, margin);
            let mut found = Vec::new();
            Grid::default().pairs(&boxes, &[], keep, &mut found);
            found.sort_unstable();
            let expected = brute_force_pairs(&boxes, keep);
            assert!(expected.len() > 100, "{}", expected.len());
            assert_eq!(found, expected, "margin {margin}");
            // The same, the grid leaving out the neighbours from the nodes it holds.
            Grid::default().pairs(&boxes, &mesh.triangles, |_, _| true, &mut found);
            found.sort_unstable();
            assert_eq!(found, expected, "margin {margin}, nodes in the table");
        }
    }

    #[test]
    fn floor_is_the_floor() {
        for v in [0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.999, -2.999, 1e15 + 0.5, -1e15 - 0.5, 4e18, -4e18] {
            assert_eq!(floor(v), v.floor() as i64, "{v}");
        }
        assert_eq!((floor(1e300), floor(-1e300), floor(f64::NAN)), (i64::MAX, i64::MIN, 0));
    }

    #[test]
    fn one_huge_box_among_small_ones() {
        let mut boxes: Vec<Aabb> = (0..50)
            .map(|i| Aabb { lo: DVec3::splat(i as f64 * 0.1), hi: DVec3::splat(i as f64 * 0.1 + 0.05) })
            .collect();
        boxes.push(Aabb { lo: DVec3::splat(-1e6), hi: DVec3::splat(1e6) });
        let mut found = Vec::new();
        Grid::default().pairs(&boxes, &[], |_, _| true, &mut found);
        found.sort_unstable();
        assert_eq!(found, brute_force_pairs(&boxes, |_, _| true));
    }
}
