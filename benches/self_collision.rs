//! `cargo bench --bench self_collision`: what self-collision costs per step, split into detection (broad and
//! narrow phase) and response (push, friction, motion bound), against the same scene without it. Every
//! figure is the minimum over several rounds, the rounds of the cases interleaved, so a noisy shared machine
//! shows in the spread rather than in the ratio.
//!
//! ```text
//! cargo bench --bench self_collision              every case
//! cargo bench --bench self_collision -- pile      cases whose name contains "pile"
//! ```

use drape::scene::Scene;
use drape::sim::Simulation;
use std::path::PathBuf;
use std::time::Instant;

const ROUNDS: usize = 3;

struct Case {
    name: String,
    scene: &'static str,
    overrides: Vec<String>,
    /// Frames simulated (with self-collision) before timing, so the cloth is in its working state.
    warmup_frames: u64,
    /// Steps per round.
    steps: u32,
}

fn build(case: &Case, on: bool) -> Simulation {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(case.scene);
    let mut sim = Simulation::build(Scene::load(&path, &case.overrides).unwrap()).unwrap();
    for _ in 0..case.warmup_frames {
        sim.advance_frame().unwrap();
    }
    if !on {
        sim.self_collision = None;
    }
    sim
}

/// Seconds per step, the minimum over rounds: without, with, detection alone.
fn measure(case: &Case) -> (f64, f64, f64, usize) {
    let base = build(case, true);
    let mut best = [f64::INFINITY; 3];
    let mut contacts = 0;
    for _ in 0..ROUNDS {
        for (k, on) in [(0, false), (1, true)] {
            let mut sim = build_like(&base, on);
            let t = Instant::now();
            for _ in 0..case.steps {
                sim.step();
            }
            best[k] = best[k].min(t.elapsed().as_secs_f64() / case.steps as f64);
            contacts = contacts.max(sim.self_contacts);
        }
        let mut sc = base.self_collision.clone().unwrap();
        let t = Instant::now();
        for _ in 0..case.steps {
            sc.begin(&base.state.x);
            sc.detect(&base.cloth);
        }
        best[2] = best[2].min(t.elapsed().as_secs_f64() / case.steps as f64);
    }
    (best[0], best[1], best[2], contacts)
}

/// A fresh simulation of the same scene at the same state, with or without self-collision.
fn build_like(base: &Simulation, on: bool) -> Simulation {
    let mut sim = Simulation::build(base.scene.clone()).unwrap();
    sim.state = base.state.clone();
    sim.steps = base.steps;
    sim.frame = base.frame;
    if !on {
        sim.self_collision = None;
    }
    sim
}

fn main() {
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let pile = |n: usize, thickness: f64, warmup: u64, steps: u32| Case {
        name: format!("pile-{n}x{n}"),
        scene: "scenes/pile.toml",
        overrides: vec![format!("cloth.mesh.grid.cells=[{n},{n}]"), format!("self_collision.thickness={thickness}")],
        warmup_frames: warmup,
        steps,
    };
    let cases = [
        Case {
            name: "warp-cloth-128".into(),
            scene: "scenes/bench/warp-cloth-128.toml",
            overrides: vec!["self_collision.thickness=0.02".into()],
            warmup_frames: 10,
            steps: 20,
        },
        Case {
            name: "pile-shipped".into(),
            scene: "scenes/pile.toml",
            overrides: vec![],
            warmup_frames: 150,
            steps: 100,
        },
        pile(63, 0.006, 30, 40),
        pile(127, 0.004, 5, 10),
        pile(255, 0.002, 1, 3),
    ];
    println!(
        "{:<16} {:>12} {:>12} {:>8} {:>12} {:>12} {:>9}",
        "case", "without ms", "with ms", "ratio", "detect ms", "respond ms", "contacts"
    );
    for case in cases.iter().filter(|c| filter.as_ref().is_none_or(|f| c.name.contains(f.as_str()))) {
        let (off, on, detect, contacts) = measure(case);
        let respond = (on - off - detect).max(0.0);
        println!(
            "{:<16} {:>12.3} {:>12.3} {:>8.2} {:>12.3} {:>12.3} {:>9}",
            case.name,
            off * 1e3,
            on * 1e3,
            on / off,
            detect * 1e3,
            respond * 1e3,
            contacts
        );
    }
}
