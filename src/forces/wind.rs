//! Wind on a triangle: the air's velocity relative to the triangle, along its normal, times its area.
//!
//! ```text
//! F_t = c_w A ((v_w - v_mean) . n) n,  a third to each node
//! A triangle area (m^2), n unit normal, v_mean the mean of its nodes' velocities (m/s),
//! v_w the air velocity (m/s), c_w the friction coefficient (kg/(m^2 s)); F in N
//! ```
//!
//! Its power on the triangle's free nodes i, split into the air's push P_t = c_w A (v_w . n) n and the
//! resistance R_t = -c_w A (v_mean . n) n:
//!
//! ```text
//! sum over free i of F_t . v_i / 3 = P_t . v_f + R_t . v_f,   v_f = (sum over free i of v_i) / 3
//! injected  P_t . v_f                 dissipated  -R_t . v_f (>= 0 when all three are free; a triangle
//!                                     dragged by a pinned node books it as injected: the fixer's work)
//! ```
//!
//! A zero-area triangle catches no wind. How the wind changes over time is [`crate::keyframes::wind`].

use super::power::Power;
pub use crate::keyframes::wind::WindNow;
use glam::DVec3;

/// Wind force on one triangle (each node gets a third); zero for a zero-area triangle.
#[inline(always)]
pub fn wind_force(p: [DVec3; 3], v: [DVec3; 3], wind: &WindNow) -> DVec3 {
    if !wind.blows() {
        return DVec3::ZERO;
    }
    facing(p, v).map_or(DVec3::ZERO, |f| f.force(wind))
}

/// The wind's power on a triangle's free nodes (`free[k]`: node k is not pinned), W (the module docs).
#[inline(always)]
pub fn wind_power(p: [DVec3; 3], v: [DVec3; 3], free: [bool; 3], wind: &WindNow) -> Power {
    if !wind.blows() {
        return Power::ZERO;
    }
    facing(p, v).map_or(Power::ZERO, |f| f.power(v, free, wind))
}

/// [`wind_force`] and [`wind_power`] from one computation of the triangle's normal and area (the same bits
/// as each).
#[inline(always)]
pub fn wind_force_and_power(p: [DVec3; 3], v: [DVec3; 3], free: [bool; 3], wind: &WindNow) -> (DVec3, Power) {
    if !wind.blows() {
        return (DVec3::ZERO, Power::ZERO);
    }
    facing(p, v).map_or((DVec3::ZERO, Power::ZERO), |f| (f.force(wind), f.power(v, free, wind)))
}

/// What the air sees of a triangle: its unit normal, twice its area (m^2) and its mean velocity (m/s).
struct Facing {
    n: DVec3,
    twice_area: f64,
    v_mean: DVec3,
}

/// The triangle's [`Facing`]; `None` for a zero-area triangle.
#[inline(always)]
fn facing(p: [DVec3; 3], v: [DVec3; 3]) -> Option<Facing> {
    let cross = (p[1] - p[0]).cross(p[2] - p[0]);
    let twice_area = cross.length();
    if twice_area <= f64::MIN_POSITIVE {
        return None;
    }
    Some(Facing { n: cross / twice_area, twice_area, v_mean: (v[0] + v[1] + v[2]) / 3.0 })
}

impl Facing {
    #[inline(always)]
    fn force(&self, wind: &WindNow) -> DVec3 {
        wind.friction * (0.5 * self.twice_area) * (wind.velocity - self.v_mean).dot(self.n) * self.n
    }

    #[inline(always)]
    fn power(&self, v: [DVec3; 3], free: [bool; 3], wind: &WindNow) -> Power {
        let ca = wind.friction * 0.5 * self.twice_area;
        let v_free = (0..3).filter(|&k| free[k]).fold(DVec3::ZERO, |f, k| f + v[k]) / 3.0;
        let along = self.n.dot(v_free);
        let pushed = ca * wind.velocity.dot(self.n) * along;
        let resisted = -ca * self.v_mean.dot(self.n) * along;
        // Non-positive unless a pinned node drags the triangle: then it is the fixer's work.
        if resisted <= 0.0 {
            Power { dissipated: -resisted, injected: pushed }
        } else {
            Power { dissipated: 0.0, injected: pushed + resisted }
        }
    }
}
