//! The forces' power at a state, W: what the energy ledger ([`crate::ledger`]) books, each force's share
//! computed by its own law's file, here only added up in the pipeline's order.
//!
//! Summed over the free nodes (a pinned node moves with its fixer: a force on it does no work on the
//! cloth, but a damping force through a spring with a pinned end is the fixer's work on it):
//!
//! | force          | power                                     | where              | booked as          |
//! |----------------|-------------------------------------------|--------------------|--------------------|
//! | gravity        | -dE_g/dt                                  | conservative       | the energy's change|
//! | spring elastic | -dE_e/dt                                  | conservative       | the energy's change|
//! | bending        | -dE_b/dt                                  | conservative       | the energy's change|
//! | spring damping | -d ((v_a - v_b) . u)^2 per spring         | [`spring::damping_power`] | dissipated; a pinned end's share injected |
//! | air drag       | -c_a \|v\|^2 + c_a v_w . v per node        | [`drag::drag_power`] | dissipated, injected |
//! | wind           | F_t . v_i / 3 per triangle and free node  | [`wind::wind_power`] | push injected, resistance dissipated |
//!
//! So `injected - dissipated` is the sum over free nodes of F_i . v_i for every force that is not the
//! gradient of an energy the ledger's total holds (a test checks this against the whole pipeline's
//! forces: a new force whose power is not added here shows there, not silently in the ledger's drift).
//!
//! The wind's share comes from the per-triangle pass that gives its force when the pass is asked for it
//! ([`ForceScratch::want_wind_power`], [`crate::forces::NodeForces::new`]): the ledger then does not redo
//! the triangles' geometry. Both ways add the same per-triangle terms in the same chunks: the same bits.
//!
//! [`ForceScratch::want_wind_power`]: crate::forces::ForceScratch::want_wind_power

use super::{drag, spring, wind, ForceParams};
use crate::cloth::Cloth;
use crate::parallel::{sum_chunked, SUM_CHUNK};
use crate::springs::Sweep;
use glam::DVec3;
use std::ops::{Add, AddAssign};

/// Power split as the energy ledger books it, W.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Power {
    /// Power removed (spring damping, air drag, the wind's resistance; never negative on free nodes).
    pub dissipated: f64,
    /// Power put in (the wind's and the moving air's push, the fixers' motion through damping).
    pub injected: f64,
}

impl Power {
    /// No power.
    pub const ZERO: Power = Power { dissipated: 0.0, injected: 0.0 };
}

impl Add for Power {
    type Output = Power;
    #[inline(always)]
    fn add(self, o: Power) -> Power {
        Power { dissipated: self.dissipated + o.dissipated, injected: self.injected + o.injected }
    }
}

impl AddAssign for Power {
    #[inline(always)]
    fn add_assign(&mut self, o: Power) {
        *self = *self + o;
    }
}

/// The power of every force but the wind at `(x, v)` under `p` (the nodes' and springs' shares, in the
/// pipeline's order: spring damping, then air drag), W. `pinned_springs`: the springs with a pinned end
/// ([`pinned_springs`]).
pub fn node_power(
    cloth: &Cloth,
    sweep: &Sweep,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    pinned_springs: &[u32],
) -> Power {
    let springs = spring::damping_power(cloth, sweep, p.damping, x, v, pinned_springs);
    springs + drag::drag_power(&cloth.air_drag, &cloth.inv_mass, v, p.wind.air_velocity())
}

/// The wind's power on the free nodes of every triangle, W (zero when it does not blow), summed as the
/// force pass sums its per-triangle terms ([`sum_triangles`]).
pub fn wind_power(cloth: &Cloth, p: &ForceParams, x: &[DVec3], v: &[DVec3]) -> Power {
    if !p.wind.blows() {
        return Power::ZERO;
    }
    let (tris, w) = (&cloth.triangles, &cloth.inv_mass);
    sum_chunked(tris.len(), Power::ZERO, |r| {
        r.fold(Power::ZERO, |acc, t| {
            let tri = tris[t].map(|i| i as usize);
            acc + wind::wind_power(tri.map(|i| x[i]), tri.map(|i| v[i]), tri.map(|i| w[i] != 0.0), &p.wind)
        })
    })
}

/// Every force's power at `(x, v)` under `p`, W: [`node_power`] and then [`wind_power`].
pub fn power(cloth: &Cloth, sweep: &Sweep, p: &ForceParams, x: &[DVec3], v: &[DVec3], pinned_springs: &[u32]) -> Power {
    with_wind(node_power(cloth, sweep, p, x, v, pinned_springs), p, || wind_power(cloth, p, x, v))
}

/// `nodes` (a [`node_power`]) with the wind's share added when it blows (nothing added otherwise, so the
/// bits are those of the nodes' share alone).
pub fn with_wind(nodes: Power, p: &ForceParams, wind: impl FnOnce() -> Power) -> Power {
    if p.wind.blows() {
        nodes + wind()
    } else {
        nodes
    }
}

/// The per-triangle wind powers of the force pass added up as [`wind_power`] adds them: in chunks of
/// [`SUM_CHUNK`], each from zero, then the chunks in order.
pub fn sum_triangles(terms: &[Power]) -> Power {
    terms.chunks(SUM_CHUNK).fold(Power::ZERO, |acc, c| acc + c.iter().fold(Power::ZERO, |a, &t| a + t))
}

