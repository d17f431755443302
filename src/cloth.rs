//! The mass-spring cloth: nodes and springs built from a triangle mesh, and the state that changes each step.
//!
//! | quantity      | symbol | unit | where                         |
//! |---------------|--------|------|-------------------------------|
//! | position      | x_i    | m    | [`State::x`]                  |
//! | velocity      | v_i    | m/s  | [`State::v`]                  |
//! | mass          | m_i    | kg   | [`Cloth::mass`]               |
//! | inverse mass  | w_i    | 1/kg | [`Cloth::inv_mass`], 0 pinned |
//! | rest length   | l0_s   | m    | [`Springs::rest`]             |
//! | stiffness     | k_s    | N/m  | [`Springs::stiffness`]        |
//! | air drag      | c_a,i  | N s/m| [`Cloth::air_drag`]           |
//! | spring damping| d_s    | N s/m| [`Cloth::spring_damping`]     |
//!
//! What is fixed after build ([`Cloth`]: springs, rest lengths, masses, triangles, adjacency) is kept apart
//! from what changes every step ([`State`]). Springs are stored as a structure of arrays and sorted by their
//! first node, so a pass over them walks memory forward. Every node also has the list of springs and
//! triangles that touch it ([`Adjacency`]), so forces are *gathered* per node in a fixed order: the sum is the
//! same bit for bit whether one thread or many compute it.
//!
//! Because springs are sorted by their first node `a` (and `a < b`), the springs *leaving* node `i`
//! (`a == i`) are one contiguous run, and every spring *arriving* at `i` (`b == i`) has a smaller index than
//! all of them and comes from at most a bandwidth of nodes back, so a sweep over the nodes in order can
//! compute each spring once and sum it at both nodes in ascending spring order (see
//! [`crate::springs::list`]). The cloth is data only: how its springs are swept is [`crate::springs::Sweep`].
//!
//! **Several cloths** (`[[cloth]]`) are one [`Cloth`] of several [`Part`]s ([`Cloth::join`]): each cloth is
//! built from its own mesh and material as it would be alone, then their nodes are numbered one cloth after
//! the other. Why one cloth and not a list of them: every force, integrator, correction, the ledger, the
//! stability bound and self-collision already work on one set of nodes and springs, and keep working
//! unchanged; the integrators' solves (implicit CG, xpbd sweeps) and self-collision's broad phase span all
//! cloths at once, so contact between cloths is contact between parts of one mesh that share no node (never
//! neighbours). What a cloth's table says of itself stays its own: masses, springs and the air drag per
//! node ([`AirDrag`]: one number while every cloth gives the same, one per node when they differ), and the
//! stretch limit per part ([`crate::corrections::stretch_limit`]), and the spring damping d per spring
//! ([`Cloth::spring_damping`]: `None` while every cloth gives the same d, which the force parameters then
//! carry as one number, [`crate::forces::ForceParams::damping`]; one d per spring when they differ). The
//! recorder splits the parts back out (`world/cloth/<name>`).

use crate::bending::Bending;
use crate::mesh::{Mesh, Topology};
use glam::DVec3;

/// Which role a spring plays; each kind has its own stiffness.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SpringKind {
    /// Along a triangle edge, or to an axis neighbour in the grid stencil.
    Structural,
    /// Along both diagonals of a grid cell (stencil only).
    Shear,
    /// Across a shared edge between opposite vertices, or to the axis neighbour two nodes away (stencil).
    Bending,
}

impl SpringKind {
    /// Every kind, in recording order.
    pub const ALL: [SpringKind; 3] = [SpringKind::Structural, SpringKind::Shear, SpringKind::Bending];

    /// Lower-case name, used in entity paths and summaries.
    pub fn name(self) -> &'static str {
        match self {
            SpringKind::Structural => "structural",
            SpringKind::Shear => "shear",
            SpringKind::Bending => "bending",
        }
    }
}

/// Which springs a grid mesh gets (the scene's `springs` key: `"triangles"` or `"stencil"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SpringPattern {
    /// The seed's layout: one spring per triangle edge, bending springs across shared edges.
    #[default]
    Triangles,
    /// Provot 1995 (`springs = "stencil"`): axis neighbours (structural), both cell diagonals (shear), axis
    /// neighbours two apart (bending).
    Stencil,
}

