//! Symplectic (semi-implicit) Euler: the velocity first, then the position with the new velocity.
//!
//! ```text
//! v_{n+1} = v_n + h a(x_n, v_n)
//! x_{n+1} = x_n + h v_{n+1}
//! ```
//!
//! Stability: h < 2 / w_max, with w_max the largest angular frequency of the springs (estimated by
//! Gershgorin: w_max^2 <= max_i 2 sum_j k_ij / m_i). Below it the energy of an undamped system stays bounded.
//!
//! The update is done inside the force sweep ([`crate::forces::forces_with`]): once node i's force is
//! gathered, its new velocity and position are written to a second buffer, which then becomes the state
//! (double buffering: every force reads the old x and v). One pass over the nodes per step.

use super::{StepReport, System};
use crate::cloth::State;
use crate::forces::{forces_with, ForceScratch};
use glam::DVec3;

/// Symplectic Euler with the state it writes the next step into.
#[derive(Clone, Debug)]
pub struct Symplectic {
    x: Vec<DVec3>,
    v: Vec<DVec3>,
    scratch: ForceScratch,
}

impl Symplectic {
    /// Buffers for `n` nodes.
    pub fn new(n: usize) -> Self {
        Symplectic { x: vec![DVec3::ZERO; n], v: vec![DVec3::ZERO; n], scratch: ForceScratch::default() }
    }

    /// One step.
    pub fn step(&mut self, sys: &System, s: &mut State, h: f64) -> StepReport {
        let n = s.x.len();
        self.x.resize(n, DVec3::ZERO);
        self.v.resize(n, DVec3::ZERO);
        let w = &sys.cloth.inv_mass;
        let (x, v) = (&s.x, &s.v);
        let out = (&mut self.x[..], &mut self.v[..]);
        forces_with(
            sys.cloth,
            &sys.forces,
            x,
            v,
            &mut self.scratch,
            sys.par,
            out,
            #[inline(always)]
            |(xs, vs), k, i, f| {
                if w[i] != 0.0 {
                    let v1 = v[i] + h * (f * w[i]);
                    vs[k] = v1;
                    xs[k] = x[i] + h * v1;
                } else {
                    vs[k] = v[i];
                    xs[k] = x[i];
                }
            },
        );
        std::mem::swap(&mut s.x, &mut self.x);
        std::mem::swap(&mut s.v, &mut self.v);
        StepReport::default()
    }
}
