//! Cloth as a material: masses, spring stiffnesses and damping derived from physical quantities, so that the
//! same fabric behaves the same at any resolution and on any triangulation.
//!
//! | quantity           | symbol | unit  | scene key          | replaces (per node / per spring) |
//! |--------------------|--------|-------|--------------------|----------------------------------|
//! | areal density      | rho    | kg/m^2| `density`          | `node_mass` (kg)                 |
//! | stretch modulus    | E      | N/m   | `stretch_modulus`  | `stiffness` (N/m)                |
//! | shear modulus      | G      | N/m   | `shear_modulus`    | `shear_stiffness` (N/m, stencil) |
//! | bending rigidity   | B      | N*m   | `bending_rigidity` | `bending_stiffness` (N/m): springs |
//! | damping ratio      | zeta   | 1     | `damping_ratio`    | `damping` (N*s/m)                |
//!
//! E and G are membrane moduli: Young's and shear modulus times thickness (force per unit width per unit
//! strain). B is the flexural rigidity per unit width (Kawabata's B, Peirce's G).
//!
//! # Lumped mass
//!
//! ```text
//! m_i = rho * sum over the triangles t of node i of A_t / 3          (kg; A_t the rest area, m^2)
//! ```
//!
//! so sum_i m_i = rho * A exactly, on grids and OBJ meshes alike.
//!
//! # Membrane stiffness of a spring lattice
//!
//! A spring of stiffness k, rest length L and direction n, under a small uniform strain eps, stretches by
//! L n.eps.n, and stores k L^2 (n.eps.n)^2 / 2. Summed over the springs of one cell of area A, the energy
//! per area is eps : C : eps / 2 with the membrane stiffness tensor
//!
//! ```text
//! C_ijkl = (1 / A) * sum over springs k L^2 n_i n_j n_k n_l                    (N/m)
//! ```
//!
//! Both of drape's grid patterns are Bravais lattices (every node has the same springs), so the uniform
//! (affine) strain is the exact equilibrium of the lattice under uniform stress and C is the patch's exact
//! linearised stiffness. In Voigt form (xx, zz, 2xz), for square cells of side a:
//!
//! **Triangles** (`springs = "triangles"`, and the mesh's own triangulation): per cell one x edge and one z
//! edge (k_a), one diagonal along (1, -1) (k_d, length a sqrt 2), and three bending pairs across the edges
//! (along (-1, 2), (2, -1) and (1, 1)). Without the bending springs:
//!
//! ```text
//! C11 = C22 = k_a + k_d / 2,   C12 = C66 = k_d / 2,   C16 = C26 = -k_d / 2
//! uniaxial stress T along x:   eps_xx = T / k_a,  eps_zz = 0,  gamma_xz = T / k_a
//! ```
//!
//! The diagonal couples stretch to shear, and under uniaxial stress the shear takes it all up: the
//! stretch along an axis is T / k_a exactly, Poisson's ratio is 0. (With the shear held, as between two
//! clamps, C11 - C12^2 / C22 = 1.2 k_a for k_d = k_a / 2 and Poisson's ratio 0.2: the factor a clamped
//! test would see.) Van Gelder (1998) gives every edge e
//!
//! ```text
//! k_e = E * (sum of the rest areas of the triangles sharing e) / |e|^2
//! ```
//!
//! which on this grid is k_a = E (interior axis edges: two triangles of a^2 / 2), k_d = E / 2, and E / 2 on
//! the boundary edges (one triangle). So the stretch under uniaxial tension is T / E at any a: exactly E.
//! Its implied shear modulus is 1 / (1 / C66 + 2 / k_a) = E / 6; `shear_modulus` does not apply to this
//! pattern. On irregular meshes Van Gelder's rule is not exact (no spring-only rule is), but it converges
//! to an isotropic membrane of about E; the tests measure it on a scrambled mesh.
//!
//! **Stencil** (`springs = "stencil"`, Provot 1995): per node the x and z axis springs (k_a), both cell
//! diagonals (k_s), and the axis springs two apart (k_b, length 2a). The two diagonals cancel each
//! other's shear coupling:
//!
//! ```text
//! C11 = C22 = k_a + k_s + 4 k_b,   C12 = C66 = k_s,   C16 = C26 = 0
//! uniaxial modulus  E_x = C11 - C12^2 / C22,   Poisson's ratio nu = C12 / C22,   shear modulus = C66
//! ```
//!
//! Given E and G drape sets k_s = G and C = (E + sqrt(E^2 + 4 G^2)) / 2, so that C - G^2 / C = E, and
//! k_a = C - G - 4 k_b (the bending springs' in-plane share is taken off the axis springs). For cells of
//! dx by dz the same sums give, per cell area A = dx dz and diagonal length L_d = sqrt(dx^2 + dz^2):
//!
//! ```text
//! k_s = G A L_d^2 / (2 dx^2 dz^2)
//! k_x = (C - G dx^2 / dz^2 - 4 k_bx dx / dz) dz / dx,   k_z likewise with dx and dz swapped
//! ```
//!
//! Axis and two-apart springs on the grid's border carry half a cell's width: half the stiffness.
//! Every k is the same at every resolution for square cells (a membrane's springs are scale-free), which is
//! why refining no longer turns the fabric into rubber.
//!
//! # Bending
//!
//! `bending_rigidity` B (N*m) is not mapped onto springs: the cloth gets the curvature energy of
//! [`crate::bending`], E = sum_i (B / (2 A_i)) |l_i - r_i u_i|^2 with l_i the cotangent Laplacian of the
//! positions, which stores B kappa^2 / 2 per unit area at every curvature, resolution and angle (Bergou et al.
//! 2006's quadratic model in its vertex form; the derivation and the measurements behind the choice are in
//! that module). Such a cloth has no bending springs on either pattern; the stencil's axis springs then take
//! no bending share (k_b = 0 below). `bending_stiffness` (N/m, per spring) still gives the seed's springs.
//!
//! # Damping
//!
//! Kelvin-Voigt: the membrane's viscous stress is tau times its elastic stress rate, so a stretch wave of
//! angular frequency w has damping ratio zeta(w) = tau w / 2 whatever the mesh. drape's spring damping d
//! (N*s/m) is one number for all springs, and like k it is scale-free in 2D; it is chosen so that the
//! direction-averaged viscous tensor is tau times the direction-averaged elastic one (the average of
//! n_theta^4 over directions is 3/8 for every spring, so the ratio is a weighted mean of k):
//!
//! ```text
//! d = tau * k_mean,   k_mean = sum_s k_s L_s^2 / sum_s L_s^2
//! tau = 2 zeta / w_ref,   w_ref = 2 pi sqrt(E / rho) / lambda_ref,   lambda_ref = 1 m
//! ```
//!
//! `damping_ratio` zeta is thus the fraction of critical damping of a stretch wave 1 m long; a wave of
//! length lambda is damped zeta (1 m / lambda), at every resolution.

