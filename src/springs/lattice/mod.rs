//! Springs at constant index offsets: the fast path of the force sweep for meshes numbered regularly, like
//! the generated grids.
//!
//! On a grid numbered row by row every spring `(a, b)`, `a < b`, has one of a few offsets `o = b - a` (for
//! Provot's stencil on `nx` columns: 1, 2, nx - 1, nx, nx + 1 and 2 nx). Grouped by offset the springs form
//! *classes*, and in class `c` the spring at slot `i` joins nodes `i` and `i + o_c`. The spring pass then
//! reads positions and velocities at `i` and `i + o_c`: contiguous memory, no index arrays, a loop the
//! compiler turns into SIMD.
//!
//! ```text
//! per class c, every slot i:  F_c[i] = spring_force(x_i, x_(i+o), v_i, v_(i+o), k_c[i], l0_c[i], d)     N
//!                             (zero where class c has no spring at i)
//! per node j:                 f_j = m_j g + sum over c, in offset order, of (F_c[j] - F_c[j - o_c])       N
//! ```
//!
//! `F_c[i]` is the force on the spring's first node (the second gets `-F_c[i]`), computed with the same
//! operations as [`crate::forces::spring::spring_force`], so every spring force has the same bits as on the general
//! path; only the order in which a node adds up its springs differs (class by class rather than by spring
//! index), so totals agree to rounding. Every node sums in one fixed order and every spring force depends
//! only on the state, so the result has the same bits on any number of threads.
//!
//! The nodes are swept in blocks of [`BLOCK`]. For each block the positions and velocities of its nodes and
//! of the `reach` (largest offset) nodes after it are copied into a structure of arrays; each class's
//! spring forces go into a window that also keeps the last `reach` forces of the block before; then the
//! block's nodes gather. A thread's part of the nodes starts `reach` nodes early (its halo), so that it
//! computes the springs arriving in it from the part before.
//!
//! Every spring of a lattice has the one damping `d` of the force parameters. A joined cloth whose cloths
//! give different spring damping ([`crate::cloth::Cloth::spring_damping`]) is never swept here
//! ([`super::Sweep::of`] gives it the list, whose kernel reads each spring's d): correct, about twice as
//! slow per spring, and it leaves this path's SIMD body and bits as they are for one cloth and for cloths
//! that agree. (Splitting each class's runs at the parts' node ranges, one d per run, would keep the lattice
//! for them; not done.)
//!
//! Files: this one detects a lattice and holds its classes; `sweep.rs` is the force sweep (the spring kernel
//! of [`super::kernel`] per class, then each node gathers and the force pipeline finishes it); `measure.rs`
//! the per-frame measures (elastic energy, stretch); `jacobian.rs` the implicit integrator's linearised
//! springs and their products.

mod jacobian;
mod measure;
mod sweep;

pub use jacobian::{Jacobian, Matrix};
pub use sweep::sweep;

use super::kernel::Real;
use crate::cloth::{SpringKind, Springs};
use crate::parallel::Parallel;

/// At most this many offsets make a lattice (a grid stencil has six).
const MAX_CLASSES: usize = 8;

/// Nodes per block of the sweep.
pub const BLOCK: usize = 2048;

/// The springs of a cloth grouped by index offset. Built once, only read afterwards.
#[derive(Clone, Debug, Default)]
pub struct Lattice {
    nodes: usize,
    reach: usize,
    classes: Vec<Class>,
}

/// The springs of one offset: slot `i` joins nodes `i` and `i + offset`.
#[derive(Clone, Debug, Default)]
pub struct Class {
    offset: usize,
    /// Stiffness per slot, N/m (0 where there is no spring).
    stiffness: Vec<f64>,
    /// Rest length per slot, m; NaN where there is no spring.
    rest: Vec<f64>,
    /// 1 / l0^2 per slot, 1/m^2; 0 where there is no spring or l0 = 0 (the stretch ratio without a division).
    inv_rest2: Vec<f64>,
    /// The kind of every spring of the class, when they all have one.
    kind: Option<SpringKind>,
    /// The same in single precision, for [`Precision::F32`](crate::forces::Precision::F32).
    stiffness32: Vec<f32>,
    rest32: Vec<f32>,
}

