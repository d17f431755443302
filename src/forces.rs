//! The force laws, each with its formula, and the energies that go with them.
//!
//! ```text
//! gravity   F_i = m_i g                                                   g in m/s^2
//! spring    F_a = -( k (l - l0) + d ((v_a - v_b) . u) ) u,  F_b = -F_a     u = (x_a - x_b) / l, l = |x_a - x_b|
//!                                                                         k in N/m, d in N*s/m
//! wind      F_t = c_w A ((v_w - v_mean) . n) n, a third to each node      A triangle area (m^2), n unit normal,
//!                                                                         v_mean mean of its nodes' velocities,
//!                                                                         c_w friction (kg/(m^2 s))
//! air drag  F_i = -c_a (v_i - v_w)                                        c_a in N*s/m, v_w = 0 without wind
//! ```
//!
//! A zero-length spring exerts no force (its direction is undefined) and a zero-area triangle catches no
//! wind, so degenerate geometry never produces NaN.
//!
//! Forces are computed per spring and per triangle into scratch buffers, then *gathered* per node in the fixed
//! order of [`crate::cloth::Adjacency`]. Each pass is a map over independent items, run on rayon's pool when
//! [`Parallel::Yes`]; the arithmetic, and so every bit of the result, is the same either way.

use crate::cloth::{Cloth, State};
use glam::DVec3;
use rayon::prelude::*;

/// Whether passes over nodes and springs run on rayon's thread pool.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Parallel {
    /// One thread.
    No,
    /// Rayon's global pool.
    Yes,
}

/// Items per rayon task; small enough to balance, large enough to amortise scheduling.
const CHUNK: usize = 2048;

/// Runs `f(i, &mut out[i])` for every element, in parallel when asked. Each call writes only its own
/// element, so the result does not depend on the thread count.
#[inline]
pub fn map_into<T: Send, F: Fn(usize, &mut T) + Sync + Send>(par: Parallel, out: &mut [T], f: F) {
    match par {
        Parallel::No => out.iter_mut().enumerate().for_each(|(i, o)| f(i, o)),
        Parallel::Yes => out.par_iter_mut().with_min_len(CHUNK).enumerate().for_each(|(i, o)| f(i, o)),
    }
}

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
        if self.enabled { self.velocity } else { DVec3::ZERO }
    }
}

/// The parameters of the force laws at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceParams {
    /// Gravitational acceleration, m/s^2.
    pub gravity: DVec3,
    /// Spring damping d, N*s/m, along each spring.
    pub damping: f64,
    /// Air drag c_a per node, N*s/m.
    pub air_drag: f64,
    /// The wind.
    pub wind: WindNow,
}

/// Scratch space for one force evaluation: forces per spring and per triangle before gathering.
#[derive(Clone, Debug, Default)]
pub struct ForceScratch {
    spring: Vec<DVec3>,
    triangle: Vec<DVec3>,
}

/// Force on node a of spring s (node b gets the opposite); zero for a zero-length spring.
#[inline(always)]
pub fn spring_force(xa: DVec3, xb: DVec3, va: DVec3, vb: DVec3, k: f64, l0: f64, d: f64) -> DVec3 {
    let delta = xa - xb;
    let l = delta.length();
    if l <= f64::MIN_POSITIVE {
        return DVec3::ZERO;
    }
    let u = delta / l;
    -(k * (l - l0) + d * (va - vb).dot(u)) * u
}

