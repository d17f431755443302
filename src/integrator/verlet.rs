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

//!
//! The update is done inside the force sweep ([`crate::forces::forces_with`]) into a second buffer, which then
//! becomes the state.

use super::{StepReport, System};
use crate::cloth::State;
use crate::forces::{forces_by_block, ForceScratch};
use glam::DVec3;

/// Stormer-Verlet with the previous step's accelerations and the state it writes the next step into.
#[derive(Clone, Debug)]
pub struct Verlet {
    a: Vec<DVec3>,
    a_prev: Vec<DVec3>,
    x: Vec<DVec3>,
    v: Vec<DVec3>,
    started: bool,
    pub(super) scratch: ForceScratch,
}

impl Verlet {
    /// Buffers for `n` nodes.
    pub fn new(n: usize) -> Self {
        let z = vec![DVec3::ZERO; n];
        Verlet { a: z.clone(), a_prev: z.clone(), x: z.clone(), v: z, started: false, scratch: ForceScratch::default() }
    }

    /// One step.
    pub fn step(&mut self, sys: &System, s: &mut State, h: f64) -> StepReport {
        let n = s.x.len();
        for buf in [&mut self.a, &mut self.a_prev, &mut self.x, &mut self.v] {
            buf.resize(n, DVec3::ZERO);
        }
        let w = &sys.cloth.inv_mass;
        let (x, v) = (&s.x, &s.v);
        // The first step starts from a_{-1} = a_0: each node's previous acceleration is its current one.
        let (started, a_prev) = (self.started, &self.a_prev);
        let out = ((&mut self.x[..], &mut self.v[..]), &mut self.a[..]);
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
            |((xs, vs), a), k0, i0, [fx, fy, fz]| {
                let m = fx.len();
                let (xs, vs, a) = (&mut xs[k0..k0 + m], &mut vs[k0..k0 + m], &mut a[k0..k0 + m]);
                let (x, v, w, a_prev) = (&x[i0..i0 + m], &v[i0..i0 + m], &w[i0..i0 + m], &a_prev[i0..i0 + m]);
                let (fy, fz) = (&fy[..m], &fz[..m]);
                for t in 0..m {
                    let ai = DVec3::new(fx[t], fy[t], fz[t]) * w[t];
                    a[t] = ai;
                    // Pinned nodes (w = 0) keep their state; the others take the update.
                    let prev = if started { a_prev[t] } else { ai };
                    let u = v[t] - 0.5 * h * prev + h * ai;
                    (xs[t], vs[t]) = if w[t] != 0.0 { (x[t] + h * u, u + 0.5 * h * ai) } else { (x[t], v[t]) };
                }
            },
        );
        self.started = true;
        std::mem::swap(&mut s.x, &mut self.x);
        std::mem::swap(&mut s.v, &mut self.v);
        std::mem::swap(&mut self.a, &mut self.a_prev);
        StepReport::default()
    }
}
