//! Measures of a state for plots, summaries and the divergence check: energies and the largest strain.
//!
//! ```text
//! kinetic        E_k = sum over nodes of m v^2 / 2                 J
//! gravitational  E_g = sum over nodes of -m g . x                  J (height 0 along -g)
//! elastic        E_e = sum over springs of k (l - l0)^2 / 2        J
//!                      + the bending energy ([`crate::bending`]) of a cloth with `bending_rigidity`
//! spring strain  max over springs with l0 > 0 of l / l0 - 1        (all springs: the divergence check)
//! cloth strain   the same over the structural springs only          (how far the cloth itself stretches)
//! ```
//!
//! Sums run in fixed chunks combined in order, so they have the same bits on any number of threads; on a
//! lattice the springs' terms come from [`crate::springs::lattice`]'s SIMD measures. A NaN anywhere makes
//! a strain NaN (a diverged state is never reported as unstrained).
//!
//! [`crossing`] counts triangles that pass through each other, exactly, sharing no code with self-collision.

pub mod crossing;

use crate::cloth::{Cloth, SpringKind, State};
use crate::parallel::Parallel;
use crate::springs::{worse, Sweep};
use glam::DVec3;
use rayon::prelude::*;

/// The energies of a state, J. Gravitational energy is measured from height 0 along -g.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    /// Sum of m v^2 / 2 over all nodes.
    pub kinetic: f64,
    /// Sum of -m g . x over all nodes.
    pub gravitational: f64,
    /// Sum of k (l - l0)^2 / 2 over all springs, plus the physical bending energy.
    pub elastic: f64,
}

impl Energy {
    /// Kinetic + gravitational + elastic.
    pub fn total(&self) -> f64 {
        self.kinetic + self.gravitational + self.elastic
    }

    /// Kinetic and gravitational energy, J, summed in fixed chunks (the same bits on any number of threads).
    fn of_nodes(cloth: &Cloth, state: &State, g: DVec3) -> (f64, f64) {
        let (x, v, m) = (&state.x, &state.v, &cloth.mass);
        let nodes = chunked(cloth.nodes(), |r| {
            r.fold((0.0, 0.0), |(k, p), i| (k + 0.5 * m[i] * v[i].length_squared(), p - m[i] * g.dot(x[i])))
        });
        nodes.into_iter().fold((0.0, 0.0), |(k, p), (dk, dp)| (k + dk, p + dp))
    }

    /// Energies of `state` under gravity `g`, summed in fixed chunks (the same bits on any number of threads).
    pub fn of(cloth: &Cloth, sweep: &Sweep, state: &State, g: DVec3) -> Energy {
        let x = &state.x;
        let (kinetic, gravitational) = Energy::of_nodes(cloth, state, g);
        if let Some(lat) = sweep.lattice() {
            return Energy { kinetic, gravitational, elastic: lat.elastic_energy(x) + cloth.bending.energy(x) };
        }
        let s = &cloth.springs;
        let elastic = chunked(s.len(), |r| {
            r.fold(0.0, |e, i| {
                let l = x[s.a[i] as usize].distance(x[s.b[i] as usize]);
                e + 0.5 * s.stiffness[i] * (l - s.rest[i]).powi(2)
            })
        });
        let springs = elastic.into_iter().fold(0.0, |e, d| e + d);
        Energy { kinetic, gravitational, elastic: springs + cloth.bending.energy(x) }
    }
}

pub(crate) use crate::parallel::chunked;

/// Largest strain (l - l0) / l0 over all springs with a non-zero rest length (the divergence check's).
pub fn max_spring_strain(cloth: &Cloth, sweep: &Sweep, x: &[DVec3]) -> f64 {
    if let Some(r2) = sweep.lattice().and_then(|l| l.max_stretch2(x, false)) {
        return if r2.is_nan() { f64::NAN } else { (r2.sqrt() - 1.0).max(0.0) };
    }
    let s = &cloth.springs;
    // The largest (l / l0)^2 first (no square root per spring), then strain = sqrt of it - 1.
    let parts = chunked(s.len(), |r| {
        r.fold(0.0f64, |worst, i| {
            let l0 = s.rest[i];
            if l0 > 0.0 && !worst.is_nan() {
                worse(worst, x[s.a[i] as usize].distance_squared(x[s.b[i] as usize]) / (l0 * l0))
            } else {
                worst
            }
        })
    });
    let ratio2 = parts.into_iter().fold(0.0, worse);
    if ratio2.is_nan() {
        f64::NAN
    } else {
        (ratio2.sqrt() - 1.0).max(0.0)
    }
}

/// The energies and the largest structural strain of a state together (one pass over the springs on a
/// lattice): `(Energy::of(..), max_structural_strain(..))`, to rounding.
pub fn energy_and_strain(cloth: &Cloth, sweep: &Sweep, state: &State, g: DVec3, par: Parallel) -> (Energy, f64) {
    if let Some(lat) = sweep.lattice().filter(|l| l.kinds_are_pure()) {
        // The springs' pass and the nodes' sums are independent: side by side on rayon when parallel.
        let springs = || lat.elastic_and_stretch2(&state.x).expect("pure kinds");
        let nodes = || Energy::of_nodes(cloth, state, g);
        let ((elastic, r2), (kinetic, gravitational)) = match par {
            Parallel::Yes => rayon::join(springs, nodes),
            Parallel::No => (springs(), nodes()),
        };
        let strain = if r2.is_nan() { f64::NAN } else { (r2.sqrt() - 1.0).max(0.0) };
        let elastic = elastic + cloth.bending.energy(&state.x);
        return (Energy { kinetic, gravitational, elastic }, strain);
    }
    (Energy::of(cloth, sweep, state, g), max_structural_strain(cloth, sweep, &state.x, par))
}

