//! The stability estimate: how large a step each explicit scheme can take on a cloth, found before running.
//!
//! ```text
//! w_max^2 <= max over free nodes i of (2 sum_j k_ij + q_i) / m_i   (Gershgorin: rad^2/s^2, k N/m, m kg;
//!                                                          q_i the row sum of |Q| of physical bending,
//!                                                          crate::bending, N/m)
//! rate    <= max over free nodes i of (2 n_i d + c_a,i) / m_i (1/s; n_i springs at i, d damping N s/m,
//!                                                              c_a,i node i's air drag N s/m)
//! rate    <= max over free nodes i of (2 sum_s d_s + c_a,i) / m_i  (each spring s at i its own d_s, when
//!                                                                   the cloths of a scene damp differently)
//! ```
//!
//! Each scheme turns the two bounds into a step limit ([`IntegratorKind::step_limit`]); `drape check` prints
//! them and a run warns once when its step is above its scheme's.

use crate::cloth::Cloth;
use crate::integrator::IntegratorKind;

/// What the stability estimate found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stability {
    /// Gershgorin bound on the largest angular frequency, rad/s: w^2 <= max_i 2 sum_j k_ij / m_i.
    pub omega_max: f64,
    /// Bound on the damping rate, 1/s: max_i 2 sum_j d / m_i.
    pub damping_rate: f64,
}

impl Stability {
    /// The largest stable step for a scheme, s (`None`: unconditionally stable; `Some(0)`: never stable).
    pub fn limit(&self, kind: IntegratorKind) -> Option<f64> {
        if self.omega_max == 0.0 {
            return None;
        }
        kind.step_limit(self.omega_max, self.damping_rate)
    }
}

impl Stability {
    /// The bounds for `cloth` with spring damping `damping` (N s/m; or each spring's own,
    /// [`Cloth::spring_damping`]) and the cloth's own air drag per node ([`Cloth::air_drag`], N s/m).
    pub fn estimate(cloth: &Cloth, damping: f64) -> Stability {
        let s = &cloth.springs;
        let mut k_sum = vec![0.0f64; cloth.nodes()];
        let mut springs_at = vec![0u32; cloth.nodes()];
        // Each node's sum of its springs' own damping (N s/m), only when springs have their own.
        let mut d_sum = vec![0.0f64; if cloth.spring_damping.is_some() { cloth.nodes() } else { 0 }];
        for i in 0..s.len() {
            for n in [s.a[i], s.b[i]] {
                k_sum[n as usize] += s.stiffness[i];
                springs_at[n as usize] += 1;
                if let Some(per) = &cloth.spring_damping {
                    d_sum[n as usize] += per[i];
                }
            }
        }
        if !cloth.bending.is_empty() {
            for (k, q) in k_sum.iter_mut().zip(cloth.bending.row_sums()) {
                *k += 0.5 * q;
            }
        }
        let mut omega2 = 0.0f64;
        let mut rate = 0.0f64;
        for i in 0..cloth.nodes() {
            if cloth.is_pinned(i) {
                continue;
            }
            let m = cloth.mass[i];
            omega2 = omega2.max(2.0 * k_sum[i] / m);
            let springs_d = match cloth.spring_damping {
                Some(_) => 2.0 * d_sum[i],
                None => 2.0 * springs_at[i] as f64 * damping,
            };
            rate = rate.max((springs_d + cloth.air_drag.at(i)) / m);
        }
        Stability { omega_max: omega2.sqrt(), damping_rate: rate }
    }
}
