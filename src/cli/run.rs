//! `drape run`: one scene into one recording, or every scene of a folder (`--all`), with summaries.

use super::output::Output;
use super::summary::{self, ClothSummary, Energies, Ledger, RunSummary};
use super::{spring_lines, stop_requested, Failure, RunArgs};
use crate::integrator::IntegratorKind;
use crate::measure::Energy;
use crate::parallel::Parallel;
use crate::record::{self, Recorder, Sink};
use crate::sim::{Divergence, Event, Level, SelfCrossings, Simulation};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How a run ended.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Integrator name.
    pub integrator: String,
    /// The last frame whose state was recorded (the recording holds frames 0 to `frames`).
    pub frames: u64,
    /// Steps taken.
    pub steps: u64,
    /// Wall-clock seconds for simulating and recording.
    pub wall: f64,
    /// Set when the run diverged.
    pub diverged: Option<Divergence>,
    /// Set when a signal stopped the run.
    pub interrupted: bool,
    /// Energies of the last recorded state, J.
    pub energy: Energy,
    /// Energies of the initial state, J.
    pub initial_energy: Energy,
    /// Largest structural strain l / l0 - 1 over the recorded frames (a divergence's reason is about the
    /// frame after the last one recorded).
    pub max_strain: f64,
    /// Implicit: steps whose CG stopped at `cg_max_iterations` before reaching `cg_tolerance`.
    pub cg_capped_steps: u64,
    /// The largest strain passed [`crate::material::RUBBER_STRAIN`] (warned once).
    pub rubber: bool,
    /// Set when triangles crossed (the scene has `[self_collision]`; a failure when it is enabled).
    pub self_crossings: Option<SelfCrossings>,
}

impl Outcome {
    /// The summary (the `--summary` format) of this run of `sim`, whose recording went to `output`.
    pub fn summary(&self, sim: &Simulation, output: Option<&Path>) -> RunSummary {
        let total = self.energy.total();
        let change = total - self.initial_energy.total();
        let finite = |x: f64| x.is_finite().then_some(x);
        // With several cloths, each one's name, nodes, springs and mass (kg), and its own spring damping d and
        // air drag (N*s/m), stretch limit and limiter passes; one cloth's summary is as ever.
        let parts = &sim.cloth.parts;
        let cloths = (parts.len() > 1).then(|| {
            parts
                .iter()
                .zip(&sim.scene.cloths)
                .zip(&sim.cloth_damping)
                .map(|((p, spec), &damping)| ClothSummary {
                    name: p.name.clone(),
                    nodes: p.nodes.len(),
                    springs: p.springs.len(),
                    mass: sim.cloth.mass[p.nodes.clone()].iter().sum(),
                    damping,
                    air_drag: spec.air_drag,
                    max_strain: spec.strain_limit,
                    strain_passes: spec.strain_passes,
                })
                .collect()
        });
        RunSummary {
            scene: sim.scene.name.clone(),
            scene_file: sim.scene.file.clone(),
            integrator: self.integrator.clone(),
            variant: None,
            status: self.status(),
            frames: self.frames,
            planned_last_frame: sim.last_frame(),
            steps: self.steps,
            step_seconds: sim.h,
            wall_seconds: self.wall,
            steps_per_second: if self.wall > 0.0 { self.steps as f64 / self.wall } else { 0.0 },
            diverged: self.diverged.as_ref().map(summary::Diverged::of),
            interrupted: self.interrupted,
            final_energy: Energies::finite(&self.energy),
            initial_energy: Energies::of(&self.initial_energy),
            energy_change: finite(change),
            energy_ledger: sim.ledger.as_ref().map(|l| Ledger {
                dissipated: l.dissipated,
                injected: l.injected,
                drift: finite(l.drift(total)),
            }),
            energy_drift: finite(sim.ledger.as_ref().map_or(change, |l| l.drift(total))),
            max_strain: self.max_strain,
            rubber_warning: self.rubber,
            cg_capped_steps: self.cg_capped_steps,
            self_crossings: self.self_crossings.as_ref().map(summary::SelfCrossings::of),
            output: output.map(|p| p.display().to_string()),
            cloths,
        }
    }

