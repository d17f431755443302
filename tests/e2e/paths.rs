//! The two spring engines give the same motion: a generated grid (the lattice, the fast path) against the
//! same grid read from an OBJ whose vertices and faces are in a scrambled order (the general path), under
//! every force (gravity, spring damping, air drag, wind) and every correction (a moving fixer, colliders,
//! the stretch limiter), with every integrator.
//!
//! The two differ only in the order each node adds up its springs and triangles, so they agree to rounding.
//! Gauss-Seidel passes over the springs (the stretch limiter, xpbd's constraints) depend on the order of the
//! springs by design, and a scrambled numbering orders them differently; those are compared on the same
//! numbering instead, the lattice against the general path forced on the same cloth.

use super::common::scratch;
use drape::integrator::IntegratorKind;
use drape::mesh::Mesh;
use drape::scene::Scene;
use drape::sim::Simulation;
use drape::springs::Sweep;
use glam::DVec3;

/// A 3 x 3 m grid of 12 x 12 cells: every vertex coordinate is a multiple of 0.25 m, exact in the OBJ's f32.
const SIZE: f64 = 3.0;
const CELLS: usize = 12;

/// A scene around `mesh` (a `mesh = ...` line): wind, drag, damping, a fixer that moves and turns, a floor
/// and a ball.
fn scene(mesh: &str, integrator: IntegratorKind, limiter: bool) -> String {
    let limit = if limiter { "max_strain = 0.05\nstrain_passes = 4\n" } else { "" };
    format!(
        r#"
[simulation]
integrator = "{integrator}"
substeps = 20
duration = 0.5
[cloth]
{mesh}
position = [0.0, 2.0, 0.0]
rotation = [10.0, 0.0, 0.0]
node_mass = 0.05
stiffness = 800.0
bending_stiffness = 40.0
damping = 0.8
air_drag = 0.02
{limit}
[[fixers]]
center = [-1.5, 2.0, 0.0]
half_extents = [0.05, 0.6, 1.6]
keyframes = [{{ time = 0.4, center = [-1.2, 2.2, 0.1], rotation = [0.0, 20.0, 0.0] }}]
[wind]
velocity = [1.0, 0.5, 3.0]
friction = 0.6
[[colliders]]
shape = "plane"
point = [0.0, 0.2, 0.0]
normal = [0.0, 1.0, 0.0]
friction = 0.4
[[colliders]]
shape = "sphere"
center = [0.3, 1.2, 0.0]
radius = 0.5
friction = 0.2
"#
    )
}

/// The grid's mesh as OBJ text, with vertices and faces in a scrambled order.
fn scrambled_obj() -> String {
    let mesh = Mesh::grid([SIZE, SIZE], [CELLS, CELLS]);
    let n = mesh.vertices.len();
    // A permutation: position k of the file holds vertex order[k] (37 is coprime with 169).
    let order: Vec<usize> = (0..n).map(|k| (k * 37 + 11) % n).collect();
    let mut slot = vec![0usize; n];
    for (k, &v) in order.iter().enumerate() {
        slot[v] = k;
    }
    let mut text = String::new();
    for &v in &order {
        let p = mesh.vertices[v];
        text += &format!("v {} {} {}\n", p.x, p.y, p.z);
    }
    let faces = mesh.triangles.len();
    for k in 0..faces {
        let t = mesh.triangles[(k * 53 + 7) % faces];
        text += &format!("f {} {} {}\n", slot[t[0] as usize] + 1, slot[t[1] as usize] + 1, slot[t[2] as usize] + 1);
    }
    text
}

fn build(text: &str, dir: &std::path::Path) -> Simulation {
    Simulation::build(Scene::parse(text, "paths.toml", dir, "paths", &[]).expect("the scene is valid")).unwrap()
}

