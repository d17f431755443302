//! `drape report DIR`: the page people open first. Reads every `*.summary.json` (and `*.diff.json`) in DIR
//! and its subfolders (a folder of shards' outputs makes one report), and writes:
//!
//! ```text
//! DIR/index.html   one static page: inline CSS, a few lines of plain JS, no network; a card per run
//!                  (thumbnail, scene, integrator, frames, verdict, wall time, steps/s, max strain, energy
//!                  drift, links), failures and divergences first
//! DIR/summary.md   the same as a Markdown table, for a CI job summary ($GITHUB_STEP_SUMMARY)
//! DIR/viewer/      Rerun's web viewer, when the `rerun` binary is installed (see [`super::viewer`])
//! ```
//!
//! A comparison's summary (`"runs": [...]`) is one card with a row per variant. A `*.diff.json` written by
//! `drape diff --summary` marks the card of its second recording: motion changed, or the same as the
//! baseline. The page's script builds each viewer link from `location`, because the viewer needs an
//! absolute http URL: `viewer/index.html?url=<recording URL>&hide_welcome_screen`.
//!
//! The page is one template, `report.html` beside this file (tinytemplate: `{value}` is HTML-escaped,
//! `{{ if }}`/`{{ for }}` blocks), filled from `PageView`; the Markdown is written here.

use super::summary::{FailedSummary, RunSummary, SummaryFile};
use super::viewer::{self, Viewer};
use super::{Failure, ReportArgs};
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// How deep subfolders are searched for summaries (DIR/shard-3/... is depth 1).
const MAX_DEPTH: usize = 4;

/// How one run (one variant of a comparison) ended.
#[derive(Clone, Debug, PartialEq)]
enum Verdict {
    Ok,
    Diverged {
        frame: u64,
        time: f64,
        reason: String,
    },
    Interrupted {
        frame: u64,
    },
    /// Triangles crossed with self-collision enabled: a failure, though every frame was recorded.
    Crossed {
        frame: u64,
        pairs: usize,
    },
    Failed(String),
}

impl Verdict {
    fn text(&self) -> String {
        match self {
            Verdict::Ok => "ok".into(),
            Verdict::Diverged { frame, time, reason } => {
                format!("diverged at frame {frame} (t = {time:.4} s): {reason}")
            }
            Verdict::Interrupted { frame } => format!("interrupted at frame {frame}"),
            Verdict::Crossed { frame, pairs } => {
                format!("passed through itself at frame {frame} ({pairs} pair(s) of triangles cross)")
            }
            Verdict::Failed(m) => format!("failed: {m}"),
        }
    }

    /// Lower comes first on the page.
    fn rank(&self) -> u8 {
        match self {
            Verdict::Failed(_) | Verdict::Crossed { .. } => 0,
            Verdict::Diverged { .. } => 1,
            Verdict::Interrupted { .. } => 2,
            Verdict::Ok => 4,
        }
    }

    fn class(&self) -> &'static str {
        match self {
            Verdict::Failed(_) | Verdict::Crossed { .. } => "failed",
            Verdict::Diverged { .. } => "diverged",
            Verdict::Interrupted { .. } => "interrupted",
            Verdict::Ok => "ok",
        }
    }
}

/// One run as its summary tells it.
#[derive(Clone, Debug)]
struct Variant {
    integrator: String,
    frames: Option<u64>,
    last_frame: Option<u64>,
    wall: Option<f64>,
    steps_per_second: Option<f64>,
    max_strain: Option<f64>,
    energy_drift: Option<f64>,
    verdict: Verdict,
}

/// What `drape diff` said about a recording against its baseline.
#[derive(Clone, Debug)]
struct Motion {
    changed: bool,
    verdict: String,
    diff: String,
}

/// One card: a summary file, its recording and thumbnail.
#[derive(Clone, Debug)]
struct Card {
    scene: String,
    scene_file: Option<String>,
    summary: String,
    recording: Option<String>,
    thumbnail: Option<String>,
    variants: Vec<Variant>,
    comparison: bool,
    motion: Option<Motion>,
}

impl Card {
    fn rank(&self) -> u8 {
        let worst = self.variants.iter().map(|v| v.verdict.rank()).min().unwrap_or(0);
        if worst == 4 && self.motion.as_ref().is_some_and(|m| m.changed) {
            3
        } else {
            worst
        }
    }

