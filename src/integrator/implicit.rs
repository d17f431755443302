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
//! D_aa = -d_s u u^T                                              (d_s the spring's damping, N s/m)
//! K_ab = -K_aa,  K_bb = K_aa,  likewise for D
//! ```
//!
//! Air drag adds -c_a,i I to D on every node i (its own cloth's coefficient, [`crate::cloth::AirDrag`]), so
//! the system's diagonal is m_i + h c_a,i; wind is treated explicitly. The system matrix is symmetric positive
//! definite, solved matrix-free with preconditioned conjugate gradients: each product gathers
//! `C_s (p_a - p_b)` per spring, where `C_s = -(h D_aa + h^2 K_aa) = alpha I + beta u u^T`. Pinned nodes
//! are held by the constraint filter of Baraff & Witkin (their rows and columns projected out, dv = 0), then
//! moved with their fixer. Iteration stops when |r| <= tolerance |b| (preconditioned norms) or after
//! `max_iterations`.
//!
//! **Preconditioner** (`cg_preconditioner`). Block Jacobi (each node's 3x3 diagonal block inverted) needs
//! about sqrt(kappa) ln(2 / tol) / 2 iterations, kappa ~ 1 + (h w_max)^2 ([`crate::stability`]'s w_max):
//! a few on soft cloths, thousands on a stiff fabric at fine cells (Peirce's ribbon at 2.5 mm: h w_max ~
//! 2000 at h = 10 ms, and bending is a fourth-order operator). There the preconditioner is a sparse
//! Cholesky factor of the system itself ([`super::cholesky`]): exact when fresh (one or two iterations),
//! and kept while the matrix changes slowly. A step with a factor of an earlier step's matrix that has
//! not converged after as many iterations as one factorisation costs (at least 4) factors this step's
//! matrix and restarts CG with it, so no step goes past that plus a few iterations. `auto` (the default)
//! weighs the two at the first step: the factor when
//!
//! ```text
//! n_J I_J > F + 5 (I_J + 2 nnz(L))      n_J = min(cap, sqrt(1 + (h w_max)^2) ln(2 / tol) / 2)
//! ```
//!
//! (I_J the multiply-adds of one block-Jacobi iteration, F of one factorisation, nnz(L) the factor's
//! entries; 5 iterations a step with the factor, measured 3 to 8), and only when F <= 1e8. A large cloth
//! (128^2 nodes and up) never gets the factor; the shipped scenes do not either (their CG takes 5 to 8
//! iterations). The matrix is symmetric positive definite ([`super::cholesky`]), so CG with either
//! preconditioner converges to the same solution; the factor's sums run on one thread in a fixed order,
//! so the same bits on any number of threads.
//!
//! On a cloth with a lattice ([`crate::springs::lattice`]) the blocks are kept per offset class and the
//! products run in SIMD over the classes ([`crate::springs::lattice::Lattice::product`]); otherwise per
//! spring, with the general sweep of [`crate::springs::list`]. Same formulas; the two differ only in the order a node adds its springs.
//! Every spring has the scene's one d unless its cloth gives its own ([`Cloth::spring_damping`], several
//! cloths that differ): then the cloth has no lattice, and each spring's block takes its own d_s.
//!
//! Physical bending ([`crate::bending`]) adds its constant Hessian: K gets -Q (x 3 identity), so b gets
//! -h^2 Q v_0, the system h^2 Q and the preconditioner's blocks h^2 Q_ii; each CG product computes Q c once.
//!
//! Stability: unconditional for the linear problem; the price is numerical damping that grows with h.

use super::cholesky::Cholesky;
use super::{StepReport, System};
use crate::cloth::{AirDrag, Cloth, Springs, State};
use crate::forces::ForceScratch;
use crate::parallel::{map_into, Parallel};
use crate::springs::lattice::{self, Jacobian};
use crate::springs::list::{each_spring, sweep};
use crate::springs::Sweep;
use glam::{DMat3, DVec3};
use rayon::prelude::*;

