//! Air drag: a node's velocity relative to the air, resisted linearly.
//!
//! ```text
//! F_i = -c_a (v_i - v_w)     c_a drag coefficient (N s/m), v_w the air velocity (m/s, 0 without wind); F in N
//! F_i . v_i = -c_a |v_i|^2 + c_a v_w . v_i      still air's resistance (dissipated), the moving air's push
//! ```

use super::power::Power;
use crate::cloth::AirDrag;
use crate::parallel::sum_chunked;
use glam::DVec3;

/// The drag on a node moving at `v` through air moving at `air` (m/s), with coefficient `c` (N s/m), added
/// to `f` (N). Nothing is added when `c` is 0, so `f` keeps its bits.
#[inline(always)]
pub fn add_drag(f: DVec3, c: f64, v: DVec3, air: DVec3) -> DVec3 {
    if c != 0.0 {
        f - c * (v - air)
    } else {
        f
    }
}

/// Air drag's power on the free nodes (`inv_mass` not 0) moving at `v` through air moving at `air`, W:
/// dissipated c_a |v|^2, injected c_a v_w . v (the module docs). Summed in fixed chunks.
pub fn drag_power(c: &AirDrag, inv_mass: &[f64], v: &[DVec3], air: DVec3) -> Power {
    match c {
        AirDrag::Uniform(c) if *c != 0.0 => {
            let s = sums(inv_mass, v, air, |_| 1.0);
            Power { dissipated: c * s.dissipated, injected: c * s.injected }
        }
        AirDrag::Uniform(_) => Power::ZERO,
        // Each node's own coefficient (several cloths that differ): c_a,k inside the sums.
        AirDrag::PerNode(c) => sums(inv_mass, v, air, |k| c[k]),
    }
}

/// (sum of c_k |v_k|^2, sum of c_k v_w . v_k) over the free nodes.
#[inline(always)]
fn sums(w: &[f64], v: &[DVec3], air: DVec3, c: impl Fn(usize) -> f64 + Sync) -> Power {
    sum_chunked(v.len(), Power::ZERO, |r| {
        r.fold(Power::ZERO, |acc, k| {
            if w[k] != 0.0 {
                acc + Power { dissipated: c(k) * v[k].length_squared(), injected: c(k) * air.dot(v[k]) }
            } else {
                acc
            }
        })
    })
}