    /// `ok`, `diverged at frame F`, `interrupted at frame F` or `passed through itself at frame F`.
    pub fn status(&self) -> String {
        match (&self.diverged, self.interrupted, self.crossed()) {
            (Some(d), _, _) => format!("diverged at frame {}", d.frame),
            (None, true, _) => format!("interrupted at frame {}", self.frames),
            (None, false, Some(c)) => format!("passed through itself at frame {}", c.first_frame),
            (None, false, None) => "ok".to_owned(),
        }
    }

    /// The crossings, when self-collision was enabled: the run failed to keep its cloth from passing through
    /// itself.
    pub fn crossed(&self) -> Option<&SelfCrossings> {
        self.self_crossings.as_ref().filter(|c| c.enabled)
    }

    /// The one-line message for crossings with self-collision enabled.
    pub fn crossing_message(&self) -> Option<String> {
        self.crossed().map(|c| {
            let (most, at) = c.max.unwrap_or((c.pairs, c.first_frame));
            format!(
                "passed through itself at frame {} (t = {:.4} s) with {}: {} pair(s) of triangles cross although \
                 self-collision is enabled (at most {most} on one frame, first at frame {at}); the recording is whole",
                c.first_frame, c.time, self.integrator, c.pairs
            )
        })
    }

    /// The one-line message for a divergence.
    pub fn divergence_message(&self) -> Option<String> {
        self.diverged.as_ref().map(|d| {
            format!("diverged at frame {} (t = {:.4} s) with {}: {}", d.frame, d.time, self.integrator, d.reason)
        })
    }
}

/// Simulates every frame of `sim`, logging to `rec` when given. Stops early on divergence or a signal; the
/// recording then holds every frame up to that point and the events say why.
pub fn simulate(
    sim: &mut Simulation,
    rec: Option<&mut Recorder>,
    bar: Option<&ProgressBar>,
) -> anyhow::Result<Outcome> {
    simulate_watched(sim, rec, bar, &mut |_, _| Ok(()))
}

/// A frame watcher: called with the simulation and its recorder after every frame is recorded (frame 0
/// included), e.g. to measure and log a comparison's error against its reference.
pub type Watch<'a> = dyn FnMut(&Simulation, Option<&mut Recorder>) -> anyhow::Result<()> + 'a;

