//! `drape compare`: the same scene once per integrator, in parallel, into one recording.
//!
//! Each run is logged under its integrator's name (`<integrator>/world/cloth`, `<integrator>/metrics/...`),
//! and each `<integrator>/world` gets a static Transform3D that places the runs side by side along X, spaced
//! by 1.4 times the cloth's extent, with a label above it. A run that diverges stops alone.

use super::output::{write_json, Output};
use super::run::{apply_threads, simulate, Outcome};
use super::{spring_lines, CompareArgs, Failure};
use crate::integrator::IntegratorKind;
use crate::record::layout::{variant_colour, Entity};
use crate::record::{self, Recorder, Sink};
use crate::sim::Simulation;
use serde_json::json;
use std::path::PathBuf;

pub fn compare(args: CompareArgs) -> Result<(), Failure> {
    args.scene_args.refuse("compare", true, false, false)?;
    let threads = args.scene_args.configure_threads()?;
    let mut kinds = Vec::new();
    for name in &args.integrators {
        let k = IntegratorKind::parse(name.trim()).map_err(|m| Failure::Input(format!("--integrators: {m}")))?;
        if kinds.contains(&k) {
            return Err(Failure::Input(format!("--integrators: {k} is listed twice")));
        }
        kinds.push(k);
    }
    if kinds.is_empty() {
        return Err(Failure::Input("--integrators: give at least one integrator".into()));
    }
    // A share of the variants, by the same rule as `run --all --shard` over the sorted list (integrators in
    // `IntegratorKind` order), kept in the order they were listed.
    let shard = super::shard::Shard::from_args_or_env(args.shard.as_deref())?;
    if let Some((shard, from)) = &shard {
        let mut sorted = kinds.clone();
        sorted.sort();
        let mine = shard.select(&sorted);
        let total = kinds.len();
        kinds.retain(|k| mine.contains(k));
        if !args.quiet {
            eprintln!("shard {shard} (from {from}): {} of {total} variants", kinds.len());
        }
        if kinds.is_empty() {
            return Ok(());
        }
    }
    let scene = args.scene_args.load(args.scene.as_ref())?;
    let mut sims = Vec::new();
    for &k in &kinds {
        let mut sim = Simulation::build(scene.clone())?;
        sim.set_integrator(k);
        apply_threads(&mut sim, threads);
        sims.push(sim);
    }
    let name = scene.name.clone();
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
    // The warnings every run shares once, then each integrator's own (its stability limit).
    let mut warned: Vec<String> = Vec::new();
    for sim in &sims {
        for w in sim.warnings() {
            if !warned.contains(&w) {
                warned.push(w.clone());
                eprintln!("warning: {}: {}: {w}", scene.file, sim.scene.integrator.name());
            }
        }
    }
    let names: Vec<String> = kinds.iter().map(|k| k.name().to_owned()).collect();
    let identity = crate::record::identity::Identity::of_comparison(
        &sims.iter().collect::<Vec<_>>(),
        &names,
        args.name.as_deref(),
    );
    let stream = record::open_stream(
        &Sink::File(output.temp_path().to_path_buf()),
        &identity,
        record::blueprint::compare(&names),
        args.compress,
    )
    .map_err(Failure::Other)?;
    let spacing = 1.4 * record::extent(&sims[0]);
    let (lo, hi) = record::bounds(&sims[0]);
    let offset = 0.5 * spacing * (kinds.len() as f64 - 1.0);
    let layout = || -> anyhow::Result<()> {
        stream.rec.log_static("/", &rerun::ViewCoordinates::RIGHT_HAND_Y_UP())?;
        for (i, n) in names.iter().enumerate() {
            let dx = i as f64 * spacing - offset;
            stream.rec.log_static(
                Entity::World.under(&format!("{n}/")),
                &rerun::Transform3D::from_translation([dx as f32, 0.0, 0.0]),
            )?;
            let top = [((lo.x + hi.x) / 2.0) as f32, (hi.y + 0.1 * spacing) as f32, ((lo.z + hi.z) / 2.0) as f32];
            let [r, g, b] = variant_colour(i);
            stream.rec.log_static(
                Entity::Label.under(&format!("{n}/")),
                &rerun::Points3D::new([top])
                    .with_labels([n.clone()])
                    .with_colors([rerun::Color::from_rgb(r, g, b)])
                    .with_radii([0.0f32])
                    .with_show_labels(true),
            )?;
        }
        Ok(())
    };
    layout().map_err(Failure::Other)?;
    let results: Vec<anyhow::Result<(Outcome, Simulation)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = sims
            .into_iter()
            .enumerate()
            .map(|(i, mut sim)| {
                let stream = stream.clone();
                scope.spawn(move || {
                    let prefix = format!("{}/", sim.scene.integrator.name());
                    let mut rec = Recorder::new(stream, &prefix, lines).tinted(variant_colour(i));
                    let outcome = simulate(&mut sim, Some(&mut rec), None)?;
                    Ok((outcome, sim))
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err(anyhow::anyhow!("a run panicked")))).collect()
    });
    record::close_stream(stream).map_err(Failure::Other)?;
    let rows = results.into_iter().collect::<anyhow::Result<Vec<_>>>().map_err(Failure::Other)?;
    let final_path = output.commit()?;
    if !args.quiet {
        print_table(&rows);
        let n = rows.len();
        eprintln!("{name}: compared {n} integrator{} -> {}", super::plural(n), final_path.display());
    }
    if let Some(s) = &args.summary {
        let runs: Vec<_> = rows.iter().map(|(o, sim)| o.to_json(sim, Some(&final_path))).collect();
        let diverged: Vec<&str> =
            rows.iter().filter(|(o, _)| o.diverged.is_some()).map(|(o, _)| o.integrator.as_str()).collect();
        let interrupted = rows.iter().any(|(o, _)| o.interrupted);
        write_json(
            s,
            &json!({
                "scene": name,
                "output": final_path.display().to_string(),
                "interrupted": interrupted,
                "diverged": diverged,
                "runs": runs,
            }),
        )?;
    }
    verdict(&rows)
}

/// The table on stdout: one row per integrator; a diverged run's energy is `-` (its last state is not finite).
fn print_table(rows: &[(Outcome, Simulation)]) {
    outln!(
        "{:<11} {:>8} {:<24} {:>16} {:>10} {:>8}",
        "integrator",
        "frames",
        "status",
        "final energy J",
        "max strain",
        "wall s"
    );
    for (o, _) in rows {
        let energy = if o.diverged.is_some() { "-".to_owned() } else { format!("{:.4}", o.energy.total()) };
        outln!(
            "{:<11} {:>8} {:<24} {:>16} {:>10.4} {:>8.2}",
            o.integrator,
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
fn verdict(rows: &[(Outcome, Simulation)]) -> Result<(), Failure> {
    if rows.iter().any(|(o, _)| o.interrupted) {
        let each: Vec<String> = rows.iter().map(|(o, _)| format!("{} {}", o.integrator, o.status())).collect();
        return Err(Failure::Interrupted(format!(
            "interrupted: {}; the recording holds every run's frames up to there",
            each.join(", ")
        )));
    }
    let diverged: Vec<String> = rows.iter().filter_map(|(o, _)| o.divergence_message()).collect();
    if !diverged.is_empty() {
        return Err(Failure::Diverged(diverged.join("\n")));
    }
    Ok(())
}
