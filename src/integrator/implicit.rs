//! Linearised backward Euler after Baraff & Witkin 1998, "Large Steps in Cloth Simulation".
//!
//! One Newton step of backward Euler per time step:
//!
//! ```text
//! (M - h D - h^2 K) dv = h (f_0 + h K v_0)        D = df/dv, K = df/dx at (x_n, v_n)
//! v_{n+1} = v_n + dv
//! x_{n+1} = x_n + h v_{n+1}
//! ```
//!
//! For a spring with u = (x_a - x_b)/l the Jacobian blocks on node a are
//!
//! ```text
//! K_aa = -k ( c (I - u u^T) + u u^T ),  c = max(0, 1 - l0/l)    (c clamped: the definiteness fix of
//!                                                                 Choi & Ko 2002 for compressed springs)
//! D_aa = -d u u^T
//! K_ab = -K_aa,  K_bb = K_aa,  likewise for D
//! ```
//!
//! Air drag adds -c_a I to D on every node; wind is treated explicitly. The system matrix is symmetric positive
//! definite, solved matrix-free with preconditioned conjugate gradients: each product gathers
//! `C_s (p_a - p_b)` per spring, where `C_s = -(h D_aa + h^2 K_aa) = alpha I + beta u u^T`. The preconditioner
//! is block Jacobi (each node's 3x3 diagonal block inverted). Pinned nodes are held by the constraint filter
//! of Baraff & Witkin (their rows and columns projected out, dv = 0), then moved with their fixer.
//! Iteration stops when |r| <= tolerance |b| (preconditioned norms) or after `max_iterations`.
//!
//! Stability: unconditional for the linear problem; the price is numerical damping that grows with h.

use super::{StepReport, System};
use crate::cloth::{Cloth, State};
use crate::forces::{map_into, ForceScratch, Parallel};
use glam::{DMat3, DVec3};
use rayon::prelude::*;

/// Conjugate-gradient settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImplicitSettings {
    /// Relative residual at which CG stops (default `1e-6`).
    pub tolerance: f64,
    /// Most CG iterations per step (default `200`).
    pub max_iterations: u32,
}

impl Default for ImplicitSettings {
    fn default() -> Self {
        ImplicitSettings { tolerance: 1e-6, max_iterations: 200 }
    }
}

/// Per-spring linearisation: C_s = alpha I + beta u u^T, and the spring's stiffness block for K v.
#[derive(Clone, Copy, Debug, Default)]
struct Block {
    u: DVec3,
    alpha: f64,
    beta: f64,
    /// K_aa = -(ka I + kb u u^T)
    ka: f64,
    kb: f64,
}

/// Backward Euler with its CG buffers.
#[derive(Clone, Debug)]
pub struct Implicit {
    settings: ImplicitSettings,
    f: Vec<DVec3>,
    b: Vec<DVec3>,
    dv: Vec<DVec3>,
    r: Vec<DVec3>,
    c: Vec<DVec3>,
    q: Vec<DVec3>,
    s: Vec<DVec3>,
    precond: Vec<DMat3>,
    blocks: Vec<Block>,
    per_spring: Vec<DVec3>,
    scratch: ForceScratch,
}

/// Dot product in fixed chunks, summed in order: the same bits sequentially or in parallel.
fn dot(par: Parallel, a: &[DVec3], b: &[DVec3]) -> f64 {
    const CH: usize = 4096;
    let part = |(x, y): (&[DVec3], &[DVec3])| x.iter().zip(y).map(|(p, q)| p.dot(*q)).sum::<f64>();
    match par {
        Parallel::No => a.chunks(CH).zip(b.chunks(CH)).map(part).fold(0.0, |s, p| s + p),
        Parallel::Yes => {
            let parts: Vec<f64> = a.par_chunks(CH).zip(b.par_chunks(CH)).map(part).collect();
            parts.into_iter().fold(0.0, |s, p| s + p)
        }
    }
}

impl Implicit {
    /// Buffers for the cloth.
    pub fn new(cloth: &Cloth, settings: ImplicitSettings) -> Self {
        let n = cloth.nodes();
        let z = vec![DVec3::ZERO; n];
        Implicit {
            settings,
            f: z.clone(),
            b: z.clone(),
            dv: z.clone(),
            r: z.clone(),
            c: z.clone(),
            q: z.clone(),
            s: z,
            precond: vec![DMat3::IDENTITY; n],
            blocks: vec![Block::default(); cloth.springs.len()],
            per_spring: vec![DVec3::ZERO; cloth.springs.len()],
            scratch: ForceScratch::default(),
        }
    }

