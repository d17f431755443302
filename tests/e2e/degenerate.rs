//! Degenerate geometry never makes NaN: zero-length springs, zero-area triangles, coincident vertices, a cloth
//! with every node pinned and one with none, each in wind, with every integrator. Every frame must stay finite
//! (and within the divergence stretch), since these scenes are well inside every scheme's stability limit.

use super::common::*;
use drape::integrator::IntegratorKind;
use drape::scene::Scene;
use drape::sim::Simulation;
use std::path::Path;

/// Material, time stepping and wind shared by every case; `{mesh}`, `{cloth}` (more cloth keys) and `{extra}`
/// (more tables) are filled in.
const TEMPLATE: &str = "
[simulation]
substeps = 40
duration = 1.0
[cloth]
mesh = {mesh}
node_mass = 0.1
stiffness = 50.0
bending_stiffness = 5.0
damping = 0.2
air_drag = 0.01
{cloth}
[wind]
velocity = [3.0, 1.0, 2.0]
friction = 1.0
keyframes = [ { time = 0.5, velocity = [-2.0, 4.0, 0.5] } ]
{extra}
";

/// Builds the scene (with an OBJ file written next to it when given).
fn build(case: &str, mesh: &str, cloth: &str, extra: &str, obj: Option<&str>) -> Simulation {
    let dir = scratch(&format!("degenerate_{case}"));
    if let Some(text) = obj {
        std::fs::write(dir.join("mesh.obj"), text).unwrap();
    }
    let text = TEMPLATE.replace("{mesh}", mesh).replace("{cloth}", cloth).replace("{extra}", extra);
    let scene = Scene::parse(&text, &format!("{case}.toml"), &dir, case, &[]).unwrap_or_else(|e| panic!("{e}"));
    Simulation::build(scene).unwrap_or_else(|e| panic!("{e}"))
}

/// How a case may end.
#[derive(Clone, Copy, PartialEq)]
enum Expect {
    /// Every frame valid: finite and within the divergence stretch.
    Whole,
    /// Finite, but possibly torn by round-off (cells far below what an iterative solver resolves): a stretch
    /// divergence may stop the run, a non-finite number may not.
    Finite,
}

/// Runs the case with every integrator for its whole second.
fn every_integrator_stays_finite(
    case: &str,
    mesh: &str,
    (cloth, extra): (&str, &str),
    obj: Option<&str>,
    expect: Expect,
    check: impl Fn(&Simulation),
) {
    for kind in IntegratorKind::ALL {
        let mut sim = build(case, mesh, cloth, extra, obj);
        sim.set_integrator(kind);
        check(&sim);
        assert_eq!(sim.stability_warning(), None, "{case}/{kind}: the case is meant to be stable");
        while sim.frame < sim.last_frame() {
            if let Err(d) = sim.advance_frame() {
                if expect == Expect::Finite && d.reason.contains("stretched") {
                    break;
                }
                panic!("{case}/{kind}: frame {}: {}", d.frame, d.reason);
            }
            let finite = sim.state.x.iter().chain(&sim.state.v).all(|p| p.is_finite());
            assert!(finite, "{case}/{kind}: frame {} is finite", sim.frame);
            assert!(sim.energy().total().is_finite(), "{case}/{kind}: energy is finite");
        }
    }
}

/// A square folded onto itself: two triangles on the edge (0,0,0)-(1,0,0) whose far corners are two vertices
/// at the same point, so the bending spring between them has rest length 0. A second folded pair along
/// another edge gives the cloth some extent.
const FOLDED: &str = "\
v 0 0 0
v 1 0 0
v 0 1 0
v 0 1 0
v 1 1 0
f 1 2 3
f 2 1 4
f 2 5 3
";

#[test]
fn zero_length_springs_stay_finite() {
    let check = |sim: &Simulation| {
        let s = &sim.cloth.springs;
        assert!(s.rest.contains(&0.0), "a spring of rest length 0: {:?}", s.rest);
    };
    let mesh = "{ obj = \"mesh.obj\" }";
    every_integrator_stays_finite("zero_length", mesh, ("", ""), Some(FOLDED), Expect::Whole, check);
    // The stretch limiter too: a zero-rest spring is pulled back to length 0, never divided by its rest length.
    every_integrator_stays_finite(
        "zero_length_limited",
        mesh,
        ("max_strain = 0.1", ""),
        Some(FOLDED),
        Expect::Whole,
        check,
    );
}

#[test]
fn zero_area_triangles_catch_no_wind_and_stay_finite() {
    // Cells 1e-100 m wide: a triangle's cross product (1e-200) squares to below the smallest f64, so the wind
    // law sees zero area, while the springs (1e-100 m, squared 1e-200) still have a length and a direction.
    let mesh = "{ grid = { size = [4e-100, 4e-100], cells = [4, 4] } }";
    let check = |sim: &Simulation| {
        let x = &sim.state.x;
        let [a, b, c] = sim.cloth.triangles[0].map(|i| x[i as usize]);
        assert_eq!((b - a).cross(c - a).length(), 0.0, "the triangles have zero area in f64");
    };
    every_integrator_stays_finite("zero_area", mesh, ("", ""), None, Expect::Finite, check);
    // With no gravity and no drag the only force would be the wind, and there is none on a zero-area cloth.
    let mut sim = build("zero_area_still", mesh, "", "", None);
    sim.scene.gravity = glam::DVec3::ZERO;
    std::sync::Arc::make_mut(&mut sim.cloth).air_drag = drape::cloth::AirDrag::Uniform(0.0);
    let start = sim.state.x.clone();
    for _ in 0..10 {
        sim.advance_frame().unwrap();
    }
    assert_eq!(sim.state.x, start, "no wind on zero-area triangles");
}

