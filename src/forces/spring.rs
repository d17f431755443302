//! The spring force: Hooke's law along the spring with damping of the relative velocity along it.
//!
//! ```text
//! F_a = -( k (l - l0) + d ((v_a - v_b) . u) ) u,   F_b = -F_a,   u = (x_a - x_b) / l,  l = |x_a - x_b|
//! k stiffness (N/m), l0 rest length (m), d damping (N s/m); F in N
//! ```
//!
//! A zero-length spring exerts no force (its direction is undefined), so degenerate geometry never gives
//! NaN. The sweeps run this law through [`crate::springs::kernel`], which has its bits lane by lane.

use super::power::Power;
use crate::cloth::Cloth;
use crate::parallel::sum_chunked;
use crate::springs::Sweep;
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

/// Spring damping's power on the free nodes at `(x, v)`, W: the dissipated d ((v_a - v_b) . u)^2 of every
/// spring with a free end, and at a spring's pinned end p the fixer's work -F_p . v_p through the damping
/// (F_a = -d s u, F_b = d s u, s = (v_a - v_b) . u; so F_a . v_a = -d s^2 - d s (u . v_b)), injected. `d`
/// is every spring's damping (N s/m) unless the cloth gives each its own ([`Cloth::spring_damping`]);
/// `pinned_springs` are the springs with a pinned end. Summed in fixed chunks (the same bits on any number
/// of threads); on a lattice the sum over springs is its SIMD measure.
pub fn damping_power(cloth: &Cloth, sweep: &Sweep, d: f64, x: &[DVec3], v: &[DVec3], pinned_springs: &[u32]) -> Power {
    let (w, s) = (&cloth.inv_mass, &cloth.springs);
    // c ((v_a - v_b) . (x_a - x_b))^2 / l^2 of spring k (no square root), with (v_a - v_b) . (x_a - x_b),
    // x_a - x_b and l^2; None for a spring too short to have a direction.
    let term = |k: usize, c: f64| {
        let (a, b) = (s.a[k] as usize, s.b[k] as usize);
        let delta = x[a] - x[b];
        let l2 = delta.length_squared();
        let dv = (v[a] - v[b]).dot(delta);
        (l2 > f64::MIN_POSITIVE).then_some((c * dv * dv / l2, dv, delta, l2))
    };
    // Each spring's own d inside the sum, or the one d times a sum of s^2; the term's weight in the sum.
    let per = cloth.spring_damping.as_deref();
    let weight = |k: usize| per.map_or(1.0, |per| per[k]);
    if per.is_none() && d == 0.0 {
        return Power::ZERO;
    }
    let sum_all =
        || sum_chunked(s.len(), 0.0, |r| r.fold(0.0, |acc, k| term(k, weight(k)).map_or(acc, |(t, ..)| acc + t)));
    let mut sum = match (per, sweep.lattice()) {
        (None, Some(lattice)) => lattice.damping_power(x, v),
        _ => sum_all(),
    };
    // The springs with a pinned end put right: none dissipates between two pinned nodes, and a pinned end
    // is the fixer's work.
    let mut inj = 0.0;
    for &k in pinned_springs {
        let k = k as usize;
        let Some((t, dv, delta, l2)) = term(k, weight(k)) else { continue };
        let (a, b) = (s.a[k] as usize, s.b[k] as usize);
        let (free_a, free_b) = (w[a] != 0.0, w[b] != 0.0);
        if !(free_a || free_b) {
            sum -= t;
            continue;
        }
        let dk = per.map_or(d, |per| per[k]);
        if !free_a {
            inj += dk * dv * delta.dot(v[a]) / l2;
        }
        if !free_b {
            inj -= dk * dv * delta.dot(v[b]) / l2;
        }
    }
    Power { dissipated: if per.is_some() { sum } else { d * sum }, injected: inj }
}
