//! Patches of a grid cloth that provably hold no contact: detection leaves the flat, little-stretched bulk
//! of a cloth out of the broad phase, and tests triangle pairs only where the cloth is folded, bent sharply
//! or stretched far.
//!
//! | quantity                         | symbol   | unit   |
//! |----------------------------------|----------|--------|
//! | grid coordinates of a point      | u        | cells  |
//! | position of a point              | f(u)     | m      |
//! | a triangle's Jacobian df/du      | J_t      | m/cell |
//! | a patch's mean Jacobian          | M        | m/cell |
//! | spread                           | eps      | m/cell |
//! | reach over a rectangle           | R        | m      |
//!
//! A grid cloth is a map f from its grid coordinates u = (i, j) (node (i, j) at u = (i, j)) into space,
//! linear on each triangle with Jacobian J_t (3 x 2: the triangle's edges along i and along j). On a convex
//! region of the grid (a rectangle of cells), for any two points u and w of it
//!
//! ```text
//! f(w) - f(u) = integral over [0, 1] of J(u + r (w - u)) (w - u) dr                the segment stays inside
//! |f(w) - f(u)| >= (sigma_min(M) - eps) |w - u|      when |J_t - M|_F <= eps for every triangle t of it
//! ```
//!
//! (the integral is M (w - u) plus a part no longer than eps |w - u|, and |A v| >= sigma_min(A) |v|). Two
//! triangles of the grid that share no node are at least `REST_GAP` = 1 / sqrt(2) apart in grid coordinates
//! (a node and the diagonal of the next cell; the unit test measures it by brute force), so every pair of
//! them inside the region is at least (sigma_min(M) - eps) / sqrt(2) metres apart: when that is at least the
//! reach R, no node-triangle or edge-edge primitive of the region is closer than R, and none would be listed.
//!
//! ```text
//! patches    BLOCK x BLOCK cells of one grid cloth; per patch M = mean of its J_t, eps = max |J_t - M|_F
//! reach      R = d + the largest skin of the rectangle's nodes (every primitive's reach inside is less)
//! itself     certified when sigma_min(M) - eps >= rho,  rho = R sqrt(2) (1 + 1e-6)
//! neighbours a patch and the next one along i or j: their rectangle, eps = max over both of |M_k - M| + eps_k
//!            diagonal neighbours: the 2 x 2 patches around their corner, likewise (the rectangle is convex)
//! hot        a patch that is not certified itself, or whose box (grown by R / 2) overlaps the box of a patch
//!            it is not certified with; every triangle of a cloth that is not a grid is hot
//! ```
//!
//! Only hot triangles enter the triangle broad phase, and a pair of them inside one certified rectangle is
//! dropped there. The list that detection builds is exactly the list it built without patches: only pairs
//! that could list nothing are left out (the margin 1e-6 covers rounding). A cloth is a grid when its
//! triangles are those of [`crate::mesh::Mesh::grid`], found from the triangles alone, so OBJ meshes and
//! joined cloths need no flag.

use super::grid::{Aabb, Grid};
use crate::cloth::Cloth;
use glam::DVec3;
use rayon::prelude::*;

/// Cells along each side of a patch.
pub const BLOCK: usize = 4;

/// The smallest distance between two triangles of a grid that share no node, in grid coordinates.
pub const REST_GAP: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// Patches per rayon task.
const CHUNK: usize = 64;

/// One grid cloth of the joined cloth.
#[derive(Clone, Debug)]
struct Sheet {
    /// Its first node.
    node0: usize,
    /// Cells along i and j.
    cells: [usize; 2],
    /// Patches along i and j, and the id of its first patch.
    dims: [usize; 2],
    patch0: usize,
}

/// What a detection knows of one patch.
#[derive(Clone, Copy, Debug, Default)]
struct Fit {
    /// The mean Jacobian's columns (along i, along j), m per cell.
    m: [DVec3; 2],
    /// The largest |J_t - M|_F over its triangles.
    eps: f64,
    /// Its nodes' box over the list's horizon (at the anchor and at the horizon's predicted places), and
    /// their largest skin.
    lo: DVec3,
    hi: DVec3,
    skin: f64,
    /// The mean Jacobian of its nodes' sweeps (their predicted motion over the horizon), m per cell, and
    /// the largest |JW_t - MW|_F over its triangles.
    mw: [DVec3; 2],
    eps_w: f64,
}

