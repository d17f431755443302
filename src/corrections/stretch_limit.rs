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
//! `s_max` is the scene's `cloth.max_strain` (a strain, dimensionless); `h` the step (s).

use super::Journal;
use crate::cloth::Cloth;
use glam::DVec3;

/// Provot's stretch limiter: for `passes` sweeps, every spring longer than (1 + strain_limit) l0 has its free
/// endpoints moved back to that length (split by inverse mass), and their velocities corrected by dx / h.
pub fn limit_strain(
    cloth: &Cloth,
    strain_limit: f64,
    passes: u32,
    h: f64,
    x: &mut [DVec3],
    v: &mut [DVec3],
    journal: &mut Journal,
) {
    let s = &cloth.springs;
    let w = &cloth.inv_mass;
    for _ in 0..passes {
        let mut worst = 0.0f64;
        for i in 0..s.len() {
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
