//! `drape thumbnail`: render a PNG of each recording with the real Rerun viewer, headless.
//!
//! Shells out to `rerun --headless ... --screenshot-to`, with Mesa's software Vulkan driver (lavapipe) when
//! it is installed (`apt-get install mesa-vulkan-drivers`). The viewer comes from `pip install
//! rerun-sdk==0.36.3`; without it this command says so and fails.

use super::output::Output;
use super::{Failure, ThumbnailArgs};
use crate::record::blueprint;
use crate::record::layout::Entity;
use std::path::{Path, PathBuf};
use std::process::Command;

const LAVAPIPE: &str = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json";

/// Renders frame `frame` (default: the last the cloth was drawn at) of `rrd` to `png`: the 3D view alone
/// (a comparison's variants side by side, without the hidden reference), as a report card shows it.
/// The PNG is written under a temporary name and moved into place when the viewer is done.
pub fn render(rrd: &Path, png: &Path, frame: Option<i64>) -> Result<(), Failure> {
    let rec = super::verify::read(rrd)?;
    // The runs (a comparison's variants: `<run>/world/cloth...`) and, with several cloths, their names
    // (`world/cloth/<name>`, every name but the single cloth's own `springs` and `pinned`).
    let cloth = Entity::Cloth.path();
    let (mut runs, mut cloths) = (std::collections::BTreeSet::new(), std::collections::BTreeSet::new());
    for k in rec.entities.keys() {
        let (run, rest) = match k.strip_prefix(&cloth) {
            Some(rest) => ("", rest),
            None => match k.split_once(&format!("/{cloth}")) {
                Some((run, rest)) if !run.contains('/') => (run, rest),
                _ => continue,
            },
        };
        if !rest.is_empty() && !rest.starts_with('/') {
            continue;
        }
        if !run.is_empty() {
            runs.insert(run.to_owned());
        }
        if let Some(name) = rest.strip_prefix('/').and_then(|r| r.split('/').next()) {
            if name != "springs" && name != "pinned" {
                cloths.insert(name.to_owned());
            }
        }
    }
    // The last frame the cloth was drawn at: a divergence's event comes one frame later, with no cloth.
    let last_recorded = rec
        .entities
        .iter()
        .filter(|(k, _)| k.as_str() == cloth || k.ends_with(&format!("/{cloth}")) || k.contains(&format!("{cloth}/")))
        .filter_map(|(_, e)| e.last_frame())
        .max()
        .or_else(|| rec.last_frame())
        .unwrap_or(0);
    let last = match frame {
        Some(f) if !(0..=last_recorded).contains(&f) => {
            return Err(Failure::Input(format!("--frame {f}: {} holds frames 0 to {last_recorded}", rrd.display())));
        }
        Some(f) => f,
        None => last_recorded,
    };
    let cloths: Vec<String> = cloths.into_iter().collect();
    let variants: Vec<String> = runs.into_iter().filter(|r| r != "reference").collect();
    let bp = blueprint::picture(&variants, &cloths, last);
    let out = Output::prepare_keeping_extension(png)?;
    let copy = Output::prepare_keeping_extension(&png.with_extension("last-frame.rrd"))?;
    crate::record::read::copy_frame(rrd, copy.temp_path(), last, bp).map_err(Failure::Other)?;
    render_file(copy.temp_path(), out.temp_path())?;
    out.commit().map(drop)
}

fn render_file(rrd: &Path, png: &Path) -> Result<(), Failure> {
    let mut cmd = Command::new("rerun");
    cmd.arg("--headless")
        .args(["--bind", "127.0.0.1", "--port", "auto"])
        .arg(rrd)
        .arg("--screenshot-to")
        .arg(png)
        .args(["--window-size", "1000x600"]);
    // The viewer shows its log messages (software rasterizer, adapter, gRPC port, loading) as toasts over the
    // right of the window for the first seconds, when the screenshot is taken; with only errors logged it
    // has none to show.
    cmd.env("RUST_LOG", "error");
    if std::env::var_os("VK_ICD_FILENAMES").is_none() && Path::new(LAVAPIPE).exists() {
        cmd.env("VK_ICD_FILENAMES", LAVAPIPE);
    }
    let out = cmd.output().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            Failure::Other(anyhow::anyhow!(
                "the Rerun viewer is not installed (no `rerun` on PATH): pip install rerun-sdk==0.36.3, and for \
                 headless rendering apt-get install mesa-vulkan-drivers"
            ))
        } else {
            Failure::Other(anyhow::anyhow!("cannot run the Rerun viewer: {e}"))
        }
    })?;
    let written = std::fs::metadata(png).is_ok_and(|m| m.len() > 0);
    if !out.status.success() || !written {
        return Err(Failure::Other(anyhow::anyhow!(
            "the Rerun viewer failed to render {}: {}",
            rrd.display(),
            String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")
        )));
    }
    Ok(())
}

pub fn thumbnail(args: ThumbnailArgs) -> Result<(), Failure> {
    // As `run --all --out-dir` does, the folder is made when missing.
    if let Some(d) = &args.out_dir {
        std::fs::create_dir_all(d)
            .map_err(|e| Failure::Input(format!("--out-dir {}: cannot create it: {e}", d.display())))?;
    }
    for f in &args.files {
        let name = f.with_extension("png");
        let png = match &args.out_dir {
            Some(d) => d.join(name.file_name().unwrap_or_default()),
            None => PathBuf::from(&name),
        };
        let replaced = png.exists();
        render(f, &png, args.frame)?;
        let note = if replaced { " (replaced the file that was there)" } else { "" };
        outln!("{} -> {}{note}", f.display(), png.display());
    }
    Ok(())
}

/// True when a `rerun` program is on PATH (and `DRAPE_NO_VIEWER` is not set: the tests' way to run as if it
/// were not installed, as `drape report` reads it too).
pub fn viewer_installed() -> bool {
    std::env::var_os("DRAPE_NO_VIEWER").is_none()
        && std::env::var_os("PATH").is_some_and(|path| std::env::split_paths(&path).any(|d| d.join("rerun").is_file()))
}

/// `run --all`'s thumbnails: `<name>.png` beside each recording when the Rerun viewer is installed. Says
/// how many it made, or that the viewer is missing (unless `quiet`); a recording the viewer fails on gets a
/// warning and no picture, and the run goes on: the recordings themselves are fine.
pub fn render_all(recordings: &[PathBuf], quiet: bool) {
    if recordings.is_empty() {
        return;
    }
    if !viewer_installed() {
        if !quiet {
            eprintln!(
                "note: no thumbnails: the Rerun viewer is not installed (pip install rerun-sdk==0.36.3, and without \
                 a GPU apt-get install mesa-vulkan-drivers)"
            );
        }
        return;
    }
    let mut made = 0;
    for r in recordings {
        match render(r, &r.with_extension("png"), None) {
            Ok(()) => made += 1,
            Err(f) => eprintln!("warning: no thumbnail of {}: {}", r.display(), f.message()),
        }
    }
    if !quiet {
        eprintln!("thumbnails: {made} of {} rendered with the Rerun viewer", recordings.len());
    }
}
