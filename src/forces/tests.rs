//! The pipeline against the seed's way of summing forces, on both spring engines and any number of threads.

use super::*;
use crate::cloth::{AirDrag, Cloth, SpringPattern, Stiffness};
use crate::mesh::Mesh;
use crate::springs::list;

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
    let cloth = Cloth::build(&mesh, &mesh.vertices, 0.2, k, SpringPattern::Triangles);
    let sweep = Sweep::of(&cloth);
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
        wind: WindNow { velocity: DVec3::new(0.0, 3.0, 1.0), friction: 0.7, enabled: false },
        precision: Precision::F64,
    };
    let mut out = vec![DVec3::ZERO; x.len()];
    total_forces(&cloth, &sweep, &params, &x, &v, &mut ForceScratch::default(), &mut out, Parallel::No);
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

/// The forces as the seed computed them: every spring with [`spring_force`], then a gather per node over
/// [`crate::cloth::Adjacency::springs`] in ascending order, with a branch on the spring's direction.
fn reference_forces(cloth: &Cloth, p: &ForceParams, x: &[DVec3], v: &[DVec3]) -> Vec<DVec3> {
    let s = &cloth.springs;
    let f: Vec<DVec3> = (0..s.len())
        .map(|i| {
            let (a, b) = (s.a[i] as usize, s.b[i] as usize);
            spring_force(x[a], x[b], v[a], v[b], s.stiffness[i], s.rest[i], p.damping)
        })
        .collect();
    let mut tri = Vec::new();
    let ends = NodeForces::new(cloth, p, x, v, &mut tri, None, None, Parallel::No);
    (0..cloth.nodes())
        .map(|i| {
            let mut acc = ends.start(i);
            for &sp in cloth.adjacency.springs.of(i) {
                let sp = sp as usize;
                if s.a[sp] as usize == i {
                    acc += f[sp]
                } else {
                    acc -= f[sp]
                }
            }
            ends.finish(i, acc)
        })
        .collect()
}

/// Raw bits, every NaN made one (the sign of a NaN means nothing).
fn bits(v: &[DVec3]) -> Vec<[u64; 3]> {
    v.iter().map(|p| p.to_array().map(|c| if c.is_nan() { f64::NAN.to_bits() } else { c.to_bits() })).collect()
}

/// The first node whose force differs, if any.
fn first_difference(a: &[DVec3], b: &[DVec3]) -> Option<(usize, DVec3, DVec3)> {
    let (ba, bb) = (bits(a), bits(b));
    (0..a.len()).find(|&i| ba[i] != bb[i]).map(|i| (i, a[i], b[i]))
}

pub(crate) fn loaded_grid(cells: [usize; 2]) -> (Cloth, Vec<DVec3>, Vec<DVec3>, ForceParams) {
    let mesh = Mesh::grid([cells[0] as f64 * 0.1, cells[1] as f64 * 0.1], cells);
    let k = Stiffness { structural: 1000.0, shear: 800.0, bending: 300.0 };
    let mut cloth = Cloth::build(&mesh, &mesh.vertices, 0.1, k, SpringPattern::Stencil);
    cloth.air_drag = AirDrag::Uniform(0.1);
    let mut x: Vec<DVec3> = mesh.vertices.iter().enumerate().map(|(i, p)| *p + 0.01 * (i as f64).sin()).collect();
    let v: Vec<DVec3> = (0..x.len()).map(|i| DVec3::new((i as f64 * 0.1).cos(), 0.3, -(i as f64).sin())).collect();
    // A zero-length spring (both ends at one point) and a non-finite position.
    x[1] = x[0];
    let last = x.len() - 1;
    x[last].y = f64::NAN;
    let params = ForceParams {
        gravity: DVec3::new(0.0, -9.81, 0.0),
        damping: 10.0,
        wind: WindNow { velocity: DVec3::new(1.0, 0.5, 2.0), friction: 0.5, enabled: true },
        precision: Precision::F64,
    };
    (cloth, x, v, params)
}

#[test]
fn sweep_matches_the_seed_gather_bit_for_bit() {
    // SIMD lanes, odd spring counts, a zero-length spring and NaN against scalar spring_force summed in
    // the seed's order.
    let (cloth, x, v, params) = loaded_grid([13, 9]);
    let sweep = Sweep::list(&cloth);
    let mut out = vec![DVec3::ZERO; x.len()];
    total_forces(&cloth, &sweep, &params, &x, &v, &mut ForceScratch::default(), &mut out, Parallel::No);
    assert_eq!(first_difference(&out, &reference_forces(&cloth, &params, &x, &v)), None);
    assert!(out[0].is_finite() && out[1].is_finite(), "a zero-length spring gives no NaN");
}