/// [`simulate`], calling `watch` after every recorded frame.
pub fn simulate_watched(
    sim: &mut Simulation,
    mut rec: Option<&mut Recorder>,
    bar: Option<&ProgressBar>,
    watch: &mut Watch,
) -> anyhow::Result<Outcome> {
    let start = Instant::now();
    let last = sim.last_frame();
    let mut max_strain = sim.structural_strain();
    let initial_energy = sim.energy();
    if let Some(r) = rec.as_deref_mut() {
        r.log_static(sim)?;
        r.log_frame(sim)?;
        let mut events: Vec<Event> = sim
            .warnings()
            .iter()
            .map(|w| Event { time: 0.0, text: format!("warning: {w}"), level: Level::Warn })
            .collect();
        events.extend(sim.take_events(0.0));
        r.log_events(0, 0.0, &events)?;
    }
    watch(sim, rec.as_deref_mut())?;
    let mut diverged = None;
    let mut interrupted = false;
    // Steps whose CG stopped at `cg_max_iterations` instead of reaching `cg_tolerance` (implicit only).
    let cap = (sim.scene.integrator == IntegratorKind::Implicit).then_some(sim.scene.settings.implicit.max_iterations);
    let mut capped = 0u64;
    let mut rubber = false;
    let mut crossing_warned = sim.self_crossings.is_some();
    while sim.frame < last {
        if stop_requested() {
            interrupted = true;
            break;
        }
        match sim.advance_frame() {
            Ok(()) => {
                let mut events = sim.take_events(sim.time());
                let hit = cap.map_or(0, |c| sim.frame_iterations.iter().filter(|&&i| i >= c).count() as u64);
                if hit > 0 && capped == 0 {
                    let text = format!(
                        "warning: CG reached cg_max_iterations = {} at frame {} without reaching cg_tolerance = {:e}; \
                         the summary counts such steps (cg_capped_steps)",
                        cap.unwrap_or(0),
                        sim.frame,
                        sim.scene.settings.implicit.tolerance
                    );
                    eprintln!("{}: {}: {text}", sim.scene.file, sim.scene.integrator.name());
                    events.push(Event { time: sim.time(), text, level: Level::Warn });
                }
                capped += hit;
                // With self-collision enabled the run fails and its last message says so; else one warning.
                if let (Some(c), false) = (&sim.self_crossings, crossing_warned) {
                    crossing_warned = true;
                    if !c.enabled {
                        eprintln!(
                            "{}: {}: warning: {} pair(s) of triangles cross at frame {} (t = {:.3} s; \
                             self_collision.enabled = false)",
                            sim.scene.file,
                            sim.scene.integrator.name(),
                            c.pairs,
                            c.first_frame,
                            c.time
                        );
                    }
                }
                // A recorder measures the strain it logs; without one, the summary measures it.
                let strain = match rec.as_deref_mut() {
                    Some(r) => {
                        let strain = r.log_frame(sim)?;
                        events.extend(rubber_event(sim, strain, &mut rubber));
                        r.log_events(sim.frame, sim.time(), &events)?;
                        strain
                    }
                    None => {
                        let strain = sim.structural_strain();
                        rubber_event(sim, strain, &mut rubber);
                        strain
                    }
                };
                max_strain = max_strain.max(strain);
                watch(sim, rec.as_deref_mut())?;
            }
            Err(d) => {
                if let Some(r) = rec.as_deref_mut() {
                    let text = format!("diverged at frame {} (t = {:.4} s): {}", d.frame, d.time, d.reason);
                    r.log_events(d.frame, d.time, &[Event { time: d.time, text, level: Level::Error }])?;
                }
                diverged = Some(d);
                break;
            }
        }
        if let Some(b) = bar {
            b.set_position(sim.frame);
        }
    }
    let recorded = if diverged.is_some() { sim.frame - 1 } else { sim.frame };
    if let Some(r) = rec {
        let text = if interrupted {
            format!("run interrupted at frame {recorded}")
        } else if diverged.is_some() {
            String::new()
        } else {
            format!("run finished: {} frames, {} steps", recorded, sim.steps)
        };
        if !text.is_empty() {
            r.log_events(
                recorded,
                recorded as f64 / sim.scene.frame_rate,
                &[Event { time: 0.0, text, level: Level::Info }],
            )?;
        }
        r.send_rows()?;
    }
    let energy = if diverged.is_some() {
        Energy { kinetic: f64::NAN, gravitational: f64::NAN, elastic: f64::NAN }
    } else {
        sim.energy()
    };
    Ok(Outcome {
        integrator: sim.scene.integrator.name().to_owned(),
        frames: recorded,
        steps: sim.steps,
        wall: start.elapsed().as_secs_f64(),
        diverged,
        interrupted,
        energy,
        initial_energy,
        max_strain,
        cg_capped_steps: capped,
        rubber,
        self_crossings: sim.self_crossings,
    })
}