impl Lattice {
    /// Groups `springs` (on `nodes` nodes, `a < b`) by offset, when that describes them well: at most
    /// `MAX_CLASSES` (8) offsets, at most one spring per slot, and at least half the slots used (so that the
    /// empty slots cost less than the indices they save). `None` otherwise.
    pub fn detect(nodes: usize, springs: &Springs) -> Option<Lattice> {
        let mut offsets: Vec<usize> = Vec::new();
        for (&a, &b) in springs.a.iter().zip(&springs.b) {
            let o = (b as usize).checked_sub(a as usize).filter(|&o| o > 0 && o < nodes)?;
            if !offsets.contains(&o) {
                if offsets.len() == MAX_CLASSES {
                    return None;
                }
                offsets.push(o);
            }
        }
        offsets.sort_unstable();
        let slots: usize = offsets.iter().map(|o| nodes - o).sum();
        if springs.is_empty() || 2 * springs.len() < slots {
            return None;
        }
        let mut classes: Vec<Class> = offsets
            .iter()
            .map(|&o| Class {
                offset: o,
                stiffness: vec![0.0; nodes - o],
                rest: vec![f64::NAN; nodes - o],
                inv_rest2: Vec::new(),
                ..Default::default()
            })
            .collect();
        let mut seen = vec![false; classes.len()];
        for s in 0..springs.len() {
            let (a, o) = (springs.a[s] as usize, (springs.b[s] - springs.a[s]) as usize);
            let c = offsets.binary_search(&o).ok()?;
            let first = !std::mem::replace(&mut seen[c], true);
            let class = &mut classes[c];
            if !class.rest[a].is_nan() || springs.rest[s].is_nan() {
                return None;
            }
            class.rest[a] = springs.rest[s];
            class.stiffness[a] = springs.stiffness[s];
            class.kind = match (first, class.kind) {
                (true, _) => Some(springs.kind[s]),
                (false, Some(k)) if k == springs.kind[s] => Some(k),
                _ => None,
            };
        }
        for c in &mut classes {
            c.stiffness32 = c.stiffness.iter().map(|&k| k as f32).collect();
            c.rest32 = c.rest.iter().map(|&l| l as f32).collect();
            c.inv_rest2 = c.rest.iter().map(|&l| if l > 0.0 { 1.0 / (l * l) } else { 0.0 }).collect();
        }
        Some(Lattice { nodes, reach: offsets.last().copied().unwrap_or(0), classes })
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// The offsets, ascending.
    pub fn offsets(&self) -> Vec<usize> {
        self.classes.iter().map(|c| c.offset).collect()
    }

    /// Number of parts a sweep is cut into: one per thread, each at least eight reaches and two blocks long
    /// (below that the halo and waking a thread cost more than the thread gains).
    fn parts(&self, par: Parallel) -> usize {
        match par {
            Parallel::No => 1,
            Parallel::Yes => {
                let min_part = (8 * self.reach).max(2 * BLOCK);
                rayon::current_num_threads().min(self.nodes / min_part).max(1)
            }
        }
    }

    /// Floats of scratch one part needs.
    fn part_scratch(&self) -> usize {
        6 * (BLOCK + self.reach) + 3 * self.classes.len() * (self.reach + BLOCK) + 3 * BLOCK
    }
}

/// A class's stiffness and rest lengths in the precision the spring pass computes in.
pub trait ClassArrays: Real {
    /// Stiffness (N/m) and rest length (m) per slot.
    fn arrays(c: &Class) -> (&[Self], &[Self]);
}

impl ClassArrays for f64 {
    fn arrays(c: &Class) -> (&[f64], &[f64]) {
        (&c.stiffness, &c.rest)
    }
}

impl ClassArrays for f32 {
    fn arrays(c: &Class) -> (&[f32], &[f32]) {
        (&c.stiffness32, &c.rest32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloth::{Cloth, SpringPattern, Stiffness};
    use crate::mesh::Mesh;
    use glam::DVec3;

    const K: Stiffness = Stiffness { structural: 100.0, shear: 50.0, bending: 10.0 };

    #[test]
    fn a_stencil_grid_is_six_classes_with_every_spring_in_its_slot() {
        let mesh = Mesh::grid([1.0, 1.0], [9, 6]);
        let cloth = Cloth::build(&mesh, &mesh.vertices, 1.0, K, SpringPattern::Stencil);
        let lat = Lattice::detect(cloth.nodes(), &cloth.springs).expect("a lattice");
        assert_eq!(lat.offsets(), vec![1, 2, 9, 10, 11, 20]);
        let s = &cloth.springs;
        let mut filled = 0;
        for class in &lat.classes {
            for i in 0..class.rest.len() {
                if class.rest[i].is_nan() {
                    continue;
                }
                filled += 1;
                let j = (0..s.len()).find(|&j| s.a[j] as usize == i && s.b[j] as usize == i + class.offset).unwrap();
                assert_eq!((class.rest[i], class.stiffness[i]), (s.rest[j], s.stiffness[j]));
                assert_eq!((class.rest32[i], class.stiffness32[i]), (s.rest[j] as f32, s.stiffness[j] as f32));
            }
        }
        assert_eq!(filled, s.len());
    }

    #[test]
    fn a_triangle_grid_is_a_lattice_and_a_shuffled_mesh_is_not() {
        let mesh = Mesh::grid([1.0, 1.0], [8, 8]);
        let grid = Cloth::build(&mesh, &mesh.vertices, 1.0, K, SpringPattern::Triangles);
        assert!(Lattice::detect(grid.nodes(), &grid.springs).is_some());
        // The same grid with its nodes numbered out of order: offsets everywhere.
        let n = mesh.vertices.len();
        let new = |i: u32| ((i as usize * 37) % n) as u32;
        let mut shuffled = mesh.clone();
        shuffled.grid = None;
        shuffled.triangles = mesh.triangles.iter().map(|t| t.map(new)).collect();
        for (i, p) in mesh.vertices.iter().enumerate() {
            shuffled.vertices[new(i as u32) as usize] = *p;
        }
        let scrambled = Cloth::build(&shuffled, &shuffled.vertices, 1.0, K, SpringPattern::Triangles);
        assert!(Lattice::detect(scrambled.nodes(), &scrambled.springs).is_none());
    }

    #[test]
    fn two_springs_in_one_slot_are_no_lattice() {
        let p = [DVec3::ZERO, DVec3::X, DVec3::X * 2.0];
        let springs = vec![
            (0, 1, SpringKind::Structural, 1.0),
            (0, 1, SpringKind::Bending, 1.0),
            (1, 2, SpringKind::Structural, 1.0),
        ];
        let two = Cloth::from_parts(vec![1.0; 3], springs, &p, vec![]);
        assert!(Lattice::detect(3, &two.springs).is_none());
        let single = vec![(0, 1, SpringKind::Structural, 1.0), (1, 2, SpringKind::Structural, 1.0)];
        let one = Cloth::from_parts(vec![1.0; 3], single, &p, vec![]);
        assert_eq!(Lattice::detect(3, &one.springs).unwrap().offsets(), vec![1]);
    }
}