/// Springs as a structure of arrays. Spring `s` joins nodes `a[s]` and `b[s]`.
#[derive(Clone, Debug, Default)]
pub struct Springs {
    /// First node of each spring.
    pub a: Vec<u32>,
    /// Second node of each spring.
    pub b: Vec<u32>,
    /// Rest length, m, from the initial mesh.
    pub rest: Vec<f64>,
    /// Stiffness k, N/m.
    pub stiffness: Vec<f64>,
    /// Role of each spring.
    pub kind: Vec<SpringKind>,
}

impl Springs {
    /// Number of springs.
    pub fn len(&self) -> usize {
        self.a.len()
    }

    /// True when there are no springs.
    pub fn is_empty(&self) -> bool {
        self.a.is_empty()
    }

    /// Number of springs of one kind.
    pub fn count(&self, kind: SpringKind) -> usize {
        self.kind.iter().filter(|&&k| k == kind).count()
    }
}

/// Compressed per-node lists: for node `i`, entries `start[i]..start[i + 1]` of `items`.
#[derive(Clone, Debug, Default)]
pub struct Csr {
    /// Offsets, one more than the number of nodes.
    pub start: Vec<u32>,
    /// Item indices (spring or triangle), grouped by node, ascending within a node.
    pub items: Vec<u32>,
}

impl Csr {
    fn build(nodes: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) -> Csr {
        let mut start = vec![0u32; nodes + 1];
        for (node, _) in pairs.clone() {
            start[node as usize + 1] += 1;
        }
        for i in 0..nodes {
            // u32 offsets: the scene's node limit (mesh::MAX_NODES) keeps the sums in range; never wrap.
            start[i + 1] = start[i + 1].checked_add(start[i]).expect("per-node lists fit u32 offsets");
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; start[nodes] as usize];
        for (node, item) in pairs {
            items[fill[node as usize] as usize] = item;
            fill[node as usize] += 1;
        }
        Csr { start, items }
    }

    /// The items of node `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.items[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

/// For every node, the springs and triangles touching it.
#[derive(Clone, Debug, Default)]
pub struct Adjacency {
    /// Springs per node.
    pub springs: Csr,
    /// Triangles per node.
    pub triangles: Csr,
}

/// Everything about the cloth that is fixed after build.
#[derive(Clone, Debug, Default)]
pub struct Cloth {
    /// Mass per node, kg.
    pub mass: Vec<f64>,
    /// Inverse mass per node, 1/kg; 0 for pinned nodes.
    pub inv_mass: Vec<f64>,
    /// Which fixer pins each node, if any.
    pub pinned_by: Vec<Option<u32>>,
    /// The springs.
    pub springs: Springs,
    /// Triangles, for rendering, normals and wind.
    pub triangles: Vec<[u32; 3]>,
    /// Per-node spring and triangle lists for deterministic gathering.
    pub adjacency: Adjacency,
    /// Edges used by more than two triangles (they get no bending spring).
    pub non_manifold_edges: usize,
    /// The cloths it is made of ([`Cloth::join`]), in order; one covering everything for a single cloth.
    pub parts: Vec<Part>,
    /// Air drag coefficient c_a of each node, N*s/m (`air_drag`; default 0): see [`crate::forces::drag`].
    pub air_drag: AirDrag,
    /// Spring damping d of each spring, N*s/m, when the cloths joined into this one give different values
    /// ([`Cloth::set_part_damping`]); every pass that damps (forces, the implicit solve's Jacobian, xpbd, the
    /// ledger, the stability bound) then takes spring s's d from entry s, and the cloth takes the list path
    /// ([`crate::springs::Sweep::of`]). `None`: every spring has the one d of
    /// [`crate::forces::ForceParams::damping`] (a single cloth, or several that agree: today's bits and speed).
    pub spring_damping: Option<Vec<f64>>,
    /// Physical bending (`bending_rigidity`): the curvature energy of [`crate::bending`]; empty when the
    /// cloth bends through springs only.
    pub bending: Bending,
}

/// The air drag coefficient c_a of every node, N*s/m. One number when every node has the same (a single
/// cloth, or several that agree): the force pipeline, the implicit solve and the ledger then run exactly as
/// with a scalar. One per node when the cloths of a scene give different values.
#[derive(Clone, Debug, PartialEq)]
pub enum AirDrag {
    /// Every node's c_a, N*s/m.
    Uniform(f64),
    /// Node i's c_a is entry i, N*s/m.
    PerNode(Vec<f64>),
}

impl Default for AirDrag {
    fn default() -> Self {
        AirDrag::Uniform(0.0)
    }
}

impl AirDrag {
    /// Node `i`'s coefficient, N*s/m.
    #[inline(always)]
    pub fn at(&self, i: usize) -> f64 {
        match self {
            AirDrag::Uniform(c) => *c,
            AirDrag::PerNode(c) => c[i],
        }
    }

