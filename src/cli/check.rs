//! `drape check`: load and validate a scene, print what it would build, without running it.

use super::{spring_lines, CheckArgs, Failure};
use crate::cloth::SpringKind;
use crate::integrator::IntegratorKind;
use crate::record::SpringLines;
use crate::sim::Simulation;

/// Bytes a recording of `sim` is expected to take, uncompressed (the default): per frame, f32 positions and
/// normals of every node, the pinned points, the drawn springs (two points, a colour and a list offset each:
/// 32 bytes), and about 150 bytes of framing for each entity. Measured: the hanging scene writes 8.4 MB for
/// an estimate of 8.7 MB, the tablecloth 64.0 MB for 63.7 MB (28 bytes a line gave 54.1 MiB, 13 % low), the
/// 128^2 benchmark cloth (no lines) 51 MB for 48 MB. `--compress` writes about 0.6 times as much
/// ([`COMPRESSED`]: 5.5 MB and 29 MB).
pub fn expected_recording_bytes(sim: &Simulation, lines: SpringLines) -> u64 {
    let nodes = sim.cloth.nodes() as u64;
    let drawn = match lines {
        SpringLines::All => sim.cloth.springs.len(),
        SpringLines::Structural => sim.cloth.springs.count(SpringKind::Structural),
        SpringLines::None => 0,
    } as u64;
    let entities = 8 + sim.fixers.len() as u64 + 3;
    let per_frame = 24 * nodes + 12 * sim.cloth.pinned_count() as u64 + 32 * drawn + 150 * entities;
    let frames = sim.last_frame() + 1;
    frames * per_frame + 12 * sim.cloth.triangles.len() as u64
}

/// What LZ4 (`--compress`) leaves of a recording, about.
pub const COMPRESSED: f64 = 0.6;

/// Human-readable byte count.
pub fn bytes(n: u64) -> String {
    match n {
        n if n >= 1 << 30 => format!("{:.1} GiB", n as f64 / (1u64 << 30) as f64),
        n if n >= 1 << 20 => format!("{:.1} MiB", n as f64 / (1u64 << 20) as f64),
        n if n >= 1 << 10 => format!("{:.1} KiB", n as f64 / 1024.0),
        n => format!("{n} B"),
    }
}

pub fn check(args: CheckArgs) -> Result<(), Failure> {
    args.scene_args.refuse("check", false, false, true)?;
    let scene = args.scene_args.load(args.scene.as_ref())?;
    let sim = Simulation::build(scene)?;
    let s = &sim.scene;
    let c = &sim.cloth;
    outln!("scene        {} ({})", s.name, s.file);
    outln!("nodes        {} ({} pinned by {} fixer(s))", c.nodes(), c.pinned_count(), sim.fixers.len());
    outln!("triangles    {}", c.triangles.len());
    let kinds: Vec<String> = SpringKind::ALL
        .iter()
        .filter(|k| c.springs.count(**k) > 0)
        .map(|k| format!("{} {}", c.springs.count(*k), k.name()))
        .collect();
    outln!("springs      {} ({})", c.springs.len(), kinds.join(", "));
    outln!("colliders    {}", sim.scene.colliders.len());
    outln!(
        "time         {} frames at {} fps, {} substeps: h = {:.4e} s, {} steps",
        s.last_frame(),
        s.frame_rate,
        s.substeps,
        sim.h,
        s.last_frame() * s.substeps as u64
    );
    outln!("integrator   {}", s.integrator);
    let st = sim.stability();
    outln!(
        "stability    stiffest node: w_max <= {:.1} rad/s (Gershgorin), damping rate <= {:.1} 1/s",
        st.omega_max,
        st.damping_rate
    );
    for kind in IntegratorKind::ALL {
        let limit = match st.limit(kind) {
            None => "unconditionally stable".to_owned(),
            Some(0.0) => "unstable at any step (gains energy without damping)".to_owned(),
            Some(l) => {
                let verdict = if sim.h <= l {
                    "ok".to_owned()
                } else {
                    format!("TOO LARGE: use substeps >= {}", (1.0 / (s.frame_rate * l * 0.9)).ceil())
                };
                format!("h < {l:.4e} s ({verdict})")
            }
        };
        let mark = if kind == s.integrator { "*" } else { " " };
        outln!("  {mark} {:<11} {limit}", kind.name());
    }
    let lines = spring_lines(&None, c.springs.len(), true)?;
    let size = expected_recording_bytes(&sim, lines);
    outln!(
        "recording    about {} ({} with --compress; springs drawn: {:?})",
        bytes(size),
        bytes((size as f64 * COMPRESSED) as u64),
        lines
    );
    for w in &sim.warnings() {
        outln!("warning      {w}");
    }
    Ok(())
}
