//! The implicit solve on a stiff fabric (issue 28, "fast on real fabrics"): Peirce's ribbon at 2.5 mm
//! cells, Gamma = rho g L^3 / B = 0.5, run by the real binary with the default CG cap (200). Block-Jacobi
//! CG stopped at the cap there (warned, counted in the summary's `cg_capped_steps`); the Cholesky
//! preconditioner, which `cg_preconditioner = "auto"` picks for a cloth this small, never does.

use super::common::*;
use drape::record::read::Recording;

/// The ribbon: 0.1 m free (plus the 5 mm clamp) x 2 cm, 2.5 mm cells, 0.2 kg/m^2, B = 3.92e-3 N m.
const RIBBON: &str = r#"name = "stiff-ribbon"
[simulation]
integrator = "implicit"
frame_rate = 25
substeps = 4
duration = 1.0
[cloth]
mesh = { grid = { size = [0.105, 0.02], cells = [42, 8], springs = "triangles" } }
density = 0.2
stretch_modulus = 4000.0
shear_modulus = 1500.0
bending_rigidity = 3.924e-3
damping_ratio = 0.0
air_drag = 1.25e-5
[[fixers]]
center = [-0.05, 0.0, 0.0]
half_extents = [0.00275, 0.01, 0.02]
"#;

/// Runs the ribbon with `sets`; the summary's `cg_capped_steps`, stderr, and the recorded CG iterations
/// per step (mean per frame) of every frame.
fn run(name: &str, sets: &[&str]) -> (u64, String, Vec<f64>) {
    let dir = scratch(&format!("stiff_solve_{name}"));
    std::fs::write(dir.join("ribbon.toml"), RIBBON).unwrap();
    let mut args = vec!["run", "ribbon.toml", "-q", "--save", "ribbon.rrd", "--summary", "s.json"];
    for s in sets {
        args.extend(["--set", s]);
    }
    let o = run_in(&dir, &args);
    assert!(o.status.success(), "{name}: {}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("s.json")).unwrap()).unwrap();
    let capped = s["cg_capped_steps"].as_u64().unwrap();
    let rec = Recording::read(&dir.join("ribbon.rrd")).unwrap();
    let it = rec.entity("metrics/solver/iterations").unwrap();
    let per_frame =
        (1..=rec.last_frame().unwrap()).map(|f| it.at(f, "Scalars:scalars").unwrap().numbers()[0]).collect();
    (capped, stderr(&o), per_frame)
}

#[test]
fn a_stiff_ribbon_never_reaches_the_cg_cap() {
    let (capped, err, iterations) = run("auto", &[]);
    assert_eq!(capped, 0, "cg_capped_steps; stderr: {err}");
    assert!(!err.contains("cg_max_iterations"), "{err}");
    let most = iterations.iter().fold(0.0f64, |a, &b| a.max(b));
    assert!(iterations.len() == 25 && most < 40.0, "CG iterations per step, frame means: {iterations:?}");
    // Block Jacobi on the same ribbon (a fifth of a second) reaches the cap, warns and counts it.
    let (capped, err, _) = run("jacobi", &["simulation.cg_preconditioner=\"jacobi\"", "simulation.duration=0.2"]);
    assert!(capped > 0, "block Jacobi: cg_capped_steps {capped}");
    assert!(err.contains("CG reached cg_max_iterations = 200"), "{err}");
}