/// Conjugate-gradient settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImplicitSettings {
    /// Relative residual at which CG stops (default `1e-6`).
    pub tolerance: f64,
    /// Most CG iterations per step (default `200`).
    pub max_iterations: u32,
    /// How CG is preconditioned (default [`Preconditioner::Auto`]).
    pub preconditioner: Preconditioner,
}

impl Default for ImplicitSettings {
    fn default() -> Self {
        ImplicitSettings { tolerance: 1e-6, max_iterations: 200, preconditioner: Preconditioner::Auto }
    }
}

/// The CG preconditioner (`simulation.cg_preconditioner`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preconditioner {
    /// The Cholesky factor when one factorisation costs at most [`FACTOR_BUDGET`] multiply-adds, else
    /// block Jacobi.
    Auto,
    /// The Cholesky factor whatever it costs (up to [`FACTOR_NODES`] nodes).
    Cholesky,
    /// Block Jacobi: each node's 3x3 diagonal block inverted.
    Jacobi,
}

impl Preconditioner {
    /// Parses `auto`, `cholesky` or `jacobi`; the error lists them.
    pub fn parse(name: &str) -> Result<Preconditioner, String> {
        match name {
            "auto" => Ok(Preconditioner::Auto),
            "cholesky" => Ok(Preconditioner::Cholesky),
            "jacobi" => Ok(Preconditioner::Jacobi),
            _ => Err(format!("unknown preconditioner \"{name}\": use \"auto\", \"cholesky\" or \"jacobi\"")),
        }
    }
}

/// Per-spring linearisation: C_s = alpha I + beta u u^T, and the spring's stiffness block for K v.
#[derive(Clone, Copy, Debug, Default)]
struct Linearised {
    u: DVec3,
    alpha: f64,
    beta: f64,
    /// K_aa = -(ka I + kb u u^T)
    ka: f64,
    kb: f64,
}

impl Linearised {
    /// Spring `s` of `sp` at positions `x`, step `h`, damping `d_s` (N s/m).
    #[inline]
    fn of(x: &[DVec3], sp: &Springs, s: usize, h: f64, d_s: f64) -> Linearised {
        let delta = x[sp.a[s] as usize] - x[sp.b[s] as usize];
        let l = delta.length();
        let k = sp.stiffness[s];
        if l <= f64::MIN_POSITIVE {
            // Direction undefined: a zero-length spring is treated as isotropic with stiffness k c = 0.
            return Linearised::default();
        }
        let u = delta / l;
        let c = (1.0 - sp.rest[s] / l).max(0.0);
        let (ka, kb) = (k * c, k * (1.0 - c));
        Linearised { u, alpha: h * h * ka, beta: h * d_s + h * h * kb, ka, kb }
    }
}

/// The profile Cholesky preconditioner and the step `h` it was factored for (NaN: to be factored).
#[derive(Clone, Debug)]
struct Direct {
    chol: Cholesky,
    h: f64,
}

/// Backward Euler with its CG buffers (allocated once; a step allocates nothing).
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
    blocks: Vec<Linearised>,
    /// The same blocks in lattice order, for cloths with a lattice.
    jacobian: Jacobian,
    partial: Vec<f64>,
    scratch: ForceScratch,
    /// Bending: the per-vertex terms of a product, Q v (for b) and Q c (each CG iteration).
    bend_y: Vec<DVec3>,
    bend_v: Vec<DVec3>,
    bend_c: Vec<DVec3>,
    /// The profile Cholesky preconditioner, on cloths small enough to factor.
    direct: Option<Direct>,
    /// CG iterations a stale factor may take before the matrix is factored again: as many as one
    /// factorisation costs, at least [`MIN_STALE_ITERATIONS`].
    stale_limit: u32,
    /// Whether `auto` has weighed the factor against block Jacobi yet (at the first step, when h is known).
    weighed: bool,
}

/// The most nodes a cloth may have for the factor to be planned at all (the ordering's graph is built
/// first, then the cost is checked against [`FACTOR_BUDGET`]).
const FACTOR_NODES: usize = 20_000;

/// The most multiply-adds one factorisation may cost for the factor to be used, instead of block Jacobi.
const FACTOR_BUDGET: f64 = 1e8;

