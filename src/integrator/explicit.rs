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
use crate::forces::{forces_by_block, ForceScratch};
use glam::DVec3;

/// Forward Euler with the state it writes the next step into.
#[derive(Clone, Debug)]
pub struct Explicit {
    x: Vec<DVec3>,
    v: Vec<DVec3>,
    pub(super) scratch: ForceScratch,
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
        forces_by_block(
            sys.cloth,
            sys.sweep,
            &sys.forces,
            x,
            v,
            &mut self.scratch,
            sys.par,
            out,
            #[inline(always)]
            |(xs, vs), k0, i0, [fx, fy, fz]| {
                let m = fx.len();
                let (xs, vs, x, v, w) = (&mut xs[k0..k0 + m], &mut vs[k0..k0 + m], &x[i0..], &v[i0..], &w[i0..]);
                let (x, v, w, fy, fz) = (&x[..m], &v[..m], &w[..m], &fy[..m], &fz[..m]);
                for t in 0..m {
                    // Pinned nodes (w = 0) keep their state; the others take the update.
                    let (x1, v1) = (x[t] + h * v[t], v[t] + h * (DVec3::new(fx[t], fy[t], fz[t]) * w[t]));
                    (xs[t], vs[t]) = if w[t] != 0.0 { (x1, v1) } else { (x[t], v[t]) };
                }
            },
        );
        std::mem::swap(&mut s.x, &mut self.x);
        std::mem::swap(&mut s.v, &mut self.v);
        StepReport::default()
    }
}