pub mod presets;

use crate::bending::Bending;
use crate::cloth::{spring_list, Cloth, SpringKind, SpringPattern, Stiffness};
use crate::mesh::Mesh;
use glam::DVec3;

/// Standard gravity, m/s^2: the g of Peirce's bending length (a material property, not the scene's).
pub const G0: f64 = 9.80665;

/// The wavelength whose stretch wave `damping_ratio` refers to, m.
pub const DAMPING_WAVELENGTH: f64 = 1.0;

/// Above this structural strain a run warns that the cloth behaves like rubber.
pub const RUBBER_STRAIN: f64 = 0.3;

/// How a scene gave one quantity: per node or spring (the seed's keys), or as a material property.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Given {
    /// `node_mass` (kg), `stiffness`, `shear_stiffness`, `bending_stiffness` (N/m) or `damping` (N*s/m).
    PerItem(f64),
    /// `density` (kg/m^2), `stretch_modulus`, `shear_modulus` (N/m), `bending_rigidity` (N*m) or
    /// `damping_ratio` (1).
    Physical(f64),
}

impl Given {
    /// True for a material property.
    pub fn is_physical(self) -> bool {
        matches!(self, Given::Physical(_))
    }
}

/// The cloth's material as the scene gave it, quantity by quantity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClothMaterial {
    /// Mass: per node or density.
    pub mass: Given,
    /// Structural springs: per spring or stretch modulus.
    pub stretch: Given,
    /// Shear springs of the stencil: per spring or shear modulus.
    pub shear: Given,
    /// Bending springs: per spring or bending rigidity.
    pub bending: Given,
    /// Spring damping: per spring or damping ratio.
    pub damping: Given,
}