/// The springs of `cloth` with a pinned end.
pub fn pinned_springs(cloth: &Cloth) -> Vec<u32> {
    let (s, w) = (&cloth.springs, &cloth.inv_mass);
    (0..s.len()).filter(|&k| w[s.a[k] as usize] == 0.0 || w[s.b[k] as usize] == 0.0).map(|k| k as u32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bending::Bending;
    use crate::cloth::{AirDrag, SpringPattern, State, Stiffness};
    use crate::forces::{total_forces, ForceScratch, Precision, WindNow};
    use crate::measure::Energy;
    use crate::mesh::Mesh;
    use crate::parallel::Parallel;

    /// What used to go unchecked: the ledger wrote each force's power by hand, so a new force's work would
    /// have landed silently in its drift. Here the whole pipeline's power on the free nodes, sum of
    /// F_i . v_i, must be the conservative forces' -dE/dt (the energy the ledger's total holds, by central
    /// differences along v) plus [`power`]'s injected minus dissipated, with every force on.
    #[test]
    fn every_force_s_power_is_in_the_ledger_s_sum() {
        let mesh = Mesh::grid([0.4, 0.3], [4, 3]);
        let k = Stiffness { structural: 1000.0, shear: 800.0, bending: 300.0 };
        let mut cloth = Cloth::build(&mesh, &mesh.vertices, 0.1, k, SpringPattern::Stencil);
        cloth.bending = Bending::new(&mesh.triangles, &mesh.vertices, 2e-3);
        cloth.air_drag = AirDrag::Uniform(0.3);
        cloth.pin(0, 0);
        let n = cloth.nodes();
        let bump = |i: usize| DVec3::new((i as f64).sin(), (1.3 * i as f64).cos(), (0.7 * i as f64).sin());
        let x: Vec<DVec3> = mesh.vertices.iter().enumerate().map(|(i, p)| *p + 0.01 * bump(i)).collect();
        // The pinned node still: a moving pin's work through damping is the fixer's, checked in the ledger.
        let v: Vec<DVec3> = (0..n).map(|i| if i == 0 { DVec3::ZERO } else { bump(3 * i + 1) }).collect();
        let p = ForceParams {
            gravity: DVec3::new(0.0, -9.81, 0.0),
            damping: 2.0,
            wind: WindNow { velocity: DVec3::new(1.0, -0.5, 3.0), friction: 0.8, enabled: true },
            precision: Precision::F64,
        };
        for sweep in [Sweep::of(&cloth), Sweep::list(&cloth)] {
            let mut f = vec![DVec3::ZERO; n];
            total_forces(&cloth, &sweep, &p, &x, &v, &mut ForceScratch::default(), &mut f, Parallel::No);
            let all: f64 = (1..n).map(|i| f[i].dot(v[i])).sum();
            let scale: f64 = (1..n).map(|i| f[i].dot(v[i]).abs()).sum();
            let potential = |t: f64| {
                let x: Vec<DVec3> = x.iter().zip(&v).map(|(x, v)| *x + t * *v).collect();
                Energy::of(&cloth, &sweep, &State { x, v: vec![DVec3::ZERO; n] }, p.gravity).total()
            };
            let eps = 1e-6;
            let conservative = -(potential(eps) - potential(-eps)) / (2.0 * eps);
            let pw = power(&cloth, &sweep, &p, &x, &v, &pinned_springs(&cloth));
            assert!(pw.dissipated > 0.0 && pw.injected != 0.0, "{pw:?}");
            let rest = all - conservative;
            assert!(
                (rest - (pw.injected - pw.dissipated)).abs() <= 1e-6 * scale,
                "the forces' power beyond the conservative ones is {rest} W, the ledger's sum {} W",
                pw.injected - pw.dissipated
            );
        }
    }

    /// The force pass's wind power (asked for) has the bits of [`wind_power`], and the pass's forces are
    /// the same with and without it.
    #[test]
    fn the_force_pass_gives_the_wind_power_with_the_ledger_s_bits() {
        let mesh = Mesh::grid([0.4, 0.3], [6, 5]);
        let k = Stiffness { structural: 1000.0, shear: 800.0, bending: 300.0 };
        let mut cloth = Cloth::build(&mesh, &mesh.vertices, 0.1, k, SpringPattern::Stencil);
        cloth.pin(0, 0);
        cloth.pin(3, 0);
        let n = cloth.nodes();
        let x: Vec<DVec3> =
            mesh.vertices.iter().enumerate().map(|(i, p)| *p + 0.02 * DVec3::splat((i as f64).sin())).collect();
        let v: Vec<DVec3> = (0..n).map(|i| DVec3::new((i as f64 * 0.1).cos(), 0.3, -(i as f64).sin())).collect();
        let p = ForceParams {
            gravity: DVec3::new(0.0, -9.81, 0.0),
            damping: 2.0,
            wind: WindNow { velocity: DVec3::new(1.0, -0.5, 3.0), friction: 0.8, enabled: true },
            precision: Precision::F64,
        };
        for (sweep, par) in [(Sweep::of(&cloth), Parallel::No), (Sweep::list(&cloth), Parallel::Yes)] {
            let (mut plain, mut asked) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
            total_forces(&cloth, &sweep, &p, &x, &v, &mut ForceScratch::default(), &mut plain, par);
            let mut scratch = ForceScratch { want_wind_power: true, ..ForceScratch::default() };
            total_forces(&cloth, &sweep, &p, &x, &v, &mut scratch, &mut asked, par);
            assert_eq!(plain, asked);
            assert!(!scratch.want_wind_power, "a pass answers once");
            assert_eq!(scratch.wind_power, Some(wind_power(&cloth, &p, &x, &v)));
            assert!(scratch.wind_power.unwrap().dissipated > 0.0);
        }
    }
}
