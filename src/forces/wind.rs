//! Wind on a triangle: the air's velocity relative to the triangle, along its normal, times its area.
//!
//! ```text
//! F_t = c_w A ((v_w - v_mean) . n) n,  a third to each node
//! A triangle area (m^2), n unit normal, v_mean the mean of its nodes' velocities (m/s),
//! v_w the air velocity (m/s), c_w the friction coefficient (kg/(m^2 s)); F in N
//! ```
//!
//! A zero-area triangle catches no wind. How the wind changes over time is [`crate::keyframes::wind`].

pub use crate::keyframes::wind::WindNow;
use glam::DVec3;

/// Wind force on one triangle (each node gets a third); zero for a zero-area triangle.
#[inline(always)]
pub fn wind_force(p: [DVec3; 3], v: [DVec3; 3], wind: &WindNow) -> DVec3 {
    if !wind.blows() {
        return DVec3::ZERO;
    }
    let cross = (p[1] - p[0]).cross(p[2] - p[0]);
    let twice_area = cross.length();
    if twice_area <= f64::MIN_POSITIVE {
        return DVec3::ZERO;
    }
    let n = cross / twice_area;
    let v_mean = (v[0] + v[1] + v[2]) / 3.0;
    wind.friction * (0.5 * twice_area) * (wind.velocity - v_mean).dot(n) * n
}
