//! What every fuzz input goes through, shared by the cargo-fuzz targets (`fuzz_targets/*.rs`) and by the
//! corpus regression test (`tests/e2e/fuzz_corpus.rs`), so a saved input replays exactly the code that found
//! it. Errors are fine; a panic, or a broken invariant asserted here, is a finding.
//!
//! ```text
//! scene   bytes -> Scene::parse (with `#! key=value` lines as --set overrides) -> Simulation::build
//!         -> a few steps when cheap enough
//! set     byte 0 picks a shipped scene, each further line is a --set value -> Scene::parse -> as `scene`
//! vary    byte 0 picks a shipped scene, lines `--vary KEY=V1,V2` are axes, the others --set values
//!         -> Axis::parse -> product -> each variant's scene as `compare` loads it -> as `scene` (two)
//! obj     bytes -> Mesh::parse_obj (weld off and on) -> topology -> Cloth -> a few steps of two schemes
//! ```

#![allow(dead_code)] // each target uses one half

use drape::cloth::{Cloth, SpringPattern, State, Stiffness};
use drape::forces::{ForceParams, WindNow};
use drape::integrator::{Integrator, IntegratorKind, IntegratorSettings, System};
use drape::mesh::Mesh;
use drape::parallel::Parallel;
use drape::scene::vary::{self, Axis};
use drape::scene::{MeshSource, Scene, SceneError};
use drape::sim::Simulation;
use drape::springs::Sweep;
use glam::DVec3;
use std::path::Path;

/// Grids with more nodes are parsed and checked but not built: the memory estimate is tested elsewhere, and
/// building millions of nodes would only slow the fuzzer down.
pub const MAX_NODES: u64 = 4096;

/// Work (node, spring and triangle visits) allowed for stepping one input.
pub const MAX_WORK: u64 = 400_000;

/// The shipped scenes, which the `set` target overrides.
pub const SCENES: [&str; 5] = [
    include_str!("../scenes/hanging.toml"),
    include_str!("../scenes/flag.toml"),
    include_str!("../scenes/curtain.toml"),
    include_str!("../scenes/tablecloth.toml"),
    include_str!("../scenes/skirt.toml"),
];

/// The scene parser, checker and builder.
pub fn scene(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    // `#! key=value` lines are `--set` overrides; they are TOML comments, so the scene text is unchanged.
    let overrides: Vec<String> = text.lines().filter_map(|l| l.strip_prefix("#! ")).map(str::to_owned).collect();
    parse_build_step(text, &overrides);
}

/// `--set` values on a shipped scene: the first byte picks the scene, every further line is one value as
/// `--set` gets it. Besides what `scene` asserts, an error about a key that a `--set` value wrote names `--set`,
/// not a line of the file.
pub fn set(data: &[u8]) {
    let Some((&pick, rest)) = data.split_first() else { return };
    let Ok(text) = std::str::from_utf8(rest) else { return };
    let overrides: Vec<String> = text.lines().map(str::to_owned).collect();
    parse_build_step(SCENES[pick as usize % SCENES.len()], &overrides);
}

/// The key a `--set` value writes, as the checks name keys (`fixers.0.center` is `fixers[0].center`).
fn set_key(value: &str) -> Option<String> {
    let key = value.split_once('=')?.0.trim();
    let parts = key.split('.').map(|p| if p.parse::<usize>().is_ok() { format!("[{p}]") } else { format!(".{p}") });
    Some(parts.collect::<String>().trim_start_matches('.').to_owned())
}

/// The most variants a `vary` input loads (`compare` refuses more than 64 without `--force`).
pub const MAX_VARIANTS: usize = 64;