/// Springs shorter than about 1.5e-154 m square to below the smallest normal f64. The force sweep of commit
/// ae4602d computed 1 / l as l * (1 / l^2), which is infinite there (and 0 * inf = NaN), while its zero-length
/// test compared l, not l^2, with `f64::MIN_POSITIVE`: every position became NaN on the first step.
#[test]
fn springs_shorter_than_1e_minus_154_m_give_no_nan() {
    let mesh = "{ grid = { size = [4e-160, 4e-160], cells = [4, 4] } }";
    every_integrator_stays_finite("tiny_springs", mesh, ("", ""), None, Expect::Finite, |_| {});
}

#[test]
fn obj_zero_area_and_repeated_index_triangles_are_dropped_not_simulated() {
    // A good triangle, a zero-area one (collinear) and one with a repeated index.
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 1 3\n";
    let sim = build("dropped", "{ obj = \"mesh.obj\" }", "", "", Some(obj));
    assert_eq!(sim.cloth.triangles.len(), 1);
    assert_eq!(sim.cloth.nodes(), 3, "the vertex only the sliver used is gone");
    assert!(sim.warnings().iter().any(|w| w.contains("dropped 2 degenerate")), "{:?}", sim.warnings());
}

/// Two quads that touch along a seam without sharing vertices: the seam's vertices are coincident pairs.
const SPLIT_SEAM: &str = "\
v 0 0 0
v 1 0 0
v 1 0 1
v 0 0 1
v 1 0 0
v 2 0 0
v 2 0 1
v 1 0 1
f 1 4 3 2
f 5 8 7 6
";

#[test]
fn coincident_vertices_stay_finite_welded_or_not() {
    let split = |sim: &Simulation| assert_eq!(sim.cloth.nodes(), 8, "unwelded: the seam is two columns of nodes");
    every_integrator_stays_finite(
        "coincident",
        "{ obj = \"mesh.obj\" }",
        ("", ""),
        Some(SPLIT_SEAM),
        Expect::Whole,
        split,
    );
    let welded = |sim: &Simulation| assert_eq!(sim.cloth.nodes(), 6, "welded: one column");
    let welded_mesh = "{ obj = \"mesh.obj\", weld = true }";
    every_integrator_stays_finite("coincident_welded", welded_mesh, ("", ""), Some(SPLIT_SEAM), Expect::Whole, welded);
}

#[test]
fn every_node_pinned_follows_the_fixer_and_stays_finite() {
    let grid = "{ grid = { size = [2.0, 2.0], cells = [6, 6] } }";
    let fixer = "[[fixers]]\ncenter = [0.0, 0.0, 0.0]\nhalf_extents = [1.5, 0.5, 1.5]\n\
                 keyframes = [ { time = 0.5, center = [1.0, 2.0, 0.0], rotation = [0.0, 45.0, 10.0] } ]";
    let all = |sim: &Simulation| assert_eq!(sim.cloth.pinned_count(), sim.cloth.nodes(), "every node is pinned");
    every_integrator_stays_finite("all_pinned", grid, ("", fixer), None, Expect::Whole, all);
    // And the pinned nodes are exactly where the box carries them, with the stretch limiter on as well.
    let mut sim = build("all_pinned_limited", grid, "max_strain = 0.05", fixer, None);
    for _ in 0..60 {
        sim.advance_frame().unwrap();
    }
    let pose = sim.fixers[0].track.pose_at(sim.time());
    for (k, &i) in sim.fixers[0].nodes.iter().enumerate() {
        let expected = pose.to_world(sim.fixers[0].local[k]);
        assert!((sim.state.x[i as usize] - expected).length() < 1e-12);
    }
    assert_eq!(sim.stability().limit(IntegratorKind::Explicit), None, "nothing free to be unstable");
}

#[test]
fn a_cloth_with_no_pins_falls_freely_and_stays_finite() {
    let grid = "{ grid = { size = [2.0, 2.0], cells = [6, 6], springs = \"stencil\" } }";
    let none = |sim: &Simulation| assert_eq!(sim.cloth.pinned_count(), 0);
    every_integrator_stays_finite("no_pins", grid, ("", ""), None, Expect::Whole, none);
    // Falling: after one second the centre of mass has dropped, by less than free fall's g t^2 / 2 = 4.9 m since
    // the wind blows upwards.
    let mut sim = build("no_pins_fall", grid, "", "", None);
    while sim.frame < sim.last_frame() {
        sim.advance_frame().unwrap();
    }
    let mean_y = sim.state.x.iter().map(|p| p.y).sum::<f64>() / sim.cloth.nodes() as f64;
    assert!(mean_y < -1.0 && mean_y > -4.91, "fell {mean_y} m in 1 s");
}

#[test]
fn a_scene_on_disk_resolves_its_obj_next_to_it() {
    // The same folded mesh through Scene::load, as the binary reads it.
    let dir = scratch("degenerate_load");
    std::fs::write(dir.join("mesh.obj"), FOLDED).unwrap();
    std::fs::write(
        dir.join("folded.toml"),
        TEMPLATE.replace("{mesh}", "{ obj = \"mesh.obj\" }").replace("{cloth}", "").replace("{extra}", ""),
    )
    .unwrap();
    let sim = Simulation::build(Scene::load(&dir.join("folded.toml"), &[]).unwrap()).unwrap();
    assert_eq!(sim.cloth.nodes(), 5);
    assert!(Path::new(&sim.scene.file).ends_with("folded.toml"));
}