/// The first time the strain passes the rubber threshold: the warning on stderr, and as an event.
fn rubber_event(sim: &Simulation, strain: f64, warned: &mut bool) -> Option<Event> {
    if *warned {
        return None;
    }
    let text = format!("warning: {}", sim.rubber_warning(strain)?);
    *warned = true;
    eprintln!("{}: {}: {text}", sim.scene.file, sim.scene.integrator.name());
    Some(Event { time: sim.time(), text, level: Level::Warn })
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub fn progress(frames: u64, label: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(frames);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] frame {pos}/{len} {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(label.to_owned());
    bar
}

pub(super) fn apply_threads(sim: &mut Simulation, threads: Option<usize>) {
    if let Some(n) = threads {
        sim.par = if n > 1 { Parallel::Yes } else { Parallel::No };
    }
}

/// Runs one loaded simulation into `sink`; returns the outcome and the output path for files.
fn run_one(
    mut sim: Simulation,
    sink: Sink,
    args_springs: &Option<String>,
    compress: bool,
    quiet: bool,
    summary: Option<&Path>,
    name: Option<&str>,
) -> Result<Outcome, Failure> {
    let lines = spring_lines(args_springs, sim.cloth.springs.len(), quiet)?;
    let output = match &sink {
        Sink::File(p) => Some(Output::prepare(p)?),
        _ => None,
    };
    if let Some(s) = summary {
        super::output::check_writable(s)?;
    }
    for w in &sim.warnings() {
        eprintln!("warning: {}: {w}", sim.scene.file);
    }
    if sim.scene.substeps_auto && !quiet {
        eprintln!(
            "note: {}: {}",
            sim.scene.file,
            sim.stability().auto_note(sim.scene.integrator, sim.scene.frame_rate)
        );
    }
    let stream_sink = match &output {
        Some(o) => Sink::File(o.temp_path().to_path_buf()),
        None => sink.clone(),
    };
    let identity = crate::record::identity::Identity::of_run(&sim, name);
    // On any early return below, the output (dropped) removes its temporary file.
    let stream = record::open_stream(
        &stream_sink,
        &identity,
        record::blueprint::single_view(&record::blueprint::SingleView::of(&sim)),
        compress,
    )
    .map_err(Failure::Other)?;
    let mut recorder = Recorder::new(stream, "", lines);
    let bar = progress(sim.last_frame(), &sim.scene.name, quiet);
    let result = simulate(&mut sim, Some(&mut recorder), Some(&bar));
    bar.finish_and_clear();
    let summarised = match &result {
        Ok(o) => serde_json::to_value(o.summary(&sim, None))
            .map_err(anyhow::Error::from)
            .and_then(|v| recorder.send_summary(&v)),
        Err(_) => Ok(()),
    };
    let closed = summarised.and(recorder.finish());
    let outcome = match (result, closed) {
        (Ok(o), Ok(())) => o,
        (Err(e), _) | (_, Err(e)) => return Err(Failure::Other(e)),
    };
    let out_path = match output {
        Some(o) => Some(o.commit()?),
        None => None,
    };
    if let Some(s) = summary {
        summary::write(s, &outcome.summary(&sim, out_path.as_deref()))?;
    }
    if !quiet {
        let dest = match (&out_path, &sink) {
            (Some(p), _) => p.display().to_string(),
            (None, Sink::Spawn) => "spawned viewer".into(),
            (None, _) => "viewer".into(),
        };
        eprintln!(
            "{}: {} frames, {} steps with {} in {:.2} s ({:.0} steps/s) -> {dest}",
            sim.scene.name,
            outcome.frames,
            outcome.steps,
            outcome.integrator,
            outcome.wall,
            outcome.steps as f64 / outcome.wall.max(1e-9),
        );
    }
    Ok(outcome)
}

fn finish(outcome: &Outcome, sim_rate: f64) -> Result<(), Failure> {
    if let Some(m) = outcome.divergence_message() {
        return Err(Failure::Diverged(m));
    }
    if outcome.interrupted {
        return Err(Failure::Interrupted(format!(
            "interrupted at frame {} (t = {:.4} s); the recording holds frames 0 to {}",
            outcome.frames,
            outcome.frames as f64 / sim_rate,
            outcome.frames
        )));
    }
    if let Some(m) = outcome.crossing_message() {
        return Err(Failure::Crossed(m));
    }
    Ok(())
}

/// `drape run`.
pub fn run(args: RunArgs) -> Result<(), Failure> {
    if let Some(dir) = &args.all {
        return run_all(&args, dir);
    }
    if args.shard.is_some() {
        return Err(Failure::Input("--shard K/N: only with --all DIR (it picks a share of DIR's scenes)".into()));
    }
    if args.out_dir.is_some() {
        return Err(Failure::Input(
            "--out-dir DIR: only with --all DIR (one run writes to --save FILE, by default <scene name>.rrd here)"
                .into(),
        ));
    }
    let threads = args.scene_args.configure_threads()?;
    let scene = args.scene_args.load(args.scene.as_ref())?;
    let mut sim = Simulation::build(scene)?;
    apply_threads(&mut sim, threads);
    let sink = if args.spawn {
        Sink::Spawn
    } else if let Some(url) = &args.connect {
        Sink::Connect(url.clone())
    } else {
        Sink::File(args.save.clone().unwrap_or_else(|| PathBuf::from(format!("{}.rrd", sim.scene.name))))
    };
    let rate = sim.scene.frame_rate;
    let outcome =
        run_one(sim, sink, &args.springs, args.compress, args.quiet, args.summary.as_deref(), args.name.as_deref())?;
    finish(&outcome, rate)
}

/// `drape run --all DIR --out-dir OUT`.
fn run_all(args: &RunArgs, dir: &Path) -> Result<(), Failure> {
    let out_dir = args
        .out_dir
        .clone()
        .ok_or_else(|| Failure::Input("--all needs --out-dir DIR for the recordings and summaries".into()))?;
    let threads = args.scene_args.configure_threads()?;
    let shard = super::shard::Shard::from_args_or_env(args.shard.as_deref())?;
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Failure::Input(format!("--all {}: cannot read the folder: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml") && p.is_file())
        .collect();
    scenes.sort();
    if scenes.is_empty() {
        return Err(Failure::Input(format!("--all {}: no *.toml scene files in it", dir.display())));
    }
    if let Some((shard, from)) = shard {
        let total = scenes.len();
        scenes = shard.select(&scenes);
        if !args.quiet {
            eprintln!("shard {shard} (from {from}): {} of {total} scenes", scenes.len());
        }
        if scenes.is_empty() {
            // An empty share is a valid run of nothing: its (empty) folder still joins the gathered report.
            super::out_dir::prepare(&out_dir, &[], args.force)?;
            return Ok(());
        }
    }
    // Outputs are named by the scenes' `name`: two scenes of one name would overwrite each other's files.
    let loaded: Vec<(PathBuf, Result<crate::scene::Scene, Failure>)> =
        scenes.into_iter().map(|p| (p.clone(), args.scene_args.load(Some(&p)))).collect();
    let mut names: std::collections::BTreeMap<&str, &Path> = Default::default();
    for (path, scene) in &loaded {
        let Ok(scene) = scene else { continue };
        if let Some(first) = names.insert(&scene.name, path) {
            return Err(Failure::Input(format!(
                "--all {}: {} and {} both name their scene \"{}\", so both would write {}.rrd; give one of them \
                 another `name`",
                dir.display(),
                first.display(),
                path.display(),
                scene.name,
                out_dir.join(&scene.name).display()
            )));
        }
    }
    // A scene's outputs are named by its `name`, or by its file when it could not be built.
    let outputs: Vec<String> = loaded
        .iter()
        .flat_map(|(path, scene)| {
            let stem = path.file_stem().unwrap_or_default().to_string_lossy().into_owned();
            std::iter::once(stem).chain(scene.as_ref().ok().map(|s| s.name.clone()))
        })
        .collect();
    let removed = super::out_dir::prepare(&out_dir, &outputs, args.force)?;
    if removed > 0 && !args.quiet {
        eprintln!("note: removed the {removed} files the previous run --all left in {}", out_dir.display());
    }
    let mut rows: Vec<(String, String, String, String, String)> = Vec::new();
    let mut tally = Tally::default();
    let mut recordings = Vec::new();
    let mut stopped = None;
    for (path, scene) in loaded {
        let label = path.file_name().unwrap_or_default().to_string_lossy().into_owned();
        let built = scene.and_then(|s| Simulation::build(s).map_err(Failure::from));
        let mut sim = match built {
            Ok(s) => s,
            Err(f) => {
                eprintln!("{label}: {}", f.message());
                super::report::write_failure(&out_dir, &path, None, None, &f)?;
                rows.push((label.clone(), "-".into(), "-".into(), "invalid".into(), "-".into()));
                tally.failed(f.code(), label);
                continue;
            }
        };
        apply_threads(&mut sim, threads);
        let name = sim.scene.name.clone();
        let rec = out_dir.join(format!("{name}.rrd"));
        let summary = out_dir.join(format!("{name}.summary.json"));
        let integrator = sim.scene.integrator.name().to_owned();
        match run_one(sim, Sink::File(rec.clone()), &args.springs, args.compress, args.quiet, Some(&summary), None) {
            Ok(o) => {
                recordings.push(rec);
                let status = if let Some(d) = &o.diverged {
                    tally.diverged.push(label.clone());
                    format!("diverged at frame {}", d.frame)
                } else if o.interrupted {
                    "interrupted".into()
                } else if o.crossed().is_some() {
                    tally.crossed.push(label.clone());
                    o.status()
                } else {
                    tally.ok += 1;
                    "ok".into()
                };
                rows.push((label.clone(), integrator, o.frames.to_string(), status, format!("{:.2}", o.wall)));
                if o.interrupted {
                    stopped = Some(format!("interrupted during {label} at frame {}", o.frames));
                    break;
                }
            }
            Err(f) => {
                eprintln!("{label}: {}", f.message());
                super::report::write_failure(&out_dir, &path, Some(&name), Some(&integrator), &f)?;
                rows.push((label.clone(), integrator, "-".into(), "failed".into(), "-".into()));
                tally.failed(f.code(), label);
            }
        }
    }
    // Columns as wide as their longest cell ("passed through itself at frame F" is 35 characters).
    let (w1, w4) = rows.iter().fold((28, 24), |(w1, w4), r| (r.0.len().max(w1), r.3.len().max(w4)));
    outln!("{:<w1$} {:<11} {:>7} {:<w4$} {:>8}", "scene", "integrator", "frames", "status", "wall s");
    for (a, b, c, d, e) in &rows {
        outln!("{a:<w1$} {b:<11} {c:>7} {d:<w4$} {e:>8}");
    }
    if stopped.is_none() && !args.no_thumbnails {
        super::thumbnail::render_all(&recordings, args.quiet);
    }
    let clean = tally.code().is_none() && stopped.is_none();
    if let Err(e) = super::report::write_quiet(&out_dir, args.quiet) {
        if clean {
            return Err(e);
        }
        eprintln!("error: the report in {}: {}", out_dir.display(), super::report::message(&e));
    }
    if let Some(s) = stopped {
        return Err(Failure::Interrupted(format!(
            "{s}; its recording and summary are complete up to there, the scenes after it were not run"
        )));
    }
    tally.verdict(rows.len())
}

/// What became of `run --all`'s scenes, by class, each with its scenes' file names.
#[derive(Debug, Default)]
struct Tally {
    ok: usize,
    invalid: Vec<String>,
    diverged: Vec<String>,
    /// Passed through itself with self-collision enabled.
    crossed: Vec<String>,
    failed: Vec<String>,
}

impl Tally {
    /// A scene that did not run: invalid for exit code 2, else failed.
    fn failed(&mut self, code: i32, label: String) {
        if code == 2 {
            self.invalid.push(label);
        } else {
            self.failed.push(label);
        }
    }

    /// The exit code, in the README's order: 2 (invalid) before 3 (diverged) before 5 (crossed itself) before 1
    /// (failed).
    fn code(&self) -> Option<i32> {
        [(2, &self.invalid), (3, &self.diverged), (5, &self.crossed), (1, &self.failed)]
            .into_iter()
            .find(|(_, v)| !v.is_empty())
            .map(|(c, _)| c)
    }

    /// Ok, or the failure whose one line names every class and its scenes.
    fn verdict(&self, scenes: usize) -> Result<(), Failure> {
        let Some(code) = self.code() else { return Ok(()) };
        let classes: Vec<String> = [
            ("invalid", &self.invalid),
            ("diverged", &self.diverged),
            ("crossed itself", &self.crossed),
            ("failed", &self.failed),
        ]
        .into_iter()
        .filter(|(_, v)| !v.is_empty())
        .map(|(what, v)| format!("{} {what} ({})", v.len(), v.join(", ")))
        .collect();
        let text = format!(
            "run --all: {} of {scenes} scene{} ran ok; {} (exit {code}: invalid before diverged before crossed before \
             failed)",
            self.ok,
            super::plural(scenes),
            classes.join(", ")
        );
        Err(match code {
            2 => Failure::Input(text),
            3 => Failure::Diverged(text),
            5 => Failure::Crossed(text),
            _ => Failure::Other(anyhow::anyhow!(text)),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_all_exits_invalid_before_diverged_before_crossed_before_failed_and_names_each_class() {
        let mut t = Tally { ok: 2, ..Tally::default() };
        assert!(t.verdict(2).is_ok());
        t.failed(1, "f.toml".into());
        assert_eq!(t.code(), Some(1));
        t.crossed.push("c.toml".into());
        assert_eq!(t.verdict(4).unwrap_err().code(), 5);
        t.diverged.push("d.toml".into());
        assert_eq!(t.code(), Some(3));
        t.failed(2, "i.toml".into());
        let f = t.verdict(6).unwrap_err();
        assert_eq!(f.code(), 2);
        assert_eq!(
            f.message(),
            "run --all: 2 of 6 scenes ran ok; 1 invalid (i.toml), 1 diverged (d.toml), 1 crossed itself (c.toml), 1 \
             failed (f.toml) (exit 2: invalid before diverged before crossed before failed)"
        );
    }
}