/// The fewest CG iterations a factor of an earlier step's matrix may take before this step's matrix is
/// factored and CG restarted with it (the limit is the factorisation's cost in iterations, at least this).
pub(super) const MIN_STALE_ITERATIONS: u32 = 4;

/// CG iterations per step expected with the factor, in `auto`'s weighing (measured: 3 to 8 on Peirce's
/// ribbon).
const FACTORED_ITERATIONS: f64 = 5.0;

/// Nodes per chunk of the vector operations; dot products are summed per chunk, then over chunks in order,
/// so they have the same bits sequentially or in parallel.
const CH: usize = 4096;

/// For every chunk of `CH` nodes, `f(chunk, first node)` into `partial[chunk]`, then their sum in order.
fn chunk_sum<T: Send>(
    par: Parallel,
    partial: &mut Vec<f64>,
    items: &mut [T],
    f: impl Fn(&mut [T], usize) -> f64 + Sync,
) -> f64 {
    partial.resize(items.len().div_ceil(CH), 0.0);
    match par {
        Parallel::No => {
            items.chunks_mut(CH).zip(partial.iter_mut()).enumerate().for_each(|(c, (it, p))| *p = f(it, c * CH))
        }
        Parallel::Yes => {
            items.par_chunks_mut(CH).zip(partial.par_iter_mut()).enumerate().for_each(|(c, (it, p))| *p = f(it, c * CH))
        }
    }
    partial.iter().fold(0.0, |s, p| s + p)
}

/// `a . b`, summed per chunk of `CH` nodes, then over chunks in order.
fn dot(par: Parallel, partial: &mut Vec<f64>, a: &[DVec3], b: &[DVec3]) -> f64 {
    partial.resize(a.len().div_ceil(CH), 0.0);
    // Four partial sums per chunk (node k into sums[k % 4]), added in order.
    let part = |((x, y), p): ((&[DVec3], &[DVec3]), &mut f64)| {
        let mut sums = [0.0f64; 4];
        for (k, (a, b)) in x.iter().zip(y).enumerate() {
            sums[k % 4] += a.dot(*b);
        }
        *p = (sums[0] + sums[1]) + (sums[2] + sums[3]);
    };
    match par {
        Parallel::No => a.chunks(CH).zip(b.chunks(CH)).zip(partial.iter_mut()).for_each(part),
        Parallel::Yes => a.par_chunks(CH).zip(b.par_chunks(CH)).zip(partial.par_iter_mut()).for_each(part),
    }
    partial.iter().fold(0.0, |s, p| s + p)
}

