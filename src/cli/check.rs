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

/// The smallest and largest of `v`.
fn range(v: &[f64]) -> (f64, f64) {
    v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)))
}

/// Four significant digits.
fn g4(x: f64) -> String {
    if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e5) {
        format!("{x:.3e}")
    } else if x == 0.0 {
        "0".to_owned()
    } else {
        let decimals = (3 - x.abs().log10().floor() as i32).max(0);
        let scale = 10f64.powi(decimals);
        format!("{}", (x * scale).round() / scale)
    }
}

/// How the scene gave its material: the preset, physical keys, or per node and per spring.
fn material_name(s: &crate::scene::Scene) -> String {
    let m = &s.material;
    if m.per_item_only() {
        "per node and per spring".to_owned()
    } else if [m.mass, m.stretch, m.shear, m.bending, m.damping].iter().all(|g| g.is_physical()) {
        "physical units".to_owned()
    } else {
        "partly physical".to_owned()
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
    let area = crate::material::total_area(&c.triangles, &sim.rest);
    let mass: f64 = c.mass.iter().sum();
    let (m_lo, m_hi) = range(&c.mass);
    outln!(
        "material     {}: {} kg on {} m^2 ({} kg/m^2), node masses {} to {} kg",
        material_name(s),
        g4(mass),
        g4(area),
        g4(mass / area),
        g4(m_lo),
        g4(m_hi)
    );
    for kind in SpringKind::ALL {
        let k: Vec<f64> =
            (0..c.springs.len()).filter(|&i| c.springs.kind[i] == kind).map(|i| c.springs.stiffness[i]).collect();
        if !k.is_empty() {
            let (lo, hi) = range(&k);
            outln!("  {:<10} k {} to {} N/m", kind.name(), g4(lo), g4(hi));
        }
    }
    outln!("  stretch    E_2D {} N/m, spring damping d = {} N*s/m", g4(sim.stretch_modulus), g4(sim.damping));
    match sim.expected_hang() {
        Some(h) => outln!(
            "static sag   hanging {:.3} m from its fixers: stretches about {} m, strain {:.3} % at the top \
             (rho g L^2 / (2 E_2D), rho g L / E_2D)",
            h.length,
            g4(h.sag),
            100.0 * h.strain
        ),
        None => outln!("static sag   none expected: nothing holds the cloth (no pinned nodes) or it has no stiffness"),
    }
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
        "recording    about {} ({} with --compress; spring lines recorded: {})",
        bytes(size),
        bytes((size as f64 * COMPRESSED) as u64),
        lines.name()
    );
    for w in &sim.warnings() {
        outln!("warning      {w}");
    }
    Ok(())
}