/// `--vary` axes and `--set` values on a shipped scene, as `drape compare` takes them: the first byte picks
/// the scene; a line `--vary KEY=V1,V2,...` is an axis, any other line a `--set` value. An error from an axis
/// or the product names `--vary`; the product has one variant per cell, each named uniquely by a valid
/// entity-path part; each variant's scene (the `--set` values, then the variant's) loads or fails with an
/// error that names `--vary KEY=V`, never `--set`, for what the variant wrote; the first two that load are
/// built and stepped as `scene`.
pub fn vary(data: &[u8]) {
    let Some((&pick, rest)) = data.split_first() else { return };
    let Ok(text) = std::str::from_utf8(rest) else { return };
    let base = SCENES[pick as usize % SCENES.len()];
    let mut axes = Vec::new();
    let mut set = Vec::new();
    for line in text.lines() {
        match line.strip_prefix("--vary ") {
            Some(a) => match Axis::parse(a) {
                Ok(axis) => axes.push(axis),
                Err(m) => {
                    assert!(m.starts_with("--vary "), "an axis error names --vary: {m}");
                    assert!(!m.contains('\n'), "an error is one line: {m}");
                    return;
                }
            },
            None => set.push(line.to_owned()),
        }
    }
    for a in &axes {
        assert!(!a.values.is_empty() && a.values.iter().all(|v| !v.is_empty() && v.trim() == v), "{a:?}");
        assert!(!a.key.is_empty() && a.key.trim() == a.key, "{a:?}");
        // `compare` refuses a --set of a varied key.
        if set.iter().filter_map(|o| o.split_once('=')).any(|(k, _)| k.trim() == a.key) {
            return;
        }
    }
    let count = vary::count(&axes);
    if count > MAX_VARIANTS {
        return;
    }
    let variants = match vary::product(&axes) {
        Ok(v) => v,
        Err(m) => {
            assert!(m.starts_with("--vary "), "a product error names --vary: {m}");
            return;
        }
    };
    // One variant per cell, the first axis slowest, each named uniquely by a valid entity-path part.
    assert_eq!(variants.len(), count, "one variant per cell");
    for (i, v) in variants.iter().enumerate() {
        assert!(!v.name.is_empty(), "a variant has a name: {v:?}");
        let valid = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.');
        assert!(v.name.chars().all(valid), "a name is a valid entity-path part: {}", v.name);
        assert!(variants[..i].iter().all(|w| w.name != v.name), "names are unique: {}", v.name);
        assert_eq!(v.values.len(), axes.len());
        for ((a, &c), (k, val)) in axes.iter().zip(&v.cell).zip(&v.values) {
            assert!(c < a.values.len() && *k == a.key && *val == a.values[c], "{v:?} of {a:?}");
        }
        if i > 0 {
            assert!(variants[i - 1].cell < v.cell, "the product runs in order: {:?}", v.cell);
        }
    }
    let mut built = 0;
    for v in &variants {
        let extra = v.overrides();
        let overrides: Vec<String> = set.iter().chain(&extra).cloned().collect();
        match parse_checked(base, &overrides) {
            Ok(scene) if built < 2 => {
                built += 1;
                build_step(scene);
            }
            Ok(_) => {}
            Err(e) => {
                let m = vary::rename_source(&e.to_string(), &extra, "--vary");
                for (o, (k, _)) in extra.iter().zip(&v.values) {
                    let named_set = m.contains(&format!("--set {o}")) || m.contains(&format!("(from --set {k})"));
                    assert!(!named_set, "an error about what --vary wrote names --vary, not --set: {m}");
                }
            }
        }
    }
}

/// Parses `text` with `overrides`; an error must say what is wrong in one line, and must not point at a line
/// of the file for a key that an override wrote.
fn parse_checked(text: &str, overrides: &[String]) -> Result<Scene, SceneError> {
    Scene::parse(text, "fuzz.toml", Path::new("fuzz-base"), "fuzz", overrides).inspect_err(|e| {
        assert!(!e.message.is_empty(), "an error says what is wrong: {e:?}");
        assert!(!e.to_string().contains('\n'), "an error is one line: {e}");
        if e.line.is_some() && !e.key.is_empty() {
            let from_set = overrides.iter().filter_map(|o| set_key(o)).any(|k| k == e.key);
            assert!(!from_set, "an error about a --set value names --set, not a line of the file: {e}");
        }
    })
}

fn parse_build_step(text: &str, overrides: &[String]) {
    if let Ok(scene) = parse_checked(text, overrides) {
        build_step(scene);
    }
}