impl Implicit {
    /// Buffers for the cloth, and its profile Cholesky factor when that costs at most [`FACTOR_BUDGET`].
    pub fn new(cloth: &Cloth, springs: &Sweep, settings: ImplicitSettings) -> Self {
        let n = cloth.nodes();
        let z = vec![DVec3::ZERO; n];
        let sp = &cloth.springs;
        let budget = match settings.preconditioner {
            Preconditioner::Auto => FACTOR_BUDGET,
            Preconditioner::Cholesky => f64::INFINITY,
            Preconditioner::Jacobi => -1.0,
        };
        let direct = (n <= FACTOR_NODES && budget >= 0.0)
            .then(|| Cholesky::plan(n, |i| !cloth.is_pinned(i), &sp.a, &sp.b, &cloth.bending, budget))
            .flatten()
            .map(|chol| Direct { chol, h: f64::NAN });
        let stale_limit = direct.as_ref().map_or(0, |dir| {
            let with_factor = iteration_cost(cloth) + 2.0 * dir.chol.entries() as f64;
            ((dir.chol.cost / with_factor).ceil() as u32).max(MIN_STALE_ITERATIONS)
        });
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
            blocks: if springs.lattice().is_some() && direct.is_none() {
                Vec::new()
            } else {
                vec![Linearised::default(); cloth.springs.len()]
            },
            jacobian: Jacobian::default(),
            partial: Vec::new(),
            scratch: ForceScratch::default(),
            bend_y: Vec::new(),
            bend_v: Vec::new(),
            bend_c: Vec::new(),
            direct,
            stale_limit,
            weighed: settings.preconditioner != Preconditioner::Auto,
        }
    }

    /// True when the solve is preconditioned by a Cholesky factor (the cloth is small enough to factor).
    pub fn factored(&self) -> bool {
        self.direct.is_some()
    }

    /// One step.
    pub fn step(&mut self, sys: &System, st: &mut State, h: f64) -> StepReport {
        let cloth = sys.cloth;
        let par = sys.par;
        let sp = &cloth.springs;
        let d = sys.forces.damping;
        let (x, v) = (&st.x, &st.v);
        // Forces and per-spring Jacobians at the start of the step.
        crate::forces::total_forces(cloth, sys.sweep, &sys.forces, x, v, &mut self.scratch, &mut self.f, par);
        let w = &cloth.inv_mass;
        let diag_extra = DiagExtra::of(&cloth.air_drag, h);
        // Bending's constant Hessian -Q: K v gets -Q v, the system h^2 Q, the preconditioner h^2 Q_ii.
        let bend = &cloth.bending;
        let bends = !bend.is_empty();
        if bends {
            bend.product(v, &mut self.bend_y, &mut self.bend_v, par);
        }
        let qv = &self.bend_v;
        let kv0 = |i: usize| if bends { -qv[i] } else { DVec3::ZERO };
        if let Sweep::Lattice(lat) = sys.sweep {
            // The same blocks and products, spring by spring, over the lattice's classes (SIMD).
            lat.jacobian(x, h, d, &mut self.jacobian);
            let f = &self.f;
            lat.product(
                &self.jacobian,
                lattice::Matrix::Stiffness,
                v,
                kv0,
                par,
                &mut self.scratch.lattice,
                &mut self.b[..],
                |b, k, i, kv| b[k] = if w[i] == 0.0 { DVec3::ZERO } else { h * (f[i] + h * kv) },
            );
        } else if let Sweep::List(list) = sys.sweep {
            self.blocks.resize(sp.len(), Linearised::default());
            map_into(par, &mut self.blocks, |s, bl| *bl = Linearised::of(x, sp, s, h, cloth.damping_of(s, d)));
            // b = h (f0 + h K v0), filtered; K v gathered per node from K_aa (v_a - v_b) per spring.
            let blocks = &self.blocks;
            let f = &self.f;
            sweep(
                list,
                par,
                &mut self.scratch.pending,
                &mut self.b[..],
                |nodes, pending, kv| {
                    each_spring(list, nodes, pending, kv, |s, a, b| {
                        let dvel = v[a] - v[b];
                        let bl = blocks[s];
                        -(bl.ka * dvel + bl.kb * bl.u.dot(dvel) * bl.u)
                    })
                },
                kv0,
                |b, k, i, kv| b[k] = if w[i] == 0.0 { DVec3::ZERO } else { h * (f[i] + h * kv) },
            );
        }
        // The preconditioner: the factor while it keeps CG within `stale_limit` iterations (refactored at
        // this step's matrix, and CG restarted, when it does not), else block Jacobi.
        if !self.weighed {
            self.weighed = true;
            if !self.factor_pays(sys, h) {
                self.direct = None;
            }
        }
        let max = self.settings.max_iterations;
        let mut iterations = 0;
        let mut jacobi = false;
        loop {
            let mut fresh = false;
            if self.direct.as_ref().is_some_and(|dir| dir.h != h) {
                fresh = self.refactor(sys, x, h, diag_extra);
                if !fresh {
                    // Not positive definite in floating point: block Jacobi from here on.
                    self.direct = None;
                }
            }
            if self.direct.is_none() && !jacobi {
                self.block_jacobi(sys, h, diag_extra);
                jacobi = true;
            }
            let limit = if fresh || jacobi { max - iterations } else { self.stale_limit.min(max - iterations) };
            let (used, done) = self.pcg(sys, h, diag_extra, limit);
            iterations += used;
            if done || fresh || jacobi || iterations >= max {
                break;
            }
            if let Some(dir) = &mut self.direct {
                dir.h = f64::NAN;
            }
        }
        let w = &cloth.inv_mass;
        #[allow(clippy::needless_range_loop)] // three arrays indexed alike
        for i in 0..st.x.len() {
            if w[i] != 0.0 {
                st.v[i] += self.dv[i];
                st.x[i] += h * st.v[i];
            }
        }
        StepReport { iterations: Some(iterations) }
    }

    /// `auto`'s choice (module docs, "Preconditioner"): the factor when a step with it, factored every
    /// step, is expected to cost less than block-Jacobi CG's expected iterations.
    fn factor_pays(&mut self, sys: &System, h: f64) -> bool {
        let Some(dir) = &self.direct else { return false };
        let cloth = sys.cloth;
        let per_iteration = iteration_cost(cloth);
        let with_factor = per_iteration + 2.0 * dir.chol.entries() as f64;
        let omega = crate::stability::Stability::estimate(cloth, sys.forces.damping).omega_max;
        let jacobi_iterations = 0.5 * (2.0 / self.settings.tolerance).ln() * (1.0 + (h * omega).powi(2)).sqrt();
        let jacobi_iterations = jacobi_iterations.min(self.settings.max_iterations as f64);
        jacobi_iterations * per_iteration > dir.chol.cost + FACTORED_ITERATIONS * with_factor
    }

    /// Factors this step's matrix at `x` (the springs linearised as in the list path); false when the
    /// factorisation failed.
    fn refactor(&mut self, sys: &System, x: &[DVec3], h: f64, diag_extra: DiagExtra) -> bool {
        let cloth = sys.cloth;
        let (sp, d) = (&cloth.springs, sys.forces.damping);
        self.blocks.resize(sp.len(), Linearised::default());
        map_into(sys.par, &mut self.blocks, |s, bl| *bl = Linearised::of(x, sp, s, h, cloth.damping_of(s, d)));
        let Some(dir) = &mut self.direct else { return false };
        let blocks = &self.blocks;
        let own = |i: usize| cloth.mass[i] + diag_extra.at(i);
        let ok = dir.chol.factor(own, h * h, (&sp.a, &sp.b), |s| (blocks[s].alpha, blocks[s].beta, blocks[s].u));
        dir.h = if ok { h } else { f64::NAN };
        ok
    }

    /// The block-Jacobi preconditioner: the inverse of each free node's 3x3 diagonal block,
    /// m_i I + h c_a I + h^2 Q_ii I + sum_s C_s.
    fn block_jacobi(&mut self, sys: &System, h: f64, diag_extra: DiagExtra) {
        let cloth = sys.cloth;
        let w = &cloth.inv_mass;
        let bend = &cloth.bending;
        let bends = !bend.is_empty();
        let own = |i: usize| {
            let own = cloth.mass[i] + diag_extra.at(i);
            if bends {
                own + h * h * bend.diagonal(i)
            } else {
                own
            }
        };
        if let Sweep::Lattice(lat) = sys.sweep {
            let jac = &self.jacobian;
            map_into(sys.par, &mut self.precond, |i, pm| {
                *pm = if w[i] == 0.0 {
                    DMat3::ZERO
                } else {
                    (DMat3::from_diagonal(DVec3::splat(own(i))) + lat.diagonal_block(jac, i)).inverse()
                };
            });
        } else {
            let blocks = &self.blocks;
            map_into(sys.par, &mut self.precond, |i, pm| {
                if w[i] == 0.0 {
                    *pm = DMat3::ZERO;
                    return;
                }
                let mut m = DMat3::from_diagonal(DVec3::splat(own(i)));
                for &s in cloth.adjacency.springs.of(i) {
                    let bl = blocks[s as usize];
                    let uu = DMat3::from_cols(bl.u * bl.u.x, bl.u * bl.u.y, bl.u * bl.u.z);
                    m += DMat3::from_diagonal(DVec3::splat(bl.alpha)) + uu * bl.beta;
                }
                *pm = m.inverse();
            });
        }
    }

    /// Preconditioned CG from dv = 0 (Baraff & Witkin's modified PCG with z = 0) for at most `limit`
    /// iterations, preconditioned by the factor when there is one, else by block Jacobi: the iterations
    /// used, and whether it stopped before `limit` (converged, or no further progress possible).
    fn pcg(&mut self, sys: &System, h: f64, diag_extra: DiagExtra, limit: u32) -> (u32, bool) {
        let (cloth, par) = (sys.cloth, sys.par);
        let bend = &cloth.bending;
        let bends = !bend.is_empty();
        let (b, r) = (&self.b, &mut self.r[..]);
        let mut delta_new = match &mut self.direct {
            Some(dir) => {
                dir.chol.solve(b, &mut self.c);
                dot(par, &mut self.partial, b, &self.c)
            }
            None => {
                let pc = &self.precond;
                chunk_sum(par, &mut self.partial, &mut self.c[..], |c, i0| {
                    let mut sum = 0.0;
                    for (k, ci) in c.iter_mut().enumerate() {
                        *ci = pc[i0 + k] * b[i0 + k];
                        sum += b[i0 + k].dot(*ci);
                    }
                    sum
                })
            }
        };
        r.copy_from_slice(b);
        self.dv.iter_mut().for_each(|e| *e = DVec3::ZERO);
        let delta0 = delta_new;
        let tol2 = self.settings.tolerance * self.settings.tolerance;
        let mut iterations = 0;
        while delta_new > tol2 * delta0 && delta0 > 0.0 {
            if iterations >= limit {
                return (iterations, false);
            }
            if bends {
                bend.product(&self.c, &mut self.bend_y, &mut self.bend_c, par);
            }
            apply(
                cloth,
                sys.sweep,
                &self.blocks,
                &self.jacobian,
                diag_extra,
                (&self.bend_c[..bends as usize * self.bend_c.len()], h * h),
                par,
                &self.c,
                &mut self.scratch,
                &mut self.q,
            );
            let (c, q) = (&self.c, &self.q);
            let cq = dot(par, &mut self.partial, c, q);
            if cq <= 0.0 || !cq.is_finite() {
                break;
            }
            let alpha = delta_new / cq;
            let (dv, r) = (&mut self.dv, &mut self.r);
            let delta_old = delta_new;
            delta_new = match &mut self.direct {
                Some(dir) => {
                    // dv += alpha c, r -= alpha q, then s = L^-T L^-1 r and r . s.
                    map_into(par, dv, |i, e| *e += alpha * c[i]);
                    map_into(par, r, |i, e| *e -= alpha * q[i]);
                    dir.chol.solve(r, &mut self.s);
                    dot(par, &mut self.partial, r, &self.s)
                }
                None => {
                    // dv += alpha c, r -= alpha q, s = P r, and r . s, in one pass.
                    let mut parts = std::mem::take(&mut self.partial);
                    let sum = fused_update(par, &mut parts, dv, r, &mut self.s, c, q, &self.precond, alpha);
                    self.partial = parts;
                    sum
                }
            };
            let beta = delta_new / delta_old;
            let s = &self.s;
            map_into(par, &mut self.c, |i, ci| *ci = s[i] + beta * *ci);
            iterations += 1;
        }
        (iterations, true)
    }
}

