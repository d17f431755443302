//! Provot's stretch limiter (Provot 1995, "Deformation constraints in a mass-spring model to describe rigid
//! cloth behavior"): after a step, springs stretched beyond a limit are shortened back to it.
//!
//! ```text
//! for `passes` sweeps over the springs, in order:
//!     l = |x_a - x_b|,  l_max = (1 + s_max) l0
//!     if l > l_max:  dx = (l - l_max) / l (x_a - x_b)
//!                    x_a -= dx w_a / (w_a + w_b),  x_b += dx w_b / (w_a + w_b)   (w inverse masses; pinned 0)
//!                    v_a, v_b change by the same over h                        (the step's velocity follows)
//!     stop early once no spring is above the limit
//! ```
//!
//! `s_max` is the cloth's `max_strain` (a strain, dimensionless), `passes` its `strain_passes`; `h` the step (s).
//!
//! **Several cloths** ([`crate::cloth::Part`]): each cloth has its own limit and its own passes, and the
//! limiter runs part by part, each over its own springs only, with its own early stop. Parts share no node
//! and no spring, so a pass over one cannot move another: every cloth ends the step exactly where the limiter
//! would leave it alone (not "the largest passes for all", which would run a cloth more passes than it asked
//! for and change its motion, nor one sweep over all springs with one stop, which would tie one cloth's
//! passes to another's worst strain). A cloth with no `max_strain` is not visited.

use super::Journal;
use crate::cloth::Cloth;
use glam::DVec3;
use std::ops::Range;

/// One cloth's stretch limit: springs kept below (1 + `max_strain`) l0, in at most `passes` sweeps a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StretchLimit {
    /// The largest strain l / l0 - 1 allowed (dimensionless, >= 0): the cloth's `max_strain`.
    pub max_strain: f64,
    /// Sweeps over the cloth's springs per step, at most (`strain_passes`, default 4).
    pub passes: u32,
}

/// Provot's stretch limiter on every part of `cloth` with a limit (`limits[p]` for part `p`; parts beyond
/// `limits`, and `None`, are not limited): for that part's `passes` sweeps, every one of its springs longer
/// than (1 + max_strain) l0 has its free endpoints moved back to that length (split by inverse mass), and
/// their velocities corrected by dx / h.
pub fn limit_strain(
    cloth: &Cloth,
    limits: &[Option<StretchLimit>],
    h: f64,
    x: &mut [DVec3],
    v: &mut [DVec3],
    journal: &mut Journal,
) {
    for (part, limit) in cloth.parts.iter().zip(limits) {
        if let Some(limit) = limit {
            limit_springs(cloth, part.springs.clone(), *limit, h, x, v, journal);
        }
    }
}

/// The limiter over the springs `springs` (one part's) alone.
fn limit_springs(
    cloth: &Cloth,
    springs: Range<usize>,
    limit: StretchLimit,
    h: f64,
    x: &mut [DVec3],
    v: &mut [DVec3],
    journal: &mut Journal,
) {
    let StretchLimit { max_strain: strain_limit, passes } = limit;
    let s = &cloth.springs;
    let w = &cloth.inv_mass;
    for _ in 0..passes {
        let mut worst = 0.0f64;
        for i in springs.clone() {
            let (a, b) = (s.a[i] as usize, s.b[i] as usize);
            let wsum = w[a] + w[b];
            if wsum == 0.0 {
                continue;
            }
            let d = x[a] - x[b];
            let l = d.length();
            let max_l = (1.0 + strain_limit) * s.rest[i];
            if l <= max_l || l == 0.0 {
                continue;
            }
            worst = worst.max(l / s.rest[i] - 1.0);
            let corr = (l - max_l) / l * d;
            let (da, db) = (-corr * (w[a] / wsum), corr * (w[b] / wsum));
            journal.note(a, x[a], v[a]);
            journal.note(b, x[b], v[b]);
            x[a] += da;
            x[b] += db;
            v[a] += da / h;
            v[b] += db / h;
        }
        if worst <= strain_limit {
            break;
        }
    }
}
