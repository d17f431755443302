//! The force pipeline: every force on a node, from one place, for both spring engines.
//!
//! | force     | law in        | acts on           | unit | its power (W, [`power`])          |
//! |-----------|---------------|-------------------|------|-----------------------------------|
//! | gravity   | [`gravity`]   | each node         | N    | conservative: -dE_g/dt            |
//! | springs   | [`spring`]    | each spring's ends| N    | elastic -dE_e/dt; damping [`spring::damping_power`] |
//! | wind      | [`wind`]      | each triangle     | N    | [`wind::wind_power`], from the force pass when asked |
//! | air drag  | [`drag`]      | each node         | N    | [`drag::drag_power`]              |
//! | bending   | [`crate::bending`] | each vertex's curvature, gathered per node | N | conservative: -dE_b/dt |
//!
//! The parameters that are one number for the whole scene at an instant (gravity, spring damping, the wind)
//! are [`ForceParams`]; what belongs to nodes and springs (masses, stiffnesses, each node's air drag
//! coefficient, [`crate::cloth::AirDrag`]) is the [`Cloth`]'s.
//!
//! A node's total is built in one fixed order:
//!
//! ```text
//! f_i = finish_i( start_i + springs_i )
//! start_i  = m_i g                                          (NodeForces::start)
//! springs_i = sum of its springs, in the engine's order     (crate::springs: the lattice or the list)
//! finish_i(f) = drag_i( wind_i(f) + bending_i )             (NodeForces::finish)
//! ```
//!
//! The spring engines ([`crate::springs::Sweep`]) only sweep springs; both take the start value and the
//! finish from [`NodeForces`], so a force added here acts on grid cloths and OBJ cloths alike.
//!
//! **Adding a force:** its law in a file of its own in this folder (formula, units, source), a field for its
//! parameters in [`ForceParams`], and one line in [`NodeForces::finish`] (or, for a force that acts on
//! triangles like the wind, a per-triangle pass in [`NodeForces::new`] beside the wind's). Its power goes
//! beside its law and is added in [`power::node_power`] (the energy ledger books it from there; a force that
//! is the gradient of an energy instead adds that energy to [`crate::measure::Energy`]):
//! `power::tests::every_force_s_power_is_in_the_ledger_s_sum` fails until one of the two is done. Corrections
//! applied after a step (fixers, the stretch limiter, colliders) are not forces: see [`crate::corrections`].
//!
//! Determinism: every node's total is summed in one fixed order whatever the thread count (see
//! [`crate::parallel`]).

pub mod drag;
pub mod gravity;
pub mod power;
pub mod spring;
pub mod wind;

pub use power::Power;
pub use spring::spring_force;
pub use wind::{wind_force, WindNow};

use crate::bending::BendingScratch;
use crate::cloth::{AirDrag, Cloth, Csr};
use crate::parallel::{map_into, map_into2, ByBlock, Deliver, EachNode, NodeOut, Parallel};
use crate::springs::kernel::Real;
use crate::springs::lattice::BLOCK;
use crate::springs::{lattice, list, NodeEnds, Sweep};
use glam::DVec3;
use std::ops::Range;

/// The parameters of the force laws at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceParams {
    /// Gravitational acceleration, m/s^2.
    pub gravity: DVec3,
    /// Spring damping d, N*s/m, along each spring (of every spring, unless the cloth gives each its own,
    /// [`Cloth::spring_damping`]).
    pub damping: f64,
    /// The wind.
    pub wind: WindNow,
    /// The precision of the spring pass on a lattice cloth ([`crate::springs::lattice`]).
    pub precision: Precision,
}

/// The float type spring forces are computed in. The state and its integration are always f64.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    /// Double precision (the default).
    #[default]
    F64,
    /// Single precision, on lattice cloths: positions rounded to f32 before the springs are computed, as
    /// Warp does; about twice as fast. Elsewhere spring forces stay f64.
    F32,
}

/// Scratch space for force evaluations: the pending forces of the general sweep (a window per part), the
/// lattice's component arrays and windows, and the wind force per triangle. Sized on first use, then
/// reused: no step allocates.
#[derive(Clone, Debug, Default)]
pub struct ForceScratch {
    /// Pending forces of [`list::sweep`], one window per part.
    pub pending: Vec<DVec3>,
    /// Component arrays and force windows of [`lattice::sweep`] in double precision.
    pub lattice: Vec<f64>,
    /// The same for [`Precision::F32`].
    pub lattice32: Vec<f32>,
    /// Wind force per triangle, a third of it (N).
    pub triangle: Vec<DVec3>,
    /// The bending pass's per-vertex terms.
    pub bending: BendingScratch,
    /// Bending force per node (N).
    pub bending_force: Vec<DVec3>,
    /// Set to have the next pass of [`forces_with`] or [`forces_by_block`] (and only that one: it clears
    /// the flag) also give the wind's power at its state in [`ForceScratch::wind_power`] (the energy
    /// ledger's share of the wind, [`power`]), from its per-triangle pass.
    pub want_wind_power: bool,
    /// The wind's power the last asked-for pass found, W (zero when it did not blow).
    pub wind_power: Option<Power>,
    /// That pass's per-triangle wind powers.
    pub triangle_power: Vec<Power>,
}

