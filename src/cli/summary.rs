//! The JSON summaries drape writes, as types: every writer fills one of these and every reader parses one.
//!
//! ```text
//! RunSummary      `run --summary`, `run --all`'s OUT/<name>.summary.json, each of a comparison's `runs`,
//!                 and the recording's `summary` property (without the wall clock and the output path)
//! FailedSummary   `run --all`'s OUT/<name>.summary.json for a scene that could not be run
//! CompareSummary  `compare --summary`: the variants, the reference, and each run's RunSummary
//! BenchReport     `bench --json` on stdout
//! SummaryFile     what `drape report` reads: one of the first three, told apart by their keys
//! ```
//!
//! Adding a field: add it to the struct with its doc (meaning and unit), fill it where the struct is built
//! ([`super::run::Outcome::summary`] for a run), and add its row to the summary table of the docs; the test
//! `every_documented_field_is_written_and_every_written_field_documented` then checks the two agree, and
//! `a_summary_round_trips` that it reads back. A field readers of older files may not find is an `Option`
//! (missing reads as `None`) or has `#[serde(default)]`.
//!
//! A quantity that is not finite (the energy after a divergence) is `null`, never a number: JSON has no NaN.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// One run's summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// The scene's `name`.
    pub scene: String,
    /// The scene file (`<built-in>` for the default scene).
    pub scene_file: String,
    /// The integrator's name.
    pub integrator: String,
    /// In a comparison's `runs`: the variant's name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    /// `ok`, `diverged at frame F`, `interrupted at frame F` or `passed through itself at frame F`.
    pub status: String,
    /// The last frame recorded: the recording holds frames 0 to `frames`.
    pub frames: u64,
    /// The last frame the scene asked for, `floor(duration * frame_rate)`.
    pub planned_last_frame: u64,
    /// Steps taken.
    pub steps: u64,
    /// The step h, s.
    pub step_seconds: f64,
    /// Wall-clock time for simulating and recording, s.
    pub wall_seconds: f64,
    /// `steps / wall_seconds` (0 when no time passed).
    pub steps_per_second: f64,
    /// Set when the run diverged.
    pub diverged: Option<Diverged>,
    /// A signal stopped the run.
    pub interrupted: bool,
    /// The energies of frame `frames`; `None` after a divergence.
    pub final_energy: Option<Energies>,
    /// The energies of frame 0.
    pub initial_energy: Energies,
    /// The final total minus the initial one, J; `None` after a divergence.
    pub energy_change: Option<f64>,
    /// The energy ledger's books, when it was kept.
    pub energy_ledger: Option<Ledger>,
    /// The ledger's drift (without a ledger, `energy_change`), J; `None` after a divergence.
    pub energy_drift: Option<f64>,
    /// The largest structural strain l / l0 - 1 over the recorded frames.
    pub max_strain: f64,
    /// The peak strain passed the rubber threshold (warned once).
    pub rubber_warning: bool,
    /// Implicit: steps whose CG stopped at `cg_max_iterations` before reaching `cg_tolerance`.
    pub cg_capped_steps: u64,
    /// Set when triangles passed through each other (checked only with `[self_collision]` in the scene).
    #[serde(default)]
    pub self_crossings: Option<SelfCrossings>,
    /// Where the recording went.
    pub output: Option<String>,
    /// Only with several cloths: each one's figures, in file order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cloths: Option<Vec<ClothSummary>>,
}

/// Where and why a run diverged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Diverged {
    /// The frame that diverged (`frames + 1`; its state is not recorded).
    pub frame: u64,
    /// Its time, s.
    pub time: f64,
    /// What was measured on it.
    pub reason: String,
}

impl Diverged {
    pub fn of(d: &crate::sim::Divergence) -> Diverged {
        Diverged { frame: d.frame, time: d.time, reason: d.reason.clone() }
    }
}

/// The first frame whose triangles cross, counted exactly ([`crate::measure::crossing`]) after every frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SelfCrossings {
    /// The first frame with crossing triangles.
    pub first_frame: u64,
    /// Its time, s.
    pub time: f64,
    /// The pairs of triangles crossing at it.
    pub pairs: usize,
    /// Self-collision was enabled: the run failed (exit 5). `false`: `enabled = false`, only warned.
    pub enabled: bool,
    /// With self-collision enabled the check goes on every frame: the most pairs on one frame (else `None`).
    pub max_pairs: Option<usize>,
    /// The first frame with `max_pairs` pairs.
    pub max_frame: Option<u64>,
}

impl SelfCrossings {
    pub fn of(c: &crate::sim::SelfCrossings) -> SelfCrossings {
        SelfCrossings {
            first_frame: c.first_frame,
            time: c.time,
            pairs: c.pairs,
            enabled: c.enabled,
            max_pairs: c.max.map(|(n, _)| n),
            max_frame: c.max.map(|(_, f)| f),
        }
    }
}

/// Energies of one state, J.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Energies {
    pub kinetic: f64,
    pub gravitational: f64,
    pub elastic: f64,
    /// The sum of the three.
    pub total: f64,
}

