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
use crate::forces::{forces_by_block, ForceScratch};
use glam::DVec3;

/// Symplectic Euler with the state it writes the next step into.
#[derive(Clone, Debug)]
pub struct Symplectic {
    x: Vec<DVec3>,
    v: Vec<DVec3>,
    pub(super) scratch: ForceScratch,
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
                    let v1 = v[t] + h * (DVec3::new(fx[t], fy[t], fz[t]) * w[t]);
                    (xs[t], vs[t]) = if w[t] != 0.0 { (x[t] + h * v1, v1) } else { (x[t], v[t]) };
                }
            },
        );
        std::mem::swap(&mut s.x, &mut self.x);
        std::mem::swap(&mut s.v, &mut self.v);
        StepReport::default()
    }
}