#[test]
fn any_number_of_parts_gives_the_same_bits() {
    // A long thin grid has a small bandwidth, so it is cut into as many parts as there are threads.
    let (cloth, x, v, params) = loaded_grid([10, 400]);
    let sweep = Sweep::list(&cloth);
    let Sweep::List(list) = &sweep else { unreachable!() };
    let mut seq = vec![DVec3::ZERO; x.len()];
    total_forces(&cloth, &sweep, &params, &x, &v, &mut ForceScratch::default(), &mut seq, Parallel::No);
    for threads in [2, 3, 7] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        assert_eq!(pool.install(|| list::parts(list, Parallel::Yes)), threads);
        let mut par = vec![DVec3::ZERO; x.len()];
        pool.install(|| {
            total_forces(&cloth, &sweep, &params, &x, &v, &mut ForceScratch::default(), &mut par, Parallel::Yes)
        });
        let raw = |v: &[DVec3]| v.iter().map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
        assert!(raw(&seq) == raw(&par), "{threads} threads: {:?}", first_difference(&seq, &par));
    }
}

#[test]
fn parallel_gather_is_bit_identical_to_sequential() {
    let mesh = Mesh::grid([3.0, 3.0], [60, 60]);
    let k = Stiffness { structural: 1000.0, shear: 1000.0, bending: 1000.0 };
    let mut cloth = Cloth::build(&mesh, &mesh.vertices, 0.1, k, SpringPattern::Stencil);
    cloth.air_drag = AirDrag::Uniform(0.1);
    let sweep = Sweep::of(&cloth);
    let x: Vec<DVec3> = mesh.vertices.iter().enumerate().map(|(i, p)| *p + 0.01 * (i as f64).sin()).collect();
    let v: Vec<DVec3> = (0..x.len()).map(|i| DVec3::splat((i as f64 * 0.1).cos())).collect();
    let params = ForceParams {
        gravity: DVec3::new(0.0, -9.81, 0.0),
        damping: 10.0,
        wind: WindNow { velocity: DVec3::new(1.0, 0.5, 2.0), friction: 0.5, enabled: true },
        precision: Precision::F64,
    };
    let mut seq = vec![DVec3::ZERO; x.len()];
    let mut par = vec![DVec3::ZERO; x.len()];
    total_forces(&cloth, &sweep, &params, &x, &v, &mut ForceScratch::default(), &mut seq, Parallel::No);
    total_forces(&cloth, &sweep, &params, &x, &v, &mut ForceScratch::default(), &mut par, Parallel::Yes);
    assert!(seq.iter().zip(&par).all(|(a, b)| a.to_array().map(f64::to_bits) == b.to_array().map(f64::to_bits)));
}

#[test]
fn lattice_path_agrees_with_the_seed_gather_to_rounding() {
    // The same springs summed class by class: equal to a few ulps of the largest spring force (f64), or
    // to f32 rounding; the zero-length spring gives no NaN and the NaN position NaN at the same nodes.
    for cells in [[13, 9], [1, 1], [2, 7], [30, 3]] {
        let (cloth, x, v, params) = loaded_grid(cells);
        let sweep = Sweep::of(&cloth);
        assert!(sweep.lattice().is_some(), "a generated grid is a lattice");
        let expected = reference_forces(&cloth, &params, &x, &v);
        let scale = expected.iter().filter(|f| f.is_finite()).map(|f| f.abs().max_element()).fold(1.0, f64::max);
        for (precision, tolerance) in [(Precision::F64, 1e-13), (Precision::F32, 1e-5)] {
            let p = ForceParams { precision, ..params };
            let mut out = vec![DVec3::ZERO; x.len()];
            total_forces(&cloth, &sweep, &p, &x, &v, &mut ForceScratch::default(), &mut out, Parallel::No);
            for (i, (a, b)) in out.iter().zip(&expected).enumerate() {
                assert_eq!(a.is_nan(), b.is_nan(), "{cells:?} {precision:?} node {i}: {a} vs {b}");
                if !b.is_nan() {
                    let err = (*a - *b).abs().max_element() / scale;
                    assert!(err < tolerance, "{cells:?} {precision:?} node {i}: {a} vs {b} ({err:e})");
                }
            }
        }
    }
}

#[test]
fn lattice_path_gives_the_same_bits_on_any_number_of_parts() {
    let (cloth, x, v, mut params) = loaded_grid([10, 2000]);
    let sweep = Sweep::of(&cloth);
    for precision in [Precision::F64, Precision::F32] {
        params.precision = precision;
        let mut seq = vec![DVec3::ZERO; x.len()];
        total_forces(&cloth, &sweep, &params, &x, &v, &mut ForceScratch::default(), &mut seq, Parallel::No);
        for threads in [2, 3, 7] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut par = vec![DVec3::ZERO; x.len()];
            let mut scratch = ForceScratch::default();
            pool.install(|| total_forces(&cloth, &sweep, &params, &x, &v, &mut scratch, &mut par, Parallel::Yes));
            assert!(scratch.lattice.len() + scratch.lattice32.len() > 0);
            assert_eq!(first_difference(&seq, &par), None, "{precision:?}, {threads} threads");
        }
    }
}