/// The patches of a cloth and what the last detection found of them.
#[derive(Clone, Debug, Default)]
pub struct Patches {
    /// False until [`Patches::classify`] first ran (it reads the cloth's triangles then).
    ready: bool,
    sheets: Vec<Sheet>,
    /// Per patch: its sheet and its place (pi, pj) in the sheet.
    place: Vec<(u32, [u32; 2])>,
    /// Per triangle: its patch, or `u32::MAX` when its cloth is not a grid.
    patch_of: Vec<u32>,
    fits: Vec<Fit>,
    /// Per patch: certified itself; certified with its neighbour along +i, +j, +i+j, -i+j.
    certificates: Vec<(bool, [bool; 4])>,
    boxes: Vec<Aabb>,
    grid: Grid,
    pairs: Vec<(u32, u32)>,
    hot_patch: Vec<bool>,
    /// The hot triangles of the last detection, ascending.
    pub hot: Vec<u32>,
}

/// The four forward neighbours of a patch: along +i, +j, +i+j and -i+j.
const FORWARD: [[i64; 2]; 4] = [[1, 0], [0, 1], [1, 1], [-1, 1]];

impl Patches {
    /// Finds the grid cloths among the cloth's parts (once) and splits them into patches.
    fn prepare(&mut self, cloth: &Cloth) {
        self.ready = true;
        self.patch_of = vec![u32::MAX; cloth.triangles.len()];
        for part in &cloth.parts {
            let Some(cells) = grid_cells(&cloth.triangles[part.triangles.clone()], part.nodes.start, part.nodes.len())
            else {
                continue;
            };
            let dims = [cells[0].div_ceil(BLOCK), cells[1].div_ceil(BLOCK)];
            let sheet = self.sheets.len() as u32;
            let patch0 = self.place.len();
            for pj in 0..dims[1] {
                for pi in 0..dims[0] {
                    self.place.push((sheet, [pi as u32, pj as u32]));
                }
            }
            for t in 0..part.triangles.len() {
                let cell = t / 2;
                let (i, j) = (cell % cells[0], cell / cells[0]);
                self.patch_of[part.triangles.start + t] = (patch0 + (j / BLOCK) * dims[0] + i / BLOCK) as u32;
            }
            self.sheets.push(Sheet { node0: part.nodes.start, cells, dims, patch0 });
        }
    }

    /// True when triangles `a` and `b` lie in one certified rectangle of patches (see the module docs), so
    /// they hold no primitive closer than the reach of the last [`Patches::classify`].
    #[inline]
    pub fn certified(&self, a: u32, b: u32) -> bool {
        let (pa, pb) = (self.patch_of[a as usize], self.patch_of[b as usize]);
        if pa == u32::MAX || pb == u32::MAX {
            return false;
        }
        if pa == pb {
            self.certificates[pa as usize].0
        } else {
            self.patches_certified(pa, pb)
        }
    }

