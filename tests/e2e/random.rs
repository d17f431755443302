//! Random testing with fixed seeds: random OBJ meshes (duplicate vertices, slivers, isolated vertices,
//! repeated indices, collinear triangles, quads, negative indices) and random valid scenes (grids, fixers on
//! nodes, winds, colliders, every integrator) run a few frames without panics or non-finite values.
//!
//! A run may stop with a divergence only for stretch (a sliver's millimetre spring is easily pulled to ten
//! times its length, and a cloth may start inside a collider): never with a non-finite number, since every
//! scene is stepped inside its scheme's estimated stability limit.

use super::common::*;
use drape::integrator::IntegratorKind;
use drape::keyframes::track::rotation_from_degrees;
use drape::mesh::Mesh;
use drape::scene::Scene;
use drape::sim::Simulation;
use glam::DVec3;

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, and the same sequence everywhere for a seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// Uniform in 0..n.
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    fn vec3(&mut self, r: f64) -> [f64; 3] {
        [self.range(-r, r), self.range(-r, r), self.range(-r, r)]
    }
}

/// Formats a list of numbers as TOML (`{:?}` keeps every bit and always writes a decimal point).
fn list(v: &[f64]) -> String {
    format!("[{}]", v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", "))
}

/// Runs up to `frames` frames; panics on a non-finite value, returns whether it ran without a divergence.
fn run_frames(sim: &mut Simulation, frames: u64, what: &str) -> bool {
    for _ in 0..frames.min(sim.last_frame()) {
        let result = sim.advance_frame();
        let finite = sim.state.x.iter().chain(&sim.state.v).all(|p| p.is_finite());
        assert!(finite, "{what}: frame {}: a non-finite position or velocity ({result:?})", sim.frame);
        if let Err(d) = result {
            assert!(d.reason.contains("stretched"), "{what}: only stretch may stop a run: {}", d.reason);
            return false;
        }
    }
    true
}

/// The integrator's substeps, raised to its stability limit when the scene's are too few (`None`: the scheme
/// is not usable here, e.g. explicit Euler with no damping).
fn stable_overrides(sim: &Simulation) -> Option<Vec<String>> {
    let kind = sim.scene.integrator;
    if kind == IntegratorKind::Explicit && sim.stability().limit(kind) == Some(0.0) {
        return None;
    }
    match sim.suggested_substeps(kind) {
        Some(s) if s > 2000 => None,
        Some(s) => Some(vec![format!("simulation.substeps={s}")]),
        None => Some(Vec::new()),
    }
}

/// A random OBJ: vertices in a 4 m box, some duplicated, some isolated; triangles of every degenerate kind.
fn random_obj(rng: &mut Rng) -> String {
    let mut v: Vec<[f64; 3]> = (0..3 + rng.below(25)).map(|_| rng.vec3(2.0)).collect();
    for _ in 0..rng.below(6) {
        let copy = v[rng.below(v.len())];
        v.push(copy); // a duplicate: coincident with another vertex
    }
    let used = v.len();
    let mut faces: Vec<Vec<i64>> = Vec::new();
    for _ in 0..1 + rng.below(30) {
        let (a, b, c, d) = (rng.below(used), rng.below(used), rng.below(used), rng.below(used));
        match rng.below(10) {
            0 => {
                // A sliver: the third corner just off the segment a-b.
                let t = rng.unit();
                let eps = 10f64.powf(rng.range(-6.0, -2.0));
                let off = rng.vec3(eps);
                v.push(std::array::from_fn(|k| v[a][k] + t * (v[b][k] - v[a][k]) + off[k]));
                faces.push(vec![a as i64, b as i64, v.len() as i64 - 1]);
            }
            1 => faces.push(vec![a as i64, a as i64, b as i64]), // repeated index
            2 => {
                v.push(std::array::from_fn(|k| 0.5 * (v[a][k] + v[b][k]))); // exactly collinear
                faces.push(vec![a as i64, b as i64, v.len() as i64 - 1]);
            }
            3 => faces.push(vec![a as i64, b as i64, c as i64, d as i64]), // a quad, triangulated by tobj
            _ => faces.push(vec![a as i64, b as i64, c as i64]),
        }
    }
    for _ in 0..rng.below(4) {
        v.push(rng.vec3(3.0)); // isolated: no face uses it
    }
    let mut text = String::from("# random mesh\n");
    for p in &v {
        text += &format!("v {} {} {}\n", p[0] as f32, p[1] as f32, p[2] as f32);
    }
    let n = v.len() as i64;
    for f in &faces {
        // Half of the faces count back from the end (OBJ's negative indices).
        let negative = rng.chance(0.5);
        let idx: Vec<String> =
            f.iter().map(|&i| if negative { (i - n).to_string() } else { (i + 1).to_string() }).collect();
        text += &format!("f {}\n", idx.join(" "));
    }
    text
}

