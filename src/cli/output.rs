//! Output files: checked writable before simulating, written under a temporary name and moved into place
//! only when complete, so a failed run never leaves a half-written recording behind.

use super::Failure;
use std::path::{Path, PathBuf};

/// Temporary files being written, removed if a second Ctrl-C forces an immediate exit.
pub static PARTIALS: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// A recording being written: `final_path` appears only when [`Output::commit`] is called.
#[derive(Debug)]
pub struct Output {
    /// Where the recording ends up.
    pub final_path: PathBuf,
    /// Where it is written meanwhile.
    pub temp_path: PathBuf,
}

impl Output {
    /// Checks that `path` can be written (its folder exists and is writable, and it is not a folder).
    pub fn prepare(path: &Path) -> Result<Output, Failure> {
        check_writable(path)?;
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let temp_path = path.with_file_name(format!(".{name}.{}.partial", std::process::id()));
        if let Ok(mut p) = PARTIALS.lock() {
            p.push(temp_path.clone());
        }
        Ok(Output { final_path: path.to_path_buf(), temp_path })
    }

    /// Moves the finished recording into place.
    pub fn commit(&self) -> Result<(), Failure> {
        std::fs::rename(&self.temp_path, &self.final_path).map_err(|e| {
            Failure::Other(anyhow::anyhow!("cannot move the recording to {}: {e}", self.final_path.display()))
        })
    }

    /// Removes the temporary file (after a failure before anything worth keeping was written).
    pub fn discard(&self) {
        let _ = std::fs::remove_file(&self.temp_path);
    }
}

/// Fails with a clear message unless a file can be created or replaced at `path`.
pub fn check_writable(path: &Path) -> Result<(), Failure> {
    let shown = path.display();
    if path.is_dir() {
        return Err(Failure::Input(format!("output {shown}: is a folder; give a file name such as {shown}/run.rrd")));
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !parent.is_dir() {
        return Err(Failure::Input(format!("output {shown}: the folder {} does not exist", parent.display())));
    }
    if path.exists() {
        std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| Failure::Input(format!("output {shown}: cannot be written: {e}")))?;
        return Ok(());
    }
    let probe = parent.join(format!(".drape-probe-{}", std::process::id()));
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(Failure::Input(format!("output {shown}: cannot write in {}: {e}", parent.display()))),
    }
}

/// Writes a JSON value to `path` atomically (temporary name, then rename).
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), Failure> {
    let tmp = path.with_extension("json.partial");
    let text = serde_json::to_string_pretty(value).map_err(|e| Failure::Other(e.into()))? + "\n";
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| Failure::Other(anyhow::anyhow!("cannot write {}: {e}", path.display())))
}