    fn class(&self) -> &'static str {
        match self.rank() {
            3 => "changed",
            _ => self.variants.iter().min_by_key(|v| v.verdict.rank()).map_or("failed", |v| v.verdict.class()),
        }
    }

    fn badge(&self) -> &'static str {
        match self.class() {
            "changed" => "motion changed",
            other => other,
        }
    }

    fn passed(&self, v: &Variant) -> bool {
        v.verdict == Verdict::Ok && !self.motion.as_ref().is_some_and(|m| m.changed)
    }
}

/// What a report holds, for the one line printed at the end.
#[derive(Debug)]
pub struct Written {
    /// Runs (variants count one each).
    pub runs: usize,
    /// Runs that ended ok with unchanged motion.
    pub passed: usize,
    /// Where the viewer links go.
    pub viewer: Viewer,
}

/// `drape report DIR`.
pub fn report(args: ReportArgs) -> Result<(), Failure> {
    let w = write(&args.dir, !args.no_viewer)?;
    print_line(&args.dir, &w);
    Ok(())
}

/// Writes the report at the end of `run --all`; says where it went unless `quiet`.
pub fn write_quiet(dir: &Path, quiet: bool) -> Result<(), Failure> {
    let w = write(dir, std::env::var_os("DRAPE_NO_VIEWER").is_none())?;
    if !quiet {
        print_line(dir, &w);
    }
    Ok(())
}

fn print_line(dir: &Path, w: &Written) {
    let viewer = match &w.viewer {
        Viewer::Local => "web viewer in viewer/".to_owned(),
        Viewer::Hosted(why) => format!("links to the hosted viewer: {why}"),
    };
    eprintln!(
        "report: {} of {} runs passed -> {} and {} ({viewer})",
        w.passed,
        w.runs,
        dir.join("index.html").display(),
        dir.join("summary.md").display()
    );
}

/// The text of a failure, as the command line prints it.
pub fn message(f: &Failure) -> String {
    f.message()
}

/// Writes the summary of a scene that could not be run (invalid, or failed before the end), so that the
/// report shows it: `DIR/<name>.summary.json` with `"failed": "<message>"`.
pub fn write_failure(
    dir: &Path,
    scene_file: &Path,
    name: Option<&str>,
    integrator: Option<&str>,
    failure: &Failure,
) -> Result<(), Failure> {
    let stem = scene_file.file_stem().unwrap_or_default().to_string_lossy();
    let name = name.map_or_else(|| stem.into_owned(), str::to_owned);
    let failed = FailedSummary {
        scene: name.clone(),
        scene_file: scene_file.display().to_string(),
        integrator: integrator.map(str::to_owned),
        failed: message(failure),
        exit_code: failure.code(),
    };
    super::summary::write(&dir.join(format!("{name}.summary.json")), &failed)
}

/// Reads DIR and writes `index.html` and `summary.md` (and the viewer when `with_viewer`).
pub fn write(dir: &Path, with_viewer: bool) -> Result<Written, Failure> {
    if !dir.is_dir() {
        return Err(Failure::Input(format!("report {}: no such folder", dir.display())));
    }
    let mut files = Vec::new();
    walk(dir, 0, &mut files);
    files.sort();
    let diffs = read_diffs(dir, &files);
    let mut cards: Vec<Card> = files
        .iter()
        .filter(|p| p.to_string_lossy().ends_with(".summary.json"))
        .map(|p| read_card(dir, p, &diffs))
        .collect();
    if cards.is_empty() {
        return Err(Failure::Input(format!(
            "report {}: no *.summary.json in it or its subfolders (`drape run --all SCENES --out-dir {}` writes them)",
            dir.display(),
            dir.display()
        )));
    }
    cards.sort_by(|a, b| (a.rank(), &a.scene, &a.summary).cmp(&(b.rank(), &b.scene, &b.summary)));
    let viewer = if with_viewer {
        viewer::install(dir)
    } else if viewer::present(dir) {
        Viewer::Local
    } else {
        Viewer::Hosted("not copied (--no-viewer)".into())
    };
    let runs = cards.iter().map(|c| c.variants.len()).sum();
    let passed = cards.iter().map(|c| c.variants.iter().filter(|v| c.passed(v)).count()).sum();
    let written = Written { runs, passed, viewer };
    let title = dir
        .canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| dir.display().to_string());
    write_atomic(&dir.join("index.html"), &html(&title, &cards, &written))?;
    write_atomic(&dir.join("summary.md"), &markdown(&title, &cards, &written))?;
    Ok(written)
}