    /// Fits every patch at positions `x`, certifies patches and their neighbours for the reach d + s + w
    /// (m; `d` the thickness, s the largest of `skins`, per node, over the rectangle, w the diameter of the
    /// box of its nodes' `sweep`, their predicted motion over the list's horizon), and finds the hot
    /// triangles ([`Patches::hot`]).
    pub fn classify(&mut self, cloth: &Cloth, x: &[DVec3], sweep: &[DVec3], d: f64, skins: &[f64]) {
        if !self.ready {
            self.prepare(cloth);
        }
        let count = self.place.len();
        let (sheets, place) = (&self.sheets, &self.place);
        self.fits.clear();
        self.fits.par_extend((0..count).into_par_iter().with_min_len(CHUNK).map(|p| {
            let (s, [pi, pj]) = place[p];
            fit(&sheets[s as usize], [pi as usize, pj as usize], x, sweep, skins)
        }));
        // Per patch, whether it is certified alone and with each forward neighbour (each patch on its own:
        // on rayon's pool, the same flags on any thread count).
        let fits = &self.fits;
        let certify = |p: usize| {
            let (s, [pi, pj]) = place[p];
            let sheet = &sheets[s as usize];
            let at = |i: i64, j: i64| {
                (i >= 0 && j >= 0 && (i as usize) < sheet.dims[0] && (j as usize) < sheet.dims[1])
                    .then(|| sheet.patch0 + j as usize * sheet.dims[0] + i as usize)
            };
            // The base patch's mean Jacobians, their smallest singular value and what the sweeps may take
            // from it (|MW|_F), the same for every rectangle it is the base of.
            let (m, mw) = (fits[p].m, fits[p].mw);
            let sigma = sigma_min(m);
            let norm = |a: [DVec3; 2]| (a[0].length_squared() + a[1].length_squared()).sqrt();
            let bend0 = norm(mw);
            let scale = m[0].length() + m[1].length();
            let sure = |members: &[usize]| {
                let skin = members.iter().map(|&k| fits[k].skin).fold(0.0, f64::max);
                let rho = (d + skin) * std::f64::consts::SQRT_2 * (1.0 + 1e-6);
                let apart = |a: [DVec3; 2], b: [DVec3; 2]| norm([a[0] - b[0], a[1] - b[1]]);
                let eps = members.iter().map(|&k| apart(fits[k].m, m) + fits[k].eps).fold(0.0, f64::max);
                // What the sweeps may take from sigma_min over the horizon: |MW|_F + their spread.
                let eps_w = members.iter().map(|&k| apart(fits[k].mw, mw) + fits[k].eps_w).fold(0.0, f64::max);
                let bend = bend0 + eps_w;
                sigma - eps - bend >= rho + 1e-9 * (scale + bend)
            };
            let (i, j) = (pi as i64, pj as i64);
            let alone = sure(&[p]);
            let mut with = [false; 4];
            for (k, d) in FORWARD.iter().enumerate() {
                // Along an axis, p and its neighbour; diagonally, the 2 x 2 patches with p and that
                // neighbour at opposite corners (along an axis the other two are p again, which changes nothing).
                let side = d[0] == 0 || d[1] == 0;
                let corners = [
                    at(i + d[0], j + d[1]),
                    if side { Some(p) } else { at(i + d[0], j) },
                    if side { Some(p) } else { at(i, j + d[1]) },
                ];
                let members = match corners {
                    [Some(a), Some(b), Some(c)] => Some([p, a, b, c]),
                    _ => None,
                };
                with[k] = members.is_some_and(|m| sure(&m));
            }
            (alone, with)
        };
        self.certificates.clear();
        self.certificates.par_extend((0..count).into_par_iter().with_min_len(CHUNK).map(certify));
        // Patches' boxes (nodes' box grown by (d + s) / 2, s their largest skin) against each other, dropping
        // certified pairs.
        self.boxes.clear();
        self.boxes.extend(self.fits.iter().map(|f| {
            let half = DVec3::splat(0.5 * (d + f.skin));
            Aabb { lo: f.lo - half, hi: f.hi + half }
        }));
        self.hot_patch.clear();
        self.hot_patch.extend(self.certificates.iter().map(|c| !c.0));
        let (mut grid, mut pairs) = (std::mem::take(&mut self.grid), std::mem::take(&mut self.pairs));
        let this = &*self;
        grid.pairs(&this.boxes, &[], |a, b| !this.patches_certified(a, b), &mut pairs);
        for &(a, b) in &pairs {
            self.hot_patch[a as usize] = true;
            self.hot_patch[b as usize] = true;
        }
        (self.grid, self.pairs) = (grid, pairs);
        self.hot.clear();
        let (patch_of, hot_patch) = (&self.patch_of, &self.hot_patch);
        self.hot.extend((0..cloth.triangles.len() as u32).filter(|&t| {
            let p = patch_of[t as usize];
            p == u32::MAX || hot_patch[p as usize]
        }));
    }

