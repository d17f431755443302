//! Classic fourth-order Runge-Kutta, the accuracy reference for small steps.
//!
//! ```text
//! k1 = (v_n,            a(x_n, v_n))
//! k2 = (v_n + h/2 k1v,  a(x_n + h/2 k1x, v_n + h/2 k1v))
//! k3 = (v_n + h/2 k2v,  a(x_n + h/2 k2x, v_n + h/2 k2v))
//! k4 = (v_n + h k3v,    a(x_n + h k3x,   v_n + h k3v))
//! (x, v)_{n+1} = (x, v)_n + h/6 (k1 + 2 k2 + 2 k3 + k4)
//! ```
//!
//! Four force evaluations per step; each stage's sums and the next stage's state are formed inside the
//! force sweep, a block of nodes at a time, into second buffers (the sweep reads the stage it evaluates).
//! Stability: h < 2 sqrt(2) / w_max on an undamped spring, with a slight
//! energy loss (order h^6 per period) below it.

use super::{StepReport, System};
use crate::cloth::State;
use crate::forces::{forces_by_block, ForceScratch};
use glam::DVec3;

/// RK4 with its stage buffers.
#[derive(Clone, Debug)]
pub struct Rk4 {
    xs: Vec<DVec3>,
    vs: Vec<DVec3>,
    next_x: Vec<DVec3>,
    next_v: Vec<DVec3>,
    sum_x: Vec<DVec3>,
    sum_v: Vec<DVec3>,
    pub(super) scratch: ForceScratch,
}

impl Rk4 {
    /// Buffers for `n` nodes.
    pub fn new(n: usize) -> Self {
        let z = vec![DVec3::ZERO; n];
        Rk4 {
            xs: z.clone(),
            vs: z.clone(),
            next_x: z.clone(),
            next_v: z.clone(),
            sum_x: z.clone(),
            sum_v: z,
            scratch: ForceScratch::default(),
        }
    }

    /// One step.
    pub fn step(&mut self, sys: &System, s: &mut State, h: f64) -> StepReport {
        let n = s.x.len();
        let w = &sys.cloth.inv_mass;
        for buf in [&mut self.xs, &mut self.vs, &mut self.next_x, &mut self.next_v, &mut self.sum_x, &mut self.sum_v] {
            buf.resize(n, DVec3::ZERO);
        }
        // Stage 1 at the start.
        self.xs.copy_from_slice(&s.x);
        self.vs.copy_from_slice(&s.v);
        let Rk4 { xs, vs, next_x, next_v, sum_x, sum_v, scratch } = self;
        for (stage, (weight, next)) in [(1.0, 0.5), (2.0, 0.5), (2.0, 1.0), (1.0, 0.0)].into_iter().enumerate() {
            let (x0, v0, xk, vk) = (&s.x, &s.v, &xs[..], &vs[..]);
            let out = ((&mut sum_x[..], &mut sum_v[..]), (&mut next_x[..], &mut next_v[..]));
            forces_by_block(
                sys.cloth,
                sys.sweep,
                &sys.forces,
                xk,
                vk,
                scratch,
                sys.par,
                out,
                #[inline(always)]
                |((sx, sv), (nx, nv)), k0, i0, [fx, fy, fz]| {
                    for t in 0..fx.len() {
                        let (k, i) = (k0 + t, i0 + t);
                        // k = (v, a) of this stage (a = f / m, zero for pinned nodes); accumulate, then form
                        // the next stage's state from the start.
                        let (kx, kv) = (vk[i], DVec3::new(fx[t], fy[t], fz[t]) * w[i]);
                        if stage == 0 {
                            (sx[k], sv[k]) = (kx, kv);
                        } else {
                            sx[k] += weight * kx;
                            sv[k] += weight * kv;
                        }
                        if next > 0.0 {
                            nx[k] = x0[i] + next * h * kx;
                            nv[k] = v0[i] + next * h * kv;
                        }
                    }
                },
            );
            std::mem::swap(xs, next_x);
            std::mem::swap(vs, next_v);
        }
        let (sum_x, sum_v) = (&self.sum_x, &self.sum_v);
        for i in 0..n {
            if w[i] != 0.0 {
                s.x[i] += h / 6.0 * sum_x[i];
                s.v[i] += h / 6.0 * sum_v[i];
            }
        }
        StepReport::default()
    }
}