fn write_atomic(path: &Path, text: &str) -> Result<(), Failure> {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let tmp = path.with_file_name(format!(".{name}.{}.partial", std::process::id()));
    std::fs::write(&tmp, text).and_then(|_| std::fs::rename(&tmp, path)).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Failure::Other(anyhow::anyhow!("cannot write {}: {e}", path.display()))
    })
}

/// Files under `dir`, skipping hidden entries, symbolic links and `viewer/` folders.
fn walk(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Ok(kind) = e.file_type() else { continue };
        if name.starts_with('.') || kind.is_symlink() {
            continue;
        }
        if kind.is_dir() {
            if name != "viewer" && depth < MAX_DEPTH {
                walk(&e.path(), depth + 1, out);
            }
        } else if name.ends_with(".summary.json") || name.ends_with(".diff.json") {
            out.push(e.path());
        }
    }
}

/// `a/b/c.rrd` relative to `root`, with `/` between parts.
fn relative(root: &Path, p: &Path) -> String {
    let rel = p.strip_prefix(root).unwrap_or(p);
    rel.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect::<Vec<_>>().join("/")
}

/// Diff verdicts by the file name of the recording they checked (the second one, `b`).
fn read_diffs(root: &Path, files: &[PathBuf]) -> BTreeMap<String, Motion> {
    let mut out = BTreeMap::new();
    for p in files.iter().filter(|p| p.to_string_lossy().ends_with(".diff.json")) {
        let Some(v) = std::fs::read_to_string(p).ok().and_then(|t| serde_json::from_str::<Value>(&t).ok()) else {
            continue;
        };
        let Some(b) = v["b"].as_str() else { continue };
        let key = Path::new(b).file_name().unwrap_or_default().to_string_lossy().into_owned();
        out.insert(
            key,
            Motion {
                changed: v["identical"].as_bool() == Some(false),
                verdict: v["verdict"].as_str().unwrap_or("").to_owned(),
                diff: relative(root, p),
            },
        );
    }
    out
}

impl Variant {
    /// A run as its summary tells it.
    fn of_run(r: &RunSummary) -> Variant {
        let crossed = r.self_crossings.as_ref().filter(|c| c.enabled);
        let verdict = match (&r.diverged, r.interrupted, crossed) {
            (Some(d), _, _) => Verdict::Diverged { frame: d.frame, time: d.time, reason: d.reason.clone() },
            (None, true, _) => Verdict::Interrupted { frame: r.frames },
            (None, false, Some(c)) => Verdict::Crossed { frame: c.first_frame, pairs: c.pairs },
            (None, false, None) => Verdict::Ok,
        };
        Variant {
            integrator: r.integrator.clone(),
            frames: Some(r.frames),
            last_frame: Some(r.planned_last_frame),
            wall: Some(r.wall_seconds),
            steps_per_second: Some(r.steps_per_second),
            max_strain: Some(r.max_strain),
            energy_drift: r.energy_drift,
            verdict,
        }
    }

    /// A run that did not happen.
    fn failed(integrator: Option<&str>, message: String) -> Variant {
        Variant {
            integrator: integrator.unwrap_or("-").to_owned(),
            frames: None,
            last_frame: None,
            wall: None,
            steps_per_second: None,
            max_strain: None,
            energy_drift: None,
            verdict: Verdict::Failed(message),
        }
    }
}

