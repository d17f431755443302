//! Area-weighted vertex normals in f32, from the f32 positions a recording stores:
//!
//! ```text
//! n_i = normalize( sum over the triangles [a, b, c] that use node i of (x_b - x_a) x (x_c - x_a) )
//! ```
//!
//! (the cross product's length is twice the triangle's area, so larger triangles weigh more); a node no
//! triangle uses, or whose triangles cancel, gets +Y. Unitless.
//!
//! Any mesh can take the general way: every triangle's product once, then every node sums its own
//! triangles in ascending order. A grid numbered row by row has a faster one. Rotated so that its smallest
//! index comes first (which keeps the product), every triangle there is `[a, a + ob, a + oc]` for one of
//! two offset pairs `(ob, oc)`, its *shape*, and no two triangles of one shape share `a`. Per shape the
//! products then form an array indexed by `a` (zero where no triangle is anchored), and node `i` sums
//! `F[i] + F[i - ob] + F[i - oc]` over the shapes: straight loops over component arrays that the compiler
//! vectorises, about ten times faster than the general way at 128^2 nodes. [`Normals::new`] finds the
//! shapes once; the two ways agree to f32 rounding (the sums are added in another order).

use crate::parallel::Parallel;
use glam::{DVec3, Vec3};

/// At most this many shapes take the fast way.
const MAX_SHAPES: usize = 4;

/// Triangles of one shape, `[a, a + ob, a + oc]`.
#[derive(Clone, Debug)]
struct Shape {
    ob: usize,
    oc: usize,
    /// 1 where a triangle of this shape is anchored at node `a`, else 0 (one per node).
    anchored: Vec<f32>,
}

/// Computes a mesh's recorded positions and normals; buffers are kept from call to call.
#[derive(Clone, Debug)]
pub struct Normals {
    nodes: usize,
    triangles: Vec<[u32; 3]>,
    /// The shapes, when the mesh has few enough (the fast way); `None`: the general way.
    shapes: Option<Vec<Shape>>,
    /// Triangles per node, ascending (the general way).
    of_node: Vec<Vec<u32>>,
    /// The largest offset of a shape (the fast way).
    pad: usize,
    per_triangle: Vec<Vec3>,
}

impl Normals {
    /// Normals for `triangles` over `nodes` nodes (every index below `nodes`).
    pub fn new(nodes: usize, triangles: &[[u32; 3]]) -> Normals {
        let shapes = find_shapes(nodes, triangles);
        let pad = shapes.as_ref().map_or(0, |s| s.iter().map(|s| s.ob.max(s.oc)).max().unwrap_or(0));
        let mut of_node = Vec::new();
        if shapes.is_none() {
            of_node = vec![Vec::new(); nodes];
            for (t, tri) in triangles.iter().enumerate() {
                for &i in tri {
                    of_node[i as usize].push(t as u32);
                }
            }
        }
        Normals { nodes, triangles: triangles.to_vec(), shapes, of_node, pad, per_triangle: Vec::new() }
    }

    /// Whether the fast (grid) way is used.
    pub fn is_fast(&self) -> bool {
        self.shapes.is_some()
    }

    /// Appends the positions `x` in f32 to `positions`, and their normals to `normals`, both as `x y z`
    /// runs (the layout Rerun stores, so the buffers become its arrays without a copy; several frames may
    /// follow one another in them). The fast way runs its blocks on rayon when `par` says so; every node's
    /// sum is added in one order, so the result does not depend on it.
    pub fn compute(&mut self, x: &[DVec3], positions: &mut Vec<f32>, normals: &mut Vec<f32>, par: Parallel) {
        assert_eq!(x.len(), self.nodes, "positions of another mesh");
        let (p0, n0) = (positions.len(), normals.len());
        positions.resize(p0 + 3 * self.nodes, 0.0);
        normals.resize(n0 + 3 * self.nodes, 0.0);
        let (positions, normals) = (&mut positions[p0..], &mut normals[n0..]);
        match &self.shapes {
            Some(shapes) => fast(shapes, self.pad, x, positions, normals, par),
            None => {
                for (p, x) in positions.as_chunks_mut::<3>().0.iter_mut().zip(x) {
                    *p = x.as_vec3().to_array();
                }
                self.general(positions.as_chunks::<3>().0, normals.as_chunks_mut::<3>().0);
            }
        }
    }

