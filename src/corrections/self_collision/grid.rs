//! The broad phase: which triangles' boxes overlap, found with a uniform grid and a counting sort.
//!
//! ```text
//! cell(p)      = floor(p / s)                       s: cell size, m (the mean largest box extent)
//! bucket(cell) = hash(cell) mod 2^k                 2^k >= 2 x (box, cell) entries
//! ```
//!
//! Every box is entered in each cell it overlaps; the entries are counting-sorted by bucket, in box order
//! within a bucket, so the table is the same bits whatever the thread count or the run. Two boxes are
//! compared only where they share a cell, and a pair is reported only in its *reference cell*, the cell of
//! the lower corner of the two boxes' intersection, so each overlapping pair comes out once. The pairs are
//! then sorted, giving exactly the set (and order) a brute-force search over all pairs gives, at a cost of
//! O(entries + pairs) when boxes are about one cell in size. Different cells that hash to one bucket are told
//! apart by their coordinates. The few boxes far larger than a cell (a triangle stretched by a pin) stay out
//! of the grid and are compared with every box.

use glam::DVec3;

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

    /// True when the boxes share a point.
    pub fn overlaps(&self, o: &Aabb) -> bool {
        self.lo.cmple(o.hi).all() && o.lo.cmple(self.hi).all()
    }
}

/// The grid's tables, kept between steps so a rebuild allocates nothing once warm.
#[derive(Clone, Debug, Default)]
pub struct Grid {
    /// Start of each bucket's run in `entries`, one more than the buckets.
    start: Vec<u32>,
    /// `(box, cell)` grouped by bucket, boxes ascending within a bucket.
    entries: Vec<(u32, [i64; 3])>,
    /// Scratch: `(bucket, box, cell)` before the sort.
    raw: Vec<(u32, u32, [i64; 3])>,
    /// Boxes too big for the grid, ascending.
    big: Vec<u32>,
}

fn cell_of(p: DVec3, inv: f64) -> [i64; 3] {
    // Saturating float-to-int casts: a far-away node cannot overflow, it only lands in an extreme cell.
    [(p.x * inv).floor() as i64, (p.y * inv).floor() as i64, (p.z * inv).floor() as i64]
}

fn hash(c: [i64; 3]) -> u64 {
    (c[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (c[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (c[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
}

/// The most cells one box may span along an axis; bigger boxes are compared with all (see [`Grid::pairs`]).
const MAX_CELLS_PER_AXIS: i64 = 16;

impl Grid {
    /// Every pair `(i, j)`, `i < j`, of overlapping boxes for which `keep(i, j)` holds, sorted, into `out`.
    pub fn pairs(&mut self, boxes: &[Aabb], keep: impl Fn(u32, u32) -> bool, out: &mut Vec<(u32, u32)>) {
        out.clear();
        if boxes.len() < 2 {
            return;
        }
        let mean: f64 = boxes.iter().map(|b| (b.hi - b.lo).max_element()).sum::<f64>() / boxes.len() as f64;
        let size = mean.max(1e-9);
        let inv = 1.0 / size;
        // Boxes spanning more than MAX_CELLS_PER_AXIS cells (a badly stretched triangle) are not entered in
        // the grid: each is compared with every other box instead.
        self.big.clear();
        self.raw.clear();
        for (i, b) in boxes.iter().enumerate() {
            let (lo, hi) = (cell_of(b.lo, inv), cell_of(b.hi, inv));
            if (0..3).any(|k| hi[k].saturating_sub(lo[k]) >= MAX_CELLS_PER_AXIS) {
                self.big.push(i as u32);
                continue;
            }
            for x in lo[0]..=hi[0] {
                for y in lo[1]..=hi[1] {
                    for z in lo[2]..=hi[2] {
                        self.raw.push((0, i as u32, [x, y, z]));
                    }
                }
            }
        }
        for &i in &self.big {
            for j in 0..boxes.len() as u32 {
                // A pair of two big boxes is taken once, from its lower one.
                let both_big = self.big.binary_search(&j).is_ok();
                if j == i || (both_big && j < i) || !boxes[i as usize].overlaps(&boxes[j as usize]) {
                    continue;
                }
                let (a, b) = if i < j { (i, j) } else { (j, i) };
                if keep(a, b) {
                    out.push((a, b));
                }
            }
        }
        let buckets = (2 * self.raw.len()).next_power_of_two();
        let mask = buckets as u64 - 1;
        self.start.clear();
        self.start.resize(buckets + 1, 0);
        for e in &mut self.raw {
            e.0 = (hash(e.2) & mask) as u32;
            self.start[e.0 as usize + 1] += 1;
        }
        for k in 0..buckets {
            self.start[k + 1] += self.start[k];
        }
        self.entries.clear();
        self.entries.resize(self.raw.len(), (0, [0; 3]));
        let mut fill: Vec<u32> = self.start[..buckets].to_vec();
        for &(bucket, i, cell) in &self.raw {
            self.entries[fill[bucket as usize] as usize] = (i, cell);
            fill[bucket as usize] += 1;
        }
        for k in 0..buckets {
            let run = &self.entries[self.start[k] as usize..self.start[k + 1] as usize];
            for (m, &(i, cell)) in run.iter().enumerate() {
                for &(j, other) in &run[m + 1..] {
                    if other != cell || !boxes[i as usize].overlaps(&boxes[j as usize]) {
                        continue;
                    }
                    let corner = boxes[i as usize].lo.max(boxes[j as usize].lo);
                    if cell_of(corner, inv) != cell {
                        continue;
                    }
                    let (a, b) = if i < j { (i, j) } else { (j, i) };
                    if keep(a, b) {
                        out.push((a, b));
                    }
                }
            }
        }
        out.sort_unstable();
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
    use crate::corrections::self_collision::neighbours::share_vertex;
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
            grid.pairs(&boxes, |_, _| true, &mut found);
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
            Grid::default().pairs(&boxes, keep, &mut found);
            let expected = brute_force_pairs(&boxes, keep);
            assert!(expected.len() > 100, "{}", expected.len());
            assert_eq!(found, expected, "margin {margin}");
        }
    }

    #[test]
    fn one_huge_box_among_small_ones() {
        let mut boxes: Vec<Aabb> = (0..50)
            .map(|i| Aabb { lo: DVec3::splat(i as f64 * 0.1), hi: DVec3::splat(i as f64 * 0.1 + 0.05) })
            .collect();
        boxes.push(Aabb { lo: DVec3::splat(-1e6), hi: DVec3::splat(1e6) });
        let mut found = Vec::new();
        Grid::default().pairs(&boxes, |_, _| true, &mut found);
        assert_eq!(found, brute_force_pairs(&boxes, |_, _| true));
    }
}