/// One quantity of a cloth's material and its two keys: per node or per spring (the seed's), or the material
/// property. The scene check ([`crate::scene`]), the recording's properties and the docs name the keys from
/// [`ClothMaterial::QUANTITIES`], their one list.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Quantity {
    /// The per-node or per-spring key, e.g. `stiffness`.
    pub per_item: &'static str,
    /// The material property's key, e.g. `stretch_modulus`.
    pub physical: &'static str,
    /// What it is, for messages ("stretch stiffness").
    pub what: &'static str,
    /// Whether it must be above zero (a mass), or may be zero.
    pub positive: bool,
}

impl ClothMaterial {
    /// The quantities in the order of [`ClothMaterial::given`]: mass, stretch, shear, bending, damping.
    pub const QUANTITIES: [Quantity; 5] = [
        Quantity { per_item: "node_mass", physical: "density", what: "mass", positive: true },
        Quantity { per_item: "stiffness", physical: "stretch_modulus", what: "stretch stiffness", positive: false },
        Quantity { per_item: "shear_stiffness", physical: "shear_modulus", what: "shear stiffness", positive: false },
        Quantity {
            per_item: "bending_stiffness",
            physical: "bending_rigidity",
            what: "bending stiffness",
            positive: false,
        },
        Quantity { per_item: "damping", physical: "damping_ratio", what: "damping", positive: false },
    ];

    /// Each quantity as given, in the order of [`ClothMaterial::QUANTITIES`].
    pub fn given(&self) -> [Given; 5] {
        [self.mass, self.stretch, self.shear, self.bending, self.damping]
    }

    /// Each quantity with its keys.
    pub fn keyed(&self) -> impl Iterator<Item = (Quantity, Given)> {
        Self::QUANTITIES.into_iter().zip(self.given())
    }

    /// True when every quantity is given per node or per spring: the cloth is built exactly as before.
    pub fn per_item_only(&self) -> bool {
        !self.given().iter().any(|g| g.is_physical())
    }
}

/// A cloth built from a material, and the spring damping it implies.
pub struct Built {
    /// Nodes and springs.
    pub cloth: Cloth,
    /// Spring damping d, N*s/m.
    pub damping: f64,
}

