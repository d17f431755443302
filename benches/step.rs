//! `cargo bench`: one step of each integrator on the 64 x 64 Warp benchmark grid, and the recorder logging a
//! frame of it into a file.
//!
//! A small timing loop of its own rather than criterion: criterion's dependencies (serde through ciborium or
//! serde_cbor) turn on serde features that Rerun's build does not use, and dev-dependencies share features
//! with `cargo test`, so adding it would rebuild all of Rerun for every test run. Each case is warmed up, then
//! timed in samples of about 50 ms; the report gives the median, fastest and slowest time per iteration.
//!
//! ```text
//! cargo bench                       every case
//! cargo bench -- symplectic         cases whose name contains "symplectic"
//! ```

use drape::integrator::IntegratorKind;
use drape::record::{self, Recorder, Sink, SpringLines};
use drape::scene::Scene;
use drape::sim::Simulation;
use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

const SAMPLES: usize = 15;
const SAMPLE_TIME: Duration = Duration::from_millis(50);
const WARM_UP: Duration = Duration::from_millis(300);

fn scene(overrides: &[&str]) -> Scene {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/bench/warp-cloth-64.toml");
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::load(&path, &overrides).expect("the bench scene loads")
}

/// Times `f`, printing median / min / max per iteration and, with `per`, nanoseconds per unit of work.
fn time(name: &str, per: Option<(f64, &str)>, mut f: impl FnMut()) {
    let start = Instant::now();
    let mut iterations = 0u64;
    while start.elapsed() < WARM_UP {
        f();
        iterations += 1;
    }
    let per_sample = ((iterations as f64 * SAMPLE_TIME.as_secs_f64() / start.elapsed().as_secs_f64()) as u64).max(1);
    let mut samples: Vec<f64> = (0..SAMPLES)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..per_sample {
                f();
            }
            t.elapsed().as_secs_f64() / per_sample as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    let us = |s: f64| s * 1e6;
    let median = samples[SAMPLES / 2];
    let unit = per.map_or(String::new(), |(n, what)| format!("  {:.2} ns per {what}", median * 1e9 / n));
    println!(
        "{name:32} median {:10.1} us   [min {:.1}, max {:.1}]{unit}",
        us(median),
        us(samples[0]),
        us(samples[SAMPLES - 1])
    );
}

fn main() {
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let wanted = |name: &str| filter.as_ref().is_none_or(|f| name.contains(f.as_str()));
    for kind in IntegratorKind::ALL {
        for threads in ["1", "auto"] {
            let name = format!("step/{kind}/threads-{threads}");
            if !wanted(&name) {
                continue;
            }
            let mut sim = Simulation::build(scene(&[])).unwrap();
            sim.set_integrator(kind);
            if threads == "1" {
                sim.par = drape::forces::Parallel::No;
            } else {
                sim.par = drape::forces::Parallel::Yes;
            }
            let springs = sim.cloth.springs.len() as f64;
            time(&name, Some((springs, "spring")), || sim.step());
            black_box(&sim.state);
        }
    }
    for lines in [SpringLines::None, SpringLines::All] {
        let name = format!("record/frame/springs-{}", if lines == SpringLines::None { "none" } else { "all" });
        if !wanted(&name) {
            continue;
        }
        let mut sim = Simulation::build(scene(&[])).unwrap();
        for _ in 0..10 {
            sim.advance_frame().unwrap();
        }
        let dir = std::env::temp_dir().join(format!("drape-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("record.rrd");
        let stream = record::open_stream(&Sink::File(path.clone()), "bench", record::blueprint::single(false)).unwrap();
        let mut recorder = Recorder::new(stream, "", lines);
        recorder.log_static(&sim).unwrap();
        let nodes = sim.cloth.nodes() as f64;
        time(&name, Some((nodes, "node")), || {
            sim.frame += 1;
            recorder.log_frame(&sim).unwrap();
        });
        recorder.finish().unwrap();
        let _ = std::fs::remove_dir_all(&dir);
    }
}
