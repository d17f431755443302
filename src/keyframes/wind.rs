//! Wind as data: a velocity, a friction coefficient and an on/off switch, each of which keyframes may change.
//!
//! Wind keys are events, not ramps: from a key's `time` (s) on, the fields it gives take its values and the
//! others keep theirs. That is what the seed did by hand at run time (toggle the wind, re-aim it), here on a
//! schedule. The force law itself is in [`crate::forces::wind::wind_force`].

use glam::DVec3;

/// Wind as it blows at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WindNow {
    /// Air velocity, m/s.
    pub velocity: DVec3,
    /// Friction coefficient c_w, kg/(m^2 s).
    pub friction: f64,
    /// Whether it blows.
    pub enabled: bool,
}

impl WindNow {
    /// The air velocity seen by the cloth: zero when the wind is off.
    pub fn air_velocity(&self) -> DVec3 {
        if self.enabled {
            self.velocity
        } else {
            DVec3::ZERO
        }
    }

    /// True when the wind exerts a force on the cloth.
    pub fn blows(&self) -> bool {
        self.enabled && self.friction != 0.0
    }
}

/// One change to the wind.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WindKey {
    /// When it happens, s.
    pub time: f64,
    /// New air velocity, m/s.
    pub velocity: Option<DVec3>,
    /// New friction coefficient.
    pub friction: Option<f64>,
    /// Switch on or off.
    pub enabled: Option<bool>,
}

/// The wind over time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Wind {
    /// The wind at t = 0.
    pub initial: WindNow,
    /// Changes, in time order.
    pub keys: Vec<WindKey>,
}

impl Wind {
    /// The wind blowing at time `t` (keys at exactly `t` have taken effect).
    pub fn at(&self, t: f64) -> WindNow {
        let mut w = self.initial;
        for k in self.keys.iter().take_while(|k| k.time <= t) {
            w.velocity = k.velocity.unwrap_or(w.velocity);
            w.friction = k.friction.unwrap_or(w.friction);
            w.enabled = k.enabled.unwrap_or(w.enabled);
        }
        w
    }

    /// A sentence for the event log for each key: what changed.
    pub fn describe(&self) -> Vec<(f64, String)> {
        let mut out = Vec::new();
        let mut before = self.initial;
        for k in &self.keys {
            let after = self.at(k.time);
            let mut parts = Vec::new();
            if after.enabled != before.enabled {
                parts.push(if after.enabled { "wind switched on".to_owned() } else { "wind switched off".to_owned() });
            }
            if after.velocity != before.velocity {
                let v = after.velocity;
                parts.push(format!("wind velocity now [{:.2}, {:.2}, {:.2}] m/s", v.x, v.y, v.z));
            }
            if after.friction != before.friction {
                parts.push(format!("wind friction now {}", after.friction));
            }
            if !parts.is_empty() {
                out.push((k.time, parts.join(", ")));
            }
            before = after;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_switch_fields_from_their_time_on() {
        let wind = Wind {
            initial: WindNow { velocity: DVec3::Z * 4.0, friction: 0.8, enabled: true },
            keys: vec![
                WindKey { time: 3.0, enabled: Some(false), ..Default::default() },
                WindKey {
                    time: 4.5,
                    enabled: Some(true),
                    velocity: Some(DVec3::new(3.0, 0.0, 3.0)),
                    ..Default::default()
                },
            ],
        };
        assert!(wind.at(2.99).enabled);
        assert!(!wind.at(3.0).enabled);
        assert_eq!(wind.at(3.0).velocity, DVec3::Z * 4.0);
        let late = wind.at(10.0);
        assert!(late.enabled && late.velocity == DVec3::new(3.0, 0.0, 3.0) && late.friction == 0.8);
        let events = wind.describe();
        assert_eq!(events.len(), 2);
        assert!(events[0].1.contains("switched off") && events[1].1.contains("switched on"));
    }
}
