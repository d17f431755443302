//! Air drag: a node's velocity relative to the air, resisted linearly.
//!
//! ```text
//! F_i = -c_a (v_i - v_w)     c_a drag coefficient (N s/m), v_w the air velocity (m/s, 0 without wind); F in N
//! ```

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
