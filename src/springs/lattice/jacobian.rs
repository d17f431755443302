//! The springs of a lattice linearised for the implicit integrator (`src/integrator/implicit.rs`), and the
//! products of its blocks with a vector, swept like the forces ([`super::sweep`]).
//!
//! ```text
//! c = max(0, 1 - l0 / l),  ka = k c,  kb = k (1 - c)          N/m
//! C = alpha I + beta u u^T,  alpha = h^2 ka,  beta = h d + h^2 kb   (the system block, kg)
//! K_aa = -(ka I + kb u u^T)                                     (the stiffness block, N/m)
//! ```

use super::sweep::{drive, Pass};
use super::{Class, Lattice, BLOCK};
use crate::parallel::{EachNode, NodeOut, Parallel};
use glam::DVec3;

/// The springs of a lattice linearised for an implicit step (the implicit integrator, `src/integrator/implicit.rs`), per class and
/// slot: the unit vector `u = (x_a - x_b) / l`, the system-matrix block `C = alpha I + beta u u^T` and the
/// stiffness block `K_aa = -(ka I + kb u u^T)`. Empty slots and zero-length springs are all zero.
#[derive(Clone, Debug, Default)]
pub struct Jacobian {
    /// Per class: u_x, u_y, u_z, alpha, beta, ka, kb.
    classes: Vec<[Vec<f64>; 7]>,
}

/// Which matrix of a [`Jacobian`] a product uses: the system matrix or the stiffness matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Matrix {
    /// `y_a = C (p_a - p_b)`.
    System,
    /// `y_a = K_aa (p_a - p_b)`.
    Stiffness,
}

impl Lattice {
    /// The blocks of every spring at positions `x` for step `h` (s) and damping `d` (N s/m), with the
    /// formulas of the implicit integrator: `c = max(0, 1 - l0 / l)`, `ka = k c`, `kb = k (1 - c)`,
    /// `alpha = h^2 ka`, `beta = h d + h^2 kb`. One rayon task per class.
    pub fn jacobian(&self, x: &[DVec3], h: f64, d: f64, jac: &mut Jacobian) {
        use rayon::prelude::*;
        assert_eq!(x.len(), self.nodes, "positions of another cloth");
        jac.classes.resize_with(self.classes.len(), Default::default);
        self.classes.par_iter().zip(jac.classes.par_iter_mut()).for_each(|(c, out)| {
            let len = c.rest.len();
            for v in out.iter_mut() {
                v.resize(len, 0.0);
            }
            let [ux, uy, uz, alpha, beta, ka, kb] = out;
            for i in 0..len {
                let delta = x[i] - x[i + c.offset];
                let l = delta.length();
                let (k, l0) = (c.stiffness[i], c.rest[i]);
                if l <= f64::MIN_POSITIVE || l0.is_nan() {
                    (ux[i], uy[i], uz[i], alpha[i], beta[i], ka[i], kb[i]) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
                    continue;
                }
                let u = delta / l;
                let stretch = (1.0 - l0 / l).max(0.0);
                let (a, b) = (k * stretch, k * (1.0 - stretch));
                (ux[i], uy[i], uz[i]) = (u.x, u.y, u.z);
                (alpha[i], beta[i], ka[i], kb[i]) = (h * h * a, h * d + h * h * b, a, b);
            }
        });
    }

    /// Node `i`'s diagonal block of the spring part of the system matrix: the sum of `alpha I + beta u u^T`
    /// over its springs, class by class (the slot leaving it, then the one arriving).
    pub fn diagonal_block(&self, jac: &Jacobian, i: usize) -> glam::DMat3 {
        let mut m = glam::DMat3::ZERO;
        for (c, [ux, uy, uz, alpha, beta, ..]) in self.classes.iter().zip(&jac.classes) {
            let mut add = |s: usize| {
                let u = DVec3::new(ux[s], uy[s], uz[s]);
                let uu = glam::DMat3::from_cols(u * u.x, u * u.y, u * u.z);
                m += glam::DMat3::from_diagonal(DVec3::splat(alpha[s])) + uu * beta[s];
            };
            if i < c.rest.len() {
                add(i);
            }
            if i >= c.offset {
                add(i - c.offset);
            }
        }
        m
    }

