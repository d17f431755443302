//! Position (Stormer) Verlet, the scheme of game cloth (NvCloth, bevy_silk), with the velocity estimated from
//! positions.
//!
//! The positions follow Stormer's recurrence, second order and exact for constant acceleration:
//!
//! ```text
//! x_{n+1} = 2 x_n - x_{n-1} + h^2 a_n,       a_n = a(x_n, v_n)
//! ```
//!
//! kept as the half-step velocity u = (x_{n+1} - x_n) / h so that colliders and fixers may change the
//! velocity between steps. The velocity used for damping, wind and energy is estimated from positions:
//!
//! ```text
//! u_{n-1/2} = v_n - (h/2) a_{n-1}            (a_{-1} = a_0: Taylor start x_1 = x_0 + h v_0 + h^2/2 a_0)
//! u_{n+1/2} = u_{n-1/2} + h a_n
//! x_{n+1}   = x_n + h u_{n+1/2}
//! v_{n+1}   = u_{n+1/2} + (h/2) a_n
//! ```
//!
//! Stability: h < 2 / w_max, like symplectic Euler; energy stays bounded without damping.

use super::{StepReport, System};
use crate::cloth::State;
use crate::forces::ForceScratch;
use glam::DVec3;

/// Stormer-Verlet with the previous step's accelerations.
#[derive(Clone, Debug)]
pub struct Verlet {
    a: Vec<DVec3>,
    a_prev: Vec<DVec3>,
    started: bool,
    scratch: ForceScratch,
}

impl Verlet {
    /// Buffers for `n` nodes.
    pub fn new(n: usize) -> Self {
        Verlet { a: vec![DVec3::ZERO; n], a_prev: vec![DVec3::ZERO; n], started: false, scratch: ForceScratch::default() }
    }

    /// One step.
    pub fn step(&mut self, sys: &System, s: &mut State, h: f64) -> StepReport {
        sys.accelerations(&s.x, &s.v, &mut self.scratch, &mut self.a);
        if !self.started {
            self.a_prev.copy_from_slice(&self.a);
            self.started = true;
        }
        let w = &sys.cloth.inv_mass;
        for i in 0..s.x.len() {
            if w[i] != 0.0 {
                let u = s.v[i] - 0.5 * h * self.a_prev[i] + h * self.a[i];
                s.x[i] += h * u;
                s.v[i] = u + 0.5 * h * self.a[i];
            }
        }
        std::mem::swap(&mut self.a, &mut self.a_prev);
        StepReport::default()
    }
}