    /// True when patches `a` and `b` (different) are neighbours certified together.
    fn patches_certified(&self, a: u32, b: u32) -> bool {
        let ((sa, ca), (sb, cb)) = (self.place[a as usize], self.place[b as usize]);
        if sa != sb {
            return false;
        }
        let mut d = [cb[0] as i64 - ca[0] as i64, cb[1] as i64 - ca[1] as i64];
        let mut from = a;
        if d[1] < 0 || (d[1] == 0 && d[0] < 0) {
            d = [-d[0], -d[1]];
            from = b;
        }
        FORWARD.iter().position(|f| *f == d).is_some_and(|k| self.certificates[from as usize].1[k])
    }
}

/// Patch (pi, pj) of `sheet` at positions `x` with predicted motions `sweep`: mean Jacobian and spread of
/// both, boxes and largest skin.
fn fit(sheet: &Sheet, [pi, pj]: [usize; 2], x: &[DVec3], sweep: &[DVec3], skins: &[f64]) -> Fit {
    let nx = sheet.cells[0] + 1;
    let (i0, i1) = (pi * BLOCK, ((pi + 1) * BLOCK).min(sheet.cells[0]));
    let (j0, j1) = (pj * BLOCK, ((pj + 1) * BLOCK).min(sheet.cells[1]));
    let k = |i: usize, j: usize| sheet.node0 + j * nx + i;
    let (m, eps) = jacobian_fit(|i, j| x[k(i, j)], [i0, i1], [j0, j1]);
    // (An empty `sweep`: nothing moves over the horizon.)
    let w = |n: usize| if sweep.is_empty() { DVec3::ZERO } else { sweep[n] };
    let (mw, eps_w) = if sweep.is_empty() {
        ([DVec3::ZERO; 2], 0.0)
    } else {
        jacobian_fit(|i, j| sweep[k(i, j)], [i0, i1], [j0, j1])
    };
    let (mut lo, mut hi, mut skin) = (DVec3::INFINITY, DVec3::NEG_INFINITY, 0.0f64);
    for j in j0..=j1 {
        for i in i0..=i1 {
            let (p, w) = (x[k(i, j)], w(k(i, j)));
            lo = lo.min(p).min(p + w);
            hi = hi.max(p).max(p + w);
            skin = skin.max(skins[k(i, j)]);
        }
    }
    Fit { m, eps, lo, hi, skin, mw, eps_w }
}

/// The mean Jacobian of the map `node` (grid coordinates to m) over the cells `i0..i1` x `j0..j1`, and the
/// largest |J_t - M|_F of their triangles.
fn jacobian_fit(node: impl Fn(usize, usize) -> DVec3, [i0, i1]: [usize; 2], [j0, j1]: [usize; 2]) -> ([DVec3; 2], f64) {
    // The Jacobians of the cell's two triangles: (i, j) (i, j+1) (i+1, j) and (i+1, j) (i, j+1) (i+1, j+1).
    let jacobians = |i: usize, j: usize| {
        let (a, b, c, d) = (node(i, j), node(i, j + 1), node(i + 1, j), node(i + 1, j + 1));
        [[c - a, b - a], [d - b, d - c]]
    };
    // Each Jacobian once, kept for the spread (in the same order as summed).
    let mut js = [[DVec3::ZERO; 2]; 2 * BLOCK * BLOCK];
    let mut count = 0;
    let mut sum = [DVec3::ZERO; 2];
    for j in j0..j1 {
        for i in i0..i1 {
            for jt in jacobians(i, j) {
                sum[0] += jt[0];
                sum[1] += jt[1];
                js[count] = jt;
                count += 1;
            }
        }
    }
    let n = (2 * (i1 - i0) * (j1 - j0)) as f64;
    let m = [sum[0] / n, sum[1] / n];
    let mut eps2 = 0.0f64;
    for jt in &js[..count] {
        eps2 = eps2.max((jt[0] - m[0]).length_squared() + (jt[1] - m[1]).length_squared());
    }
    (m, eps2.sqrt())
}