/// Builds the cloth of `mesh` (placed at `positions`) with springs of `pattern` from `material`.
/// Errors are messages about the material (the caller names the key).
pub fn build(
    mesh: &Mesh,
    positions: &[DVec3],
    pattern: SpringPattern,
    material: &ClothMaterial,
) -> Result<Built, String> {
    let per = |g: Given| match g {
        Given::PerItem(v) => v,
        Given::Physical(_) => 0.0,
    };
    if material.per_item_only() {
        let k =
            Stiffness { structural: per(material.stretch), shear: per(material.shear), bending: per(material.bending) };
        let cloth = Cloth::build(mesh, positions, per(material.mass), k, pattern);
        return Ok(Built { cloth, damping: per(material.damping) });
    }
    let mass = match material.mass {
        Given::PerItem(m) => vec![m; positions.len()],
        Given::Physical(rho) => lumped_masses(&mesh.triangles, positions, rho),
    };
    let area = total_area(&mesh.triangles, positions);
    let rho = mass.iter().sum::<f64>() / area;
    let (mut list, non_manifold) = spring_list(mesh, pattern);
    if material.bending.is_physical() {
        list.retain(|s| s.2 != SpringKind::Bending);
    }
    let grid = match (pattern, mesh.grid) {
        (SpringPattern::Stencil, Some(g)) => Some(g),
        _ => None,
    };
    let stiffness = match grid {
        Some(g) => stencil_stiffness(&list, positions, g, material)?,
        None => triangle_stiffness(&list, &mesh.triangles, positions, material),
    };
    let springs: Vec<(u32, u32, SpringKind, f64)> =
        list.iter().zip(&stiffness).map(|(&(a, b, kind), &k)| (a, b, kind, k)).collect();
    let mut cloth = Cloth::from_parts(mass, springs, positions, mesh.triangles.clone());
    cloth.non_manifold_edges = non_manifold;
    if let Given::Physical(b) = material.bending {
        cloth.bending = Bending::new(&mesh.triangles, positions, b.max(0.0));
    }
    let damping = match material.damping {
        Given::PerItem(d) => d,
        Given::Physical(zeta) => {
            let e = match material.stretch {
                Given::Physical(e) => e,
                Given::PerItem(_) => effective_stretch_modulus(&cloth, mesh, positions, pattern),
            };
            zeta * damping_per_ratio(&cloth, e, rho)
        }
    };
    Ok(Built { cloth, damping })
}

/// Lumped masses: each node gets `rho` times a third of the area of each of its triangles, kg.
pub fn lumped_masses(triangles: &[[u32; 3]], x: &[DVec3], rho: f64) -> Vec<f64> {
    let mut m = vec![0.0; x.len()];
    for t in triangles {
        let share = rho * triangle_area(t, x) / 3.0;
        for &i in t {
            m[i as usize] += share;
        }
    }
    m
}

/// Area of triangle `t` over positions `x`, m^2.
pub fn triangle_area(t: &[u32; 3], x: &[DVec3]) -> f64 {
    let [a, b, c] = t.map(|i| x[i as usize]);
    0.5 * (b - a).cross(c - a).length()
}

/// Total area of the triangles, m^2.
pub fn total_area(triangles: &[[u32; 3]], x: &[DVec3]) -> f64 {
    triangles.iter().map(|t| triangle_area(t, x)).sum()
}

/// Peirce's curvature 1 / c = (rho g0 / B)^(1/3), 1/m.
pub fn reference_curvature(rho: f64, b: f64) -> f64 {
    (rho * G0 / b).cbrt()
}

/// Van Gelder's structural springs and hinge bending springs, for triangle-edge springs (any mesh).
fn triangle_stiffness(
    list: &[(u32, u32, SpringKind)],
    triangles: &[[u32; 3]],
    x: &[DVec3],
    material: &ClothMaterial,
) -> Vec<f64> {
    // Every edge with the triangles beside it: (edge, opposite vertex, triangle area), sorted.
    let mut half: Vec<((u32, u32), u32, f64)> = Vec::with_capacity(3 * triangles.len());
    for t in triangles {
        let area = triangle_area(t, x);
        let [a, b, c] = *t;
        for (p, q, o) in [(a, b, c), (b, c, a), (c, a, b)] {
            half.push(((p.min(q), p.max(q)), o, area));
        }
    }
    half.sort_unstable_by_key(|h| (h.0, h.1));
    list.iter()
        .map(|&(a, b, kind)| match kind {
            SpringKind::Structural => match material.stretch {
                Given::PerItem(k) => k,
                Given::Physical(e) => {
                    let first = half.partition_point(|h| h.0 < (a, b));
                    let area: f64 = half[first..].iter().take_while(|h| h.0 == (a, b)).map(|h| h.2).sum();
                    e * area / x[a as usize].distance_squared(x[b as usize])
                }
            },
            SpringKind::Bending => match material.bending {
                Given::PerItem(k) => k,
                // A physical rigidity bends through crate::bending: its cloth has no bending springs.
                Given::Physical(_) => 0.0,
            },
            SpringKind::Shear => match material.shear {
                Given::PerItem(k) => k,
                Given::Physical(g) => g,
            },
        })
        .collect()
}

