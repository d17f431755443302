//! Symplectic (semi-implicit) Euler: the velocity first, then the position with the new velocity.
//!
//! ```text
//! v_{n+1} = v_n + h a(x_n, v_n)
//! x_{n+1} = x_n + h v_{n+1}
//! ```
//!
//! Stability: h < 2 / w_max, with w_max the largest angular frequency of the springs (estimated by
//! Gershgorin: w_max^2 <= max_i sum_j k_ij / m_i). Below it the energy of an undamped system stays bounded.

use super::{StepReport, System};
use crate::cloth::State;
use crate::forces::ForceScratch;
use glam::DVec3;

/// Symplectic Euler with its acceleration buffer.
#[derive(Clone, Debug)]
pub struct Symplectic {
    a: Vec<DVec3>,
    scratch: ForceScratch,
}

impl Symplectic {
    /// Buffers for `n` nodes.
    pub fn new(n: usize) -> Self {
        Symplectic { a: vec![DVec3::ZERO; n], scratch: ForceScratch::default() }
    }

    /// One step.
    pub fn step(&mut self, sys: &System, s: &mut State, h: f64) -> StepReport {
        sys.accelerations(&s.x, &s.v, &mut self.scratch, &mut self.a);
        let w = &sys.cloth.inv_mass;
        for i in 0..s.x.len() {
            if w[i] != 0.0 {
                s.v[i] += h * self.a[i];
                s.x[i] += h * s.v[i];
            }
        }
        StepReport::default()
    }
}
