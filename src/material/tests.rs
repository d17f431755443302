//! The material against known answers: lumped masses add up, a patch under uniaxial tension stretches by
//! F / (E w) on grids and an irregular mesh, every preset builds.

use super::*;
use crate::forces::{total_forces, ForceParams, ForceScratch};
use crate::keyframes::wind::WindNow;
use crate::parallel::Parallel;
use crate::springs::Sweep;

/// All five quantities physical.
fn physical(rho: f64, e: f64, g: f64, b: f64) -> ClothMaterial {
    ClothMaterial {
        mass: Given::Physical(rho),
        stretch: Given::Physical(e),
        shear: Given::Physical(g),
        bending: Given::Physical(b),
        damping: Given::Physical(0.1),
    }
}

/// A small deterministic generator (64-bit LCG, Knuth's MMIX constants) for scrambled meshes.
struct Lcg(u64);

impl Lcg {
    /// A number in [-1, 1).
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// An irregular triangulation of the square `size` x `size` with `n` x `n` cells: interior vertices moved
/// by up to a quarter of a cell, and each cell's diagonal chosen at random.
fn scrambled(size: f64, n: usize, seed: u64) -> Mesh {
    let mut rng = Lcg(seed);
    let mut mesh = Mesh::grid([size, size], [n, n]);
    let a = size / n as f64;
    for j in 1..n {
        for i in 1..n {
            let v = &mut mesh.vertices[j * (n + 1) + i];
            v.x += 0.25 * a * rng.next();
            v.z += 0.25 * a * rng.next();
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    mesh.triangles.clear();
    for j in 0..n {
        for i in 0..n {
            let (p00, p10, p01, p11) = (id(i, j), id(i + 1, j), id(i, j + 1), id(i + 1, j + 1));
            if rng.next() < 0.0 {
                mesh.triangles.push([p00, p01, p10]);
                mesh.triangles.push([p10, p01, p11]);
            } else {
                mesh.triangles.push([p00, p01, p11]);
                mesh.triangles.push([p00, p11, p10]);
            }
        }
    }
    mesh.grid = None;
    mesh
}

#[test]
fn lumped_masses_add_up_to_density_times_area_on_a_grid_and_an_irregular_mesh() {
    let rho = 0.23;
    for mesh in [Mesh::grid([3.0, 2.0], [7, 5]), scrambled(2.0, 9, 7)] {
        let built = build(&mesh, &mesh.vertices, SpringPattern::Triangles, &physical(rho, 100.0, 10.0, 1e-5)).unwrap();
        let total: f64 = built.cloth.mass.iter().sum();
        let area = total_area(&mesh.triangles, &mesh.vertices);
        assert!((total - rho * area).abs() < 1e-12 * total, "{total} vs {}", rho * area);
        assert!(built.cloth.mass.iter().all(|&m| m > 0.0));
    }
    // On a grid of 1 x 1 m cells an interior node has six triangles of 1/2 m^2: a third of 3 m^2.
    let mesh = Mesh::grid([4.0, 4.0], [4, 4]);
    let built = build(&mesh, &mesh.vertices, SpringPattern::Triangles, &physical(rho, 100.0, 10.0, 1e-5)).unwrap();
    assert!((built.cloth.mass[2 * 5 + 2] - rho).abs() < 1e-15);
}

/// Loads the left and right edges of a square patch (side `w`, lying in the XZ plane) with a tension `t`
/// (N/m) in opposite directions, relaxes it to rest with heavily damped dynamics on drape's own force
/// pipeline, and returns the stretch: the gap between the mean x of the two edges over `w`, minus 1.
fn stretch_under_tension(cloth: &Cloth, x0: &[DVec3], w: f64, t: f64) -> f64 {
    let mut cloth = cloth.clone();
    let n = cloth.nodes();
    // Statics do not depend on the masses: unit masses make the relaxation quick.
    cloth.mass = vec![1.0; n];
    cloth.inv_mass = vec![1.0; n];
    let sweep = Sweep::of(&cloth);
    let left: Vec<usize> = (0..n).filter(|&i| (x0[i].x + 0.5 * w).abs() < 1e-9).collect();
    let right: Vec<usize> = (0..n).filter(|&i| (x0[i].x - 0.5 * w).abs() < 1e-9).collect();
    // Consistent loads: each edge node carries half of each edge segment beside it.
    let mut load = vec![DVec3::ZERO; n];
    for (side, sign) in [(&left, -1.0), (&right, 1.0)] {
        let mut zs: Vec<(f64, usize)> = side.iter().map(|&i| (x0[i].z, i)).collect();
        zs.sort_by(|a, b| a.0.total_cmp(&b.0));
        for pair in zs.windows(2) {
            let half = 0.5 * (pair[1].0 - pair[0].0) * t * sign;
            load[pair[0].1].x += half;
            load[pair[1].1].x += half;
        }
    }
    let k_sum = cloth.springs.stiffness.iter().sum::<f64>() / n as f64;
    let k_max = (0..n)
        .map(|i| cloth.adjacency.springs.of(i).iter().map(|&s| cloth.springs.stiffness[s as usize]).sum::<f64>())
        .fold(0.0, f64::max);
    let h = 0.5 / (2.0 * k_max).sqrt();
    // Drag near critical for the slowest mode, spring damping for the fastest.
    cloth.air_drag = crate::cloth::AirDrag::Uniform(4.0 * k_sum.sqrt() / (n as f64).sqrt());
    let params = ForceParams {
        gravity: DVec3::ZERO,
        damping: 0.5 * (k_max / 2.0).sqrt(),
        wind: WindNow::default(),
        precision: Default::default(),
    };
    let mut x = x0.to_vec();
    let mut v = vec![DVec3::ZERO; n];
    let mut f = vec![DVec3::ZERO; n];
    let mut scratch = ForceScratch::default();
    let gap = |x: &[DVec3]| {
        let mean = |side: &[usize]| side.iter().map(|&i| x[i].x).sum::<f64>() / side.len() as f64;
        mean(&right) - mean(&left)
    };
    let mut last = f64::NAN;
    for step in 0..400_000 {
        total_forces(&cloth, &sweep, &params, &x, &v, &mut scratch, &mut f, Parallel::No);
        for i in 0..n {
            v[i] += h * (f[i] + load[i]);
            x[i] += h * v[i];
        }
        if step % 2000 == 1999 {
            let now = gap(&x);
            let vmax = v.iter().map(|v| v.length()).fold(0.0, f64::max);
            if (now - last).abs() < 1e-10 * w && vmax < 1e-10 {
                break;
            }
            last = now;
        }
    }
    gap(&x) / w - 1.0
}

#[test]
fn a_square_patch_under_uniaxial_tension_stretches_by_f_over_e_w() {
    let (w, e, t) = (1.0, 1000.0, 1.0); // tension 1 N/m: strain 1e-3, linear
    let expected = t / e;
    let mut report = Vec::new();
    for cells in [8, 16] {
        let grid = Mesh::grid([w, w], [cells, cells]);
        let cases = [
            ("triangles", grid.clone(), SpringPattern::Triangles, 0.005),
            ("stencil", grid.clone(), SpringPattern::Stencil, 0.005),
            ("scrambled", scrambled(w, cells, 11 + cells as u64), SpringPattern::Triangles, 0.05),
        ];
        for (name, mesh, pattern, tolerance) in cases {
            // A woven fabric's shear modulus, no bending: the membrane alone.
            let built = build(&mesh, &mesh.vertices, pattern, &physical(0.2, e, 0.05 * e, 0.0)).unwrap();
            let eps = stretch_under_tension(&built.cloth, &mesh.vertices, w, t);
            let err = eps / expected - 1.0;
            report.push(format!("{name} {cells}^2: strain {eps:.5e}, F/(E w) {expected:.5e}, {:+.2} %", 100.0 * err));
            assert!(err.abs() < tolerance, "{}", report.join("\n"));
        }
    }
    println!("{}", report.join("\n"));
}

#[test]
fn the_stencil_derivation_gives_the_asked_moduli() {
    // k_s = G and C = (E + sqrt(E^2 + 4 G^2)) / 2 make C - G^2 / C = E.
    let mesh = Mesh::grid([1.0, 1.0], [6, 6]);
    let (e, g) = (2000.0, 300.0);
    let built = build(&mesh, &mesh.vertices, SpringPattern::Stencil, &physical(0.1, e, g, 0.0)).unwrap();
    let got = effective_stretch_modulus(&built.cloth, &mesh, &mesh.vertices, SpringPattern::Stencil);
    assert!((got / e - 1.0).abs() < 1e-12, "{got}");
    let s = &built.cloth.springs;
    let shear = (0..s.len()).find(|&i| s.kind[i] == SpringKind::Shear).unwrap();
    assert!((s.stiffness[shear] - g).abs() < 1e-9);
    // Van Gelder on the triangle grid: interior axis edges E, diagonals E / 2, border edges E / 2.
    let built = build(&mesh, &mesh.vertices, SpringPattern::Triangles, &physical(0.1, e, g, 0.0)).unwrap();
    let mut ks: Vec<f64> = built
        .cloth
        .springs
        .stiffness
        .iter()
        .zip(&built.cloth.springs.kind)
        .filter(|(_, &k)| k == SpringKind::Structural)
        .map(|(&k, _)| (k * 1e6).round() / 1e6)
        .collect();
    ks.sort_by(f64::total_cmp);
    ks.dedup();
    assert_eq!(ks, vec![e / 2.0, e]);
}

#[test]
fn spring_stiffness_and_damping_do_not_change_under_refinement() {
    let m = physical(0.12, 1.0e4, 56.0, 1.0e-5);
    let mut damping = Vec::new();
    for cells in [10, 20, 40] {
        let mesh = Mesh::grid([10.0, 10.0], [cells, cells]);
        for pattern in [SpringPattern::Triangles, SpringPattern::Stencil] {
            let built = build(&mesh, &mesh.vertices, pattern, &m).unwrap();
            let e = effective_stretch_modulus(&built.cloth, &mesh, &mesh.vertices, pattern);
            assert!((e / 1.0e4 - 1.0).abs() < 1e-3, "{pattern:?} {cells}: {e}");
            damping.push((pattern, built.damping));
        }
    }
    for pattern in [SpringPattern::Triangles, SpringPattern::Stencil] {
        let d: Vec<f64> = damping.iter().filter(|(p, _)| *p == pattern).map(|(_, d)| *d).collect();
        assert!(d.iter().all(|x| (x / d[2] - 1.0).abs() < 0.1), "{pattern:?}: {d:?}");
    }
}

/// A physical rigidity bends through the curvature energy on both patterns, not through springs: no bending
/// springs, and a cylinder of curvature kappa stores B kappa^2 / 2 per area (less the border vertices across
/// the curvature, 1 / n of the area) at every resolution.
#[test]
fn a_physical_rigidity_bends_through_the_curvature_energy_at_every_resolution() {
    let (b, kappa) = (1.0e-5, 12.0);
    let m = physical(0.12, 1.0e4, 56.0, b);
    for pattern in [SpringPattern::Triangles, SpringPattern::Stencil] {
        for cells in [10, 20, 40] {
            let mesh = Mesh::grid([0.5, 0.5], [cells, cells]);
            let built = build(&mesh, &mesh.vertices, pattern, &m).unwrap();
            assert_eq!(built.cloth.springs.count(SpringKind::Bending), 0, "{pattern:?}");
            // Rolled about z: x -> (sin(kappa x) / kappa, (1 - cos(kappa x)) / kappa).
            let rolled: Vec<DVec3> = mesh
                .vertices
                .iter()
                .map(|p| DVec3::new((kappa * p.x).sin() / kappa, (1.0 - (kappa * p.x).cos()) / kappa, p.z))
                .collect();
            let per_area = built.cloth.bending.energy(&rolled) / 0.25;
            let ratio = per_area / (0.5 * b * kappa * kappa);
            assert!(ratio > 1.0 - 1.1 / cells as f64 && ratio < 1.001, "{pattern:?} {cells}: {ratio}");
        }
    }
}

#[test]
fn every_preset_builds_a_cloth_on_both_patterns() {
    for p in presets::PRESETS {
        let m = physical(p.density, p.stretch_modulus, p.shear_modulus, p.bending_rigidity);
        for pattern in [SpringPattern::Triangles, SpringPattern::Stencil] {
            let mesh = Mesh::grid([2.0, 2.0], [20, 20]);
            let built = build(&mesh, &mesh.vertices, pattern, &m).unwrap();
            assert!(built.cloth.springs.stiffness.iter().all(|k| k.is_finite() && *k >= 0.0), "{}", p.name);
            assert!(built.damping.is_finite() && built.damping > 0.0, "{}", p.name);
        }
    }
}