/// Largest strain (l - l0) / l0 of the structural springs at positions `x`: how far the cloth itself is
/// stretched (bending springs span two cells and stretch when the cloth folds, so they are left out).
pub fn max_structural_strain(cloth: &Cloth, sweep: &Sweep, x: &[DVec3], par: Parallel) -> f64 {
    let s = &cloth.springs;
    if let Some(r2) = sweep.lattice().and_then(|l| l.max_stretch2(x, true)) {
        return if r2.is_nan() { f64::NAN } else { (r2.sqrt() - 1.0).max(0.0) };
    }
    // The largest (l / l0)^2, then one square root: strain = l / l0 - 1. NaN wins. The maximum of
    // chunks is the same whatever the thread count.
    let chunk = |c: usize| {
        (c * 16384..((c + 1) * 16384).min(s.len())).fold(0.0f64, |worst, i| {
            let l0 = s.rest[i];
            if s.kind[i] == SpringKind::Structural && l0 > 0.0 {
                worse(worst, x[s.a[i] as usize].distance_squared(x[s.b[i] as usize]) / (l0 * l0))
            } else {
                worst
            }
        })
    };
    let chunks = s.len().div_ceil(16384);
    let worst = match par {
        Parallel::Yes => (0..chunks).into_par_iter().map(chunk).reduce(|| 0.0, worse),
        Parallel::No => (0..chunks).map(chunk).fold(0.0, worse),
    };
    if worst.is_nan() {
        f64::NAN
    } else {
        (worst.sqrt() - 1.0).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloth::{SpringPattern, Stiffness};
    use crate::forces::tests::loaded_grid;
    use crate::mesh::Mesh;

    #[test]
    fn lattice_elastic_energy_agrees_with_the_spring_list() {
        for cells in [[13, 9], [1, 1], [40, 3]] {
            let (cloth, mut x, v, params) = loaded_grid(cells);
            let last = x.len() - 1;
            x[last].y = 0.3; // finite, so the energies are numbers
            let state = State { x, v };
            let lattice = Energy::of(&cloth, &Sweep::of(&cloth), &state, params.gravity);
            let list = Energy::of(&cloth, &Sweep::list(&cloth), &state, params.gravity);
            assert!(list.elastic > 0.0);
            assert!((lattice.elastic - list.elastic).abs() <= 1e-12 * list.elastic, "{lattice:?} vs {list:?}");
            assert_eq!((lattice.kinetic, lattice.gravitational), (list.kinetic, list.gravitational));
        }
    }

    #[test]
    fn lattice_strains_agree_with_the_spring_list() {
        let (cloth, mut x, _, _) = loaded_grid([13, 9]);
        let last = x.len() - 1;
        x[last].y = 0.3;
        let s = cloth.springs.clone();
        let strain = |keep: &dyn Fn(usize) -> bool| {
            (0..s.len())
                .filter(|&i| keep(i))
                .map(|i| x[s.a[i] as usize].distance(x[s.b[i] as usize]) / s.rest[i] - 1.0)
                .fold(0.0, f64::max)
        };
        let sweep = Sweep::of(&cloth);
        let lat = sweep.lattice().unwrap();
        let structural = lat.max_stretch2(&x, true).unwrap().sqrt() - 1.0;
        let expected = strain(&|i| s.kind[i] == SpringKind::Structural);
        assert!((structural - expected).abs() < 1e-12, "{structural} vs {expected}");
        let all = max_spring_strain(&cloth, &sweep, &x);
        assert!(
            (all - max_spring_strain(&cloth, &Sweep::list(&cloth), &x)).abs() < 1e-12
                && (all - strain(&|_| true)).abs() < 1e-12
        );
        x[5].x = f64::NAN;
        assert!(lat.max_stretch2(&x, false).unwrap().is_nan() && lat.max_stretch2(&x, true).unwrap().is_nan());
    }

    #[test]
    fn energy_and_strain_in_one_pass_agree_with_each_alone() {
        for pattern in [SpringPattern::Stencil, SpringPattern::Triangles] {
            let mesh = Mesh::grid([1.3, 0.9], [13, 9]);
            let k = Stiffness { structural: 1000.0, shear: 800.0, bending: 300.0 };
            let cloth = Cloth::build(&mesh, &mesh.vertices, 0.1, k, pattern);
            let sweep = Sweep::of(&cloth);
            let x: Vec<DVec3> =
                mesh.vertices.iter().enumerate().map(|(i, p)| *p * (1.0 + 0.01 * (i as f64).sin())).collect();
            let v = vec![DVec3::new(0.1, -0.2, 0.3); x.len()];
            let state = State { x, v };
            let g = DVec3::new(0.0, -9.81, 0.0);
            let (e, strain) = energy_and_strain(&cloth, &sweep, &state, g, Parallel::No);
            let (e1, strain1) =
                (Energy::of(&cloth, &sweep, &state, g), max_structural_strain(&cloth, &sweep, &state.x, Parallel::No));
            assert!((e.elastic - e1.elastic).abs() <= 1e-12 * e1.elastic, "{pattern:?}: {e:?} vs {e1:?}");
            assert_eq!((e.kinetic, e.gravitational), (e1.kinetic, e1.gravitational));
            assert!(strain > 0.0 && (strain - strain1).abs() < 1e-12, "{pattern:?}: {strain} vs {strain1}");
        }
    }
}
