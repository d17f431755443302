//! The event log: what the scene schedules (wind keys, fixers and colliders starting and stopping) and what
//! the run finds (a first crossing, a divergence), each a line with a time and a level.
//!
//! Scheduled events are made once at build time, sorted by time, and handed out by
//! [`crate::sim::Simulation::take_events`] as the run passes them; the recorder logs them to `events`.

use crate::corrections::fixer::Fixer;
use crate::scene::Scene;

/// A line for the event log.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// When, s.
    pub time: f64,
    /// What happened.
    pub text: String,
    /// How serious it is.
    pub level: Level,
}

/// Severity of an event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// Something happened as scheduled.
    Info,
    /// Something the user should look at.
    Warn,
    /// The run failed.
    Error,
}

/// The events the scene schedules, sorted by time: each wind key, and each interval in which a fixer or a
/// collider moves (its start and its end).
pub(super) fn scheduled(scene: &Scene, fixers: &[Fixer]) -> Vec<Event> {
    let mut schedule: Vec<Event> = Vec::new();
    for (time, text) in scene.wind.describe() {
        schedule.push(Event { time, text, level: Level::Info });
    }
    for (f, fixer) in fixers.iter().enumerate() {
        for (start, end) in fixer.track.moving_intervals() {
            schedule.push(Event { time: start, text: format!("fixer {f} starts moving"), level: Level::Info });
            schedule.push(Event { time: end, text: format!("fixer {f} stops moving"), level: Level::Info });
        }
    }
    for (c, col) in scene.colliders.iter().enumerate() {
        for (start, end) in col.track.moving_intervals() {
            schedule.push(Event { time: start, text: format!("collider {c} starts moving"), level: Level::Info });
            schedule.push(Event { time: end, text: format!("collider {c} stops moving"), level: Level::Info });
        }
    }
    schedule.sort_by(|a, b| a.time.total_cmp(&b.time));
    schedule
}
