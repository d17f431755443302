//! The command line: clap definitions, exit codes, and the subcommands that wire scene -> simulation ->
//! recorder.
//!
//! | exit code | meaning                                                        |
//! |-----------|----------------------------------------------------------------|
//! | 0         | success                                                        |
//! | 1         | any other failure (I/O, viewer not reachable, ...)             |
//! | 2         | bad input: scene file, `--set`, arguments, output path         |
//! | 3         | the simulation diverged (the recording is valid up to it)      |
//! | 4         | `drape diff`: the recordings differ beyond the tolerance       |
//! | 5         | self-collision on, yet the cloth passed through itself         |
//! | 130       | interrupted by Ctrl-C or SIGTERM (the recording is valid)      |

/// `println!` that ignores a closed stdout (`drape check | head -1`) instead of panicking.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

mod bench;
mod check;
mod compare;
mod diff;
mod out_dir;
mod output;
mod reference;
mod report;
mod run;
mod serve;
mod shard;
pub mod summary;
mod thumbnail;
pub mod verify;
mod viewer;

use crate::integrator::IntegratorKind;
use crate::record::SpringLines;
use crate::scene::vary::rename_source;
use crate::scene::{Scene, SceneError};
use clap::{Args, Parser, Subcommand};
use std::ffi::OsString;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Why a command failed; each kind has its exit code.
#[derive(Debug)]
pub enum Failure {
    /// Bad input (exit 2).
    Input(String),
    /// The simulation diverged (exit 3).
    Diverged(String),
    /// Stopped by a signal (exit 130).
    Interrupted(String),
    /// `drape diff`: the recordings differ (exit 4); the message is the verdict.
    Differ(String),
    /// Self-collision was enabled and triangles passed through each other (exit 5); the recording is whole.
    Crossed(String),
    /// Anything else (exit 1).
    Other(anyhow::Error),
}

impl Failure {
    /// The process exit code.
    pub fn code(&self) -> i32 {
        match self {
            Failure::Input(_) => 2,
            Failure::Diverged(_) => 3,
            Failure::Interrupted(_) => 130,
            Failure::Differ(_) => 4,
            Failure::Crossed(_) => 5,
            Failure::Other(_) => 1,
        }
    }

    /// The message, without the `error: ` the binary puts before bad input and other failures.
    pub fn message(&self) -> String {
        match self {
            Failure::Input(m)
            | Failure::Diverged(m)
            | Failure::Interrupted(m)
            | Failure::Differ(m)
            | Failure::Crossed(m) => m.clone(),
            Failure::Other(e) => format!("{e:#}"),
        }
    }
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure::Other(e)
    }
}

impl From<SceneError> for Failure {
    fn from(e: SceneError) -> Self {
        Failure::Input(in_words(&e.to_string()))
    }
}

/// Serde's type names in words a user reads: `expected f64` -> `expected a number`, `expected i64` ->
/// `expected an integer`.
pub fn in_words(message: &str) -> String {
    let mut out = message.to_owned();
    for (types, words) in [
        (&["f64", "f32"][..], "a number"),
        (&["u8"][..], "an integer from 0 to 255"),
        (&["i64", "i32", "i16", "i8", "u64", "u32", "u16", "usize", "isize"][..], "an integer"),
    ] {
        for t in types {
            for end in [",", ";", ")", " "] {
                out = out.replace(&format!("expected {t}{end}"), &format!("expected {words}{end}"));
            }
            if let Some(stem) = out.strip_suffix(&format!("expected {t}")) {
                out = format!("{stem}expected {words}");
            }
        }
    }
    out
}