/// Air drag per node (several cloths that give different `air_drag`): each node's force is, bit for bit, the
/// force it gets when every node has its coefficient, on both spring engines and on one or more threads; a
/// node whose coefficient is 0 gets no drag at all.
#[test]
fn drag_per_node_acts_on_each_node_with_its_own_coefficient() {
    let (mut cloth, mut x, v, params) = loaded_grid([13, 9]);
    let last = x.len() - 1;
    x[last].y = 0.5;
    let values = [0.0, 0.1, 0.35];
    let of = |i: usize| values[(i / 7) % 3];
    for sweep in [Sweep::of(&cloth), Sweep::list(&cloth)] {
        let mut alike = Vec::new();
        for c in values {
            cloth.air_drag = AirDrag::Uniform(c);
            let mut out = vec![DVec3::ZERO; x.len()];
            total_forces(&cloth, &sweep, &params, &x, &v, &mut ForceScratch::default(), &mut out, Parallel::No);
            alike.push(out);
        }
        assert_ne!(bits(&alike[0]), bits(&alike[2]), "drag changes the forces");
        cloth.air_drag = AirDrag::PerNode((0..x.len()).map(of).collect());
        for par in [Parallel::No, Parallel::Yes] {
            let mut out = vec![DVec3::ZERO; x.len()];
            total_forces(&cloth, &sweep, &params, &x, &v, &mut ForceScratch::default(), &mut out, par);
            for (i, f) in out.iter().enumerate() {
                let k = values.iter().position(|&c| c == of(i)).unwrap();
                assert_eq!(
                    bits(&[*f]),
                    bits(&[alike[k][i]]),
                    "node {i} ({par:?}, lattice {})",
                    sweep.lattice().is_some()
                );
            }
        }
        cloth.air_drag = AirDrag::PerNode(vec![0.0; x.len()]);
        let mut out = vec![DVec3::ZERO; x.len()];
        total_forces(&cloth, &sweep, &params, &x, &v, &mut ForceScratch::default(), &mut out, Parallel::No);
        assert_eq!(bits(&out), bits(&alike[0]), "all zero per node is no drag");
    }
}

/// Two cloths of the same width, joined: one lattice while they share one spring damping; with each its
/// own d the list, and every node's force has the bits it has in its cloth alone with that cloth's d (on
/// one thread and on many).
#[test]
fn each_cloth_of_a_joined_cloth_is_damped_with_its_own_d() {
    let mesh = Mesh::grid([1.0, 1.0], [6, 5]);
    let k = Stiffness { structural: 300.0, shear: 80.0, bending: 30.0 };
    let xa: Vec<DVec3> =
        mesh.vertices.iter().enumerate().map(|(i, p)| *p + 0.03 * (i as f64).sin() * DVec3::Y).collect();
    let xb: Vec<DVec3> = mesh.vertices.iter().map(|p| *p + DVec3::new(3.0, 0.2, 0.0)).collect();
    let a = Cloth::build(&mesh, &xa, 0.2, k, SpringPattern::Stencil);
    let b = Cloth::build(&mesh, &xb, 0.1, k, SpringPattern::Stencil);
    let mut j = Cloth::join(&[("a".into(), a.clone(), &xa[..]), ("b".into(), b.clone(), &xb[..])]);
    j.set_part_damping(&[2.0, 2.0]);
    assert!(Sweep::of(&j).lattice().is_some(), "cloths of one width that agree keep the lattice");
    j.set_part_damping(&[2.0, 0.25]);
    let sweep = Sweep::of(&j);
    assert!(sweep.lattice().is_none(), "cloths damped apart take the list");
    let vel = |n: usize, s: f64| (0..n).map(|i| DVec3::new((i as f64 * s).cos(), 0.4, (i as f64).sin())).collect();
    let (va, vb): (Vec<DVec3>, Vec<DVec3>) = (vel(xa.len(), 0.7), vel(xb.len(), 1.3));
    let p = |damping| ForceParams {
        gravity: DVec3::new(0.0, -9.81, 0.0),
        damping,
        wind: WindNow::default(),
        precision: Precision::F64,
    };
    let forces = |c: &Cloth, s: &Sweep, d: f64, x: &[DVec3], v: &[DVec3], par| {
        let mut out = vec![DVec3::ZERO; x.len()];
        total_forces(c, s, &p(d), x, v, &mut ForceScratch::default(), &mut out, par);
        out
    };
    let alone = [
        forces(&a, &Sweep::list(&a), 2.0, &xa, &va, Parallel::No),
        forces(&b, &Sweep::list(&b), 0.25, &xb, &vb, Parallel::No),
    ]
    .concat();
    let (x, v) = ([xa.clone(), xb.clone()].concat(), [va.clone(), vb.clone()].concat());
    for par in [Parallel::No, Parallel::Yes] {
        // The scene's one d (cloth 0's) is ignored where the springs have their own.
        assert_eq!(forces(&j, &sweep, 2.0, &x, &v, par), alone);
    }
    // Not what one d on both gives.
    let mut one = j.clone();
    one.spring_damping = None;
    assert_ne!(forces(&one, &Sweep::list(&one), 2.0, &x, &v, Parallel::No), alone);
}