impl Energies {
    /// The energies of `e`.
    pub fn of(e: &crate::measure::Energy) -> Energies {
        Energies { kinetic: e.kinetic, gravitational: e.gravitational, elastic: e.elastic, total: e.total() }
    }

    /// The energies of `e`, or `None` when any is not finite.
    pub fn finite(e: &crate::measure::Energy) -> Option<Energies> {
        let out = Energies::of(e);
        [out.kinetic, out.gravitational, out.elastic, out.total].iter().all(|x| x.is_finite()).then_some(out)
    }
}

/// The energy ledger's final books, J.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ledger {
    /// Energy taken out by damping, drag and friction (cumulative).
    pub dissipated: f64,
    /// Energy put in by wind and moving fixers or colliders (cumulative).
    pub injected: f64,
    /// total - total(0) + dissipated - injected: what the integrator itself made (> 0) or lost (< 0); `None`
    /// after a divergence.
    pub drift: Option<f64>,
}

/// One of several cloths.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClothSummary {
    pub name: String,
    pub nodes: usize,
    pub springs: usize,
    /// kg.
    pub mass: f64,
    /// The spring damping d, N*s/m.
    pub damping: f64,
    /// N*s/m.
    pub air_drag: f64,
    /// The stretch limit; `None` without one.
    pub max_strain: Option<f64>,
    /// The limiter's passes.
    pub strain_passes: u32,
}

/// The summary of a scene that could not be run (`run --all`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailedSummary {
    pub scene: String,
    pub scene_file: String,
    /// `None` when the scene did not load far enough to tell.
    pub integrator: Option<String>,
    /// The message, as the command line printed it.
    pub failed: String,
    /// The exit code this failure has on its own.
    pub exit_code: i32,
}

/// `compare --summary`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CompareSummary {
    pub scene: String,
    /// The comparison's recording.
    pub output: String,
    /// A signal stopped the comparison.
    pub interrupted: bool,
    /// The names of the variants that diverged.
    pub diverged: Vec<String>,
    /// One entry per variant, in product order.
    pub variants: Vec<VariantSummary>,
    /// The reference run, with `--reference`.
    pub reference: Option<ReferenceSummary>,
    /// Each variant's full summary (with `variant` set), in the order of `variants`.
    pub runs: Vec<RunSummary>,
}

/// A comparison's variant, in short.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VariantSummary {
    pub name: String,
    /// The varied keys and their values.
    pub overrides: serde_json::Map<String, serde_json::Value>,
    pub frames: u64,
    pub diverged: Option<Diverged>,
    /// Its final energies (`None` after a divergence).
    pub final_energy: Option<Energies>,
    /// Its ledger's books.
    pub energy_ledger: Option<Ledger>,
    pub max_strain: f64,
    /// The largest distance from the reference over its recorded frames, m (`None` without `--reference`).
    pub error: Option<f64>,
    pub wall_seconds: f64,
}

/// A comparison's reference run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReferenceSummary {
    pub integrator: String,
    pub substeps: u64,
    /// `--reference`'s overrides, as given.
    pub overrides: Vec<String>,
    pub frames: u64,
    pub diverged: Option<Diverged>,
    pub wall_seconds: f64,
}

/// `bench --json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchReport {
    pub scene: String,
    pub integrator: String,
    pub nodes: usize,
    pub springs: usize,
    pub substeps: u32,
    pub threads: usize,
    pub parallel: bool,
    /// Frames timed.
    pub frames: u64,
    /// Recorded while timing.
    pub record: bool,
    pub ms_per_frame: Spread,
    /// 1000 / the median ms per frame.
    pub frames_per_second: f64,
    /// The median frame over (springs x substeps), ns.
    pub ns_per_spring_update: f64,
    pub wall_seconds: f64,
    /// CPU time of all threads during the timed frames, s.
    pub cpu_seconds: f64,
    pub load_average_before: f64,
    pub flush_ms: f64,
    pub recording_bytes: u64,
    pub peak_rss_bytes: u64,
    /// Implicit and xpbd: each step's iterations in the last frame.
    pub solver_iterations_last_frame: Vec<u32>,
}

/// Min, median, mean and max of a sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    pub min: f64,
    pub median: f64,
    pub mean: f64,
    pub max: f64,
}

/// A `*.summary.json` as `drape report` reads it.
#[derive(Clone, Debug, PartialEq)]
pub enum SummaryFile {
    Run(Box<RunSummary>),
    Failed(FailedSummary),
    Comparison(CompareSummary),
}

impl SummaryFile {
    /// Parses a summary: a comparison has `runs`, a failure `failed`, anything else is one run.
    pub fn parse(text: &str) -> Result<SummaryFile, String> {
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
        let Some(map) = value.as_object() else { return Err("not a JSON object".into()) };
        let typed = if map.contains_key("runs") {
            serde_json::from_value(value).map(SummaryFile::Comparison)
        } else if map.contains_key("failed") {
            serde_json::from_value(value).map(SummaryFile::Failed)
        } else {
            serde_json::from_value(value).map(|r| SummaryFile::Run(Box::new(r)))
        };
        typed.map_err(|e| e.to_string())
    }