#[test]
fn random_meshes_load_and_simulate_without_non_finite_values() {
    let dir = scratch("random_meshes");
    let (mut loaded, mut whole) = (0, 0);
    for seed in 0..150u64 {
        let mut rng = Rng(seed);
        let obj = random_obj(&mut rng);
        let weld = rng.chance(0.5);
        let what = format!("mesh seed {seed} (weld {weld})");
        let mesh = match Mesh::parse_obj(&obj, weld) {
            Ok(m) => m,
            Err(e) => {
                assert!(
                    e.contains("no (non-degenerate) triangles"),
                    "{what}: only an all-degenerate mesh fails: {e}\n{obj}"
                );
                continue;
            }
        };
        loaded += 1;
        assert!(mesh.triangles.iter().flatten().all(|&i| (i as usize) < mesh.vertices.len()), "{what}");
        let file = format!("mesh{seed}.obj");
        std::fs::write(dir.join(&file), &obj).unwrap();
        let kind = IntegratorKind::ALL[rng.below(IntegratorKind::ALL.len())];
        // Pin the first vertex in half of the runs (the box holds exactly it and anything coincident).
        let fixer = if rng.chance(0.5) {
            format!("[[fixers]]\ncenter = {}\nhalf_extents = [0.0, 0.0, 0.0]\n", list(&mesh.vertices[0].to_array()))
        } else {
            String::new()
        };
        let text = format!(
            "[simulation]\nintegrator = \"{}\"\nduration = 1.0\n[cloth]\nmesh = {{ obj = \"{file}\", weld = {weld} }}\n\
             node_mass = {:?}\nstiffness = {:?}\nbending_stiffness = {:?}\ndamping = {:?}\n\
             [wind]\nvelocity = {}\nfriction = {:?}\n{fixer}",
            kind.name(),
            rng.range(0.05, 1.0),
            rng.range(1.0, 300.0),
            rng.range(0.0, 30.0),
            rng.range(0.05, 1.0),
            list(&rng.vec3(5.0)),
            rng.range(0.0, 2.0),
        );
        let scene = Scene::parse(&text, &format!("mesh{seed}.toml"), &dir, "random", &[]).unwrap();
        let mut sim = Simulation::build(scene).unwrap_or_else(|e| panic!("{what}: {e}\n{text}"));
        let Some(overrides) = stable_overrides(&sim) else { continue };
        if !overrides.is_empty() {
            sim = Simulation::build(Scene::parse(&text, "m.toml", &dir, "random", &overrides).unwrap()).unwrap();
        }
        whole += run_frames(&mut sim, 5, &what) as usize;
    }
    assert!(loaded > 100 && whole > loaded / 2, "the cases mean something: {loaded} loaded, {whole} ran whole");
}