/// Wind force on one triangle (each node gets a third); zero for a zero-area triangle.
#[inline(always)]
pub fn wind_force(p: [DVec3; 3], v: [DVec3; 3], wind: &WindNow) -> DVec3 {
    if !wind.enabled || wind.friction == 0.0 {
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

/// Total force on every node into `out` (N). Pinned nodes get their force too; integrators ignore it.
pub fn total_forces(
    cloth: &Cloth,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    out: &mut [DVec3],
    par: Parallel,
) {
    forces(cloth, p, x, v, scratch, out, par, true)
}

/// Gravity, wind and air drag only, without springs (for schemes that treat springs as constraints), N.
pub fn external_forces(
    cloth: &Cloth,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    out: &mut [DVec3],
    par: Parallel,
) {
    forces(cloth, p, x, v, scratch, out, par, false)
}

#[allow(clippy::too_many_arguments)]
fn forces(
    cloth: &Cloth,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    out: &mut [DVec3],
    par: Parallel,
    with_springs: bool,
) {
    let s = &cloth.springs;
    if with_springs {
        scratch.spring.resize(s.len(), DVec3::ZERO);
        map_into(par, &mut scratch.spring, |i, f| {
            let (a, b) = (s.a[i] as usize, s.b[i] as usize);
            *f = spring_force(x[a], x[b], v[a], v[b], s.stiffness[i], s.rest[i], p.damping);
        });
    }
    let wind_on = p.wind.enabled && p.wind.friction != 0.0;
    if wind_on {
        scratch.triangle.resize(cloth.triangles.len(), DVec3::ZERO);
        map_into(par, &mut scratch.triangle, |t, f| {
            let tri = cloth.triangles[t];
            let pos = tri.map(|i| x[i as usize]);
            let vel = tri.map(|i| v[i as usize]);
            *f = wind_force(pos, vel, &p.wind) / 3.0;
        });
    }
    let air = p.wind.air_velocity();
    let (spring_f, tri_f) = (&scratch.spring, &scratch.triangle);
    map_into(par, out, |i, f| {
        let mut acc = cloth.mass[i] * p.gravity;
        for &sp in cloth.adjacency.springs.of(i).iter().filter(|_| with_springs) {
            let sp = sp as usize;
            if s.a[sp] as usize == i {
                acc += spring_f[sp];
            } else {
                acc -= spring_f[sp];
            }
        }
        if wind_on {
            for &t in cloth.adjacency.triangles.of(i) {
                acc += tri_f[t as usize];
            }
        }
        if p.air_drag != 0.0 {
            acc -= p.air_drag * (v[i] - air);
        }
        *f = acc;
    });
}

/// The energies of a state, J. Gravitational energy is measured from height 0 along -g.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    /// Sum of m v^2 / 2 over all nodes.
    pub kinetic: f64,
    /// Sum of -m g . x over all nodes.
    pub gravitational: f64,
    /// Sum of k (l - l0)^2 / 2 over all springs.
    pub elastic: f64,
}

impl Energy {
    /// Kinetic + gravitational + elastic.
    pub fn total(&self) -> f64 {
        self.kinetic + self.gravitational + self.elastic
    }

    /// Energies of `state` under gravity `g`.
    pub fn of(cloth: &Cloth, state: &State, g: DVec3) -> Energy {
        let mut e = Energy::default();
        for i in 0..cloth.nodes() {
            e.kinetic += 0.5 * cloth.mass[i] * state.v[i].length_squared();
            e.gravitational -= cloth.mass[i] * g.dot(state.x[i]);
        }
        let s = &cloth.springs;
        for i in 0..s.len() {
            let l = state.x[s.a[i] as usize].distance(state.x[s.b[i] as usize]);
            e.elastic += 0.5 * s.stiffness[i] * (l - s.rest[i]).powi(2);
        }
        e
    }
}

/// Largest strain (l - l0) / l0 over all springs with a non-zero rest length, and the largest stretch ratio
/// l / l0 (used for divergence checks).
pub fn max_strain(cloth: &Cloth, x: &[DVec3]) -> f64 {
    let s = &cloth.springs;
    let mut worst = 0.0f64;
    for i in 0..s.len() {
        if s.rest[i] > 0.0 {
            let l = x[s.a[i] as usize].distance(x[s.b[i] as usize]);
            let strain = (l - s.rest[i]) / s.rest[i];
            // NaN must win, so a diverged state is never reported as unstrained.
            if strain.is_nan() || strain > worst {
                worst = strain;
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloth::{Stencil, Stiffness};
    use crate::mesh::Mesh;

    fn spring_energy(xa: DVec3, xb: DVec3, k: f64, l0: f64) -> f64 {
        0.5 * k * (xa.distance(xb) - l0).powi(2)
    }

    #[test]
    fn spring_force_is_minus_the_gradient_of_its_energy() {
        let (xa, xb) = (DVec3::new(0.3, 1.2, -0.4), DVec3::new(-0.5, 0.1, 0.6));
        let (k, l0) = (250.0, 0.9);
        let f = spring_force(xa, xb, DVec3::ZERO, DVec3::ZERO, k, l0, 0.0);
        let h = 1e-6;
        for axis in 0..3 {
            let mut e = DVec3::ZERO;
            e[axis] = h;
            let grad = (spring_energy(xa + e, xb, k, l0) - spring_energy(xa - e, xb, k, l0)) / (2.0 * h);
            assert!((f[axis] + grad).abs() < 1e-6, "axis {axis}: force {} vs -dE/dx {}", f[axis], -grad);
        }
    }

    #[test]
    fn damping_acts_along_the_spring_only() {
        let f = spring_force(DVec3::X, DVec3::ZERO, DVec3::new(2.0, 5.0, 0.0), DVec3::ZERO, 0.0, 1.0, 3.0);
        assert_eq!(f, DVec3::new(-6.0, 0.0, 0.0));
    }

    #[test]
    fn zero_length_spring_gives_no_force() {
        let f = spring_force(DVec3::ONE, DVec3::ONE, DVec3::X, DVec3::ZERO, 10.0, 1.0, 1.0);
        assert_eq!(f, DVec3::ZERO);
    }

    #[test]
    fn internal_forces_conserve_momentum() {
        let mesh = Mesh::grid([1.0, 1.0], [4, 4]);
        let k = Stiffness { structural: 300.0, shear: 0.0, bending: 30.0 };
        let cloth = Cloth::build(&mesh, &mesh.vertices, 0.2, k, Stencil::Triangles);
        // Deform and give random-ish velocities.
        let x: Vec<DVec3> = mesh
            .vertices
            .iter()
            .enumerate()
            .map(|(i, p)| *p + 0.05 * DVec3::new((i as f64).sin(), (i as f64 * 1.7).cos(), (i as f64 * 0.3).sin()))
            .collect();
        let v: Vec<DVec3> = (0..x.len()).map(|i| DVec3::new((i as f64).cos(), 0.5, -(i as f64).sin())).collect();
        let params = ForceParams {
            gravity: DVec3::ZERO,
            damping: 2.0,
            air_drag: 0.0,
            wind: WindNow { velocity: DVec3::new(0.0, 3.0, 1.0), friction: 0.7, enabled: false },
        };
        let mut out = vec![DVec3::ZERO; x.len()];
        total_forces(&cloth, &params, &x, &v, &mut ForceScratch::default(), &mut out, Parallel::No);
        let sum: DVec3 = out.iter().sum();
        let scale: f64 = out.iter().map(|f| f.length()).sum();
        assert!(scale > 1.0, "the cloth must actually be loaded");
        assert!(sum.length() < 1e-9 * scale, "net internal force {sum}");
    }

    #[test]
    fn wind_is_zero_when_air_moves_with_the_cloth_or_along_it() {
        let p = [DVec3::ZERO, DVec3::Z, DVec3::X]; // normal +Y... (Z x X = +Y)
        let wind = WindNow { velocity: DVec3::new(1.0, 2.0, 3.0), friction: 1.0, enabled: true };
        assert_eq!(wind_force(p, [wind.velocity; 3], &wind), DVec3::ZERO);
        let along = WindNow { velocity: DVec3::new(4.0, 0.0, -2.0), ..wind };
        assert_eq!(wind_force(p, [DVec3::ZERO; 3], &along), DVec3::ZERO);
        // Head-on: F = c A (v . n) n with A = 1/2.
        let head_on = WindNow { velocity: DVec3::new(0.0, 2.0, 0.0), ..wind };
        assert_eq!(wind_force(p, [DVec3::ZERO; 3], &head_on), DVec3::new(0.0, 1.0, 0.0));
        // Off, or on a zero-area triangle: nothing.
        assert_eq!(wind_force(p, [DVec3::ZERO; 3], &WindNow { enabled: false, ..head_on }), DVec3::ZERO);
        assert_eq!(wind_force([DVec3::ZERO, DVec3::X, DVec3::X * 2.0], [DVec3::ZERO; 3], &head_on), DVec3::ZERO);
    }

    #[test]
    fn parallel_gather_is_bit_identical_to_sequential() {
        let mesh = Mesh::grid([3.0, 3.0], [60, 60]);
        let k = Stiffness { structural: 1000.0, shear: 1000.0, bending: 1000.0 };
        let cloth = Cloth::build(&mesh, &mesh.vertices, 0.1, k, Stencil::Grid);
        let x: Vec<DVec3> = mesh.vertices.iter().enumerate().map(|(i, p)| *p + 0.01 * (i as f64).sin()).collect();
        let v: Vec<DVec3> = (0..x.len()).map(|i| DVec3::splat((i as f64 * 0.1).cos())).collect();
        let params = ForceParams {
            gravity: DVec3::new(0.0, -9.81, 0.0),
            damping: 10.0,
            air_drag: 0.1,
            wind: WindNow { velocity: DVec3::new(1.0, 0.5, 2.0), friction: 0.5, enabled: true },
        };
        let mut seq = vec![DVec3::ZERO; x.len()];
        let mut par = vec![DVec3::ZERO; x.len()];
        total_forces(&cloth, &params, &x, &v, &mut ForceScratch::default(), &mut seq, Parallel::No);
        total_forces(&cloth, &params, &x, &v, &mut ForceScratch::default(), &mut par, Parallel::Yes);
        assert!(seq.iter().zip(&par).all(|(a, b)| a.to_array().map(f64::to_bits) == b.to_array().map(f64::to_bits)));
    }
}
