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
//!
//! The update is done inside the force sweep ([`crate::forces::forces_with`]) into a second buffer, which then
//! becomes the state.

use super::{StepReport, System};
use crate::cloth::State;
use crate::forces::{forces_with, ForceScratch};
use glam::DVec3;

/// Forward Euler with the state it writes the next step into.
#[derive(Clone, Debug)]
pub struct Explicit {
    x: Vec<DVec3>,
    v: Vec<DVec3>,
    scratch: ForceScratch,
}

impl Explicit {
    /// Buffers for `n` nodes.
    pub fn new(n: usize) -> Self {
        Explicit { x: vec![DVec3::ZERO; n], v: vec![DVec3::ZERO; n], scratch: ForceScratch::default() }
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
                    xs[k] = x[i] + h * v[i];
                    vs[k] = v[i] + h * (f * w[i]);
                } else {
                    xs[k] = x[i];
                    vs[k] = v[i];
                }
            },
        );
        std::mem::swap(&mut s.x, &mut self.x);
        std::mem::swap(&mut s.v, &mut self.v);
        StepReport::default()
    }
}
