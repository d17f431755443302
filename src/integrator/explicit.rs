//! Forward (explicit) Euler: both updates from the old state.
//!
//! ```text
//! x_{n+1} = x_n + h v_n
//! v_{n+1} = v_n + h a(x_n, v_n)
//! ```
//!
//! Stability: none without damping. On an undamped spring of angular frequency w each step multiplies the
//! energy by 1 + h^2 w^2, so it gains energy at any step; damping d on mass m keeps it stable only while
//! h < (d/m) / w^2.

use super::{StepReport, System};
use crate::cloth::State;
use crate::forces::ForceScratch;
use glam::DVec3;

/// Forward Euler with its acceleration buffer.
#[derive(Clone, Debug)]
pub struct Explicit {
    a: Vec<DVec3>,
    scratch: ForceScratch,
}

impl Explicit {
    /// Buffers for `n` nodes.
    pub fn new(n: usize) -> Self {
        Explicit { a: vec![DVec3::ZERO; n], scratch: ForceScratch::default() }
    }

    /// One step.
    pub fn step(&mut self, sys: &System, s: &mut State, h: f64) -> StepReport {
        sys.accelerations(&s.x, &s.v, &mut self.scratch, &mut self.a);
        let w = &sys.cloth.inv_mass;
        for i in 0..s.x.len() {
            if w[i] != 0.0 {
                s.x[i] += h * s.v[i];
                s.v[i] += h * self.a[i];
            }
        }
        StepReport::default()
    }
}
