//! `drape compare`: variants of one scene, in parallel, into one recording.
//!
//! The variants are the cartesian product of `--vary KEY=V1,V2,...` lists ([`crate::scene::vary`]);
//! `--integrators a,b` is `--vary simulation.integrator=a,b` (the last axis), and is the default
//! (symplectic, rk4, implicit: [`DEFAULT_INTEGRATORS`]) when nothing is varied. A variant's wall time is
//! its own: the time it waits for the reference's frames is taken out. Each variant is logged under its name
//! (`<variant>/world/cloth`, `<variant>/metrics/...`), and each `<variant>/world` gets a static Transform3D
//! that places it in a grid: the last axis along X, the others in rows downwards, spaced by 1.4 times the
//! largest cloth's extent, with a label above it that gives its values in full. A run that diverges stops
//! alone.
//!
//! With `--reference`, one more run (by default rk4 at 8x the scene's substeps) is logged under `reference/`
//! (hidden in the 3D view by default) and every variant records its distance from it per frame
//! ([`super::reference`]): `metrics/error/max` and `metrics/error/rms` (m), and on its cloth the per-node
//! distance as colour on a log scale whose range the `legend` document gives.

use super::output::Output;
use super::reference::{distances, FinishOnDrop, ReferenceFrames};
use super::run::{apply_threads, simulate_watched, Outcome};
use super::summary::{self, CompareSummary, ReferenceSummary, RunSummary, VariantSummary};
use super::{spring_lines, CompareArgs, Failure};
use crate::integrator::IntegratorKind;
use crate::record::layout::{variant_colour, Entity};
use crate::record::{self, ErrorScale, Recorder, Sink};
use crate::scene::vary::{self, Axis, Variant, INTEGRATOR_KEY};
use crate::sim::Simulation;
use glam::DVec3;
use serde_json::json;
use std::path::PathBuf;

/// The most variants a comparison runs without `--force`.
pub const MAX_VARIANTS: usize = 64;

/// The integrators compared when nothing is varied: explicit Euler is left out, as it needs ten times the
/// substeps of the others or more and so diverges on ordinary scenes (ask for it with `--integrators`).
const DEFAULT_INTEGRATORS: [IntegratorKind; 3] =
    [IntegratorKind::Symplectic, IntegratorKind::Rk4, IntegratorKind::Implicit];

/// The reference's integrator and substep factor when `--reference` gives no overrides for them.
const REFERENCE_INTEGRATOR: IntegratorKind = IntegratorKind::Rk4;
const REFERENCE_SUBSTEP_FACTOR: u64 = 8;

/// The reference's default substeps for a scene stepped `substeps` times a frame.
fn reference_substeps(substeps: u32) -> u64 {
    substeps as u64 * REFERENCE_SUBSTEP_FACTOR
}

/// One variant's run: what it was, how it went, and its largest distance from the reference (m).
struct Row {
    variant: Variant,
    outcome: Outcome,
    sim: Simulation,
    error: Option<f64>,
}

