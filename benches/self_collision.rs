//! `cargo bench --bench self_collision`: what self-collision costs per step, split into detection (broad and
//! narrow phase, run only when the list's skin is used up) and the per-step rest (the listed primitives
//! evaluated, the push, friction, the motion bound), against the same scene without it. Each round steps
//! the scene without and with self-collision by turns, from the same state, timing each step: the ratio is
//! the median of the rounds' ratios (a burst of noise on a shared machine spoils one round, not the figure),
//! the times the minimum over rounds, and "detect" one detection on the state the timed steps end in.
//! warp-cloth-128 is timed at three points of its run (after 10, 60 and 108 frames): early on it falls
//! almost as a whole, later it swings from its pins, which costs self-collision far more.
//!
//! ```text
//! cargo bench --bench self_collision              every case
//! cargo bench --bench self_collision -- pile      cases whose name contains "pile"
//! cargo bench --bench self_collision -- =pile-63x63   the case of exactly that name
//! ```

use drape::scene::Scene;
use drape::sim::Simulation;
use std::path::PathBuf;
use std::time::Instant;

struct Case {
    name: String,
    scene: &'static str,
    overrides: Vec<String>,
    /// Frames simulated (with self-collision) before timing, so the cloth is in its working state.
    warmup_frames: u64,
    /// Steps per round, and rounds (each from the same state; the minimum is kept).
    steps: u32,
    rounds: usize,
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

/// What one case measured.
struct Figures {
    /// Seconds per step, the minimum over rounds: without, with, one detection.
    without: f64,
    with: f64,
    detect: f64,
    /// With over without, per round (the two timed back to back), sorted: the median is the figure, the
    /// ends show the machine's noise.
    ratios: Vec<f64>,
    /// Detections per step in the timed steps with self-collision.
    rate: f64,
    contacts: usize,
    /// Triangles that entered the broad phase at the last detection (the rest were certified).
    hot: usize,
}

/// The minimum over rounds of each time, and each round's ratio.
fn measure(case: &Case) -> Figures {
    let base = build(case, true);
    let mut best = [f64::INFINITY; 3];
    let mut ratios = Vec::new();
    let mut contacts = 0;
    let mut rate = 0.0;
    let mut hot = 0;
    for _ in 0..case.rounds {
        // Without and with step by turns, so that the machine's bursts of noise fall on both alike.
        let mut sims = [build_like(&base, false), build_like(&base, true)];
        let mut round = [0.0; 2];
        for _ in 0..case.steps {
            for (k, sim) in sims.iter_mut().enumerate() {
                let t = Instant::now();
                sim.step();
                round[k] += t.elapsed().as_secs_f64();
            }
        }
        for k in 0..2 {
            round[k] /= case.steps as f64;
            best[k] = best[k].min(round[k]);
        }
        let [_, end] = sims;
        contacts = contacts.max(end.self_contacts);
        if let Some(sc) = &end.self_collision {
            let before = base.self_collision.as_ref().map_or(0, |b| b.detections);
            rate = (sc.detections - before) as f64 / case.steps as f64;
            hot = sc.hot_triangles();
        }
        ratios.push(round[1] / round[0]);
        // One detection, on the state the timed steps with self-collision ended in.
        let mut sc = end.self_collision.clone().unwrap();
        let t = Instant::now();
        for _ in 0..case.steps {
            sc.invalidate();
            sc.begin(&end.state.x, &end.state.v, &[], end.h);
            sc.detect(&end.cloth);
        }
        best[2] = best[2].min(t.elapsed().as_secs_f64() / case.steps as f64);
    }
    ratios.sort_by(f64::total_cmp);
    Figures { without: best[0], with: best[1], detect: best[2], ratios, rate, contacts, hot }
}

/// A fresh simulation of the same scene at the same state, with or without self-collision.
fn build_like(base: &Simulation, on: bool) -> Simulation {
    let mut sim = Simulation::build(base.scene.clone()).unwrap();
    sim.state = base.state.clone();
    sim.steps = base.steps;
    sim.frame = base.frame;
    // Self-collision carries on from the base's (its list, skins and patch fits were made on this state),
    // as it does from one step to the next in a run: a fresh one would time its first detection's set-up
    // (finding the grids, first allocations), which a run pays once.
    sim.self_collision = if on { base.self_collision.clone() } else { None };
    sim
}

/// The triangles of a case's cloth.
fn case_triangles(case: &Case) -> usize {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(case.scene);
    Simulation::build(Scene::load(&path, &case.overrides).unwrap()).unwrap().cloth.triangles.len()
}

fn main() {
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let pile = |n: usize, thickness: f64, warmup: u64, steps: u32, rounds: usize| Case {
        name: format!("pile-{n}x{n}"),
        scene: "scenes/pile.toml",
        overrides: vec![format!("cloth.mesh.grid.cells=[{n},{n}]"), format!("self_collision.thickness={thickness}")],
        warmup_frames: warmup,
        steps,
        rounds,
    };
    // warp-cloth-128 with self-collision on, timed after `warmup` frames.
    let warp = |name: &str, warmup: u64, rounds: usize| Case {
        name: name.into(),
        scene: "scenes/bench/warp-cloth-128.toml",
        overrides: vec!["self_collision.thickness=0.02".into()],
        warmup_frames: warmup,
        steps: 40,
        rounds,
    };
    let cases = [
        warp("warp-cloth-128", 10, 9),
        // The same scene later in its run: falling fast at 1 s, swinging from its pins at 1.8 s
        // (benches/runs/2026-12-15-self-collision-5.md: the window at 0.17 s above is the cheap part of the run).
        warp("warp-cloth-128@1s", 60, 5),
        warp("warp-cloth-128@1.8s", 108, 5),
        Case {
            name: "pile-shipped".into(),
            scene: "scenes/pile.toml",
            overrides: vec![],
            warmup_frames: 150,
            steps: 100,
            rounds: 5,
        },
        // Thickness 0.38 of the shortest rest edge (the 1 m side over n cells), as the shipped pile has: a
        // thicker one would put the rest shape's own neighbourhood within reach (drape warns above half).
        pile(63, 0.006, 30, 40, 9),
        pile(127, 0.003, 5, 10, 3),
        pile(255, 0.0015, 1, 3, 3),
    ];
    println!(
        "{:<20} {:>11} {:>11} {:>7} {:>13} {:>11} {:>9} {:>11} {:>11} {:>9} {:>15}",
        "case",
        "without ms",
        "with ms",
        "ratio",
        "round ratios",
        "detect ms",
        "per step",
        "detect/st",
        "rest/st",
        "contacts",
        "hot triangles"
    );
    let wanted = |name: &str| match filter.as_deref() {
        None => true,
        Some(f) => f.strip_prefix('=').map_or(name.contains(f), |exact| name == exact),
    };
    for case in cases.iter().filter(|c| wanted(&c.name)) {
        let f = measure(case);
        // Detection's share of a step, and the rest: listed primitives, push, bound.
        let detect = f.detect * f.rate;
        let rest = (f.with - f.without - detect).max(0.0);
        println!(
            "{:<20} {:>11.3} {:>11.3} {:>7.2} {:>13} {:>11.3} {:>9.3} {:>11.3} {:>11.3} {:>9} {:>15}",
            case.name,
            f.without * 1e3,
            f.with * 1e3,
            f.ratios[f.ratios.len() / 2],
            format!("{:.2}-{:.2}", f.ratios[0], f.ratios[f.ratios.len() - 1]),
            f.detect * 1e3,
            f.rate,
            detect * 1e3,
            rest * 1e3,
            f.contacts,
            format!("{} of {}", f.hot, case_triangles(case))
        );
    }
}