/// drape: mass-spring cloth simulation, recorded to Rerun.
#[derive(Parser, Debug)]
#[command(name = "drape", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Simulate a scene and write a recording (the default command).
    Run(RunArgs),
    /// Load and check a scene without running it; print what it would build.
    // The shared options a command refuses ([`SceneArgs::refuse`]) are left out of its help.
    #[command(mut_arg("threads", |a| a.hide(true)))]
    Check(CheckArgs),
    /// Run one scene with several integrators into one recording, side by side.
    #[command(mut_arg("integrator", |a| a.hide(true)))]
    Compare(CompareArgs),
    /// Time a scene: milliseconds per frame, nanoseconds per spring update, peak memory.
    #[command(mut_arg("duration", |a| a.hide(true)))]
    Bench(BenchArgs),
    /// Read recordings back and check they are complete and valid.
    Verify(VerifyArgs),
    /// Render a PNG of each recording with the Rerun viewer (headless), if it is installed.
    Thumbnail(ThumbnailArgs),
    /// Write DIR/index.html and DIR/summary.md from the summaries and thumbnails in DIR.
    Report(ReportArgs),
    /// Serve a report folder over HTTP on 127.0.0.1, read-only, until Ctrl-C.
    Serve(ServeArgs),
    /// Compare the cloth positions of two recordings frame by frame (exit 4 when they differ).
    Diff(DiffArgs),
}

/// Options shared by commands that load a scene.
#[derive(Args, Debug, Clone, Default)]
struct SceneArgs {
    /// Use this integrator instead of the scene's (explicit, symplectic, verlet, rk4, implicit, xpbd).
    #[arg(long)]
    integrator: Option<String>,
    /// Simulated duration in seconds, instead of the scene's.
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Override a scene key with a TOML value, e.g. --set cloth.stiffness=800 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Worker threads for large meshes (1: single-threaded; default: chosen by size).
    #[arg(long)]
    threads: Option<usize>,
}

impl SceneArgs {
    /// The `--set` list with `--integrator` and `--duration` folded in.
    fn overrides(&self) -> Result<Vec<String>, Failure> {
        let mut out = self.set.clone();
        if let Some(i) = &self.integrator {
            IntegratorKind::parse(i).map_err(|m| Failure::Input(format!("--integrator: {m}")))?;
            out.push(format!("simulation.integrator=\"{i}\""));
        }
        if let Some(d) = self.duration {
            if !(d.is_finite() && d > 0.0) {
                return Err(Failure::Input(format!("--duration: must be a positive number of seconds, got {d}")));
            }
            out.push(format!("simulation.duration={d:?}"));
        }
        Ok(out)
    }

    /// Loads the scene at `path` (or the built-in default).
    fn load(&self, path: Option<&PathBuf>) -> Result<Scene, Failure> {
        self.load_with(path, &[], "")
    }

    /// Loads the scene with `extra` overrides after the `--set` list; their errors name `option` (e.g.
    /// `--vary`) as their source instead of `--set`.
    fn load_with(&self, path: Option<&PathBuf>, extra: &[String], option: &str) -> Result<Scene, Failure> {
        let mut overrides = self.overrides()?;
        overrides.extend(extra.iter().cloned());
        let loaded = match path {
            Some(p) => Scene::load(p, &overrides),
            None => Scene::default_scene(&overrides),
        };
        // `--duration` is folded into `--set simulation.duration`: its errors name the option.
        loaded.map_err(|e| match self.duration {
            Some(_) if e.key == "simulation.duration" => Failure::Input(format!(
                "--duration: {}",
                e.message.trim_start_matches("(from --set simulation.duration) ")
            )),
            _ => match Failure::from(e) {
                Failure::Input(m) if !extra.is_empty() => Failure::Input(rename_source(&m, extra, option)),
                other => other,
            },
        })
    }

    /// The threads asked for, checked (rayon's one pool is sized with them in [`main`], before its first
    /// use).
    fn configure_threads(&self) -> Result<Option<usize>, Failure> {
        if let Some(n) = self.threads {
            check_threads(n)?;
        }
        Ok(self.threads)
    }

    /// Refuses an option that the command `command` does not use, with what to do instead.
    fn refuse(&self, command: &str, integrator: bool, duration: bool, threads: bool) -> Result<(), Failure> {
        let given = [
            (
                integrator && self.integrator.is_some(),
                "--integrator",
                "compare runs the integrators of --integrators a,b,c (or --vary simulation.integrator=a,b)",
            ),
            (duration && self.duration.is_some(), "--duration", "bench times --frames N frames after --warmup N"),
            (threads && self.threads.is_some(), "--threads", "check runs nothing"),
        ];
        match given.into_iter().find(|g| g.0) {
            Some((_, option, why)) => {
                Err(Failure::Input(format!("{option}: does not apply to `drape {command}`: {why}")))
            }
            None => Ok(()),
        }
    }
}

