//! Gravity: every node's weight.
//!
//! ```text
//! F_i = m_i g        m_i mass (kg), g gravitational acceleration (m/s^2); F in N
//! ```
//!
//! It is where a node's force starts, before its springs are added (the seed's order).

use glam::DVec3;

/// The weight of a node of mass `m` (kg) under gravity `g` (m/s^2), N.
#[inline(always)]
pub fn gravity(m: f64, g: DVec3) -> DVec3 {
    m * g
}