    /// The product of one block of `jac` with `p`: `node(out, k, i, init(i) + sum of y_s)` for every node,
    /// with `y_s = B (p_a - p_b)` on a spring's first node and `-y_s` on its second (see [`sweep`] for the
    /// order and the parts).
    #[allow(clippy::too_many_arguments)]
    pub fn product<O, I, N>(
        &self,
        jac: &Jacobian,
        matrix: Matrix,
        p: &[DVec3],
        init: I,
        par: Parallel,
        scratch: &mut Vec<f64>,
        out: O,
        node: N,
    ) where
        O: NodeOut,
        I: Fn(usize) -> DVec3 + Sync,
        N: Fn(&mut O, usize, usize, DVec3) + Sync,
    {
        assert_eq!(p.len(), self.nodes, "a vector of another cloth");
        assert_eq!(jac.classes.len(), self.classes.len(), "a Jacobian of another cloth");
        drive(self, &Product { jac, matrix, p, init }, par, scratch, out, EachNode(node));
    }
}

/// [`Lattice::product`] as a pass.
struct Product<'a, I> {
    jac: &'a Jacobian,
    matrix: Matrix,
    p: &'a [DVec3],
    init: I,
}

impl<I: Fn(usize) -> DVec3 + Sync> Pass<f64> for Product<'_, I> {
    #[inline(always)]
    fn fill(&self, nodes: std::ops::Range<usize>, soa: &mut [&mut [f64]]) {
        let p = &self.p[nodes];
        let [px, py, pz, ..] = soa else { unreachable!("six components") };
        let (px, py, pz) = (&mut px[..p.len()], &mut py[..p.len()], &mut pz[..p.len()]);
        for s in 0..p.len() {
            (px[s], py[s], pz[s]) = (p[s].x, p[s].y, p[s].z);
        }
    }

    #[inline(always)]
    fn class(
        &self,
        c: usize,
        _: &Class,
        slots: std::ops::Range<usize>,
        a: &[&[f64]],
        b: &[&[f64]],
        f: [&mut [f64]; 3],
    ) {
        let [ux, uy, uz, alpha, beta, ka, kb] = &self.jac.classes[c];
        let u = [&ux[slots.clone()], &uy[slots.clone()], &uz[slots.clone()]];
        let (s1, s2, negate) = match self.matrix {
            Matrix::System => (&alpha[slots.clone()], &beta[slots], false),
            Matrix::Stiffness => (&ka[slots.clone()], &kb[slots], true),
        };
        let (pa, pb) = ([a[0], a[1], a[2]], [b[0], b[1], b[2]]);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the processor has AVX.
            return unsafe { class_product_avx(pa, pb, u, s1, s2, negate, f) };
        }
        class_product(pa, pb, u, s1, s2, negate, f)
    }

    #[inline(always)]
    fn finish(&self, b0: usize, r: std::ops::Range<usize>, acc: &[&mut [f64]], total: &mut [[f64; BLOCK]; 3]) {
        for t in r {
            let y = (self.init)(b0 + t) + DVec3::new(acc[0][t], acc[1][t], acc[2][t]);
            (total[0][t], total[1][t], total[2][t]) = (y.x, y.y, y.z);
        }
    }
}

/// [`class_product`] compiled with AVX (the same operations, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn class_product_avx(
    pa: [&[f64]; 3],
    pb: [&[f64]; 3],
    u: [&[f64]; 3],
    s1: &[f64],
    s2: &[f64],
    negate: bool,
    f: [&mut [f64]; 3],
) {
    class_product(pa, pb, u, s1, s2, negate, f)
}

/// `y = s1 d + (s2 (u . d)) u` per slot, d = p_a - p_b (negated when asked: `-(s1 d + (s2 (u . d)) u)`, the
/// stiffness block), as the implicit integrator writes it for one spring.
#[inline(always)]
fn class_product(
    pa: [&[f64]; 3],
    pb: [&[f64]; 3],
    u: [&[f64]; 3],
    s1: &[f64],
    s2: &[f64],
    negate: bool,
    f: [&mut [f64]; 3],
) {
    let len = s1.len();
    let [fx, fy, fz] = f;
    let (fx, fy, fz) = (&mut fx[..len], &mut fy[..len], &mut fz[..len]);
    let (s2, [a0, a1, a2], [b0, b1, b2], [u0, u1, u2]) =
        (&s2[..len], pa.map(|s| &s[..len]), pb.map(|s| &s[..len]), u.map(|s| &s[..len]));
    let sign = if negate { -1.0 } else { 1.0 };
    for t in 0..len {
        let (dx, dy, dz) = (a0[t] - b0[t], a1[t] - b1[t], a2[t] - b2[t]);
        let along = s2[t] * (u0[t] * dx + u1[t] * dy + u2[t] * dz);
        // Multiplying by -1 is exact, so the negated sum has the bits of -(...).
        fx[t] = sign * (s1[t] * dx + along * u0[t]);
        fy[t] = sign * (s1[t] * dy + along * u1[t]);
        fz[t] = sign * (s1[t] * dz + along * u2[t]);
    }
}