/// The most worker threads `--threads` may ask for.
pub const MAX_THREADS: usize = 256;

/// `--threads N`: between 1 and [`MAX_THREADS`].
fn check_threads(n: usize) -> Result<(), Failure> {
    if (1..=MAX_THREADS).contains(&n) {
        return Ok(());
    }
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    Err(Failure::Input(format!(
        "--threads: must be between 1 and {MAX_THREADS}, got {n} (this machine has {cores} core{})",
        plural(cores)
    )))
}

/// "s" unless `n` is 1: `format!("{n} frame{}", plural(n))`.
pub fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}

#[derive(Args, Debug, Default)]
struct RunArgs {
    /// Scene file (TOML). Default: the built-in hanging scene.
    scene: Option<PathBuf>,
    /// Where to write the recording (default: `<scene name>.rrd` in the current folder).
    #[arg(long)]
    save: Option<PathBuf>,
    /// Stream to a newly spawned Rerun viewer instead of a file.
    #[arg(long, conflicts_with_all = ["save", "connect"])]
    spawn: bool,
    /// Stream to a running Rerun viewer (default URL: the local viewer).
    #[arg(long, num_args = 0..=1, value_name = "URL", conflicts_with = "save")]
    connect: Option<Option<String>>,
    /// The recording's name in the viewer (default: the scene's name, the integrator and every --set).
    #[arg(long, conflicts_with = "all")]
    name: Option<String>,
    /// Write a JSON summary of the run here.
    #[arg(long)]
    summary: Option<PathBuf>,
    /// Run every scene (*.toml) in this folder, one recording and summary each (needs --out-dir).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["scene", "save", "spawn", "connect", "summary"])]
    all: Option<PathBuf>,
    /// Folder for --all's recordings and summaries.
    #[arg(long, value_name = "DIR", requires = "all")]
    out_dir: Option<PathBuf>,
    /// With --all: run only share K of N of the sorted scenes (K = 1..N); default: a job array's
    /// SLURM_ARRAY_TASK_ID/COUNT or DRAPE_SHARD_INDEX/COUNT when set.
    #[arg(long, value_name = "K/N", requires = "all")]
    shard: Option<String>,
    /// With --all: write into an OUT that holds files run --all did not write (by default refused; what
    /// the previous run --all wrote there is always removed first).
    #[arg(long, requires = "all")]
    force: bool,
    /// With --all: do not render thumbnails (by default each recording gets OUT/<name>.png when the Rerun
    /// viewer is installed).
    #[arg(long, requires = "all")]
    no_thumbnails: bool,
    /// Springs drawn as lines: all, structural or none (default: all below 20,000 springs, none above).
    #[arg(long)]
    springs: Option<String>,
    /// LZ4-compress the recording: about 45 % smaller, about 0.6 ms more CPU per frame at 128^2 nodes
    /// (recordings are written uncompressed by default).
    #[arg(long)]
    compress: bool,
    /// No progress bar or summary line.
    #[arg(long, short)]
    quiet: bool,
    #[command(flatten)]
    scene_args: SceneArgs,
}

#[derive(Args, Debug)]
struct CheckArgs {
    /// Scene file (TOML). Default: the built-in hanging scene.
    scene: Option<PathBuf>,
    #[command(flatten)]
    scene_args: SceneArgs,
}

