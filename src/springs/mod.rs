//! How springs are swept: the one spring kernel, and the two engines that run it over a cloth.
//!
//! - [`kernel`]: the force law over runs of springs in SIMD lanes (one generic body, AVX or baseline).
//! - [`lattice`]: the fast path, for meshes numbered regularly (every generated grid): springs grouped by
//!   index offset, no index arrays.
//! - [`list`]: the general path, for any mesh: springs sorted by their first node, swept node by node.
//!
//! [`Sweep`] is the engine a cloth gets ([`Sweep::of`] picks the lattice when the springs form one and all
//! share one damping d; a joined cloth whose parts damp differently, [`Cloth::spring_damping`], takes the
//! list, whose kernel reads each spring's d: correct, a little slower, while the lattice's classes keep their
//! one-`d` SIMD body and today's bits). The two
//! paths differ only in how they sweep springs: both start each node from the force pipeline's start
//! value and hand it to the pipeline's finish ([`NodeEnds`], implemented by [`crate::forces::NodeForces`]),
//! so a force added to the pipeline acts on every cloth.

pub mod kernel;
pub mod lattice;
pub mod list;

use crate::cloth::Cloth;
use glam::DVec3;
use kernel::Real;
use lattice::{Lattice, BLOCK};
use list::SpringList;
use std::ops::Range;

/// What the force pipeline does at the two ends of a node's sum: the value it starts from, before any
/// spring (gravity), and what is added once its springs are in (wind, drag, and any force added later).
///
/// A sweep gives node `i` the total `finish(i, start(i) + springs_i)`. The lattice works a block of nodes at a
/// time: it calls [`NodeEnds::start_block`] (the same arithmetic as `start(i) + springs_i`, in SIMD when an
/// implementation provides it), then `finish` on each node unless [`NodeEnds::finishes`] says it would add
/// nothing.
pub trait NodeEnds: Sync {
    /// The force node `i` starts from, N.
    fn start(&self, i: usize) -> DVec3;
    /// Node `i`'s total, from `f`: its start value plus its springs, N.
    fn finish(&self, i: usize, f: DVec3) -> DVec3;
    /// False when [`NodeEnds::finish`] returns its `f` unchanged for every node (nothing to add).
    fn finishes(&self) -> bool {
        true
    }
    /// `total[c][t] = start(i0 + t)[c] + springs[c][t]` for the block entries `t` in `r`, component by
    /// component; node by node unless an implementation does it faster with the same bits.
    fn start_block<T: Real>(&self, i0: usize, springs: [&[T]; 3], total: &mut [[f64; BLOCK]; 3], r: Range<usize>) {
        for t in r {
            let f = self.start(i0 + t) + DVec3::new(springs[0][t].wide(), springs[1][t].wide(), springs[2][t].wide());
            (total[0][t], total[1][t], total[2][t]) = (f.x, f.y, f.z);
        }
    }
}

/// The engine that sweeps a cloth's springs: built once from the cloth, then only read.
#[derive(Clone, Debug)]
pub enum Sweep {
    /// Springs at constant index offsets (see [`lattice`]).
    Lattice(Lattice),
    /// Springs in a list sorted by their first node (see [`list`]).
    List(SpringList),
}

impl Sweep {
    /// The lattice when the cloth's springs form one and share one damping, the list otherwise.
    pub fn of(cloth: &Cloth) -> Sweep {
        if cloth.spring_damping.is_some() {
            return Sweep::list(cloth);
        }
        match Lattice::detect(cloth.nodes(), &cloth.springs) {
            Some(lat) => Sweep::Lattice(lat),
            None => Sweep::list(cloth),
        }
    }

    /// The general path, whatever the mesh (for tests comparing the two paths).
    pub fn list(cloth: &Cloth) -> Sweep {
        Sweep::List(SpringList::new(cloth.nodes(), &cloth.springs))
    }

    /// The lattice, when this is one.
    pub fn lattice(&self) -> Option<&Lattice> {
        match self {
            Sweep::Lattice(lat) => Some(lat),
            Sweep::List(_) => None,
        }
    }

    /// Number of nodes the engine was built for.
    pub fn nodes(&self) -> usize {
        match self {
            Sweep::Lattice(lat) => lat.nodes(),
            Sweep::List(list) => list.nodes(),
        }
    }
}

/// The larger of two values, NaN winning (so a diverged state is never reported as unstrained).
#[inline(always)]
pub fn worse(worst: f64, r: f64) -> f64 {
    if r.is_nan() || r > worst {
        r
    } else {
        worst
    }
}
