//! Extended position-based dynamics (Macklin, Mueller & Chentanez 2016, "XPBD: Position-Based Simulation of
//! Compliant Constrained Dynamics"), the method of Houdini Vellum and modern game cloth.
//!
//! Every spring (structural, shear and bending alike) is a distance constraint C = |p_a - p_b| - l0 with
//! compliance alpha = 1/k (m/N) and damping beta = d (N s/m; the spring's own d_s when cloths of a scene
//! differ, [`crate::cloth::Cloth::spring_damping`]). Per step:
//!
//! ```text
//! v   <- v + h a_ext                      gravity, wind, air drag (no spring forces)
//! p   <- x + h v                          prediction
//! lambda_s <- 0
//! repeat `iterations` times, over the springs in order (Gauss-Seidel):
//!     alpha~ = alpha / h^2,  gamma = alpha~ beta~ / h  with beta~ = h^2 beta   (so gamma = d / (k h))
//!     dlambda = (-C - alpha~ lambda - gamma grad C . (p - x)) / ((1 + gamma)(w_a + w_b) + alpha~)
//!     p_a += w_a dlambda grad C,  p_b -= w_b dlambda grad C,  lambda += dlambda    grad C = u
//! v   <- (p - x) / h,  x <- p
//! ```
//!
//! Physical bending ([`crate::bending`]) is three more constraints per vertex, the vectors C_r = X_r - R Xr_r
//! (its fitted second derivatives) with compliance 1 / (B A_i), projected after the springs in each sweep
//! ([`crate::bending::Bending::project`]).
//!
//! Stability: unconditional, since constraints are projected rather than integrated as forces; with few
//! iterations stiff cloth behaves softer than its k. Springs with k = 0 are skipped. The Gauss-Seidel sweep is
//! sequential by nature, so this scheme runs on one thread whatever `--threads` says.

use super::{StepReport, System};
use crate::cloth::{Cloth, State};
use crate::forces::{node_forces, ForceScratch};
use glam::DVec3;

/// XPBD settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct XpbdSettings {
    /// Gauss-Seidel sweeps over all constraints per step (default `10`).
    pub iterations: u32,
}

impl Default for XpbdSettings {
    fn default() -> Self {
        XpbdSettings { iterations: 10 }
    }
}

/// XPBD with its prediction and multiplier buffers.
#[derive(Clone, Debug)]
pub struct Xpbd {
    settings: XpbdSettings,
    p: Vec<DVec3>,
    a: Vec<DVec3>,
    lambda: Vec<f64>,
    /// The bending constraints' multipliers, one vector per row.
    bend_lambda: Vec<DVec3>,
    /// Vertex normals of a curved rest shape's bending (scratch).
    bend_normals: Vec<DVec3>,
    scratch: ForceScratch,
}

impl Xpbd {
    /// Buffers for the cloth.
    pub fn new(cloth: &Cloth, settings: XpbdSettings) -> Self {
        Xpbd {
            settings,
            p: vec![DVec3::ZERO; cloth.nodes()],
            a: vec![DVec3::ZERO; cloth.nodes()],
            lambda: vec![0.0; cloth.springs.len()],
            bend_lambda: vec![DVec3::ZERO; cloth.bending.rows()],
            bend_normals: Vec::new(),
            scratch: ForceScratch::default(),
        }
    }

    /// One step.
    pub fn step(&mut self, sys: &System, st: &mut State, h: f64) -> StepReport {
        let cloth = sys.cloth;
        let w = &cloth.inv_mass;
        node_forces(cloth, &sys.forces, &st.x, &st.v, &mut self.scratch, &mut self.a, sys.par);
        #[allow(clippy::needless_range_loop)] // several arrays indexed alike
        for i in 0..st.x.len() {
            // Pinned nodes are predicted along their fixer's velocity; they are placed exactly after the step.
            let v = st.v[i] + h * w[i] * self.a[i];
            self.p[i] = st.x[i] + h * v;
        }
        self.lambda.iter_mut().for_each(|l| *l = 0.0);
        self.bend_lambda.iter_mut().for_each(|l| *l = DVec3::ZERO);
        let sp = &cloth.springs;
        let d = sys.forces.damping;
        for _ in 0..self.settings.iterations {
            for s in 0..sp.len() {
                let k = sp.stiffness[s];
                let (a, b) = (sp.a[s] as usize, sp.b[s] as usize);
                let wsum = w[a] + w[b];
                if k <= 0.0 || wsum == 0.0 {
                    continue;
                }
                let delta = self.p[a] - self.p[b];
                let l = delta.length();
                if l <= f64::MIN_POSITIVE {
                    continue;
                }
                let u = delta / l;
                let c = l - sp.rest[s];
                let alpha_t = 1.0 / (k * h * h);
                if alpha_t.is_infinite() {
                    // k h^2 underflowed (a subnormal k): infinite compliance, a constraint that does nothing,
                    // as k = 0.
                    continue;
                }
                let gamma = cloth.damping_of(s, d) / (k * h);
                let moved = u.dot((self.p[a] - st.x[a]) - (self.p[b] - st.x[b]));
                let dl = (-c - alpha_t * self.lambda[s] - gamma * moved) / ((1.0 + gamma) * wsum + alpha_t);
                self.p[a] += w[a] * dl * u;
                self.p[b] -= w[b] * dl * u;
                self.lambda[s] += dl;
            }
            if !cloth.bending.is_empty() {
                cloth.bending.project(&mut self.p, w, h, &mut self.bend_lambda, &mut self.bend_normals);
            }
        }
        #[allow(clippy::needless_range_loop)] // several arrays indexed alike
        for i in 0..st.x.len() {
            if w[i] != 0.0 {
                st.v[i] = (self.p[i] - st.x[i]) / h;
                st.x[i] = self.p[i];
            }
        }
        StepReport { iterations: Some(self.settings.iterations) }
    }
}