#[derive(Args, Debug)]
struct CompareArgs {
    /// Scene file (TOML). Default: the built-in hanging scene.
    scene: Option<PathBuf>,
    /// Comma-separated integrators to compare (shorthand for --vary simulation.integrator=a,b; default, when
    /// no --vary is given: symplectic,rk4,implicit; explicit Euler only when asked for).
    #[arg(long, value_delimiter = ',')]
    integrators: Option<Vec<String>>,
    /// Vary a scene key over values, e.g. --vary cloth.stiffness=100,400,1600 (repeatable: the runs are the
    /// cartesian product of every list; any key --set accepts; commas inside [..] or quotes do not split).
    #[arg(long, value_name = "KEY=V1,V2,...")]
    vary: Vec<String>,
    /// Allow more than 64 variants.
    #[arg(long)]
    force: bool,
    /// Add a reference run and record each variant's error against it (metrics/error/max and rms, m; the
    /// per-node error as the cloth's colour). The reference is rk4 at 8x the scene's substeps; OVERRIDES
    /// (KEY=VALUE,... as --set takes them) change it, e.g. --reference simulation.substeps=400.
    #[arg(long, value_name = "OVERRIDES", num_args = 0..=1, default_missing_value = "")]
    reference: Option<String>,
    /// Where to write the recording (default: `<scene name>-compare.rrd`).
    #[arg(long)]
    save: Option<PathBuf>,
    /// The recording's name in the viewer (default: `<scene> compare` and every --set).
    #[arg(long)]
    name: Option<String>,
    /// Run only share K of N of the variants (round-robin over the variants sorted by name), K = 1..N;
    /// default: a job array's SLURM_ARRAY_TASK_ID/COUNT or DRAPE_SHARD_INDEX/COUNT when set.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Write the result table as JSON here.
    #[arg(long)]
    summary: Option<PathBuf>,
    /// Springs drawn as lines: all, structural or none.
    #[arg(long)]
    springs: Option<String>,
    /// LZ4-compress the recording: about 45 % smaller, about 0.6 ms more CPU per frame at 128^2 nodes
    /// (recordings are written uncompressed by default).
    #[arg(long)]
    compress: bool,
    /// No progress output.
    #[arg(long, short)]
    quiet: bool,
    #[command(flatten)]
    scene_args: SceneArgs,
}

#[derive(Args, Debug)]
struct BenchArgs {
    /// Scene file (TOML). Default: the built-in hanging scene.
    scene: Option<PathBuf>,
    /// Frames to time after the warm-up.
    #[arg(long, default_value_t = 60)]
    frames: u64,
    /// Warm-up frames, not timed.
    #[arg(long, default_value_t = 5)]
    warmup: u64,
    /// Record while timing (to a temporary file, or --save).
    #[arg(long)]
    record: bool,
    /// Where to write the recording when --record is given.
    #[arg(long, requires = "record")]
    save: Option<PathBuf>,
    /// Springs drawn as lines when recording: all, structural or none.
    #[arg(long)]
    springs: Option<String>,
    /// LZ4-compress the recording (with --record).
    #[arg(long, requires = "record")]
    compress: bool,
    /// Keep the energy ledger while timing (run and compare always keep it; bench times the physics
    /// without it unless asked).
    #[arg(long)]
    ledger: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    scene_args: SceneArgs,
}

#[derive(Args, Debug)]
struct VerifyArgs {
    /// Recordings to check.
    #[arg(required = true)]
    files: Vec<PathBuf>,
}

#[derive(Args, Debug)]
struct ThumbnailArgs {
    /// Recordings to render.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Folder for the PNGs (default: next to each recording).
    #[arg(long)]
    out_dir: Option<PathBuf>,
    /// Render this frame instead of the last one.
    #[arg(long, allow_negative_numbers = true)]
    frame: Option<i64>,
}

#[derive(Args, Debug)]
struct ReportArgs {
    /// Folder holding the runs' summaries (`*.summary.json`), recordings and thumbnails, searched with its
    /// subfolders (one per shard, say).
    dir: PathBuf,
    /// Do not copy Rerun's web viewer into DIR/viewer/ (links then go to the hosted viewer).
    #[arg(long)]
    no_viewer: bool,
}

#[derive(Args, Debug)]
struct ServeArgs {
    /// The folder to serve (a report folder).
    dir: PathBuf,
    /// TCP port on 127.0.0.1 (0: any free port).
    #[arg(long, default_value_t = 8000)]
    port: u16,
}

#[derive(Args, Debug)]
struct DiffArgs {
    /// The reference recording (e.g. the previous run's).
    a: PathBuf,
    /// The recording to check against it.
    b: PathBuf,
    /// Largest distance between corresponding nodes, in metres, still taken as the same (default 0:
    /// bit-identical positions).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    tolerance: f64,
    /// Compare only this cloth entity (e.g. `world/cloth` or `implicit/world/cloth`).
    #[arg(long, value_name = "PATH")]
    entity: Option<String>,
    /// Write the result as JSON here.
    #[arg(long)]
    summary: Option<PathBuf>,
}