    /// True when no node has any drag.
    pub fn is_zero(&self) -> bool {
        match self {
            AirDrag::Uniform(c) => *c == 0.0,
            AirDrag::PerNode(c) => c.iter().all(|&c| c == 0.0),
        }
    }

    /// The coefficients of consecutive runs of nodes, `(nodes, c_a)` in order, as one: a single number when
    /// they all agree (bit for bit), else one per node.
    pub fn of_runs(runs: &[(usize, f64)]) -> AirDrag {
        match runs.first() {
            Some(&(_, c)) if runs.iter().all(|r| r.1.to_bits() == c.to_bits()) => AirDrag::Uniform(c),
            None => AirDrag::default(),
            _ => AirDrag::PerNode(runs.iter().flat_map(|&(n, c)| std::iter::repeat_n(c, n)).collect()),
        }
    }

    /// The coefficients of the nodes in `nodes`, one per node (every entry the same for [`AirDrag::Uniform`]).
    pub fn of_nodes(&self, nodes: std::ops::Range<usize>) -> Vec<f64> {
        nodes.map(|i| self.at(i)).collect()
    }
}

/// One cloth of several joined into one [`Cloth`]: contiguous ranges of its nodes, triangles and springs.
/// Parts share no node, triangle or spring, so no force, correction or mesh neighbourhood reaches across
/// them except through contact (self-collision sees two cloths as two parts of one mesh that are never
/// neighbours).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Part {
    /// The cloth's name (`[[cloth]] name`); empty for a single `[cloth]`.
    pub name: String,
    /// Its nodes.
    pub nodes: std::ops::Range<usize>,
    /// Its triangles (their node indices are the joined cloth's).
    pub triangles: std::ops::Range<usize>,
    /// Its springs.
    pub springs: std::ops::Range<usize>,
}

/// What changes every step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct State {
    /// Node positions, m.
    pub x: Vec<DVec3>,
    /// Node velocities, m/s.
    pub v: Vec<DVec3>,
}

/// Stiffness of each spring kind, N/m.
#[derive(Clone, Copy, Debug)]
pub struct Stiffness {
    /// Structural springs.
    pub structural: f64,
    /// Shear springs (stencil).
    pub shear: f64,
    /// Bending springs.
    pub bending: f64,
}

impl Cloth {
    /// Builds nodes and springs from a mesh whose vertices are already placed in the world.
    /// Rest lengths are the distances in `positions`.
    pub fn build(mesh: &Mesh, positions: &[DVec3], node_mass: f64, k: Stiffness, stencil: SpringPattern) -> Cloth {
        let n = positions.len();
        let (list, non_manifold) = spring_list(mesh, stencil);
        let springs: Vec<(u32, u32, SpringKind, f64)> = list
            .into_iter()
            .map(|(a, b, kind)| {
                let stiffness = match kind {
                    SpringKind::Structural => k.structural,
                    SpringKind::Shear => k.shear,
                    SpringKind::Bending => k.bending,
                };
                (a, b, kind, stiffness)
            })
            .collect();
        let mut cloth = Cloth::from_parts(vec![node_mass; n], springs, positions, mesh.triangles.clone());
        cloth.non_manifold_edges = non_manifold;
        cloth
    }

