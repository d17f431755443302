//! The spring force: Hooke's law along the spring with damping of the relative velocity along it.
//!
//! ```text
//! F_a = -( k (l - l0) + d ((v_a - v_b) . u) ) u,   F_b = -F_a,   u = (x_a - x_b) / l,  l = |x_a - x_b|
//! k stiffness (N/m), l0 rest length (m), d damping (N s/m); F in N
//! ```
//!
//! A zero-length spring exerts no force (its direction is undefined), so degenerate geometry never gives
//! NaN. The sweeps run this law through [`crate::springs::kernel`], which has its bits lane by lane.

use glam::DVec3;

/// Force on node a of spring s (node b gets the opposite), N; zero for a zero-length spring.
///
/// Computed as `F_a = c (x_a - x_b)` with `c = -(k (l - l0) + d (v_a - v_b) . (x_a - x_b) / l) / l`, where
/// `1 / l = l / l^2` so that the square root and the division do not wait for each other.
#[inline(always)]
pub fn spring_force(xa: DVec3, xb: DVec3, va: DVec3, vb: DVec3, k: f64, l0: f64, d: f64) -> DVec3 {
    let delta = xa - xb;
    let l2 = delta.dot(delta);
    // Zero when l^2 is below the smallest normal f64 (l < 1.5e-154 m): 1 / l^2 would be infinite there.
    if l2 <= f64::MIN_POSITIVE {
        return DVec3::ZERO;
    }
    let l = l2.sqrt();
    let inv = l * (1.0 / l2);
    let c = -(k * (l - l0) + d * ((va - vb).dot(delta) * inv)) * inv;
    c * delta
}