pub fn compare(args: CompareArgs) -> Result<(), Failure> {
    args.scene_args.refuse("compare", true, false, false)?;
    let threads = args.scene_args.configure_threads()?;
    let axes = axes(&args)?;
    let total = vary::count(&axes);
    if total > MAX_VARIANTS && !args.force {
        let sizes: Vec<String> = axes.iter().map(|a| a.values.len().to_string()).collect();
        return Err(Failure::Input(format!(
            "--vary: the product has {total} variants ({}), more than {MAX_VARIANTS}; pass --force to run them all",
            sizes.join(" x ")
        )));
    }
    let mut variants = vary::product(&axes).map_err(Failure::Input)?;
    let integrators_only = axes.len() == 1 && axes[0].key == INTEGRATOR_KEY;
    let varied: Vec<&str> = axes.iter().map(|a| a.key.as_str()).collect();
    for o in &args.scene_args.set {
        let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
        if varied.contains(&key) {
            return Err(Failure::Input(format!("--set {o}: {key} is also varied; give its values to --vary only")));
        }
    }
    let reference = match &args.reference {
        Some(text) => {
            if varied.contains(&"simulation.frame_rate") {
                return Err(Failure::Input(
                    "--reference: the variants vary simulation.frame_rate, but the reference is compared frame by \
                     frame; vary simulation.substeps instead"
                        .into(),
                ));
            }
            Some(reference_overrides(text)?)
        }
        None => None,
    };
    // A share of the variants, by the same rule as `run --all --shard` over the variants sorted by name, kept
    // in product order.
    let shard = super::shard::Shard::from_args_or_env(args.shard.as_deref())?;
    if let Some((shard, from)) = &shard {
        let mut sorted: Vec<String> = variants.iter().map(|v| v.name.clone()).collect();
        sorted.sort();
        let mine = shard.select(&sorted);
        variants.retain(|v| mine.contains(&v.name));
        if !args.quiet {
            eprintln!("shard {shard} (from {from}): {} of {total} variants", variants.len());
        }
        if variants.is_empty() {
            return Ok(());
        }
    }
    let option = if integrators_only { "--integrators" } else { "--vary" };
    let base = args.scene_args.load(args.scene.as_ref())?;
    let mut sims = Vec::new();
    for v in &variants {
        let scene = args.scene_args.load_with(args.scene.as_ref(), &v.overrides(), option)?;
        let mut sim = Simulation::build(scene).map_err(|e| match Failure::from(e) {
            Failure::Input(m) => Failure::Input(vary::rename_source(&m, &v.overrides(), option)),
            other => other,
        })?;
        apply_threads(&mut sim, threads);
        sims.push(sim);
    }
    // The scene's substeps; with "auto", the most its variants chose.
    let base_substeps = match base.substeps_auto {
        true => sims.iter().map(|s| s.scene.substeps).max().unwrap_or(base.substeps),
        false => base.substeps,
    };
    let mut reference_sim = match &reference {
        Some(extra) => {
            let mut ov = vec![
                format!("{INTEGRATOR_KEY}=\"{REFERENCE_INTEGRATOR}\""),
                format!("simulation.substeps={}", reference_substeps(base_substeps)),
            ];
            ov.extend(extra.iter().cloned());
            let scene = args.scene_args.load_with(args.scene.as_ref(), &ov, "--reference")?;
            let mut sim = Simulation::build(scene)?;
            apply_threads(&mut sim, threads);
            for (v, s) in variants.iter().zip(&sims) {
                if s.cloth.nodes() != sim.cloth.nodes() {
                    return Err(Failure::Input(format!(
                        "--reference: variant {} has {} nodes, the reference {}; the error is measured node by \
                         node, so vary keys that keep the mesh",
                        v.name,
                        s.cloth.nodes(),
                        sim.cloth.nodes()
                    )));
                }
            }
            Some(sim)
        }
        None => None,
    };
    let name = base.name.clone();
    let path = args.save.clone().unwrap_or_else(|| match &shard {
        Some((s, _)) => PathBuf::from(format!("{name}-compare-{}of{}.rrd", s.index, s.count)),
        None => PathBuf::from(format!("{name}-compare.rrd")),
    });
    // Dropped on any early return, the output removes its temporary file.
    let output = Output::prepare(&path)?;
    if let Some(s) = &args.summary {
        super::output::check_writable(s)?;
    }
    let lines = spring_lines(&args.springs, sims[0].cloth.springs.len(), args.quiet)?;
    // The warnings every run shares once, then each variant's own (its stability limit).
    let mut warned: Vec<String> = Vec::new();
    for (v, sim) in variants.iter().zip(&sims) {
        for w in sim.warnings() {
            if !warned.contains(&w) {
                warned.push(w.clone());
                eprintln!("warning: {}: {}: {w}", base.file, v.name);
            }
        }
    }
    let names: Vec<String> = variants.iter().map(|v| v.name.clone()).collect();
    let identity = crate::record::identity::Identity::of_comparison(
        &sims.iter().collect::<Vec<_>>(),
        &names,
        &base.overrides,
        args.name.as_deref(),
    );
    let view = record::blueprint::CompareView {
        title: if integrators_only { "integrators side by side" } else { "variants side by side" },
        reference: reference_sim.is_some(),
        cloths: sims.first().map(record::cloth_names).unwrap_or_default(),
        lab: sims.first().and_then(|s| s.scene.measure).map(|m| m.quantities()[0]),
    };
    let stream = record::open_stream(
        &Sink::File(output.temp_path().to_path_buf()),
        &identity,
        record::blueprint::compare(&names, &view),
        args.compress,
    )
    .map_err(Failure::Other)?;
    let reference_substeps_used = reference_sim.as_ref().map(|s| s.scene.substeps as u64);
    let all: Vec<&Simulation> = sims.iter().chain(reference_sim.as_ref()).collect();
    let place = Placement::of(&axes, &all);
    let scale = ErrorScale::for_extent(place.extent);
    let layout = || -> anyhow::Result<()> {
        stream.rec.log_static("/", &rerun::ViewCoordinates::RIGHT_HAND_Y_UP())?;
        for (i, v) in variants.iter().enumerate() {
            let label = if integrators_only { v.name.clone() } else { short_label(v) };
            place.log(&stream, &v.name, place.offset(&v.cell), &label, variant_colour(i))?;
        }
        record::log_legend(&stream.rec, reference_sim.as_ref().map(|_| &scale))?;
        if reference_sim.is_some() {
            place.log(&stream, "reference", place.beside(), "reference", REFERENCE_GREY)?;
        }
        Ok(())
    };
    layout().map_err(Failure::Other)?;
    let frames = ReferenceFrames::default();
    let with_reference = reference_sim.is_some();
    let (results, reference_outcome) = std::thread::scope(|scope| {
        let reference_handle = reference_sim.take().map(|mut sim| {
            let stream = stream.clone();
            let frames = &frames;
            scope.spawn(move || -> anyhow::Result<Outcome> {
                let _finish = FinishOnDrop(frames);
                let mut rec = Recorder::new(stream, "reference/", lines).tinted(REFERENCE_GREY);
                let mut push = |sim: &Simulation, _: Option<&mut Recorder>| {
                    frames.push(&sim.state.x);
                    Ok(())
                };
                simulate_watched(&mut sim, Some(&mut rec), None, &mut push)
            })
        });
        let handles: Vec<_> = sims
            .into_iter()
            .zip(variants.iter().cloned())
            .enumerate()
            .map(|(i, (mut sim, variant))| {
                let stream = stream.clone();
                let frames = &frames;
                let scale = &scale;
                scope.spawn(move || -> anyhow::Result<Row> {
                    let prefix = format!("{}/", variant.name);
                    let mut rec = Recorder::new(stream, &prefix, lines).tinted(variant_colour(i));
                    if with_reference {
                        rec = rec.coloured_by_error(*scale);
                    }
                    let mut worst: Option<f64> = None;
                    // Time spent waiting for the reference's frames: not this variant's cost.
                    let mut waited = 0.0f64;
                    let mut measure = |sim: &Simulation, rec: Option<&mut Recorder>| -> anyhow::Result<()> {
                        if !with_reference {
                            return Ok(());
                        }
                        let start = std::time::Instant::now();
                        let reference_frame = frames.wait(sim.frame);
                        waited += start.elapsed().as_secs_f64();
                        let Some(x_ref) = reference_frame else { return Ok(()) };
                        let (each, max, rms) = distances(&sim.state.x, &x_ref);
                        worst = Some(match worst {
                            Some(w) if w.is_nan() || max.is_nan() => f64::NAN,
                            Some(w) => w.max(max),
                            None => max,
                        });
                        match rec {
                            Some(r) => r.log_error(sim, max, rms, &each),
                            None => Ok(()),
                        }
                    };
                    let mut outcome = simulate_watched(&mut sim, Some(&mut rec), None, &mut measure)?;
                    outcome.wall = (outcome.wall - waited).max(0.0);
                    Ok(Row { variant, outcome, sim, error: worst })
                })
            })
            .collect();
        let results: Vec<anyhow::Result<Row>> =
            handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err(anyhow::anyhow!("a run panicked")))).collect();
        let reference_outcome =
            reference_handle.map(|h| h.join().unwrap_or_else(|_| Err(anyhow::anyhow!("the reference run panicked"))));
        (results, reference_outcome)
    });
    record::close_stream(stream).map_err(Failure::Other)?;
    let rows = results.into_iter().collect::<anyhow::Result<Vec<_>>>().map_err(Failure::Other)?;
    let reference_outcome = reference_outcome.transpose().map_err(Failure::Other)?;
    let final_path = output.commit()?;
    if !args.quiet {
        print_table(&rows, reference_outcome.is_some());
        if let Some(r) = &reference_outcome {
            let text = r.divergence_message().unwrap_or_else(|| format!("{} frames in {:.2} s", r.frames, r.wall));
            outln!("reference: {} at {} substeps: {text}", r.integrator, reference_substeps_used.unwrap_or(0));
        }
        let n = rows.len();
        let what = if integrators_only { "integrator" } else { "variant" };
        eprintln!("{name}: compared {n} {what}{} -> {}", super::plural(n), final_path.display());
    }
    if let Some(s) = &args.summary {
        let runs = rows
            .iter()
            .map(|r| RunSummary {
                variant: Some(r.variant.name.clone()),
                ..r.outcome.summary(&r.sim, Some(&final_path))
            })
            .collect();
        let reference = reference_outcome.as_ref().map(|o| ReferenceSummary {
            integrator: o.integrator.clone(),
            substeps: reference_substeps_used.unwrap_or(0),
            overrides: reference.clone().unwrap_or_default(),
            frames: o.frames,
            diverged: o.diverged.as_ref().map(summary::Diverged::of),
            wall_seconds: o.wall,
        });
        summary::write(
            s,
            &CompareSummary {
                scene: name.clone(),
                output: final_path.display().to_string(),
                interrupted: rows.iter().any(|r| r.outcome.interrupted),
                diverged: rows
                    .iter()
                    .filter(|r| r.outcome.diverged.is_some())
                    .map(|r| r.variant.name.clone())
                    .collect(),
                variants: rows.iter().map(variant_summary).collect(),
                reference,
                runs,
            },
        )?;
    }
    verdict(&rows)
}

