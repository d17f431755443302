//! Helpers: run the binary, make scratch folders, read recordings.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test.
pub fn drape() -> Command {
    Command::new(env!("CARGO_BIN_EXE_drape"))
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh, empty scratch folder for one test.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("e2e").join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs the binary with `args` in `dir`.
pub fn run_in(dir: &Path, args: &[&str]) -> Output {
    drape().args(args).current_dir(dir).output().expect("the drape binary runs")
}

/// Stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Every shipped scene at the top of `scenes/`.
pub fn shipped_scenes() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

/// Files in a folder, by name.
pub fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

/// The built-in scene on a 60 x 60 grid (light nodes, so it stays stable) for ten minutes of simulated time:
/// far longer than the test runs (the signal tests of signals.rs and reliability.rs stop it).
/// (The seed's per-spring stiffness: the default scene's cotton would need more substeps at 60 x 60.)
pub const LONG_RUN: [&str; 8] = [
    "--duration",
    "600",
    "--set",
    "cloth.mesh.grid.cells=[60,60]",
    "--set",
    "cloth.node_mass=0.03",
    "--set",
    "cloth.stiffness=400.0",
];
