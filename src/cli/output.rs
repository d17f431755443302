//! Output files: checked writable before simulating, written under a temporary name in the same folder and
//! moved into place only when complete, so a failed command never leaves a half-written file behind and an
//! existing file is only ever replaced by a complete one.
//!
//! The temporary file is `.<name>.<pid>.<random>.partial` beside `<name>`, made by `tempfile`'s
//! `NamedTempFile`, which removes it when dropped: every early return, error or panic cleans up on its own,
//! and [`Output::commit`] is the only way a file reaches its name. A second signal (an immediate exit, no
//! destructors) removes the files registered in [`PARTIALS`]. A process killed outright (SIGKILL) cannot
//! clean up: the next command writing the same output removes such files once the process whose id they
//! carry no longer runs ([`remove_stale`]).

use super::Failure;
use std::path::{Path, PathBuf};
use tempfile::NamedTempFile;

/// Temporary files being written, removed if a second signal forces an immediate exit.
pub static PARTIALS: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// A file being written: `final_path` appears only when [`Output::commit`] is called; dropped without a
/// commit, the temporary file is removed.
#[derive(Debug)]
pub struct Output {
    /// Where the file ends up.
    pub final_path: PathBuf,
    temp: Option<NamedTempFile>,
}

impl Output {
    /// Checks that `path` can be written (its folder exists and is writable, and it is not a folder), removes
    /// stale temporary files of the same output left by dead processes, and creates the temporary file.
    pub fn prepare(path: &Path) -> Result<Output, Failure> {
        Output::prepare_as(path, ".partial")
    }

    /// [`Output::prepare`] with a temporary name that keeps the file's extension
    /// (`.<name>.<pid>.<random>.partial.png`), for programs that choose a format by it (the Rerun viewer).
    pub fn prepare_keeping_extension(path: &Path) -> Result<Output, Failure> {
        let ext = path.extension().map(|e| format!(".partial.{}", e.to_string_lossy()));
        Output::prepare_as(path, ext.as_deref().unwrap_or(".partial"))
    }

    fn prepare_as(path: &Path, suffix: &str) -> Result<Output, Failure> {
        check_writable(path)?;
        let folder = folder_of(path);
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        remove_stale(&folder, &name);
        let prefix = format!(".{name}.{}.", std::process::id());
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(suffix).rand_bytes(6);
        // A finished file gets the usual permissions (0666 less the umask), not NamedTempFile's 0600.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let temp = builder.tempfile_in(&folder).map_err(|e| {
            Failure::Input(format!("output {}: cannot write in {}: {e}", path.display(), folder.display()))
        })?;
        if let Ok(mut p) = PARTIALS.lock() {
            p.push(temp.path().to_path_buf());
        }
        Ok(Output { final_path: path.to_path_buf(), temp: Some(temp) })
    }

    /// Where the file is written meanwhile.
    pub fn temp_path(&self) -> &Path {
        self.temp.as_ref().map_or(Path::new(""), |t| t.path())
    }

    /// Moves the finished file into place (replacing any file there); returns its path.
    pub fn commit(mut self) -> Result<PathBuf, Failure> {
        let temp = self.temp.take().expect("an output is committed once");
        unregister(temp.path());
        temp.persist(&self.final_path).map_err(|e| {
            Failure::Other(anyhow::anyhow!("cannot move the output to {}: {}", self.final_path.display(), e.error))
        })?;
        Ok(self.final_path.clone())
    }
}

impl Drop for Output {
    fn drop(&mut self) {
        // Not committed: the NamedTempFile removes its file as it goes.
        if let Some(t) = self.temp.take() {
            unregister(t.path());
        }
    }
}

fn unregister(path: &Path) {
    if let Ok(mut p) = PARTIALS.lock() {
        p.retain(|q| q != path);
    }
}

/// The folder a file is written in (`.` for a bare name).
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Removes `.<name>.<pid>.<random>.partial[.<ext>]` files in `folder` whose process no longer runs (Linux: no
/// `/proc/<pid>`; elsewhere nothing is removed, as liveness cannot be told). Returns how many it removed.
pub fn remove_stale(folder: &Path, name: &str) -> usize {
    if !Path::new("/proc/self").exists() {
        return 0;
    }
    let prefix = format!(".{name}.");
    let Ok(entries) = std::fs::read_dir(folder) else { return 0 };
    let mut removed = 0;
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix) else { continue };
        let mut parts = rest.splitn(4, '.');
        let (Some(pid), Some(_random), Some("partial")) = (parts.next(), parts.next(), parts.next()) else { continue };
        let Ok(pid) = pid.parse::<u32>() else { continue };
        if pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists() {
            continue;
        }
        if std::fs::remove_file(entry.path()).is_ok() {
            eprintln!("note: removed {}, left by process {pid}, which no longer runs", entry.path().display());
            removed += 1;
        }
    }
    removed
}

/// Fails with a clear message unless a file can be created or replaced at `path`.
pub fn check_writable(path: &Path) -> Result<(), Failure> {
    let shown = path.display();
    if path.is_dir() {
        return Err(Failure::Input(format!("output {shown}: is a folder; give a file name such as {shown}/run.rrd")));
    }
    let parent = folder_of(path);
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
    tempfile::Builder::new()
        .prefix(".drape-probe-")
        .tempfile_in(&parent)
        .map(drop)
        .map_err(|e| Failure::Input(format!("output {shown}: cannot write in {}: {e}", parent.display())))
}

/// Writes a JSON value to `path` through an [`Output`] (temporary name, then rename).
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), Failure> {
    let out = Output::prepare(path)?;
    let text = serde_json::to_string_pretty(value).map_err(|e| Failure::Other(e.into()))? + "\n";
    std::fs::write(out.temp_path(), text)
        .map_err(|e| Failure::Other(anyhow::anyhow!("cannot write {}: {e}", path.display())))?;
    out.commit().map(drop)
}