/// The grey the reference is drawn and plotted in.
const REFERENCE_GREY: [u8; 3] = [160, 160, 160];

/// The axes of the comparison: every `--vary`, then `--integrators` (the default integrators when nothing
/// is varied).
fn axes(args: &CompareArgs) -> Result<Vec<Axis>, Failure> {
    let mut axes = Vec::new();
    for text in &args.vary {
        axes.push(Axis::parse(text).map_err(Failure::Input)?);
    }
    let integrators = match (&args.integrators, axes.is_empty()) {
        (Some(list), _) => Some(list.clone()),
        (None, true) => Some(DEFAULT_INTEGRATORS.iter().map(|k| k.name().to_owned()).collect()),
        (None, false) => None,
    };
    if let Some(list) = integrators {
        let mut kinds = Vec::new();
        for name in &list {
            let k = IntegratorKind::parse(name.trim()).map_err(|m| Failure::Input(format!("--integrators: {m}")))?;
            if kinds.contains(&k) {
                return Err(Failure::Input(format!("--integrators: {k} is listed twice")));
            }
            kinds.push(k);
        }
        if kinds.is_empty() {
            return Err(Failure::Input("--integrators: give at least one integrator".into()));
        }
        if axes.iter().any(|a: &Axis| a.key == INTEGRATOR_KEY) {
            return Err(Failure::Input(format!(
                "--integrators: {INTEGRATOR_KEY} is also given to --vary; use one of them"
            )));
        }
        axes.push(Axis { key: INTEGRATOR_KEY.into(), values: kinds.iter().map(|k| k.name().to_owned()).collect() });
    }
    Ok(axes)
}