/// The largest distance between corresponding nodes (matched by their starting position), relative to the
/// cloth's size.
fn deviation(a: &Simulation, b: &Simulation, start_a: &[DVec3], start_b: &[DVec3]) -> f64 {
    let key = |p: &DVec3| p.to_array().map(f64::to_bits);
    let of_b: std::collections::HashMap<_, usize> = start_b.iter().enumerate().map(|(i, p)| (key(p), i)).collect();
    let mut worst = 0.0f64;
    for (i, p) in start_a.iter().enumerate() {
        let j = of_b[&key(p)];
        let d = a.state.x[i].distance(b.state.x[j]);
        assert!(d.is_finite(), "node {i}: {} vs {}", a.state.x[i], b.state.x[j]);
        worst = worst.max(d / SIZE);
    }
    worst
}

/// Steps both for half a second (600 steps), checking that they agree after every frame; returns the worst
/// deviation and the largest structural strain seen.
fn agree(mut a: Simulation, mut b: Simulation, what: &str) -> (f64, f64) {
    let (start_a, start_b) = (a.state.x.clone(), b.state.x.clone());
    assert_eq!(a.cloth.pinned_count(), b.cloth.pinned_count(), "{what}: the same nodes are pinned");
    let mut worst = 0.0f64;
    let mut moved = 0.0f64;
    let mut strain = 0.0f64;
    while a.frame < a.last_frame() {
        a.advance_frame().unwrap_or_else(|d| panic!("{what}: {d:?}"));
        b.advance_frame().unwrap_or_else(|d| panic!("{what}: {d:?}"));
        worst = worst.max(deviation(&a, &b, &start_a, &start_b));
        strain = strain.max(a.structural_strain());
        moved = moved.max(a.state.x.iter().zip(&start_a).map(|(p, q)| p.distance(*q)).fold(0.0, f64::max));
    }
    assert!(moved > 0.2, "{what}: the cloth must actually move (moved {moved} m)");
    assert!(worst < 1e-9, "{what}: the paths differ by {worst:e} of the cloth's size");
    (worst, strain)
}

#[test]
fn a_grid_and_the_same_grid_as_a_scrambled_obj_move_alike_under_every_force_and_correction() {
    let dir = scratch("paths_scrambled");
    std::fs::write(dir.join("scrambled.obj"), scrambled_obj()).unwrap();
    let grid = format!("mesh = {{ grid = {{ size = [{SIZE}, {SIZE}], cells = [{CELLS}, {CELLS}] }} }}");
    let obj = "mesh = { obj = \"scrambled.obj\" }";
    for kind in IntegratorKind::ALL.into_iter().filter(|&k| k != IntegratorKind::Xpbd) {
        let a = build(&scene(&grid, kind, false), &dir);
        let b = build(&scene(obj, kind, false), &dir);
        assert!(a.sweep.lattice().is_some(), "the grid takes the lattice");
        assert!(b.sweep.lattice().is_none(), "the scrambled OBJ takes the general path");
        assert_eq!(a.cloth.springs.len(), b.cloth.springs.len());
        let (worst, _) = agree(a, b, &format!("{kind}, scrambled OBJ"));
        eprintln!("{kind}: lattice vs scrambled OBJ within {worst:.1e}");
    }
}

#[test]
fn the_lattice_and_the_general_path_agree_with_the_stretch_limiter_and_xpbd() {
    let dir = scratch("paths_same_order");
    let grid = format!("mesh = {{ grid = {{ size = [{SIZE}, {SIZE}], cells = [{CELLS}, {CELLS}] }} }}");
    for kind in IntegratorKind::ALL {
        let text = scene(&grid, kind, true);
        let a = build(&text, &dir);
        let mut b = build(&text, &dir);
        b.sweep = Sweep::list(&b.cloth);
        b.set_integrator(kind);
        assert!(a.sweep.lattice().is_some() && b.sweep.lattice().is_none());
        let (worst, strain) = agree(a, b, &format!("{kind}, general path forced"));
        if kind != IntegratorKind::Xpbd {
            // The limiter works: the cloth reaches its 5 % and stays there (xpbd's own constraints keep it
            // below).
            assert!(strain > 0.045 && strain < 0.06, "{kind}: largest strain {strain}");
        }
        eprintln!("{kind}: lattice vs general path within {worst:.1e}");
    }
}