/// Set by Ctrl-C or SIGTERM; long loops stop at the end of the current frame.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// True once a stop was requested.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

/// A second signal within this time of the first is the same request delivered twice (`timeout` signals the
/// process and then its group; CI runners do likewise) and is ignored; a later one stops at once.
pub const SIGNAL_WINDOW: Duration = Duration::from_secs(1);

/// When the first stop was requested.
static FIRST_SIGNAL: Mutex<Option<Instant>> = Mutex::new(None);

/// Ctrl-C or SIGTERM (ctrlc runs this on a thread of its own, not in the signal handler). The first asks
/// long loops to stop at the end of the current frame; a second one after [`SIGNAL_WINDOW`] exits at once,
/// removing the half-written files.
fn on_signal() {
    let mut first = FIRST_SIGNAL.lock().unwrap_or_else(|p| p.into_inner());
    match *first {
        None => {
            *first = Some(Instant::now());
            STOP.store(true, Ordering::SeqCst);
        }
        Some(t) if t.elapsed() < SIGNAL_WINDOW => {}
        Some(_) => {
            if let Ok(partials) = output::PARTIALS.lock() {
                for p in partials.iter() {
                    let _ = std::fs::remove_file(p);
                }
            }
            eprintln!("interrupted twice: stopped at once, no recording written");
            std::process::exit(130);
        }
    }
}

fn spring_lines(arg: &Option<String>, springs: usize, quiet: bool) -> Result<SpringLines, Failure> {
    match arg {
        Some(s) => SpringLines::parse(s).map_err(|m| Failure::Input(format!("--springs: {m}"))),
        None if springs > SpringLines::AUTO_LIMIT => {
            if !quiet {
                eprintln!(
                    "note: {springs} springs: not drawing them as lines (over {}); use --springs all to draw them",
                    SpringLines::AUTO_LIMIT
                );
            }
            Ok(SpringLines::None)
        }
        None => Ok(SpringLines::All),
    }
}

/// Runs drape with these arguments; returns the exit code.
pub fn main(args: impl IntoIterator<Item = OsString>) -> i32 {
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    let _ = ctrlc::set_handler(on_signal);
    // The pool is sized before its first use (--threads), then the whole command runs on one of its workers,
    // so that every parallel pass of a step starts there instead of waking the pool from outside.
    let threads = match &cli.command {
        Some(Command::Run(a)) => a.scene_args.threads,
        Some(Command::Check(a)) => a.scene_args.threads,
        Some(Command::Compare(a)) => a.scene_args.threads,
        Some(Command::Bench(a)) => a.scene_args.threads,
        _ => None,
    };
    if let Some(n) = threads {
        if let Err(f) = check_threads(n) {
            eprintln!("error: {}", f.message());
            return f.code();
        }
        let _ = rayon::ThreadPoolBuilder::new().num_threads(n).build_global();
    }
    let result = rayon::scope(|_| dispatch(cli.command));
    match result {
        Ok(()) => 0,
        Err(f) => {
            match &f {
                Failure::Input(_) | Failure::Other(_) => eprintln!("error: {}", f.message()),
                Failure::Diverged(m) | Failure::Interrupted(m) | Failure::Differ(m) | Failure::Crossed(m) => {
                    eprintln!("{m}")
                }
            }
            f.code()
        }
    }
}

/// Runs one command.
fn dispatch(command: Option<Command>) -> Result<(), Failure> {
    match command {
        None => run::run(RunArgs::default()),
        Some(Command::Run(a)) => run::run(a),
        Some(Command::Check(a)) => check::check(a),
        Some(Command::Compare(a)) => compare::compare(a),
        Some(Command::Bench(a)) => bench::bench(a),
        Some(Command::Verify(a)) => verify::verify(a),
        Some(Command::Thumbnail(a)) => thumbnail::thumbnail(a),
        Some(Command::Report(a)) => report::report(a),
        Some(Command::Serve(a)) => serve::serve(a),
        Some(Command::Diff(a)) => diff::diff(a),
    }
}