/// The forces on single nodes and triangles at one state: where each node's sum starts (gravity) and how
/// it is finished (wind on its triangles, air drag). The one place a node's force is finished, for both
/// spring engines.
pub struct NodeForces<'a> {
    mass: &'a [f64],
    gravity: DVec3,
    v: &'a [DVec3],
    triangles_of: &'a Csr,
    triangle: Option<&'a [DVec3]>,
    air: DVec3,
    drag: &'a AirDrag,
    /// Bending force per node, when the cloth bends physically and the caller wants it.
    bending: Option<&'a [DVec3]>,
    /// Some node has drag (found once here: [`NodeEnds::finishes`] is asked once per block).
    drag_on: bool,
}

impl<'a> NodeForces<'a> {
    /// Computes the wind force of every triangle (a third of it per node) when the wind blows, and the
    /// bending force of every node when `bending` gives its buffers and the cloth bends physically. With
    /// `wind_power`, also the wind's power on every triangle's free nodes into it ([`wind::wind_power`]).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        cloth: &'a Cloth,
        p: &ForceParams,
        x: &[DVec3],
        v: &'a [DVec3],
        triangle: &'a mut Vec<DVec3>,
        bending: Option<(&mut BendingScratch, &'a mut Vec<DVec3>)>,
        wind_power: Option<&mut Vec<Power>>,
        par: Parallel,
    ) -> Self {
        let bending = match bending {
            Some((scratch, f)) if !cloth.bending.is_empty() => {
                cloth.bending.forces(x, scratch, f, par);
                Some(&f[..])
            }
            _ => None,
        };
        let wind_on = p.wind.blows();
        if wind_on {
            triangle.resize(cloth.triangles.len(), DVec3::ZERO);
            let corners = |t: usize| {
                let tri = cloth.triangles[t].map(|i| i as usize);
                (tri.map(|i| x[i]), tri.map(|i| v[i]), tri)
            };
            match wind_power {
                None => map_into(par, triangle, |t, f| {
                    let (pos, vel, _) = corners(t);
                    *f = wind_force(pos, vel, &p.wind) / 3.0;
                }),
                Some(power) => {
                    power.resize(cloth.triangles.len(), Power::ZERO);
                    let w = &cloth.inv_mass;
                    map_into2(par, triangle, power, |t, f, pw| {
                        let (pos, vel, tri) = corners(t);
                        let (force, power) = wind::wind_force_and_power(pos, vel, tri.map(|i| w[i] != 0.0), &p.wind);
                        (*f, *pw) = (force / 3.0, power);
                    });
                }
            }
        }
        NodeForces {
            mass: &cloth.mass,
            gravity: p.gravity,
            v,
            triangles_of: &cloth.adjacency.triangles,
            triangle: wind_on.then_some(&triangle[..]),
            air: p.wind.air_velocity(),
            drag: &cloth.air_drag,
            bending,
            drag_on: !cloth.air_drag.is_zero(),
        }
    }

    /// `f` plus the wind on node `i`'s triangles, in their order.
    #[inline(always)]
    fn add_wind(&self, i: usize, mut f: DVec3) -> DVec3 {
        if let Some(tri_f) = self.triangle {
            for &t in self.triangles_of.of(i) {
                f += tri_f[t as usize];
            }
        }
        f
    }
}

impl NodeEnds for NodeForces<'_> {
    #[inline(always)]
    fn start(&self, i: usize) -> DVec3 {
        gravity::gravity(self.mass[i], self.gravity)
    }

    /// The forces that act on nodes after their springs, in this order (a new one is one line here, and
    /// its "is it on" in [`NodeEnds::finishes`]).
    #[inline(always)]
    fn finish(&self, i: usize, f: DVec3) -> DVec3 {
        let mut f = self.add_wind(i, f);
        if let Some(b) = self.bending {
            f += b[i];
        }
        drag::add_drag(f, self.drag.at(i), self.v[i], self.air)
    }

    #[inline(always)]
    fn finishes(&self) -> bool {
        self.triangle.is_some() || self.drag_on || self.bending.is_some()
    }

    /// Gravity plus the springs a block at a time, component by component (vectorised): the bits of
    /// [`gravity::gravity`] plus the springs, node by node.
    #[inline(always)]
    fn start_block<T: Real>(&self, i0: usize, springs: [&[T]; 3], total: &mut [[f64; BLOCK]; 3], r: Range<usize>) {
        let m = &self.mass[i0 + r.start..i0 + r.end];
        for ((a, out), g) in springs.iter().zip(total.iter_mut()).zip([self.gravity.x, self.gravity.y, self.gravity.z])
        {
            let (a, out) = (&a[r.clone()], &mut out[r.clone()]);
            for t in 0..a.len() {
                out[t] = m[t] * g + a[t].wide();
            }
        }
    }
}