/// `--reference`'s overrides: `KEY=VALUE` items split at top-level commas (none: the default reference).
fn reference_overrides(text: &str) -> Result<Vec<String>, Failure> {
    let items =
        crate::scene::vary::split_values(text).map_err(|m| Failure::Input(format!("--reference {text}: {m}")))?;
    for item in &items {
        if !item.contains('=') {
            return Err(Failure::Input(format!(
                "--reference {text}: `{item}` is not KEY=VALUE; give overrides as --set takes them, e.g. \
                 --reference simulation.substeps=400"
            )));
        }
    }
    Ok(items)
}

/// Where each variant goes: a grid with the last axis along X and the rows downwards, spaced by 1.4 times
/// the largest cloth's extent.
struct Placement {
    /// Axis lengths.
    sizes: Vec<usize>,
    /// Step between columns and between rows, m.
    column: DVec3,
    row: DVec3,
    /// The largest cloth extent, m.
    extent: f64,
    /// The label's position in a variant's frame.
    top: [f32; 3],
}

impl Placement {
    fn of(axes: &[Axis], sims: &[&Simulation]) -> Placement {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for s in sims {
            let (l, h) = record::bounds(s);
            lo = lo.min(l);
            hi = hi.max(h);
        }
        let size = (hi - lo).max(DVec3::splat(1e-3));
        let extent = size.max_element();
        let spacing = 1.4 * extent;
        // Rows go down: from the viewer's oblique default camera, rows one behind the other would overlap.
        let row = DVec3::new(0.0, -spacing, 0.0);
        let top = [((lo.x + hi.x) / 2.0) as f32, (hi.y + 0.1 * spacing) as f32, ((lo.z + hi.z) / 2.0) as f32];
        Placement {
            sizes: axes.iter().map(|a| a.values.len()).collect(),
            column: DVec3::new(spacing, 0.0, 0.0),
            row,
            extent,
            top,
        }
    }