/// The smallest singular value of the 3 x 2 matrix with columns `m`: the square root of the smaller
/// eigenvalue of the 2 x 2 matrix M^T M.
fn sigma_min(m: [DVec3; 2]) -> f64 {
    let (a, b, c) = (m[0].length_squared(), m[0].dot(m[1]), m[1].length_squared());
    let mean = 0.5 * (a + c);
    let root = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    (mean - root).max(0.0).sqrt()
}

/// The cells `[cx, cz]` when `triangles` (of nodes `node0..node0 + nodes`) are exactly those of
/// [`crate::mesh::Mesh::grid`], in its order.
fn grid_cells(triangles: &[[u32; 3]], node0: usize, nodes: usize) -> Option<[usize; 2]> {
    if triangles.is_empty() || !triangles.len().is_multiple_of(2) {
        return None;
    }
    // cx cz = cells and (cx + 1)(cz + 1) = nodes, so cx + cz = nodes - 1 - cells: the roots of a quadratic.
    let cells = triangles.len() / 2;
    let sum = nodes.checked_sub(1 + cells)?;
    let disc = (sum * sum).checked_sub(4 * cells)?;
    let root = disc.isqrt();
    if root * root != disc {
        return None;
    }
    let candidates = [(sum + root) / 2, (sum - root) / 2];
    candidates.into_iter().filter(|&cx| cx > 0 && cells.is_multiple_of(cx)).map(|cx| [cx, cells / cx]).find(
        |&[cx, cz]| {
            let id = |i: usize, j: usize| (node0 + j * (cx + 1) + i) as u32;
            (0..cz).all(|j| {
                (0..cx).all(|i| {
                    let t = 2 * (j * cx + i);
                    triangles[t] == [id(i, j), id(i, j + 1), id(i + 1, j)]
                        && triangles[t + 1] == [id(i + 1, j), id(i, j + 1), id(i + 1, j + 1)]
                })
            })
        },
    )
}

#[cfg(test)]
mod tests {
    use super::super::neighbours::share_vertex;
    use super::super::primitives::{edge_edge, point_triangle};
    use super::*;
    use crate::cloth::SpringKind;
    use crate::mesh::Mesh;

    /// The exact distance of two disjoint triangles: the least of their 6 node-triangle and 9 edge-edge
    /// distances.
    fn triangle_distance(a: [DVec3; 3], b: [DVec3; 3]) -> f64 {
        let mut d = f64::INFINITY;
        for (p, t) in [(a, b), (b, a)] {
            for q in p {
                d = d.min(point_triangle(q, t[0], t[1], t[2]).distance);
            }
        }
        for k in 0..3 {
            for l in 0..3 {
                d = d.min(edge_edge(a[k], a[(k + 1) % 3], b[l], b[(l + 1) % 3]).distance);
            }
        }
        d
    }

    #[test]
    fn disjoint_triangles_of_a_grid_are_half_a_diagonal_apart() {
        // In grid coordinates (cells of 1 x 1).
        let mesh = Mesh::grid([5.0, 5.0], [5, 5]);
        let x = &mesh.vertices;
        let mut least = f64::INFINITY;
        for (i, a) in mesh.triangles.iter().enumerate() {
            for b in &mesh.triangles[i + 1..] {
                if !share_vertex(*a, *b) {
                    least = least.min(triangle_distance(a.map(|k| x[k as usize]), b.map(|k| x[k as usize])));
                }
            }
        }
        assert!((least - REST_GAP).abs() < 1e-12, "{least}");
    }

    fn cloth_of(mesh: &Mesh, x: &[DVec3]) -> Cloth {
        let springs = vec![(0, 1, SpringKind::Structural, 1.0)];
        Cloth::from_parts(vec![1.0; x.len()], springs, x, mesh.triangles.clone())
    }