/// Runs the force pipeline on `(x, v)` and calls `node(out, k, i, f_i)` with the total force on every node
/// (N), in node order within each part. Pinned nodes get their force too; integrators ignore it.
#[allow(clippy::too_many_arguments)]
pub fn forces_with<O, N>(
    cloth: &Cloth,
    sweep: &Sweep,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    par: Parallel,
    out: O,
    node: N,
) where
    O: NodeOut,
    N: Fn(&mut O, usize, usize, DVec3) + Sync,
{
    forces_delivered(cloth, sweep, p, x, v, scratch, par, out, EachNode(node))
}

/// [`forces_with`] a block of nodes at a time: `block(out, k0, i0, [f_x, f_y, f_z])` gets the totals of
/// nodes `i0..` (outputs from `out[k0]`), so that an integrator's update is one tight loop. The blocks are
/// consecutive runs of nodes (a single node on cloths without a lattice); the bits are those of
/// [`forces_with`].
#[allow(clippy::too_many_arguments)]
pub fn forces_by_block<O, B>(
    cloth: &Cloth,
    sweep: &Sweep,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    par: Parallel,
    out: O,
    block: B,
) where
    O: NodeOut,
    B: Fn(&mut O, usize, usize, [&[f64]; 3]) + Sync,
{
    forces_delivered(cloth, sweep, p, x, v, scratch, par, out, ByBlock(block))
}

/// The pipeline, handing its totals to `deliver`: the node forces, then the cloth's spring engine.
#[allow(clippy::too_many_arguments)]
fn forces_delivered<O: NodeOut, D: Deliver<O>>(
    cloth: &Cloth,
    sweep: &Sweep,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    par: Parallel,
    out: O,
    deliver: D,
) {
    let n = cloth.nodes();
    assert!(x.len() == n && v.len() == n, "state of {} / {} nodes for a cloth of {n}", x.len(), v.len());
    assert_eq!(sweep.nodes(), n, "the spring engine belongs to another cloth");
    let ForceScratch {
        pending,
        lattice,
        lattice32,
        triangle,
        bending,
        bending_force,
        want_wind_power,
        wind_power,
        triangle_power,
    } = scratch;
    // The wind's power when asked (and it blows: else zero, and nothing to sum).
    let asked = std::mem::take(want_wind_power);
    let blows = p.wind.blows();
    let tp = (asked && blows).then_some(&mut *triangle_power);
    let ends = NodeForces::new(cloth, p, x, v, triangle, Some((bending, bending_force)), tp, par);
    if asked {
        *wind_power = Some(if blows { power::sum_triangles(triangle_power) } else { Power::ZERO });
    }
    let d = p.damping;
    match sweep {
        // Sweep::of gives a cloth with damping per spring the list (the lattice takes one d).
        Sweep::Lattice(_) if cloth.spring_damping.is_some() => panic!("a lattice sweep for springs damped apart"),
        Sweep::Lattice(lat) => match p.precision {
            Precision::F64 => lattice::sweep(lat, x, v, d, par, lattice, &ends, out, deliver),
            Precision::F32 => lattice::sweep(lat, x, v, d, par, lattice32, &ends, out, deliver),
        },
        Sweep::List(springs) => list::sweep(
            springs,
            par,
            pending,
            out,
            |nodes, pending, f| match &cloth.spring_damping {
                None => list::spring_forces(springs, x, v, |_| d, nodes, pending, f),
                Some(per) => list::spring_forces(springs, x, v, |s| per[s], nodes, pending, f),
            },
            |i| ends.start(i),
            |out, k, i, f| {
                let f = ends.finish(i, f);
                deliver.deliver(out, k, i, [&[f.x], &[f.y], &[f.z]])
            },
        ),
    }
}

/// Total force on every node into `out` (N). Pinned nodes get their force too; integrators ignore it.
#[allow(clippy::too_many_arguments)]
pub fn total_forces(
    cloth: &Cloth,
    sweep: &Sweep,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    out: &mut [DVec3],
    par: Parallel,
) {
    forces_with(cloth, sweep, p, x, v, scratch, par, out, |out, k, _, f| out[k] = f);
}

/// Every force but the springs and bending (for schemes that treat both as constraints), N: the
/// pipeline's start value finished, for every node.
pub fn node_forces(
    cloth: &Cloth,
    p: &ForceParams,
    x: &[DVec3],
    v: &[DVec3],
    scratch: &mut ForceScratch,
    out: &mut [DVec3],
    par: Parallel,
) {
    let ends = NodeForces::new(cloth, p, x, v, &mut scratch.triangle, None, None, par);
    map_into(par, out, |i, f| *f = ends.finish(i, ends.start(i)));
}

#[cfg(test)]
pub(crate) mod tests;