/// Multiply-adds of one block-Jacobi CG iteration, roughly: 30 per spring and per node, 6 per bending entry.
fn iteration_cost(cloth: &Cloth) -> f64 {
    30.0 * (cloth.springs.len() + cloth.nodes()) as f64 + 6.0 * cloth.bending.col.len() as f64
}

/// What air drag adds to node i's diagonal of the system matrix, h c_a,i (kg): one number for a cloth whose
/// nodes all have the same drag (computed once, as before there were several cloths), else per node.
#[derive(Clone, Copy, Debug)]
enum DiagExtra<'a> {
    Uniform(f64),
    PerNode(&'a [f64], f64),
}

impl<'a> DiagExtra<'a> {
    fn of(drag: &'a AirDrag, h: f64) -> Self {
        match drag {
            AirDrag::Uniform(c) => DiagExtra::Uniform(h * c),
            AirDrag::PerNode(c) => DiagExtra::PerNode(c, h),
        }
    }

    #[inline(always)]
    fn at(self, i: usize) -> f64 {
        match self {
            DiagExtra::Uniform(e) => e,
            DiagExtra::PerNode(c, h) => h * c[i],
        }
    }
}

/// `dv += alpha c`, `r -= alpha q`, `s = P r`, returning `r . s` summed per chunk in order.
#[allow(clippy::too_many_arguments)]
fn fused_update(
    par: Parallel,
    partial: &mut Vec<f64>,
    dv: &mut [DVec3],
    r: &mut [DVec3],
    s: &mut [DVec3],
    c: &[DVec3],
    q: &[DVec3],
    pc: &[DMat3],
    alpha: f64,
) -> f64 {
    let n = dv.len();
    partial.resize(n.div_ceil(CH), 0.0);
    type Chunk<'a> = (usize, (((&'a mut [DVec3], &'a mut [DVec3]), &'a mut [DVec3]), &'a mut f64));
    let chunk = |(ch, (((dv, r), s), p)): Chunk| {
        let i0 = ch * CH;
        // Four partial sums (node k into sums[k % 4]), added in order: no chain of dependent additions.
        let mut sums = [0.0f64; 4];
        for k in 0..dv.len() {
            let i = i0 + k;
            // Through locals: stored and read back, the vectors would wait on store forwarding.
            let rk = r[k] - alpha * q[i];
            let sk = pc[i] * rk;
            dv[k] += alpha * c[i];
            r[k] = rk;
            s[k] = sk;
            sums[k % 4] += rk.dot(sk);
        }
        *p = (sums[0] + sums[1]) + (sums[2] + sums[3]);
    };
    match par {
        Parallel::No => dv
            .chunks_mut(CH)
            .zip(r.chunks_mut(CH))
            .zip(s.chunks_mut(CH))
            .zip(partial.iter_mut())
            .enumerate()
            .for_each(chunk),
        Parallel::Yes => dv
            .par_chunks_mut(CH)
            .zip(r.par_chunks_mut(CH))
            .zip(s.par_chunks_mut(CH))
            .zip(partial.par_iter_mut())
            .enumerate()
            .for_each(chunk),
    }
    partial.iter().fold(0.0, |s, p| s + p)
}