/// A random valid scene: a grid of any shape and orientation, fixers placed on nodes, wind with keys,
/// colliders, every integrator, the stretch limiter sometimes.
fn random_scene(rng: &mut Rng) -> String {
    let kind = IntegratorKind::ALL[rng.below(IntegratorKind::ALL.len())];
    let size = [rng.range(0.2, 8.0), rng.range(0.2, 8.0)];
    let cells = [1 + rng.below(12), 1 + rng.below(12)];
    let position = rng.vec3(3.0);
    let rotation = rng.vec3(180.0);
    let stencil = if rng.chance(0.5) { "stencil" } else { "triangles" };
    let mut text = format!(
        "[simulation]\nintegrator = \"{}\"\nframe_rate = {:?}\nsubsteps = {}\nduration = 5.0\ngravity = {}\n\
         [cloth]\nmesh = {{ grid = {{ size = {}, cells = [{}, {}], springs = \"{stencil}\" }} }}\n\
         position = {}\nrotation = {}\nnode_mass = {:?}\nstiffness = {:?}\nshear_stiffness = {:?}\n\
         bending_stiffness = {:?}\ndamping = {:?}\nair_drag = {:?}\n",
        kind.name(),
        [24.0, 30.0, 60.0, 120.0][rng.below(4)],
        1 + rng.below(20),
        list(&if rng.chance(0.2) { [0.0; 3] } else { rng.vec3(15.0) }),
        list(&size),
        cells[0],
        cells[1],
        list(&position),
        list(&rotation),
        rng.range(0.01, 2.0),
        rng.range(0.0, 2000.0),
        rng.range(0.0, 2000.0),
        rng.range(0.0, 200.0),
        rng.range(0.01, 2.0),
        if rng.chance(0.5) { 0.0 } else { rng.range(0.0, 0.5) },
    );
    if rng.chance(0.3) {
        text += &format!("max_strain = {:?}\nstrain_passes = {}\n", rng.range(0.0, 0.5), 1 + rng.below(8));
    }
    // Fixers centred on distinct nodes, each box smaller than half the node spacing, so each holds exactly its
    // node (a node inside two boxes would belong to the first, leaving the second empty: an error).
    let mesh = Mesh::grid(size, cells);
    let q = rotation_from_degrees(rotation);
    let spacing = (size[0] / cells[0] as f64).min(size[1] / cells[1] as f64);
    let mut nodes: Vec<usize> = (0..rng.below(3)).map(|_| rng.below(mesh.vertices.len())).collect();
    nodes.sort();
    nodes.dedup();
    for node in nodes {
        let center = DVec3::from(position) + q * mesh.vertices[node];
        let half = [0; 3].map(|_| rng.range(0.0, 0.49 * spacing));
        text += &format!("[[fixers]]\ncenter = {}\nhalf_extents = {}\n", list(&center.to_array()), list(&half));
        let mut t = 0.0;
        let keys: Vec<String> = (0..rng.below(4))
            .map(|_| {
                t += rng.range(0.01, 1.0);
                format!("{{ time = {t:?}, center = {}, rotation = {} }}", list(&rng.vec3(3.0)), list(&rng.vec3(90.0)))
            })
            .collect();
        text += &format!("keyframes = [{}]\n", keys.join(", "));
    }
    if rng.chance(0.7) {
        let mut t = 0.0;
        let keys: Vec<String> = (0..rng.below(4))
            .map(|_| {
                t += rng.range(0.01, 1.0);
                format!("{{ time = {t:?}, velocity = {}, enabled = {} }}", list(&rng.vec3(8.0)), rng.chance(0.7))
            })
            .collect();
        text += &format!(
            "[wind]\nvelocity = {}\nfriction = {:?}\nenabled = {}\nkeyframes = [{}]\n",
            list(&rng.vec3(8.0)),
            rng.range(0.0, 2.0),
            rng.chance(0.8),
            keys.join(", ")
        );
    }
    for _ in 0..rng.below(3) {
        let common = format!("friction = {:?}\nthickness = {:?}\n", rng.range(0.0, 1.0), rng.range(0.0, 0.05));
        text += &match rng.below(3) {
            0 => format!(
                "[[colliders]]\nshape = \"plane\"\npoint = {}\nnormal = {}\n{common}",
                list(&rng.vec3(4.0)),
                list(&rng.vec3(1.0))
            ),
            1 => format!(
                "[[colliders]]\nshape = \"sphere\"\ncenter = {}\nradius = {:?}\n{common}",
                list(&rng.vec3(4.0)),
                rng.range(0.1, 2.0)
            ),
            _ => format!(
                "[[colliders]]\nshape = \"box\"\ncenter = {}\nhalf_extents = {}\nrotation = {}\n{common}",
                list(&rng.vec3(4.0)),
                list(&[rng.range(0.1, 1.0), rng.range(0.1, 1.0), rng.range(0.1, 1.0)]),
                list(&rng.vec3(90.0)),
            ),
        };
    }
    text
}

#[test]
fn random_valid_scenes_run_without_non_finite_values() {
    let (mut ran, mut whole) = (0, 0);
    for seed in 0..250u64 {
        let mut rng = Rng(1_000_000 + seed);
        let text = random_scene(&mut rng);
        let what = format!("scene seed {seed}");
        let parse = |o: &[String]| Scene::parse(&text, "random.toml", std::path::Path::new("."), "random", o);
        let scene = parse(&[]).unwrap_or_else(|e| panic!("{what}: a valid scene is refused: {e}\n{text}"));
        let sim = Simulation::build(scene).unwrap_or_else(|e| panic!("{what}: {e}\n{text}"));
        let Some(overrides) = stable_overrides(&sim) else { continue };
        let mut sim = Simulation::build(parse(&overrides).unwrap()).unwrap();
        ran += 1;
        whole += run_frames(&mut sim, 4, &format!("{what}\n{text}")) as usize;
    }
    assert!(ran > 200 && whole > ran * 3 / 4, "the cases mean something: {ran} ran, {whole} whole");
}