    /// A cloth from explicit parts: node masses (kg), springs `(a, b, kind, k)` and triangles; rest lengths
    /// from `positions`. Springs are sorted by their nodes; duplicates are dropped.
    pub fn from_parts(
        mass: Vec<f64>,
        mut list: Vec<(u32, u32, SpringKind, f64)>,
        positions: &[DVec3],
        triangles: Vec<[u32; 3]>,
    ) -> Cloth {
        let n = mass.len();
        for s in &mut list {
            if s.0 > s.1 {
                *s = (s.1, s.0, s.2, s.3);
            }
        }
        // Sort by first node so a pass over springs walks positions forward; the kind breaks ties so a
        // bending and structural spring between the same two nodes (possible on tiny meshes) both stay.
        list.sort_unstable_by_key(|s| (s.0, s.1, s.2));
        list.dedup_by(|x, y| (x.0, x.1, x.2) == (y.0, y.1, y.2));
        let mut springs = Springs::default();
        for (a, b, kind, k) in list {
            springs.a.push(a);
            springs.b.push(b);
            springs.rest.push(positions[a as usize].distance(positions[b as usize]));
            springs.stiffness.push(k);
            springs.kind.push(kind);
        }
        let spring_pairs = springs.a.iter().zip(&springs.b).enumerate();
        let spring_csr = Csr::build(n, spring_pairs.flat_map(|(s, (&a, &b))| [(a, s as u32), (b, s as u32)]));
        let tri_csr = Csr::build(n, triangles.iter().enumerate().flat_map(|(t, tri)| tri.map(|i| (i, t as u32))));
        Cloth {
            inv_mass: mass.iter().map(|m| 1.0 / m).collect(),
            mass,
            pinned_by: vec![None; n],
            parts: vec![Part {
                name: String::new(),
                nodes: 0..n,
                triangles: 0..triangles.len(),
                springs: 0..springs.len(),
            }],
            adjacency: Adjacency { springs: spring_csr, triangles: tri_csr },
            triangles,
            springs,
            non_manifold_edges: 0,
            air_drag: AirDrag::default(),
            spring_damping: None,
            bending: Bending::default(),
        }
    }

    /// Gives each part ([`Cloth::parts`], in order) its spring damping `d[p]`, N*s/m: none per spring
    /// ([`Cloth::spring_damping`] `None`) when every part has the same d bit for bit, else one d per spring.
    pub fn set_part_damping(&mut self, d: &[f64]) {
        assert_eq!(d.len(), self.parts.len(), "one damping per part");
        self.spring_damping = if d.iter().all(|x| x.to_bits() == d[0].to_bits()) {
            None
        } else {
            let mut per = vec![0.0; self.springs.len()];
            for (part, &dp) in self.parts.iter().zip(d) {
                per[part.springs.clone()].iter_mut().for_each(|e| *e = dp);
            }
            Some(per)
        };
    }

    /// Spring `s`'s damping, N*s/m: its own ([`Cloth::spring_damping`]) or else `d`, the scene's one value.
    #[inline(always)]
    pub fn damping_of(&self, s: usize, d: f64) -> f64 {
        match &self.spring_damping {
            Some(per) => per[s],
            None => d,
        }
    }

