//! `drape bench`: time a scene frame by frame.
//!
//! After `--warmup` untimed frames, each of `--frames` frames is timed (stepping, and logging when
//! `--record` is given). Reports min / median / max milliseconds per frame, nanoseconds per spring update
//! (median frame time / (springs x substeps)), the process's peak resident memory, the CPU time the
//! process used during the timed frames (all threads; both from getrusage) and the load average before the
//! run, so a busy machine shows in the report.

use super::output::Output;
use super::run::apply_threads;
use super::summary::{BenchReport, Spread};
use super::{spring_lines, BenchArgs, Failure};
use crate::record::{self, Recorder, Sink};
use crate::sim::Simulation;
use std::time::Instant;

/// Peak resident set size of this process, bytes (from `getrusage`; 0 where it fails).
pub fn peak_rss() -> u64 {
    crate::memory::usage().0
}

/// CPU time this process has used, all threads, s (from `getrusage`; 0 where it fails).
pub fn cpu_seconds() -> f64 {
    crate::memory::usage().1
}

/// The one-minute load average (Linux; 0 elsewhere).
fn load_average() -> f64 {
    std::fs::read_to_string("/proc/loadavg").ok().and_then(|s| s.split_whitespace().next()?.parse().ok()).unwrap_or(0.0)
}

/// The most frames `--frames` and `--warmup` may ask for (the timings of 10 million frames take 80 MB).
pub const MAX_FRAMES: u64 = 10_000_000;

pub fn bench(args: BenchArgs) -> Result<(), Failure> {
    args.scene_args.refuse("bench", false, true, false)?;
    if !(1..=MAX_FRAMES).contains(&args.frames) {
        return Err(Failure::Input(format!("--frames: must be between 1 and {MAX_FRAMES}, got {}", args.frames)));
    }
    if args.warmup > MAX_FRAMES {
        return Err(Failure::Input(format!("--warmup: must be between 0 and {MAX_FRAMES}, got {}", args.warmup)));
    }
    let load = load_average();
    let threads = args.scene_args.configure_threads()?;
    let scene = args.scene_args.load(args.scene.as_ref())?;
    let mut sim = Simulation::build(scene)?;
    apply_threads(&mut sim, threads);
    if !args.ledger {
        sim.ledger = None;
    }
    let mut recorder = None;
    let mut output = None;
    if args.record {
        let lines = spring_lines(&args.springs, sim.cloth.springs.len(), args.json)?;
        let path = args
            .save
            .clone()
            .unwrap_or_else(|| std::env::temp_dir().join(format!("drape-bench-{}.rrd", std::process::id())));
        let out = Output::prepare(&path)?;
        let stream = record::open_stream(
            &Sink::File(out.temp_path().to_path_buf()),
            &crate::record::identity::Identity::of_run(&sim, None),
            record::blueprint::single_view(&record::blueprint::SingleView::of(&sim)),
            args.compress,
        )
        .map_err(Failure::Other)?;
        let mut r = Recorder::new(stream, "", lines);
        r.log_static(&sim).map_err(Failure::Other)?;
        r.log_frame(&sim).map_err(Failure::Other)?;
        recorder = Some(r);
        // Dropped on any early return (a divergence below), the output removes its temporary file.
        output = Some((out, args.save.is_none()));
    }
    let diverged = |d: crate::sim::Divergence| {
        Failure::Diverged(format!("diverged at frame {} during the benchmark: {}", d.frame, d.reason))
    };
    for _ in 0..args.warmup {
        sim.advance_frame().map_err(diverged)?;
        if let Some(r) = recorder.as_mut() {
            r.log_frame(&sim).map_err(Failure::Other)?;
        }
    }
    let mut ms = Vec::with_capacity(args.frames as usize);
    let cpu0 = cpu_seconds();
    let total = Instant::now();
    for _ in 0..args.frames {
        let t = Instant::now();
        sim.advance_frame().map_err(diverged)?;
        if let Some(r) = recorder.as_mut() {
            r.log_frame(&sim).map_err(Failure::Other)?;
        }
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let mut flush_ms = 0.0;
    if let Some(r) = recorder {
        let t = Instant::now();
        r.finish().map_err(Failure::Other)?;
        flush_ms = t.elapsed().as_secs_f64() * 1e3;
    }
    let wall = total.elapsed().as_secs_f64();
    let cpu = cpu_seconds() - cpu0;
    let mut bytes = 0;
    if let Some((out, temporary)) = output {
        bytes = std::fs::metadata(out.temp_path()).map(|m| m.len()).unwrap_or(0);
        if !temporary {
            out.commit()?;
        }
    }
    ms.sort_by(f64::total_cmp);
    let median = if ms.is_empty() { 0.0 } else { ms[ms.len() / 2] };
    let springs = sim.cloth.springs.len().max(1) as f64;
    let ns_per_spring = median * 1e6 / (springs * sim.scene.substeps as f64);
    let rss = peak_rss();
    let iterations: Vec<u32> = sim.frame_iterations.clone();
    let threads_used = if sim.par == crate::parallel::Parallel::Yes { rayon::current_num_threads() } else { 1 };
    let mean = if ms.is_empty() { 0.0 } else { ms.iter().sum::<f64>() / ms.len() as f64 };
    let report = BenchReport {
        scene: sim.scene.name.clone(),
        integrator: sim.scene.integrator.name().to_owned(),
        nodes: sim.cloth.nodes(),
        springs: sim.cloth.springs.len(),
        substeps: sim.scene.substeps,
        threads: threads_used,
        parallel: sim.par == crate::parallel::Parallel::Yes,
        frames: args.frames,
        record: args.record,
        ms_per_frame: Spread {
            min: ms.first().copied().unwrap_or(0.0),
            median,
            mean,
            max: ms.last().copied().unwrap_or(0.0),
        },
        frames_per_second: if median > 0.0 { 1e3 / median } else { 0.0 },
        ns_per_spring_update: ns_per_spring,
        wall_seconds: wall,
        cpu_seconds: cpu,
        load_average_before: load,
        flush_ms,
        recording_bytes: bytes,
        peak_rss_bytes: rss,
        solver_iterations_last_frame: iterations.clone(),
    };
    if args.json {
        outln!("{}", serde_json::to_string(&report).unwrap_or_default());
    } else {
        outln!(
            "{} ({}, {} nodes, {} springs, {} substeps, {} thread(s){}): {} frames",
            sim.scene.name,
            sim.scene.integrator,
            sim.cloth.nodes(),
            sim.cloth.springs.len(),
            sim.scene.substeps,
            threads_used,
            if args.record { ", recording" } else { "" },
            args.frames
        );
        outln!(
            "ms/frame     min {:.3}  median {:.3}  max {:.3}",
            ms.first().copied().unwrap_or(0.0),
            median,
            ms.last().copied().unwrap_or(0.0)
        );
        outln!("spring update {ns_per_spring:.2} ns (median frame / (springs x substeps))");
        if !iterations.is_empty() {
            outln!("solver       {:?} iterations per step in the last frame", iterations);
        }
        outln!("peak memory  {}", super::check::bytes(rss));
        outln!("time         {wall:.3} s wall, {cpu:.2} s CPU (all threads); load average {load:.2} before the run");
        if args.record {
            outln!("recording    {} ({} flush ms)", super::check::bytes(bytes), flush_ms as u64);
        }
    }
    Ok(())
}