    #[test]
    fn grids_are_told_from_their_triangles() {
        let mesh = Mesh::grid([3.0, 2.0], [6, 3]);
        assert_eq!(grid_cells(&mesh.triangles, 0, mesh.vertices.len()), Some([6, 3]));
        let shifted: Vec<[u32; 3]> = mesh.triangles.iter().map(|t| t.map(|i| i + 10)).collect();
        assert_eq!(grid_cells(&shifted, 10, mesh.vertices.len()), Some([6, 3]));
        let mut flipped = mesh.triangles.clone();
        flipped[5].swap(0, 1);
        assert_eq!(grid_cells(&flipped, 0, mesh.vertices.len()), None);
        assert_eq!(grid_cells(&mesh.triangles[..10], 0, mesh.vertices.len()), None);
    }

    /// Every pair the patches certify holds no primitive closer than the reach (checked by brute force) at
    /// any point of the horizon (the anchor moved on by a part of its sweep: a common motion and a shear),
    /// on a flat grid, a gently curved one and one folded onto itself; and the folded one has hot triangles.
    #[test]
    fn certified_pairs_are_never_within_reach() {
        let cells = [16, 12];
        let mesh = Mesh::grid([1.6, 1.2], cells);
        // Flat; curved; folded over at x = 0.2 onto a layer 0.03 m below.
        type Shape = fn(DVec3) -> DVec3;
        let shapes: [(&str, Shape); 3] = [
            ("flat", |p| p),
            ("curved", |p| DVec3::new(p.x, 0.3 * (2.0 * p.x).sin(), p.z)),
            ("folded", |p| if p.x < 0.2 { p } else { DVec3::new(0.4 - p.x, -0.03, p.z) }),
        ];
        for (name, shape) in shapes {
            let x: Vec<DVec3> = mesh.vertices.iter().map(|&p| shape(p)).collect();
            let cloth = cloth_of(&mesh, &x);
            let tris = &cloth.triangles;
            // A thickness and a skin per node (larger on one half) whose reach is at most 0.06 m.
            let d = 0.02;
            let skins: Vec<f64> = x.iter().map(|p| if p.z > 0.0 { 0.04 } else { 0.01 }).collect();
            let reach = |t: u32| d + tris[t as usize].iter().map(|&k| skins[k as usize]).fold(0.0, f64::max);
            // Over the horizon: a common motion (which moves nothing closer); and the same with the half
            // z < 0 squeezed to 40 % along x, which brings its triangles within reach of each other.
            let common = DVec3::new(0.1, -0.3, 0.0);
            let moves: [(&str, Vec<DVec3>); 2] = [
                ("moved", x.iter().map(|_| common).collect()),
                (
                    "squeezed",
                    x.iter().map(|p| common - if p.z < 0.0 { 0.6 * p.x * DVec3::X } else { DVec3::ZERO }).collect(),
                ),
            ];
            let mut certified = 0;
            let mut hot = 0;
            for (motion, sweep) in &moves {
                let mut patches = Patches::default();
                patches.classify(&cloth, &x, sweep, d, &skins);
                hot = patches.hot.len();
                for a in 0..tris.len() as u32 {
                    for b in a + 1..tris.len() as u32 {
                        if share_vertex(tris[a as usize], tris[b as usize]) || !patches.certified(a, b) {
                            continue;
                        }
                        certified += 1;
                        let r = 0.5 * (reach(a) + reach(b));
                        for f in [0.0, 0.25, 0.5, 0.75, 1.0] {
                            let p = |t: u32| tris[t as usize].map(|k| x[k as usize] + f * sweep[k as usize]);
                            let gap = triangle_distance(p(a), p(b));
                            assert!(
                                gap >= r,
                                "{name}, {motion}: {a} and {b} certified, {gap} apart at {f} (reach {r})"
                            );
                        }
                    }
                }
            }
            assert!(certified > 0, "{name}: nothing certified");
            // (Of the squeezed grid.)
            match name {
                "flat" => assert!(hot > 0, "a squeezed flat grid has hot triangles"),
                "folded" => assert!(hot > 0, "a folded grid has hot triangles"),
                _ => {}
            }
        }
    }
}