/// Provot's stencil from E, G and B (module docs), on a grid of `nodes = (nx, nz)` nodes per side.
fn stencil_stiffness(
    list: &[(u32, u32, SpringKind)],
    x: &[DVec3],
    (nx, nz): (usize, usize),
    material: &ClothMaterial,
) -> Result<Vec<f64>, String> {
    let dx = x[0].distance(x[1]);
    let dz = x[0].distance(x[nx]);
    let area = dx * dz;
    // Bending springs along x and z, interior.
    // A physical rigidity bends through crate::bending: no bending springs.
    let (kbx, kbz) = match material.bending {
        Given::PerItem(k) => (k, k),
        Given::Physical(_) => (0.0, 0.0),
    };
    let e = match material.stretch {
        Given::Physical(e) => Some(e),
        Given::PerItem(_) => None,
    };
    let g = match (material.shear, e) {
        (Given::Physical(g), _) => g,
        (Given::PerItem(k), _) => k * 2.0 * dx * dx * dz * dz / (area * (dx * dx + dz * dz)),
    };
    let ks = match material.shear {
        Given::PerItem(k) => k,
        Given::Physical(g) => g * area * (dx * dx + dz * dz) / (2.0 * dx * dx * dz * dz),
    };
    let (kx, kz) = match (material.stretch, e) {
        (Given::PerItem(k), _) => (k, k),
        (_, Some(e)) => {
            let c = 0.5 * (e + (e * e + 4.0 * g * g).sqrt());
            let kx = (c - g * dx * dx / (dz * dz) - 4.0 * kbx * dx / dz) * dz / dx;
            let kz = (c - g * dz * dz / (dx * dx) - 4.0 * kbz * dz / dx) * dx / dz;
            if kx <= 0.0 || kz <= 0.0 {
                return Err(format!(
                    "cells of {dx:.3e} x {dz:.3e} m leave the stencil's axis springs no stiffness for stretch_modulus \
                     {e} N/m with shear_modulus {g} N/m and these bending springs; use squarer or larger cells, a \
                     smaller shear_modulus or bending_rigidity"
                ));
            }
            (kx, kz)
        }
        (Given::Physical(_), None) => unreachable!("a physical stretch has a modulus"),
    };
    Ok(list
        .iter()
        .map(|&(a, b, kind)| {
            let (a, b) = (a as usize, b as usize);
            let (i, j) = (a % nx, a / nx);
            let along_x = match kind {
                SpringKind::Structural => b - a == 1,
                SpringKind::Bending => b - a == 2 && nx > 2,
                SpringKind::Shear => false,
            };
            // A spring along the border carries half a cell's width.
            let border = if along_x { j == 0 || j == nz - 1 } else { i == 0 || i == nx - 1 };
            let half = if border { 0.5 } else { 1.0 };
            match kind {
                SpringKind::Shear => ks,
                SpringKind::Structural if material.stretch.is_physical() => half * if along_x { kx } else { kz },
                SpringKind::Structural => kx,
                SpringKind::Bending if material.bending.is_physical() => half * if along_x { kbx } else { kbz },
                SpringKind::Bending => kbx,
            }
        })
        .collect())
}