    fn general(&mut self, x: &[[f32; 3]], out: &mut [[f32; 3]]) {
        self.per_triangle.clear();
        self.per_triangle.extend(self.triangles.iter().map(|tri| {
            let [a, b, c] = tri.map(|i| Vec3::from_array(x[i as usize]));
            (b - a).cross(c - a)
        }));
        for (n, tris) in out.iter_mut().zip(&self.of_node) {
            let sum = tris.iter().fold(Vec3::ZERO, |s, &t| s + self.per_triangle[t as usize]);
            *n = sum.try_normalize().unwrap_or(Vec3::Y).to_array();
        }
    }
}

/// Nodes per block of the fast way: a block's windows (about 40 KiB) stay in the processor's caches.
const BLOCK: usize = 1024;

/// A block's windows, by component: positions of nodes `i0 - pad .. i1 + pad`, each shape's products at
/// anchors `i0 - pad .. i1`, and the block's sums (zero outside the mesh).
#[derive(Default)]
struct Windows {
    p: [Vec<f32>; 3],
    f: Vec<[Vec<f32>; 3]>,
    s: [Vec<f32>; 3],
}

/// The fast way, a block of [`BLOCK`] nodes at a time.
fn fast(shapes: &[Shape], pad: usize, x: &[DVec3], positions: &mut [f32], normals: &mut [f32], par: Parallel) {
    use rayon::prelude::*;
    let block = |b: usize, pos: &mut [f32], out: &mut [f32], w: &mut Windows| {
        let n = x.len();
        let (i0, len) = (b * BLOCK, pos.len() / 3);
        for (p, x) in pos.as_chunks_mut::<3>().0.iter_mut().zip(&x[i0..i0 + len]) {
            *p = x.as_vec3().to_array();
        }
        // Window index q is node i0 - pad + q; nodes outside the mesh read as zero. The nodes inside are
        // window indices q_lo..q_hi.
        let (q_lo, q_hi) = (pad.saturating_sub(i0), (len + 2 * pad).min(n + pad - i0));
        let first = i0 + q_lo - pad;
        for comp in w.p.iter_mut() {
            comp.clear();
            comp.resize(len + 2 * pad, 0.0);
        }
        let [px, py, pz] = &mut w.p;
        let (px, py, pz) = (&mut px[q_lo..q_hi], &mut py[q_lo..q_hi], &mut pz[q_lo..q_hi]);
        for (k, p) in x[first..first + px.len()].iter().enumerate() {
            (px[k], py[k], pz[k]) = (p.x as f32, p.y as f32, p.z as f32);
        }
        w.f.resize_with(shapes.len(), Default::default);
        let (m, [px, py, pz]) = (len + pad, &w.p);
        // Anchors inside the mesh: q_lo..a_hi.
        let a_hi = m.min(n + pad - i0);
        for (shape, [fx, fy, fz]) in shapes.iter().zip(&mut w.f) {
            for comp in [&mut *fx, &mut *fy, &mut *fz] {
                comp.clear();
                comp.resize(m, 0.0);
            }
            let (ax, ay, az) = (&px[..m], &py[..m], &pz[..m]);
            let (bx, by, bz) = (&px[shape.ob..shape.ob + m], &py[shape.ob..shape.ob + m], &pz[shape.ob..shape.ob + m]);
            let (cx, cy, cz) = (&px[shape.oc..shape.oc + m], &py[shape.oc..shape.oc + m], &pz[shape.oc..shape.oc + m]);
            let (fx, fy, fz) = (&mut fx[q_lo..a_hi], &mut fy[q_lo..a_hi], &mut fz[q_lo..a_hi]);
            let anchored = &shape.anchored[first..first + fx.len()];
            for (k, &on) in anchored.iter().enumerate() {
                let q = q_lo + k;
                let (ux, uy, uz) = (bx[q] - ax[q], by[q] - ay[q], bz[q] - az[q]);
                let (vx, vy, vz) = (cx[q] - ax[q], cy[q] - ay[q], cz[q] - az[q]);
                let (nx, ny, nz) = (uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx);
                // Where no triangle of this shape is anchored: nothing (not 0 times the product, which
                // may not be finite).
                let keep = on != 0.0;
                (fx[k], fy[k], fz[k]) =
                    (if keep { nx } else { 0.0 }, if keep { ny } else { 0.0 }, if keep { nz } else { 0.0 });
            }
        }
        for (s, c) in w.s.iter_mut().zip(0..3) {
            s.clear();
            s.resize(len, 0.0);
            for (shape, f) in shapes.iter().zip(&w.f) {
                // Node i0 + t is corner a of the triangle anchored at itself, b of the one anchored ob
                // before it, c of the one oc before it.
                let f = &f[c];
                let (at_a, at_b, at_c) = (&f[pad..pad + len], &f[pad - shape.ob..][..len], &f[pad - shape.oc..][..len]);
                for (((s, a), b), c) in s.iter_mut().zip(at_a).zip(at_b).zip(at_c) {
                    *s += a + b + c;
                }
            }
        }
        // glam's `try_normalize` written out, in place on the component arrays so that it vectorises (the
        // same operations, so the same bits), then interleaved.
        let [sx, sy, sz] = &mut w.s;
        for ((x, y), z) in sx.iter_mut().zip(sy.iter_mut()).zip(sz.iter_mut()) {
            let rcp = 1.0 / (*x * *x + *y * *y + *z * *z).sqrt();
            let ok = rcp.is_finite() && rcp > 0.0;
            (*x, *y, *z) =
                (if ok { *x * rcp } else { 0.0 }, if ok { *y * rcp } else { 1.0 }, if ok { *z * rcp } else { 0.0 });
        }
        for (((o, &x), &y), &z) in out.as_chunks_mut::<3>().0.iter_mut().zip(&*sx).zip(&*sy).zip(&*sz) {
            *o = [x, y, z];
        }
    };
    let (pos, out) = (positions.par_chunks_mut(3 * BLOCK), normals.par_chunks_mut(3 * BLOCK));
    match par {
        Parallel::Yes => pos.zip(out).enumerate().for_each_init(Windows::default, |w, (b, (p, o))| block(b, p, o, w)),
        Parallel::No => {
            let mut w = Windows::default();
            for (b, (p, o)) in positions.chunks_mut(3 * BLOCK).zip(normals.chunks_mut(3 * BLOCK)).enumerate() {
                block(b, p, o, &mut w);
            }
        }
    }
}