    /// The offset of the variant in `cell` (its index on each axis), centred on the columns.
    fn offset(&self, cell: &[usize]) -> DVec3 {
        let (cols, last) = match (self.sizes.last(), cell.last()) {
            (Some(&n), Some(&c)) => (n, c),
            _ => (1, 0),
        };
        let row = cell[..cell.len().saturating_sub(1)].iter().zip(&self.sizes).fold(0usize, |r, (&c, &n)| r * n + c);
        (last as f64 - 0.5 * (cols as f64 - 1.0)) * self.column + row as f64 * self.row
    }

    /// A place to the right of the grid's first row.
    fn beside(&self) -> DVec3 {
        let cols = self.sizes.last().copied().unwrap_or(1);
        (0.5 * (cols as f64 - 1.0) + 1.0) * self.column
    }

    /// Logs a subtree's static offset and its label.
    fn log(&self, stream: &record::Stream, name: &str, at: DVec3, label: &str, colour: [u8; 3]) -> anyhow::Result<()> {
        let prefix = format!("{name}/");
        stream
            .rec
            .log_static(Entity::World.under(&prefix), &rerun::Transform3D::from_translation(at.as_vec3().to_array()))?;
        let [r, g, b] = colour;
        stream.rec.log_static(
            Entity::Label.under(&prefix),
            &rerun::Points3D::new([self.top])
                .with_labels([label.to_owned()])
                .with_colors([rerun::Color::from_rgb(r, g, b)])
                .with_radii([0.0f32])
                .with_show_labels(true),
        )?;
        Ok(())
    }
}

