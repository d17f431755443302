//! The stiff case of the integrator issue: the hanging scene at one step per frame with 10x its stiffness.
//! Symplectic Euler diverges, stops cleanly with exit 3 and a valid recording; implicit Euler stays finite.

use super::common::*;
use drape::record::read::Recording;

const STIFF: [&str; 6] =
    ["--set", "simulation.substeps=1", "--set", "cloth.stiffness=4000", "--set", "cloth.bending_stiffness=400"];

#[test]
fn symplectic_diverges_on_the_stiff_case_and_the_recording_ends_at_the_reported_frame() {
    let dir = scratch("diverge_symplectic");
    let mut args = vec!["run", "--integrator", "symplectic", "--save", "stiff.rrd", "--summary", "s.json"];
    args.extend(STIFF);
    let o = run_in(&dir, &args);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let err = stderr(&o);
    let line = err.lines().find(|l| l.starts_with("diverged at frame ")).unwrap_or_else(|| panic!("{err}"));
    assert!(line.contains("with symplectic: "), "{line}");
    assert!(err.contains("above the estimated stability limit"), "the warning came first: {err}");
    let frame: i64 = line["diverged at frame ".len()..].split_whitespace().next().unwrap().parse().unwrap();
    let rec = Recording::read(&dir.join("stiff.rrd")).expect("a diverged run's recording is valid");
    assert_eq!(rec.last_frame(), Some(frame), "the last frame is the one reported");
    let events = rec.entity("events").unwrap();
    let text = events.at(frame, "TextLog:text").unwrap().texts().join("|");
    assert!(text.contains("diverged"), "{text}");
    let first = events.at(0, "TextLog:text").unwrap().texts().join("|");
    assert!(first.contains("stability limit"), "stability warning in events: {first}");
    // Every recorded mesh is finite and there is one per frame up to the divergence.
    let cloth = rec.entity("world/cloth").unwrap();
    assert_eq!(cloth.frames_with("Mesh3D:vertex_positions"), (0..frame).collect::<Vec<_>>());
    for f in 0..frame {
        assert!(cloth.at(f, "Mesh3D:vertex_positions").unwrap().numbers().iter().all(|v| v.is_finite()));
    }
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("s.json")).unwrap()).unwrap();
    assert_eq!(s["diverged"]["frame"], frame);
}

#[test]
fn implicit_stays_finite_on_the_stiff_case_for_the_whole_duration() {
    let dir = scratch("stiff_implicit");
    let mut args = vec!["run", "--integrator", "implicit", "--save", "stiff.rrd"];
    args.extend(STIFF);
    let o = run_in(&dir, &args);
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = Recording::read(&dir.join("stiff.rrd")).unwrap();
    assert_eq!(rec.last_frame(), Some(360));
    let cloth = rec.entity("world/cloth").unwrap();
    for f in 0..=360 {
        assert!(cloth
            .at(f, "Mesh3D:vertex_positions")
            .unwrap()
            .numbers()
            .iter()
            .all(|v| v.is_finite() && v.abs() < 100.0));
    }
    let it = rec.entity("metrics/solver/iterations").unwrap();
    let n = it.at(100, "Scalars:scalars").unwrap().numbers()[0];
    assert!((1.0..=200.0).contains(&n), "CG iterations per step recorded: {n}");
}