/// What a checked scene promises, then what building it and a few frames promise.
fn build_step(scene: Scene) {
    // What a checked scene promises.
    assert!(scene.frame_rate.is_finite() && scene.frame_rate > 0.0);
    assert!(scene.duration.is_finite() && scene.duration > 0.0);
    assert!(scene.substeps >= 1);
    assert!(scene.step().is_finite() && scene.step() > 0.0, "step {}", scene.step());
    for cloth in &scene.cloths {
        assert!(cloth.air_drag.is_finite() && cloth.air_drag >= 0.0);
        // Every material quantity, per item or physical: finite, a mass above zero, the rest not negative.
        for (q, given) in cloth.material.keyed() {
            let (drape::material::Given::PerItem(v) | drape::material::Given::Physical(v)) = given;
            assert!(v.is_finite() && (v > 0.0 || !q.positive && v == 0.0), "{}: {v}", q.per_item);
        }
        match &cloth.mesh {
            // The OBJ loader has its own target; a scene's OBJ path would read whatever file it names.
            MeshSource::Obj { .. } => return,
            MeshSource::Grid { cells, .. } => {
                if (cells[0] as u64 + 1) * (cells[1] as u64 + 1) > MAX_NODES {
                    return;
                }
            }
            MeshSource::Disc { rings, .. } => {
                if 1 + 3 * (*rings as u64) * (*rings as u64 + 1) > MAX_NODES {
                    return;
                }
            }
        }
    }
    let overrides = scene.overrides.clone();
    let mut sim = match Simulation::build(scene) {
        Ok(sim) => sim,
        Err(e) => {
            // A build error about a key a --set value wrote names --set, not a line of the file, as a parse
            // error does.
            let from_set = overrides.iter().filter_map(|o| set_key(o)).any(|k| k == e.key);
            assert!(!(from_set && e.line.is_some()), "a build error about a --set value names --set: {e}");
            return;
        }
    };
    // What a built simulation promises: a finite state to start from.
    assert!(sim.state.x.iter().all(|p| p.is_finite()), "initial positions are finite");
    assert!(sim.cloth.springs.rest.iter().all(|l| l.is_finite() && *l >= 0.0), "rest lengths are finite");
    let per_step = (sim.cloth.nodes() + sim.cloth.springs.len() + sim.cloth.triangles.len()) as u64;
    let solver = match sim.scene.integrator {
        IntegratorKind::Rk4 => 4,
        IntegratorKind::Implicit => 2 + sim.scene.settings.implicit.max_iterations as u64,
        IntegratorKind::Xpbd => 1 + sim.scene.settings.xpbd.iterations as u64,
        _ => 1,
    };
    let limiter =
        sim.scene.cloths.iter().map(|c| c.strain_limit.map_or(0, |_| c.strain_passes as u64)).max().unwrap_or(0);
    let per_frame = sim.scene.substeps as u64 * per_step * (solver + limiter + sim.scene.colliders.len() as u64);
    let frames = (MAX_WORK / per_frame.max(1)).min(3).min(sim.last_frame());
    for _ in 0..frames {
        if sim.advance_frame().is_err() {
            break; // a divergence is reported, not a failure
        }
    }
    let _ = sim.energy();
    let _ = sim.stability_warning();
}

/// The OBJ loader and the edge analysis, then the cloth built from the mesh under wind.
pub fn obj(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    for weld in [false, true] {
        let mesh = match Mesh::parse_obj(text, weld) {
            Ok(m) => m,
            Err(e) => {
                assert!(!e.is_empty());
                continue;
            }
        };
        // What a loaded mesh promises.
        let n = mesh.vertices.len();
        assert!(!mesh.triangles.is_empty());
        assert!(mesh.vertices.iter().all(|v| v.is_finite()));
        let mut used = vec![false; n];
        for t in &mesh.triangles {
            assert!(t.iter().all(|&i| (i as usize) < n), "index in range: {t:?} of {n}");
            assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2], "no repeated vertex: {t:?}");
            t.iter().for_each(|&i| used[i as usize] = true);
        }
        assert!(used.iter().all(|&u| u), "no unused vertex");
        let topo = mesh.topology();
        assert!(topo.edges.windows(2).all(|w| w[0] < w[1]), "edges sorted and unique");
        assert!(topo.edges.iter().all(|&(a, b)| a < b && (b as usize) < n));
        assert!(topo.bending.iter().all(|&(a, b)| a < b && (b as usize) < n));
        assert_eq!(mesh.topology(), topo, "the same every time");
        // Three steps from rest cannot blow up a cloth of sane size; a 1e38 m one in a 4 m/s wind can (and the
        // simulation reports that as a divergence), so only the sane ones must stay finite.
        let sane = mesh.vertices.iter().all(|v| v.abs().max_element() <= 1e3);
        if n <= MAX_NODES as usize {
            step_cloth(&mesh, sane);
        }
    }
}

/// A few steps of symplectic and implicit Euler on the mesh as a cloth (first vertex pinned) in wind; the state
/// must stay finite when `finite` is asked for.
fn step_cloth(mesh: &Mesh, finite: bool) {
    let k = Stiffness { structural: 100.0, shear: 100.0, bending: 10.0 };
    let mut cloth = Cloth::build(mesh, &mesh.vertices, 1.0, k, SpringPattern::Triangles);
    cloth.pin(0, 0);
    cloth.air_drag = drape::cloth::AirDrag::Uniform(0.01);
    let forces = ForceParams {
        gravity: DVec3::new(0.0, -9.81, 0.0),
        damping: 0.5,
        wind: WindNow { velocity: DVec3::new(3.0, 1.0, 2.0), friction: 0.8, enabled: true },
        precision: Default::default(),
    };
    for kind in [IntegratorKind::Symplectic, IntegratorKind::Implicit] {
        let sweep = Sweep::of(&cloth);
        let mut integrator = Integrator::new(kind, IntegratorSettings::default(), &cloth, &sweep);
        let sys = System { cloth: &cloth, sweep: &sweep, forces, par: Parallel::No };
        let n = cloth.nodes();
        let mut state = State { x: mesh.vertices.clone(), v: vec![DVec3::ZERO; n] };
        for _ in 0..3 {
            integrator.step(&sys, &mut state, 1e-3);
        }
        let ok = state.x.iter().chain(&state.v).all(|p| p.is_finite());
        assert!(ok || !finite, "{kind}: finite after 3 steps");
    }
}