    /// One step.
    pub fn step(&mut self, sys: &System, st: &mut State, h: f64) -> StepReport {
        let cloth = sys.cloth;
        let par = sys.par;
        let sp = &cloth.springs;
        let d = sys.forces.damping;
        let (x, v) = (&st.x, &st.v);
        // Forces and per-spring Jacobians at the start of the step.
        crate::forces::total_forces(cloth, &sys.forces, x, v, &mut self.scratch, &mut self.f, par);
        map_into(par, &mut self.blocks, |s, bl| {
            let delta = x[sp.a[s] as usize] - x[sp.b[s] as usize];
            let l = delta.length();
            let k = sp.stiffness[s];
            if l <= f64::MIN_POSITIVE {
                // Direction undefined: a zero-length spring is treated as isotropic with stiffness k c = 0.
                *bl = Block::default();
                return;
            }
            let u = delta / l;
            let c = (1.0 - sp.rest[s] / l).max(0.0);
            let (ka, kb) = (k * c, k * (1.0 - c));
            *bl = Block { u, alpha: h * h * ka, beta: h * d + h * h * kb, ka, kb };
        });
        // b = h (f0 + h K v0), filtered.
        let blocks = &self.blocks;
        map_into(par, &mut self.per_spring, |s, y| {
            let dvel = v[sp.a[s] as usize] - v[sp.b[s] as usize];
            let bl = blocks[s];
            *y = -(bl.ka * dvel + bl.kb * bl.u.dot(dvel) * bl.u); // K_aa (v_a - v_b)
        });
        let per = &self.per_spring;
        let f = &self.f;
        let drag = sys.forces.air_drag;
        let diag_extra = h * drag;
        map_into(par, &mut self.b, |i, bi| {
            if cloth.inv_mass[i] == 0.0 {
                *bi = DVec3::ZERO;
                return;
            }
            let mut kv = DVec3::ZERO;
            for &s in cloth.adjacency.springs.of(i) {
                let s = s as usize;
                if sp.a[s] as usize == i { kv += per[s] } else { kv -= per[s] }
            }
            *bi = h * (f[i] + h * kv);
        });
        // Block-Jacobi preconditioner: inverse of m_i I + h c_a I + sum_s C_s.
        map_into(par, &mut self.precond, |i, pm| {
            if cloth.inv_mass[i] == 0.0 {
                *pm = DMat3::ZERO;
                return;
            }
            let mut m = DMat3::from_diagonal(DVec3::splat(cloth.mass[i] + diag_extra));
            for &s in cloth.adjacency.springs.of(i) {
                let bl = blocks[s as usize];
                let uu = DMat3::from_cols(bl.u * bl.u.x, bl.u * bl.u.y, bl.u * bl.u.z);
                m += DMat3::from_diagonal(DVec3::splat(bl.alpha)) + uu * bl.beta;
            }
            *pm = m.inverse();
        });
        // Preconditioned CG from dv = 0 (Baraff & Witkin's modified PCG with z = 0).
        let n = st.x.len();
        self.dv.iter_mut().for_each(|e| *e = DVec3::ZERO);
        self.r.copy_from_slice(&self.b);
        let pc = &self.precond;
        let r = &self.r;
        map_into(par, &mut self.c, |i, ci| *ci = pc[i] * r[i]);
        let mut delta_new = dot(par, &self.r, &self.c);
        let delta0 = delta_new;
        let tol2 = self.settings.tolerance * self.settings.tolerance;
        let mut iterations = 0;
        while delta_new > tol2 * delta0 && iterations < self.settings.max_iterations && delta0 > 0.0 {
            apply(cloth, &self.blocks, diag_extra, par, &self.c, &mut self.per_spring, &mut self.q);
            let cq = dot(par, &self.c, &self.q);
            if cq <= 0.0 || !cq.is_finite() {
                break;
            }
            let alpha = delta_new / cq;
            for i in 0..n {
                self.dv[i] += alpha * self.c[i];
                self.r[i] -= alpha * self.q[i];
            }
            let r = &self.r;
            map_into(par, &mut self.s, |i, si| *si = pc[i] * r[i]);
            let delta_old = delta_new;
            delta_new = dot(par, &self.r, &self.s);
            let beta = delta_new / delta_old;
            for i in 0..n {
                self.c[i] = self.s[i] + beta * self.c[i];
            }
            iterations += 1;
        }
        for i in 0..n {
            if cloth.inv_mass[i] != 0.0 {
                st.v[i] += self.dv[i];
                st.x[i] += h * st.v[i];
            }
        }
        StepReport { iterations: Some(iterations) }
    }
}

/// q = S A p: the filtered system-matrix product, gathered per node.
fn apply(
    cloth: &Cloth,
    blocks: &[Block],
    diag_extra: f64,
    par: Parallel,
    p: &[DVec3],
    per_spring: &mut [DVec3],
    q: &mut [DVec3],
) {
    let sp = &cloth.springs;
    map_into(par, per_spring, |s, y| {
        let d = p[sp.a[s] as usize] - p[sp.b[s] as usize];
        let bl = blocks[s];
        *y = bl.alpha * d + bl.beta * bl.u.dot(d) * bl.u;
    });
    let per = &*per_spring;
    map_into(par, q, |i, out| {
        if cloth.inv_mass[i] == 0.0 {
            *out = DVec3::ZERO;
            return;
        }
        let mut acc = (cloth.mass[i] + diag_extra) * p[i];
        for &s in cloth.adjacency.springs.of(i) {
            let s = s as usize;
            if sp.a[s] as usize == i { acc += per[s] } else { acc -= per[s] }
        }
        *out = acc;
    });
}