    /// Reads and parses the summary at `path`.
    pub fn read(path: &Path) -> Result<SummaryFile, String> {
        let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
        SummaryFile::parse(&text)
    }
}

/// Writes a summary as pretty JSON through an [`super::output::Output`] (temporary name, then rename).
pub fn write(path: &Path, value: &impl Serialize) -> Result<(), super::Failure> {
    let json = serde_json::to_value(value).map_err(|e| super::Failure::Other(e.into()))?;
    super::output::write_json(path, &json)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run's summary with every optional field set.
    fn full() -> RunSummary {
        let e = Energies { kinetic: 1.0, gravitational: -2.0, elastic: 0.5, total: -0.5 };
        RunSummary {
            scene: "s".into(),
            scene_file: "s.toml".into(),
            integrator: "implicit".into(),
            variant: Some("v".into()),
            status: "diverged at frame 4".into(),
            frames: 3,
            planned_last_frame: 60,
            steps: 30,
            step_seconds: 1.0 / 600.0,
            wall_seconds: 0.25,
            steps_per_second: 120.0,
            diverged: Some(Diverged { frame: 4, time: 4.0 / 60.0, reason: "stretched".into() }),
            interrupted: false,
            final_energy: Some(e.clone()),
            initial_energy: e,
            energy_change: Some(0.0),
            energy_ledger: Some(Ledger { dissipated: 0.1, injected: 0.2, drift: Some(0.1) }),
            energy_drift: Some(0.1),
            max_strain: 0.05,
            rubber_warning: false,
            cg_capped_steps: 2,
            self_crossings: Some(SelfCrossings {
                first_frame: 3,
                time: 0.05,
                pairs: 4,
                enabled: true,
                max_pairs: Some(9),
                max_frame: Some(3),
            }),
            output: Some("s.rrd".into()),
            cloths: Some(vec![ClothSummary {
                name: "a".into(),
                nodes: 4,
                springs: 5,
                mass: 0.1,
                damping: 0.01,
                air_drag: 0.0,
                max_strain: Some(0.1),
                strain_passes: 4,
            }]),
        }
    }

    #[test]
    fn a_summary_round_trips() {
        let s = full();
        let text = serde_json::to_string_pretty(&s).unwrap();
        assert_eq!(SummaryFile::parse(&text).unwrap(), SummaryFile::Run(Box::new(s.clone())));
        // A diverged run's energies are null, and read back as None.
        let mut d = s;
        d.final_energy = None;
        d.energy_drift = None;
        let text = serde_json::to_string(&d).unwrap();
        assert!(text.contains("\"final_energy\":null"), "{text}");
        assert_eq!(SummaryFile::parse(&text).unwrap(), SummaryFile::Run(Box::new(d)));
        let f = FailedSummary {
            scene: "x".into(),
            scene_file: "x.toml".into(),
            integrator: None,
            failed: "bad".into(),
            exit_code: 2,
        };
        assert_eq!(SummaryFile::parse(&serde_json::to_string(&f).unwrap()).unwrap(), SummaryFile::Failed(f));
    }

    #[test]
    fn a_summary_missing_a_field_says_which() {
        let mut v = serde_json::to_value(full()).unwrap();
        v.as_object_mut().unwrap().remove("frames");
        let e = SummaryFile::parse(&v.to_string()).unwrap_err();
        assert!(e.contains("missing field `frames`"), "{e}");
    }

    /// The summary table of the docs (README.md or a file in docs/): the backquoted names in its first
    /// column.
    fn documented_fields() -> Vec<String> {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut files = vec![root.join("README.md")];
        if let Ok(entries) = std::fs::read_dir(root.join("docs")) {
            files.extend(entries.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "md")));
        }
        files.sort();
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap_or_default();
            let lines: Vec<&str> = text.lines().collect();
            let Some(at) = lines.iter().position(|l| l.starts_with("| `planned_last_frame`")) else { continue };
            let start = lines[..at].iter().rposition(|l| !l.starts_with('|')).map_or(0, |i| i + 1);
            let end = lines[at..].iter().position(|l| !l.starts_with('|')).map_or(lines.len(), |i| at + i);
            let mut names = Vec::new();
            for row in &lines[start + 2..end] {
                let first = row.split('|').nth(1).unwrap_or("");
                names.extend(first.split('`').skip(1).step_by(2).map(str::to_owned));
            }
            return names;
        }
        panic!("no summary table (a row starting with | `planned_last_frame`) in README.md or docs/*.md");
    }

    #[test]
    fn every_documented_field_is_written_and_every_written_field_documented() {
        let documented = documented_fields();
        let mut written: Vec<String> =
            serde_json::to_value(full()).unwrap().as_object().unwrap().keys().cloned().collect();
        // The failure's own fields, in the same table.
        written.extend(["failed".to_owned(), "exit_code".to_owned()]);
        // A comparison's `runs` name their variant; compare's own summary documents that.
        written.retain(|k| k != "variant");
        for k in &documented {
            assert!(written.contains(k), "the docs' summary table has `{k}`, which no summary writes");
        }
        for k in &written {
            assert!(documented.contains(k), "summaries write `{k}`, which the docs' summary table does not list");
        }
    }
}