    /// Several cloths as one: `(name, cloth, its positions)` in order, nodes numbered one cloth after the
    /// other. Masses, springs (stiffness, rest length, kind) and triangles are each cloth's own with its
    /// node indices shifted, so every node and spring is what it was alone: springs stay sorted by first
    /// node (a cloth's nodes all come after the previous cloth's), and each node's spring and triangle lists
    /// hold the same items in the same order, shifted. Rest lengths are measured again from `positions`,
    /// the same numbers, by the same formula. Pins are kept, and so is each node's air drag.
    pub fn join(cloths: &[(String, Cloth, &[DVec3])]) -> Cloth {
        let mut mass = Vec::new();
        let mut list = Vec::new();
        let mut triangles = Vec::new();
        let mut positions = Vec::new();
        let mut pinned = Vec::new();
        let mut parts = Vec::with_capacity(cloths.len());
        let mut drag: Vec<f64> = Vec::new();
        let mut uniform = Vec::with_capacity(cloths.len());
        let (mut non_manifold, mut spring_start) = (0, 0);
        let mut bending = Bending::default();
        let bends = cloths.iter().any(|(_, c, _)| !c.bending.is_empty());
        for (name, c, x) in cloths {
            if bends {
                let own = if c.bending.is_empty() { Bending::none(c.nodes()) } else { c.bending.clone() };
                bending.append(&own, mass.len() as u32);
            }
            let off = mass.len() as u32;
            let s = &c.springs;
            list.extend((0..s.len()).map(|i| (s.a[i] + off, s.b[i] + off, s.kind[i], s.stiffness[i])));
            let t0 = triangles.len();
            triangles.extend(c.triangles.iter().map(|t| t.map(|i| i + off)));
            mass.extend_from_slice(&c.mass);
            positions.extend_from_slice(x);
            pinned.extend_from_slice(&c.pinned_by);
            drag.extend(c.air_drag.of_nodes(0..c.nodes()));
            uniform.push(match c.air_drag {
                AirDrag::Uniform(a) => Some((c.nodes(), a)),
                AirDrag::PerNode(_) => None,
            });
            non_manifold += c.non_manifold_edges;
            parts.push(Part {
                name: name.clone(),
                nodes: off as usize..mass.len(),
                triangles: t0..triangles.len(),
                springs: spring_start..spring_start + s.len(),
            });
            spring_start += s.len();
        }
        let mut joined = Cloth::from_parts(mass, list, &positions, triangles);
        assert_eq!(joined.springs.len(), spring_start, "the cloths' springs are kept, one for one");
        for (i, p) in pinned.into_iter().enumerate() {
            if let Some(f) = p {
                joined.pin(i, f);
            }
        }
        joined.non_manifold_edges = non_manifold;
        joined.parts = parts;
        joined.bending = bending;
        joined.air_drag = match uniform.into_iter().collect::<Option<Vec<_>>>() {
            Some(runs) => AirDrag::of_runs(&runs),
            None => AirDrag::PerNode(drag),
        };
        joined
    }

    /// The part that holds node `i`.
    pub fn part_of(&self, i: usize) -> usize {
        self.parts.iter().position(|p| p.nodes.contains(&i)).unwrap_or(0)
    }

    /// Number of nodes.
    pub fn nodes(&self) -> usize {
        self.mass.len()
    }

    /// Marks node `i` as held by fixer `f`: it is no longer integrated.
    pub fn pin(&mut self, i: usize, f: u32) {
        self.pinned_by[i] = Some(f);
        self.inv_mass[i] = 0.0;
    }

    /// True when node `i` is held by a fixer.
    #[inline]
    pub fn is_pinned(&self, i: usize) -> bool {
        self.inv_mass[i] == 0.0
    }

    /// Number of pinned nodes.
    pub fn pinned_count(&self) -> usize {
        self.pinned_by.iter().filter(|p| p.is_some()).count()
    }
}

/// The springs a mesh gets with `pattern`, `(a, b, kind)`, and the number of non-manifold edges: Provot's
/// stencil on grids when asked for, else one structural spring per triangle edge and a bending spring
/// across every edge shared by two triangles. Stiffnesses are the caller's ([`Cloth::build`] or
/// [`crate::material`]).
pub fn spring_list(mesh: &Mesh, pattern: SpringPattern) -> (Vec<(u32, u32, SpringKind)>, usize) {
    match (pattern, mesh.grid) {
        (SpringPattern::Stencil, Some((nx, nz))) => (grid_stencil(nx, nz), 0),
        _ => {
            let Topology { edges, bending, non_manifold } = mesh.topology();
            let mut list: Vec<(u32, u32, SpringKind)> =
                edges.into_iter().map(|(a, b)| (a, b, SpringKind::Structural)).collect();
            list.extend(bending.into_iter().map(|(a, b)| (a, b, SpringKind::Bending)));
            (list, non_manifold.len())
        }
    }
}