fn read_card(root: &Path, path: &Path, diffs: &BTreeMap<String, Motion>) -> Card {
    let summary = relative(root, path);
    let folder = path.parent().unwrap_or(root);
    let stem = path.file_name().unwrap_or_default().to_string_lossy().trim_end_matches(".summary.json").to_owned();
    let parsed = SummaryFile::read(path).map_err(|e| format!("cannot read {summary} as a drape summary: {e}"));
    let (scene, scene_file, output, variants, comparison) = match &parsed {
        Ok(SummaryFile::Run(r)) => {
            (Some(r.scene.clone()), Some(r.scene_file.clone()), r.output.clone(), vec![Variant::of_run(r)], false)
        }
        Ok(SummaryFile::Comparison(c)) => {
            let variants = if c.runs.is_empty() {
                vec![Variant::failed(None, "the comparison holds no runs".into())]
            } else {
                c.runs.iter().map(Variant::of_run).collect()
            };
            (Some(c.scene.clone()), None, Some(c.output.clone()), variants, true)
        }
        Ok(SummaryFile::Failed(f)) => (
            Some(f.scene.clone()),
            Some(f.scene_file.clone()),
            None,
            vec![Variant::failed(f.integrator.as_deref(), f.failed.clone())],
            false,
        ),
        Err(e) => (None, None, None, vec![Variant::failed(None, e.clone())], false),
    };
    let ran = !matches!(parsed, Ok(SummaryFile::Failed(_)) | Err(_));
    // The recording and thumbnail sit next to the summary (the summary's `output` may be relative to
    // wherever the run was started).
    let recording =
        output.as_deref().and_then(|o| Path::new(o).file_name()).map(|n| folder.join(n)).filter(|p| p.is_file() && ran);
    let thumbnail = recording
        .as_ref()
        .map(|r| r.with_extension("png"))
        .into_iter()
        .chain([folder.join(format!("{stem}.png"))])
        .find(|p| p.is_file() && ran && !older(p, recording.as_deref()));
    let motion = recording.as_ref().and_then(|r| diffs.get(&*r.file_name().unwrap_or_default().to_string_lossy()));
    Card {
        scene: scene.unwrap_or_else(|| stem.clone()),
        scene_file,
        summary,
        recording: recording.map(|r| relative(root, &r)),
        thumbnail: thumbnail.map(|t| relative(root, &t)),
        variants,
        comparison,
        motion: motion.cloned(),
    }
}

/// True when `picture` was written before `recording`: a picture of an earlier run, never shown beside the
/// new recording.
fn older(picture: &Path, recording: Option<&Path>) -> bool {
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    match (modified(picture), recording.and_then(modified)) {
        (Some(p), Some(r)) => p < r,
        _ => false,
    }
}

/// Escapes text for HTML.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// Percent-encodes a relative path for an href (keeps `/` and unreserved characters).
fn href(path: &str) -> String {
    let mut out = String::new();
    for b in path.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            out.push(b as char);
        } else {
            let _ = write!(out, "%{b:02X}");
        }
    }
    out
}

fn num(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "-".into(),
    }
}

fn drift(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:+.4} J"),
        _ => "-".into(),
    }
}

fn frames(v: &Variant) -> String {
    match (v.frames, v.last_frame) {
        (Some(f), Some(l)) if f != l => format!("{f} of {l}"),
        (Some(f), _) => f.to_string(),
        _ => "-".into(),
    }
}

fn counts(cards: &[Card]) -> Vec<(&'static str, usize)> {
    let mut failed = 0;
    let mut diverged = 0;
    let mut interrupted = 0;
    let mut changed = 0;
    for c in cards {
        for v in &c.variants {
            match v.verdict {
                Verdict::Failed(_) | Verdict::Crossed { .. } => failed += 1,
                Verdict::Diverged { .. } => diverged += 1,
                Verdict::Interrupted { .. } => interrupted += 1,
                Verdict::Ok => {}
            }
        }
        if c.motion.as_ref().is_some_and(|m| m.changed) {
            changed += 1;
        }
    }
    [("failed", failed), ("diverged", diverged), ("interrupted", interrupted), ("motion changed", changed)]
        .into_iter()
        .filter(|(_, n)| *n > 0)
        .collect()
}

fn viewer_note(w: &Written) -> String {
    match &w.viewer {
        Viewer::Local => format!(
            "Recordings open in Rerun's {} web viewer, copied into <code>viewer/</code>: no network needed.",
            viewer::VERSION
        ),
        Viewer::Hosted(why) => format!(
            "Recordings open in the hosted Rerun {} viewer at app.rerun.io (needs the network, and the folder \
             served over HTTP, e.g. by <code>drape serve</code>): no local viewer, because {}.",
            viewer::VERSION,
            esc(why)
        ),
    }
}