/// The shapes of `triangles`, when there are at most [`MAX_SHAPES`] of them, no two triangles of one shape
/// share an anchor, and every shape anchors at least a quarter of the nodes (otherwise its array would be
/// mostly zeros, and the general way is as fast).
fn find_shapes(nodes: usize, triangles: &[[u32; 3]]) -> Option<Vec<Shape>> {
    let mut shapes: Vec<Shape> = Vec::new();
    let mut count = Vec::new();
    for tri in triangles {
        // The cyclic rotation that puts the smallest index first keeps the orientation, so the product.
        let first = (0..3).min_by_key(|&k| tri[k])?;
        let [a, b, c] = [tri[first], tri[(first + 1) % 3], tri[(first + 2) % 3]].map(|i| i as usize);
        if a == b || a == c || b == c || b >= nodes || c >= nodes {
            return None;
        }
        let (ob, oc) = (b - a, c - a);
        let k = match shapes.iter().position(|s| s.ob == ob && s.oc == oc) {
            Some(k) => k,
            None if shapes.len() < MAX_SHAPES => {
                shapes.push(Shape { ob, oc, anchored: vec![0.0; nodes] });
                count.push(0usize);
                shapes.len() - 1
            }
            None => return None,
        };
        if shapes[k].anchored[a] != 0.0 {
            return None;
        }
        shapes[k].anchored[a] = 1.0;
        count[k] += 1;
    }
    (!shapes.is_empty() && count.iter().all(|&c| 4 * c >= nodes)).then_some(shapes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{vertex_normals, Mesh};

    /// A grid bent into a wavy, sheared surface, so that every triangle's normal differs.
    fn wavy(cells: [usize; 2]) -> (Mesh, Vec<DVec3>) {
        let mesh = Mesh::grid([2.0, 1.5], cells);
        let x = mesh
            .vertices
            .iter()
            .map(|v| DVec3::new(v.x + 0.1 * v.z, 0.3 * (3.0 * v.x).sin() * (2.0 * v.z).cos(), v.z - 0.05 * v.x * v.x))
            .collect();
        (mesh, x)
    }

    fn assert_close(a: &[f32], b: &[[f32; 3]], tol: f32) {
        let a = a.as_chunks::<3>().0;
        assert_eq!(a.len(), b.len());
        for (i, (p, q)) in a.iter().zip(b).enumerate() {
            let d = Vec3::from_array(*p) - Vec3::from_array(*q);
            assert!(d.length() <= tol, "node {i}: {p:?} vs {q:?}");
        }
    }

    #[test]
    fn a_grid_takes_the_fast_way_and_agrees_with_the_f64_normals() {
        for cells in [[1, 1], [1, 5], [7, 3], [32, 32]] {
            let (mesh, x) = wavy(cells);
            let mut normals = Normals::new(x.len(), &mesh.triangles);
            assert!(normals.is_fast(), "{cells:?}");
            let (mut pos, mut out, mut reference) = (vec![], vec![], vec![]);
            normals.compute(&x, &mut pos, &mut out, Parallel::Yes);
            // A second frame follows the first in the same buffers.
            normals.compute(&x, &mut pos, &mut out, Parallel::No);
            let half = out.len() / 2;
            assert_eq!(out[..half], out[half..]);
            let (pos, out) = (&pos[..half], &out[..half]);
            vertex_normals(&mesh.triangles, &x, &mut reference);
            assert_close(out, &reference, 2e-6);
            assert_eq!(pos[9..12], x[3].as_vec3().to_array());
            for n in out.as_chunks::<3>().0 {
                assert!((Vec3::from_array(*n).length() - 1.0).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn the_general_way_agrees_with_the_fast_way() {
        let (mesh, x) = wavy([9, 6]);
        let mut fast = Normals::new(x.len(), &mesh.triangles);
        // The same mesh forced the general way.
        let mut general = Normals::new(x.len(), &mesh.triangles);
        general.shapes = None;
        general.of_node = vec![Vec::new(); x.len()];
        for (t, tri) in mesh.triangles.iter().enumerate() {
            for &i in tri {
                general.of_node[i as usize].push(t as u32);
            }
        }
        let (mut pos, mut a, mut b) = (vec![], vec![], vec![]);
        fast.compute(&x, &mut pos, &mut a, Parallel::No);
        general.compute(&x, &mut vec![], &mut b, Parallel::No);
        assert_close(&a, b.as_chunks::<3>().0, 2e-6);
    }

    #[test]
    fn irregular_meshes_take_the_general_way() {
        // Two triangles reusing one anchor and shape.
        let tris = [[0, 1, 2], [0, 1, 2]];
        assert!(!Normals::new(3, &tris).is_fast());
        // Five shapes.
        let tris = [[0, 1, 2], [0, 2, 3], [0, 3, 5], [0, 4, 5], [0, 5, 6]];
        assert!(!Normals::new(7, &tris).is_fast());
        // A flat triangle's nodes get its normal (+Z here: X x Y), and a node no triangle uses gets the
        // fallback +Y, which no triangle of this mesh points along.
        let x = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::splat(5.0)];
        let mut n = Normals::new(4, &[[0, 1, 2]]);
        let (mut pos, mut out) = (vec![], vec![]);
        n.compute(&x, &mut pos, &mut out, Parallel::No);
        assert_eq!(out, [[0.0, 0.0, 1.0].repeat(3), vec![0.0, 1.0, 0.0]].concat());
        (pos, out) = (vec![], vec![]);
        // A degenerate (zero-area) triangle: its nodes fall back to +Y too, on both ways.
        let x = [DVec3::ZERO, DVec3::X, 2.0 * DVec3::X];
        let mut n = Normals::new(3, &[[0, 1, 2]]);
        n.compute(&x, &mut pos, &mut out, Parallel::No);
        assert_eq!(out, [0.0, 1.0, 0.0].repeat(3));
    }
}