/// Provot's stencil on an `nx x nz` node grid (vertex `(i, j)` has index `j * nx + i`).
/// How many springs of each kind [`Cloth::build`] makes of a grid of `nx` x `nz` nodes (both at least 3), counted
/// without making them (`drape check` on grids too large to build). With `h = (nx-1) nz` and `v = nx (nz-1)`
/// axis neighbours and `c = (nx-1)(nz-1)` cells:
///
/// ```text
/// triangles  structural h + v + c (every triangle edge), bending h + v + c - 2(nx-1) - 2(nz-1) (interior edges)
/// stencil    structural h + v, shear 2c, bending (nx-2) nz + nx (nz-2)
/// ```
pub fn grid_spring_counts(pattern: SpringPattern, nx: u64, nz: u64) -> [(SpringKind, u64); 3] {
    let (h, v, c) = ((nx - 1) * nz, nx * (nz - 1), (nx - 1) * (nz - 1));
    match pattern {
        SpringPattern::Triangles => [
            (SpringKind::Structural, h + v + c),
            (SpringKind::Shear, 0),
            (SpringKind::Bending, h + v + c - 2 * (nx - 1) - 2 * (nz - 1)),
        ],
        SpringPattern::Stencil => [
            (SpringKind::Structural, h + v),
            (SpringKind::Shear, 2 * c),
            (SpringKind::Bending, (nx - 2) * nz + nx * (nz - 2)),
        ],
    }
}

