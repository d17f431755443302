//! Self-collision on the shipped scenes that need it: with every integrator at the scene's own step, no two
//! triangles cross on any frame (counted by `drape::crossing`, the exact test that shares no code with the
//! collision response); the same scenes with `self_collision.enabled = false` do cross, so the check can
//! fail; and the result is the same bits on 1, 2 and 3 threads.

use super::common::*;
use drape::integrator::IntegratorKind;
use drape::parallel::Parallel;
use drape::scene::Scene;
use drape::sim::Simulation;

/// The shipped scenes with `[self_collision]`, and the simulated time of each run, s: long enough for the
/// cloth to reach itself (the disabled runs cross well before it), short enough for six integrators on two
/// cores (the napkin lands on the tablecloth at 0.2 s and lies still on it by 0.8 s).
const SCENES: [(&str, f64); 3] = [("pile", 3.0), ("twist", 3.0), ("napkin", 0.8)];

fn build(scene: &str, extra: &[String]) -> Simulation {
    let path = root().join("scenes").join(format!("{scene}.toml"));
    let duration = SCENES.iter().find(|(s, _)| *s == scene).map_or(3.0, |(_, d)| *d);
    let mut overrides = vec![format!("simulation.duration={duration:?}")];
    overrides.extend_from_slice(extra);
    Simulation::build(Scene::load(&path, &overrides).unwrap()).unwrap()
}

/// Runs to the end; returns (frame, crossing pairs) of the first frame with crossings, if any, and the
/// largest number of self-contacts seen in a frame.
fn run_counting(sim: &mut Simulation) -> (Option<(u64, usize)>, usize) {
    let mut most = 0;
    while sim.frame < sim.last_frame() {
        sim.advance_frame().unwrap_or_else(|d| panic!("{}: diverged: {d:?}", sim.scene.name));
        most = most.max(sim.self_contacts);
        let c = drape::crossing::count(&sim.state.x, &sim.cloth.triangles);
        if c.pairs > 0 {
            return (Some((sim.frame, c.pairs)), most);
        }
    }
    (None, most)
}

#[test]
fn no_triangles_cross_with_any_integrator_and_they_do_without_self_collision() {
    for (scene, _) in SCENES {
        for kind in IntegratorKind::ALL {
            let mut sim = build(scene, &[format!("simulation.integrator=\"{}\"", kind.name())]);
            let (crossed, most) = run_counting(&mut sim);
            assert_eq!(crossed, None, "{scene}/{kind}: triangles cross (frame, pairs)");
            assert!(most > 0, "{scene}/{kind}: the cloth never touched itself, so the scene tests nothing");
        }
        let mut off = build(scene, &["self_collision.enabled=false".into()]);
        let (crossed, _) = run_counting(&mut off);
        assert!(crossed.is_some(), "{scene} without self-collision must cross (else this test cannot fail)");
    }
}

/// FNV-1a over the raw bits of every position and velocity.
fn hash(sim: &Simulation) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for p in sim.state.x.iter().chain(&sim.state.v) {
        for c in p.to_array() {
            for b in c.to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
    }
    h
}

#[test]
fn self_collision_is_bit_identical_on_one_two_and_three_threads() {
    for (scene, duration) in SCENES {
        let run = |par: Parallel| {
            let mut sim = build(scene, &[format!("simulation.duration={:?}", duration.min(2.0))]);
            sim.par = par;
            let mut hashes = Vec::new();
            while sim.frame < sim.last_frame() {
                sim.advance_frame().unwrap();
                hashes.push(hash(&sim));
            }
            assert!(sim.self_contacts > 0, "{scene}: in contact at the end");
            hashes
        };
        let reference = run(Parallel::No);
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            assert_eq!(pool.install(|| run(Parallel::Yes)), reference, "{scene}: {threads} threads, frame by frame");
        }
    }
}
