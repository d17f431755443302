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
//! Four force evaluations per step. Stability: h < 2 sqrt(2) / w_max on an undamped spring, with a slight
//! energy loss (order h^6 per period) below it.

use super::{StepReport, System};
use crate::cloth::State;
use crate::forces::ForceScratch;
use glam::DVec3;

/// RK4 with its stage buffers.
#[derive(Clone, Debug)]
pub struct Rk4 {
    xs: Vec<DVec3>,
    vs: Vec<DVec3>,
    a: Vec<DVec3>,
    sum_x: Vec<DVec3>,
    sum_v: Vec<DVec3>,
    scratch: ForceScratch,
}

impl Rk4 {
    /// Buffers for `n` nodes.
    pub fn new(n: usize) -> Self {
        let z = vec![DVec3::ZERO; n];
        Rk4 { xs: z.clone(), vs: z.clone(), a: z.clone(), sum_x: z.clone(), sum_v: z, scratch: ForceScratch::default() }
    }

    /// One step.
    pub fn step(&mut self, sys: &System, s: &mut State, h: f64) -> StepReport {
        let n = s.x.len();
        let w = &sys.cloth.inv_mass;
        // Stage 1 at the start.
        self.xs.copy_from_slice(&s.x);
        self.vs.copy_from_slice(&s.v);
        for (stage, (weight, next)) in [(1.0, 0.5), (2.0, 0.5), (2.0, 1.0), (1.0, 0.0)].into_iter().enumerate() {
            sys.accelerations(&self.xs, &self.vs, &mut self.scratch, &mut self.a);
            for i in 0..n {
                // k = (vs, a); accumulate, then form the next stage's state from the start.
                let (kx, kv) = (self.vs[i], self.a[i]);
                if stage == 0 {
                    self.sum_x[i] = kx;
                    self.sum_v[i] = kv;
                } else {
                    self.sum_x[i] += weight * kx;
                    self.sum_v[i] += weight * kv;
                }
                if next > 0.0 {
                    self.xs[i] = s.x[i] + next * h * kx;
                    self.vs[i] = s.v[i] + next * h * kv;
                }
            }
        }
        for i in 0..n {
            if w[i] != 0.0 {
                s.x[i] += h / 6.0 * self.sum_x[i];
                s.v[i] += h / 6.0 * self.sum_v[i];
            }
        }
        StepReport::default()
    }
}