fn grid_stencil(nx: usize, nz: usize) -> Vec<(u32, u32, SpringKind)> {
    let id = |i: usize, j: usize| crate::mesh::node_id(j * nx + i);
    let mut out = Vec::new();
    for j in 0..nz {
        for i in 0..nx {
            if i + 1 < nx {
                out.push((id(i, j), id(i + 1, j), SpringKind::Structural));
            }
            if j + 1 < nz {
                out.push((id(i, j), id(i, j + 1), SpringKind::Structural));
            }
            if i + 1 < nx && j + 1 < nz {
                out.push((id(i, j), id(i + 1, j + 1), SpringKind::Shear));
                out.push((id(i + 1, j), id(i, j + 1), SpringKind::Shear));
            }
            if i + 2 < nx {
                out.push((id(i, j), id(i + 2, j), SpringKind::Bending));
            }
            if j + 2 < nz {
                out.push((id(i, j), id(i, j + 2), SpringKind::Bending));
            }
        }
    }
    for s in &mut out {
        if s.0 > s.1 {
            *s = (s.1, s.0, s.2);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: Stiffness = Stiffness { structural: 100.0, shear: 50.0, bending: 10.0 };

    /// Two cloths joined: every node, spring and triangle of each is in the joined cloth, shifted by the
    /// nodes before it, with its mass, stiffness, rest length, kind and pin; the parts' ranges cover them in
    /// order; each node's spring and triangle lists are the part's, shifted; no spring joins two cloths.
    #[test]
    fn joining_cloths_keeps_each_one_whole_and_apart() {
        let ma = Mesh::grid([1.0, 1.0], [3, 2]);
        let xa: Vec<DVec3> = ma.vertices.clone();
        let mut a = Cloth::build(&ma, &xa, 0.5, K, SpringPattern::Stencil);
        a.pin(2, 0);
        let mb = Mesh::grid([0.4, 0.6], [2, 4]);
        let xb: Vec<DVec3> = mb.vertices.iter().map(|v| *v + DVec3::new(3.0, 1.0, 0.0)).collect();
        let b = Cloth::build(
            &mb,
            &xb,
            0.25,
            Stiffness { structural: 7.0, shear: 3.0, bending: 1.0 },
            SpringPattern::Triangles,
        );
        a.air_drag = AirDrag::Uniform(0.125);
        let mut b = b;
        b.air_drag = AirDrag::Uniform(0.5);
        let j = Cloth::join(&[("a".into(), a.clone(), &xa[..]), ("b".into(), b.clone(), &xb[..])]);
        let (na, nb) = (a.nodes(), b.nodes());
        // Each node keeps its own cloth's drag: one per node when the cloths differ, one number when they agree.
        assert_eq!(j.air_drag, AirDrag::PerNode([vec![0.125; na], vec![0.5; nb]].concat()));
        b.air_drag = AirDrag::Uniform(0.125);
        let same = Cloth::join(&[("a".into(), a.clone(), &xa[..]), ("b".into(), b.clone(), &xb[..])]);
        assert_eq!(same.air_drag, AirDrag::Uniform(0.125));
        let three = Cloth::join(&[
            ("j".into(), j.clone(), &[xa.clone(), xb.clone()].concat()[..]),
            ("b".into(), b.clone(), &xb[..]),
        ]);
        assert_eq!(three.air_drag, AirDrag::PerNode([vec![0.125; na], vec![0.5; nb], vec![0.125; nb]].concat()));
        b.air_drag = AirDrag::Uniform(0.5);
        assert_eq!(j.nodes(), na + nb);
        assert_eq!(j.parts.len(), 2);
        assert_eq!((j.parts[0].name.as_str(), j.parts[1].name.as_str()), ("a", "b"));
        assert_eq!((j.parts[0].nodes.clone(), j.parts[1].nodes.clone()), (0..na, na..na + nb));
        assert_eq!(j.parts[1].triangles, a.triangles.len()..a.triangles.len() + b.triangles.len());
        assert_eq!(j.parts[1].springs, a.springs.len()..a.springs.len() + b.springs.len());
        for (p, (c, off)) in [(&a, 0usize), (&b, na)].into_iter().enumerate() {
            let part = &j.parts[p];
            assert_eq!(&j.mass[part.nodes.clone()], &c.mass[..]);
            assert_eq!(&j.inv_mass[part.nodes.clone()], &c.inv_mass[..]);
            assert_eq!(&j.pinned_by[part.nodes.clone()], &c.pinned_by[..]);
            for (t, tri) in c.triangles.iter().enumerate() {
                assert_eq!(j.triangles[part.triangles.start + t], tri.map(|i| i + off as u32));
            }
            for s in 0..c.springs.len() {
                let js = part.springs.start + s;
                let (cs, sp) = (&c.springs, &j.springs);
                assert_eq!((sp.a[js], sp.b[js]), (cs.a[s] + off as u32, cs.b[s] + off as u32));
                assert_eq!(
                    (sp.rest[js].to_bits(), sp.stiffness[js], sp.kind[js]),
                    (cs.rest[s].to_bits(), cs.stiffness[s], cs.kind[s])
                );
            }
            for i in 0..c.nodes() {
                let shift = |items: &[u32], by: usize| items.iter().map(|&x| x + by as u32).collect::<Vec<_>>();
                assert_eq!(j.adjacency.springs.of(off + i), shift(c.adjacency.springs.of(i), part.springs.start));
                assert_eq!(j.adjacency.triangles.of(off + i), shift(c.adjacency.triangles.of(i), part.triangles.start));
                assert_eq!(j.part_of(off + i), p);
            }
        }
        assert!((0..j.springs.len()).all(|s| j.part_of(j.springs.a[s] as usize) == j.part_of(j.springs.b[s] as usize)));
        assert_eq!(j.pinned_count(), 1);
        // One cloth alone is one part over everything, unnamed.
        assert_eq!(
            a.parts,
            vec![Part {
                name: String::new(),
                nodes: 0..na,
                triangles: 0..a.triangles.len(),
                springs: 0..a.springs.len()
            }]
        );
    }

    /// Each part's spring damping lands on exactly its own springs; parts that agree keep one number.
    #[test]
    fn each_part_damps_its_own_springs() {
        let ma = Mesh::grid([1.0, 1.0], [3, 2]);
        let mb = Mesh::grid([0.4, 0.6], [2, 4]);
        let (a, b) = (
            Cloth::build(&ma, &ma.vertices, 0.5, K, SpringPattern::Stencil),
            Cloth::build(&mb, &mb.vertices, 0.25, K, SpringPattern::Triangles),
        );
        let mut j =
            Cloth::join(&[("a".into(), a.clone(), &ma.vertices[..]), ("b".into(), b.clone(), &mb.vertices[..])]);
        assert_eq!(j.spring_damping, None);
        j.set_part_damping(&[0.5, 0.5]);
        assert_eq!((j.spring_damping.as_ref(), j.damping_of(3, 0.5)), (None, 0.5));
        j.set_part_damping(&[0.5, 2.0]);
        let (na, nb) = (a.springs.len(), b.springs.len());
        assert_eq!(j.spring_damping, Some([vec![0.5; na], vec![2.0; nb]].concat()));
        assert_eq!((j.damping_of(na - 1, 9.0), j.damping_of(na, 9.0)), (0.5, 2.0));
        // Signed zeros differ in bits: one d per spring (the same forces, but no silent merge).
        j.set_part_damping(&[0.0, -0.0]);
        assert!(j.spring_damping.is_some());
    }

    #[test]
    fn stencil_counts_match_provot_layout() {
        for n in [3usize, 4, 7, 16] {
            let mesh = Mesh::grid([1.0, 1.0], [n - 1, n - 1]);
            let cloth = Cloth::build(&mesh, &mesh.vertices, 1.0, K, SpringPattern::Stencil);
            let s = &cloth.springs;
            assert_eq!(s.count(SpringKind::Structural), 2 * n * (n - 1), "n = {n}");
            assert_eq!(s.count(SpringKind::Shear), 2 * (n - 1) * (n - 1), "n = {n}");
            assert_eq!(s.count(SpringKind::Bending), 2 * n * (n - 2), "n = {n}");
        }
    }

    /// `drape check` counts the springs of grids too large to build with these formulas: they must be what a
    /// build makes, for both patterns and grids that are not square.
    #[test]
    fn grid_spring_counts_are_what_build_makes() {
        for pattern in [SpringPattern::Triangles, SpringPattern::Stencil] {
            for (nx, nz) in [(3usize, 3usize), (3, 5), (6, 4), (9, 9), (17, 3)] {
                let mesh = Mesh::grid([2.0, 1.0], [nx - 1, nz - 1]);
                let cloth = Cloth::build(&mesh, &mesh.vertices, 1.0, K, pattern);
                for (kind, n) in grid_spring_counts(pattern, nx as u64, nz as u64) {
                    assert_eq!(cloth.springs.count(kind) as u64, n, "{pattern:?} {nx} x {nz} nodes: {kind:?}");
                }
            }
        }
    }

    #[test]
    fn springs_are_sorted_with_rest_lengths_and_stiffness_by_kind() {
        let mesh = Mesh::grid([2.0, 2.0], [2, 2]);
        let cloth = Cloth::build(&mesh, &mesh.vertices, 0.5, K, SpringPattern::Stencil);
        let s = &cloth.springs;
        assert!(s.a.windows(2).all(|w| w[0] <= w[1]));
        for i in 0..s.len() {
            assert!(s.a[i] < s.b[i]);
            let expected = match s.kind[i] {
                SpringKind::Structural => 1.0,
                SpringKind::Shear => 2f64.sqrt(),
                SpringKind::Bending => 2.0,
            };
            assert!((s.rest[i] - expected).abs() < 1e-12);
        }
        assert_eq!(s.stiffness[s.kind.iter().position(|&k| k == SpringKind::Shear).unwrap()], 50.0);
        assert_eq!(cloth.mass, vec![0.5; 9]);
    }

    #[test]
    fn adjacency_lists_every_spring_twice_and_every_triangle_thrice() {
        let mesh = Mesh::grid([1.0, 1.0], [3, 3]);
        let cloth = Cloth::build(&mesh, &mesh.vertices, 1.0, K, SpringPattern::Triangles);
        assert_eq!(cloth.adjacency.springs.items.len(), 2 * cloth.springs.len());
        assert_eq!(cloth.adjacency.triangles.items.len(), 3 * cloth.triangles.len());
        for i in 0..cloth.nodes() {
            for &s in cloth.adjacency.springs.of(i) {
                let s = s as usize;
                assert!(cloth.springs.a[s] as usize == i || cloth.springs.b[s] as usize == i);
            }
        }
    }
}
