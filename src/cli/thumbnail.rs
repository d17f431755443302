//! `drape thumbnail`: render a PNG of each recording with the real Rerun viewer, headless.
//!
//! Shells out to `rerun --headless ... --screenshot-to`, with Mesa's software Vulkan driver (lavapipe) when
//! it is installed (`apt-get install mesa-vulkan-drivers`). The viewer comes from `pip install
//! rerun-sdk==0.36.3`; without it this command says so and fails.

use super::output::Output;
use super::{Failure, ThumbnailArgs};
use crate::record::blueprint::{self, Start};
use crate::record::layout::Entity;
use std::path::{Path, PathBuf};
use std::process::Command;

const LAVAPIPE: &str = "/usr/share/vulkan/icd.d/lvp_icd.x86_64.json";

/// Renders frame `frame` (default: the last) of `rrd` to `png`, in the recording's layout without its side
/// panels: the 3D view at that frame, the plots and events of the whole run, with the time cursor there.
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
    let last_recorded = rec.last_frame().unwrap_or(0);
    let last = match frame {
        Some(f) if !(0..=last_recorded).contains(&f) => {
            return Err(Failure::Input(format!("--frame {f}: {} holds frames 0 to {last_recorded}", rrd.display())));
        }
        Some(f) => f,
        None => last_recorded,
    };
    let cloths: Vec<String> = cloths.into_iter().collect();
    let bp = if runs.is_empty() {
        // Every run names its iterations' series; only implicit and xpbd plot any.
        let plotted = |e: Entity| rec.entities.get(&e.path()).is_some_and(|e| !e.frames.is_empty());
        let view = blueprint::SingleView {
            solver: plotted(Entity::Iterations),
            self_contacts: plotted(Entity::SelfContacts),
            cloths,
        };
        blueprint::single_from(&view, Start::At(last))
    } else {
        let view = blueprint::CompareView {
            reference: runs.iter().any(|r| r == "reference"),
            cloths,
            ..blueprint::CompareView::default()
        };
        let variants: Vec<String> = runs.into_iter().filter(|r| r != "reference").collect();
        blueprint::compare_from(&variants, &view, Start::At(last))
    };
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
        .args(["--window-size", "1200x720"]);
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