/// A variant's label: each value in full, one per line, after its key's last part (`substeps=10`).
fn short_label(v: &Variant) -> String {
    let line = |(k, val): &(String, String)| format!("{}={val}", k.rsplit('.').next().unwrap_or(k));
    v.values.iter().map(line).collect::<Vec<_>>().join("\n")
}

/// A variant's entry in the summary's `variants` list.
fn variant_summary(r: &Row) -> VariantSummary {
    let o = &r.outcome;
    let full = o.summary(&r.sim, None);
    VariantSummary {
        name: r.variant.name.clone(),
        overrides: r.variant.values.iter().map(|(k, v)| (k.clone(), toml_to_json(v))).collect(),
        frames: o.frames,
        diverged: full.diverged,
        final_energy: full.final_energy,
        energy_ledger: full.energy_ledger,
        max_strain: o.max_strain,
        error: r.error.filter(|e| e.is_finite()),
        wall_seconds: o.wall,
    }
}

/// A `--vary` value (TOML text) as JSON: numbers, strings, arrays as they are; a bare word as a string.
fn toml_to_json(text: &str) -> serde_json::Value {
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(t) => t.get("v").and_then(|v| serde_json::to_value(v).ok()).unwrap_or_else(|| json!(text)),
        Err(_) => json!(text),
    }
}

/// The table on stdout: one row per variant; a diverged run's energy is `-` (its last state is not finite).
fn print_table(rows: &[Row], with_error: bool) {
    let width = rows.iter().map(|r| r.variant.name.len()).max().unwrap_or(7).max(10);
    let error_head = if with_error { format!(" {:>12}", "max error m") } else { String::new() };
    let head = if rows.iter().all(|r| r.variant.name == r.outcome.integrator) { "integrator" } else { "variant" };
    outln!(
        "{:<width$} {:>8} {:<24} {:>16} {:>10} {:>8}{error_head}",
        head,
        "frames",
        "status",
        "final energy J",
        "max strain",
        "wall s"
    );
    for r in rows {
        let o = &r.outcome;
        let energy = if o.diverged.is_some() { "-".to_owned() } else { format!("{:.4}", o.energy.total()) };
        let error = match (with_error, r.error) {
            (false, _) => String::new(),
            (true, Some(e)) => format!(" {e:>12.3e}"),
            (true, None) => format!(" {:>12}", "-"),
        };
        outln!(
            "{:<width$} {:>8} {:<24} {:>16} {:>10.4} {:>8.2}{error}",
            r.variant.name,
            o.frames,
            o.status(),
            energy,
            o.max_strain,
            o.wall
        );
    }
}

/// The exit code of a comparison: 130 when a signal stopped it, else 3 when any run diverged (each one said
/// on its own line: which, at which frame, why), else success.
fn verdict(rows: &[Row]) -> Result<(), Failure> {
    if rows.iter().any(|r| r.outcome.interrupted) {
        let each: Vec<String> = rows.iter().map(|r| format!("{} {}", r.variant.name, r.outcome.status())).collect();
        return Err(Failure::Interrupted(format!(
            "interrupted: {}; the recording holds every run's frames up to there",
            each.join(", ")
        )));
    }
    let diverged: Vec<String> = rows
        .iter()
        .filter_map(|r| {
            let m = r.outcome.divergence_message()?;
            // The message names the integrator; a variant named otherwise is named too.
            Some(if r.variant.name == r.outcome.integrator { m } else { format!("{}: {m}", r.variant.name) })
        })
        .collect();
    if !diverged.is_empty() {
        return Err(Failure::Diverged(diverged.join("\n")));
    }
    Ok(())
}