/// q = S A p: the filtered system-matrix product, with the spring sweep (each spring once, summed per node
/// in spring order).
#[allow(clippy::too_many_arguments)]
fn apply(
    cloth: &Cloth,
    springs: &Sweep,
    blocks: &[Linearised],
    jacobian: &Jacobian,
    diag_extra: DiagExtra,
    (qb, h2): (&[DVec3], f64),
    par: Parallel,
    p: &[DVec3],
    scratch: &mut ForceScratch,
    q: &mut [DVec3],
) {
    let w = &cloth.inv_mass;
    let m = &cloth.mass;
    // The diagonal mass and drag, plus h^2 Q p when the cloth bends physically (qb = Q p, else empty).
    let own = |i: usize| {
        let a = (m[i] + diag_extra.at(i)) * p[i];
        if qb.is_empty() {
            a
        } else {
            a + h2 * qb[i]
        }
    };
    let list = match springs {
        Sweep::Lattice(lat) => {
            let filter = |q: &mut &mut [DVec3], k: usize, i: usize, acc: DVec3| {
                q[k] = if w[i] == 0.0 { DVec3::ZERO } else { acc }
            };
            return lat.product(jacobian, lattice::Matrix::System, p, own, par, &mut scratch.lattice, q, filter);
        }
        Sweep::List(list) => list,
    };
    sweep(
        list,
        par,
        &mut scratch.pending,
        q,
        |nodes, pending, y| {
            each_spring(list, nodes, pending, y, |s, a, b| {
                let d = p[a] - p[b];
                let bl = blocks[s];
                bl.alpha * d + bl.beta * bl.u.dot(d) * bl.u
            })
        },
        own,
        |q, k, i, acc| q[k] = if w[i] == 0.0 { DVec3::ZERO } else { acc },
    );
}