const CSS: &str = r#"
:root { color-scheme: light dark; --bg: #f4f5f7; --fg: #1c2128; --card: #fff; --muted: #59636e; --line: #d8dee4;
  --ok: #1a7f37; --bad: #cf222e; --warn: #bc4c00; --changed: #8250df; --tint: #ffebe9; }
@media (prefers-color-scheme: dark) { :root { --bg: #0d1117; --fg: #e6edf3; --card: #161b22; --muted: #9198a1;
  --line: #30363d; --ok: #3fb950; --bad: #f85149; --warn: #db6d28; --changed: #ab7df8; --tint: #2d1214; } }
* { box-sizing: border-box; }
body { margin: 0; font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; background: var(--bg);
  color: var(--fg); }
header { padding: 18px 20px 12px; background: var(--card); border-bottom: 1px solid var(--line); }
h1 { margin: 0; font-size: 1.35rem; }
.tally { margin: 6px 0 0; font-size: 1.05rem; }
.tally b { font-size: 1.2rem; }
.pill { display: inline-block; margin: 4px 6px 0 0; padding: 1px 10px; border-radius: 99px; color: #fff;
  font-weight: 600; font-size: .85rem; }
.pill.failed { background: var(--bad); } .pill.diverged { background: var(--warn); }
.pill.interrupted { background: var(--muted); } .pill.changed { background: var(--changed); }
.note { margin: 8px 0 0; color: var(--muted); font-size: .9rem; }
.note.file { color: var(--fg); background: #fff8c5; border: 1px solid #d4a72c; padding: 8px 10px; border-radius: 6px; }
@media (prefers-color-scheme: dark) { .note.file { background: #2e2a14; } }
main { display: grid; grid-template-columns: repeat(auto-fill, minmax(min(100%, 360px), 1fr)); gap: 16px;
  padding: 16px 20px 28px; }
.card { background: var(--card); border: 1px solid var(--line); border-top: 5px solid var(--ok); border-radius: 8px;
  overflow: hidden; display: flex; flex-direction: column; min-width: 0; }
.card.failed { border-color: var(--bad); background: var(--tint); }
.card.diverged { border-color: var(--warn); background: var(--tint); }
.card.interrupted { border-top-color: var(--muted); } .card.changed { border-color: var(--changed); }
.pic { display: block; aspect-ratio: 5 / 3; background: #1b1f24; }
.pic img { width: 100%; height: 100%; object-fit: cover; display: block; }
.pic.missing { display: flex; align-items: center; justify-content: center; color: #9198a1; text-decoration: none; }
.pic.missing img { display: none; } .pic.missing::after { content: "picture missing"; }
.nopic { aspect-ratio: 5 / 3; display: flex; align-items: center; justify-content: center; padding: 0 16px;
  color: var(--muted); font-size: .9rem;
  background: repeating-linear-gradient(45deg, transparent 0 10px, rgba(127,127,127,.08) 10px 20px); }
.nopic span { white-space: nowrap; overflow: hidden; text-overflow: ellipsis; }
.body { padding: 10px 14px 12px; display: flex; flex-direction: column; gap: 6px; flex: 1; }
h2 { margin: 0; font-size: 1.1rem; display: flex; align-items: center; gap: 8px; flex-wrap: wrap; word-break: break-word; }
.badge { text-transform: uppercase; letter-spacing: .03em; font-size: .7rem; font-weight: 700; padding: 2px 8px;
  border-radius: 99px; color: #fff; background: var(--ok); }
.failed .badge { background: var(--bad); } .diverged .badge { background: var(--warn); }
.interrupted .badge { background: var(--muted); } .changed .badge { background: var(--changed); }
.verdict { margin: 0; font-weight: 600; overflow-wrap: anywhere; }
.failed .verdict, .diverged .verdict { color: var(--bad); }
.motion { margin: 0; font-size: .9rem; color: var(--muted); overflow-wrap: anywhere; }
.changed .motion { color: var(--changed); font-weight: 600; }
dl { display: grid; grid-template-columns: max-content 1fr; gap: 1px 14px; margin: 0; font-size: .92rem; }
dt { color: var(--muted); } dd { margin: 0; font-variant-numeric: tabular-nums; overflow-wrap: anywhere; }
.scroll { overflow-x: auto; }
table { border-collapse: collapse; width: 100%; font-size: .88rem; font-variant-numeric: tabular-nums; }
th, td { padding: 3px 6px; border-bottom: 1px solid var(--line); text-align: right; white-space: nowrap; }
th:first-child, td:first-child, td.v, th.v { text-align: left; }
td.v { white-space: normal; min-width: 8em; }
tr.failed td.v, tr.diverged td.v { color: var(--bad); font-weight: 600; }
.links { margin-top: auto; padding-top: 4px; display: flex; flex-wrap: wrap; gap: 4px 14px; font-size: .92rem; }
a { color: #0969da; } @media (prefers-color-scheme: dark) { a { color: #4493f8; } }
a.open { font-weight: 600; }
footer { padding: 0 20px 24px; color: var(--muted); font-size: .85rem; }
"#;

/// Builds every viewer link from `location` (the viewer needs an absolute URL), and warns when the page
/// was opened from a file.
const SCRIPT: &str = r#"
(function () {
  var body = document.body;
  var base = body.dataset.viewer === "local" ? new URL("viewer/index.html", location.href).href : body.dataset.hosted;
  var links = document.querySelectorAll("a[data-rrd]");
  for (var i = 0; i < links.length; i++) {
    var rrd = new URL(links[i].dataset.rrd, location.href).href;
    links[i].href = base + "?url=" + encodeURIComponent(rrd) + "&hide_welcome_screen";
  }
  if (location.protocol === "file:") document.getElementById("file-note").hidden = false;
  body.dataset.links = String(links.length);
})();
"#;

/// The page: one template, [`PAGE`], filled from [`PageView`]; values are HTML-escaped by the template, the
/// CSS, the script and the viewer note (which holds `<code>`) are not.
const PAGE: &str = include_str!("report.html");

/// What [`PAGE`] reads.
#[derive(Serialize)]
struct PageView<'a> {
    title: &'a str,
    passed: usize,
    runs: usize,
    viewer_kind: &'static str,
    hosted: String,
    pills: Vec<PillView>,
    viewer_note: String,
    cards: Vec<CardView>,
    version: &'static str,
    css: &'static str,
    script: &'static str,
}

/// A count in the header: "2 failed".
#[derive(Serialize)]
struct PillView {
    class: &'static str,
    text: String,
}

/// One card as the page shows it.
#[derive(Serialize)]
struct CardView {
    class: &'static str,
    id: String,
    scene: String,
    badge: &'static str,
    /// The picture's link, when there is one.
    thumbnail: Option<String>,
    /// Why there is no picture (shown when `thumbnail` is none).
    no_picture: &'static str,
    /// A comparison's table rows.
    comparison: bool,
    variants: Vec<VariantView>,
    /// A single run's details.
    first: Option<VariantView>,
    scene_file: Option<String>,
    motion: Option<String>,
    recording: Option<String>,
    summary: String,
    diff: Option<String>,
}

/// One run's numbers as text.
#[derive(Clone, Serialize)]
struct VariantView {
    class: &'static str,
    integrator: String,
    verdict: String,
    /// False for a run that failed before it started (no numbers to show).
    ran: bool,
    frames: String,
    wall: String,
    steps_per_second: String,
    max_strain: String,
    energy_drift: String,
}

impl VariantView {
    fn of(v: &Variant) -> VariantView {
        VariantView {
            class: v.verdict.class(),
            integrator: v.integrator.clone(),
            verdict: v.verdict.text(),
            ran: !matches!(v.verdict, Verdict::Failed(_)),
            frames: frames(v),
            wall: num(v.wall, 2),
            steps_per_second: num(v.steps_per_second, 0),
            max_strain: num(v.max_strain, 4),
            energy_drift: drift(v.energy_drift),
        }
    }
}

impl CardView {
    fn of(c: &Card) -> CardView {
        let variants: Vec<VariantView> = c.variants.iter().map(VariantView::of).collect();
        let no_picture = if c.variants.iter().any(|v| matches!(v.verdict, Verdict::Failed(_))) {
            "no recording"
        } else {
            "no picture: the Rerun viewer was not installed"
        };
        CardView {
            class: c.class(),
            id: href(&c.summary.trim_end_matches(".summary.json").replace('/', "-")),
            scene: c.scene.clone(),
            badge: c.badge(),
            thumbnail: c.thumbnail.as_deref().map(href),
            no_picture,
            comparison: c.comparison,
            first: if c.comparison { None } else { variants.first().cloned() },
            variants: if c.comparison { variants } else { Vec::new() },
            scene_file: c.scene_file.clone(),
            motion: c.motion.as_ref().map(|m| {
                if m.changed {
                    m.verdict.clone()
                } else {
                    format!("same motion as the baseline: {}", m.verdict)
                }
            }),
            recording: c.recording.as_deref().map(href),
            summary: href(&c.summary),
            diff: c.motion.as_ref().map(|m| href(&m.diff)),
        }
    }
}

fn html(title: &str, cards: &[Card], w: &Written) -> String {
    let view = PageView {
        title,
        passed: w.passed,
        runs: w.runs,
        viewer_kind: if matches!(w.viewer, Viewer::Local) { "local" } else { "hosted" },
        hosted: viewer::hosted_url(),
        pills: counts(cards)
            .into_iter()
            .map(|(what, n)| PillView {
                class: if what == "motion changed" { "changed" } else { what },
                text: format!("{n} {what}"),
            })
            .collect(),
        viewer_note: viewer_note(w),
        cards: cards.iter().map(CardView::of).collect(),
        version: env!("CARGO_PKG_VERSION"),
        css: CSS,
        script: SCRIPT,
    };
    let mut tt = tinytemplate::TinyTemplate::new();
    // The template is part of the program: a mistake in it is a bug, which the tests catch.
    tt.add_template("page", PAGE).expect("report.html parses");
    tt.render("page", &view).expect("report.html renders")
}

/// Escapes a table cell for Markdown.
fn md(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

fn markdown(title: &str, cards: &[Card], w: &Written) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "## drape report: {}\n", md(title));
    let extra: Vec<String> = counts(cards).iter().map(|(what, n)| format!("{n} {what}")).collect();
    let _ = write!(m, "**{} of {} runs passed**", w.passed, w.runs);
    if !extra.is_empty() {
        let _ = write!(m, " ({})", extra.join(", "));
    }
    m.push_str("\n\n");
    m.push_str(
        "| | scene | integrator | verdict | frames | wall s | steps/s | max strain | energy drift J | motion |\n\
         |---|---|---|---|---:|---:|---:|---:|---:|---|\n",
    );
    for c in cards {
        for v in &c.variants {
            let mark = match (&v.verdict, c.passed(v)) {
                (Verdict::Failed(_) | Verdict::Crossed { .. }, _) => "❌",
                (Verdict::Diverged { .. }, _) => "💥",
                (Verdict::Interrupted { .. }, _) => "⏹",
                (Verdict::Ok, false) => "🔀",
                (Verdict::Ok, true) => "✅",
            };
            let motion = match &c.motion {
                Some(x) if x.changed => format!("**changed**: {}", md(&x.verdict)),
                Some(_) => "same".into(),
                None => "-".into(),
            };
            let _ = writeln!(
                m,
                "| {mark} | {} | {} | {} | {} | {} | {} | {} | {} | {motion} |",
                md(&c.scene),
                md(&v.integrator),
                md(&v.verdict.text()),
                frames(v),
                num(v.wall, 2),
                num(v.steps_per_second, 0),
                num(v.max_strain, 4),
                num(v.energy_drift, 4),
            );
        }
    }
    let note = viewer_note(w).replace("<code>", "`").replace("</code>", "`");
    let _ = writeln!(m, "\n{note} Open `index.html` from the artifact with `drape serve DIR`.");
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_for_html_and_paths_for_urls() {
        assert_eq!(esc("<a href=\"x\">&'"), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;");
        assert_eq!(href("shard 1/a#b?.rrd"), "shard%201/a%23b%3F.rrd");
        assert_eq!(md("a|b\nc"), "a\\|b c");
    }

    #[test]
    fn failures_come_first_then_divergences_then_changed_motion() {
        let v = |verdict| Variant { verdict, ..Variant::failed(Some("x"), String::new()) };
        let card = |verdict, changed: Option<bool>| Card {
            scene: "s".into(),
            scene_file: None,
            summary: "s.summary.json".into(),
            recording: None,
            thumbnail: None,
            variants: vec![v(Verdict::Ok), v(verdict)],
            comparison: true,
            motion: changed.map(|changed| Motion { changed, verdict: String::new(), diff: String::new() }),
        };
        let ranks: Vec<u8> = [
            card(Verdict::Failed("x".into()), None),
            card(Verdict::Diverged { frame: 1, time: 0.0, reason: String::new() }, Some(true)),
            card(Verdict::Ok, Some(true)),
            card(Verdict::Ok, Some(false)),
            card(Verdict::Ok, None),
        ]
        .iter()
        .map(Card::rank)
        .collect();
        assert_eq!(ranks, [0, 1, 3, 4, 4]);
    }
}