/// The spring damping (N*s/m) for a damping ratio of 1 with stretch modulus `e` (N/m) and density `rho`:
/// tau k_mean with tau = 2 / w_ref (module docs).
pub fn damping_per_ratio(cloth: &Cloth, e: f64, rho: f64) -> f64 {
    let s = &cloth.springs;
    let (mut kl2, mut l2) = (0.0, 0.0);
    for i in 0..s.len() {
        let r2 = s.rest[i] * s.rest[i];
        kl2 += s.stiffness[i] * r2;
        l2 += r2;
    }
    if l2 == 0.0 || e <= 0.0 {
        return 0.0;
    }
    let omega = 2.0 * std::f64::consts::PI * (e / rho).sqrt() / DAMPING_WAVELENGTH;
    2.0 / omega * kl2 / l2
}

/// The stretch modulus a built cloth has, N/m: on grids the uniaxial modulus of the module docs from its
/// interior springs; on other meshes the median of Van Gelder's rule read backwards, k_e |e|^2 / (sum of
/// areas), over the structural springs.
pub fn effective_stretch_modulus(cloth: &Cloth, mesh: &Mesh, x: &[DVec3], pattern: SpringPattern) -> f64 {
    let s = &cloth.springs;
    let k_of = |kind: SpringKind, off: u32, from: u32| {
        (0..s.len()).find(|&i| s.kind[i] == kind && s.a[i] == from && s.b[i] == from + off).map(|i| s.stiffness[i])
    };
    if let Some((nx, nz)) = mesh.grid {
        // An interior node, so its springs are not on the border.
        let from = ((nz / 2) * nx + nx / 2 - 1) as u32;
        let nx32 = nx as u32;
        let dx = x[0].distance(x[1]);
        let dz = x[0].distance(x[nx]);
        match pattern {
            SpringPattern::Triangles => {
                return k_of(SpringKind::Structural, 1, from).unwrap_or(0.0);
            }
            SpringPattern::Stencil => {
                let ka = k_of(SpringKind::Structural, 1, from).unwrap_or(0.0) * dx / dz;
                let kb = k_of(SpringKind::Bending, 2, from).unwrap_or(0.0) * 4.0 * dx / dz;
                let ks = k_of(SpringKind::Shear, nx32 + 1, from).unwrap_or(0.0);
                let l2 = dx * dx + dz * dz;
                let c11 = ka + kb + 2.0 * ks * dx.powi(4) / (l2 * dx * dz);
                let c12 = 2.0 * ks * dx * dx * dz * dz / (l2 * dx * dz);
                let kaz = k_of(SpringKind::Structural, nx32, from).unwrap_or(0.0) * dz / dx;
                let kbz = k_of(SpringKind::Bending, 2 * nx32, from).unwrap_or(0.0) * 4.0 * dz / dx;
                let c22 = kaz + kbz + 2.0 * ks * dz.powi(4) / (l2 * dx * dz);
                return if c22 > 0.0 { c11 - c12 * c12 / c22 } else { c11 };
            }
        }
    }
    let mut area_of: Vec<((u32, u32), f64)> = Vec::new();
    for t in &mesh.triangles {
        let area = triangle_area(t, x);
        let [a, b, c] = *t;
        for (p, q) in [(a, b), (b, c), (c, a)] {
            area_of.push(((p.min(q), p.max(q)), area));
        }
    }
    area_of.sort_unstable_by_key(|h| h.0);
    let mut e: Vec<f64> = (0..s.len())
        .filter(|&i| s.kind[i] == SpringKind::Structural)
        .map(|i| {
            let key = (s.a[i], s.b[i]);
            let first = area_of.partition_point(|h| h.0 < key);
            let area: f64 = area_of[first..].iter().take_while(|h| h.0 == key).map(|h| h.1).sum();
            s.stiffness[i] * s.rest[i] * s.rest[i] / area.max(f64::MIN_POSITIVE)
        })
        .collect();
    e.sort_unstable_by(f64::total_cmp);
    e.get(e.len() / 2).copied().unwrap_or(0.0)
}

#[cfg(test)]
mod tests;
