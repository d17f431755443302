//! `drape compare`: one recording with a subtree per integrator, offsets, a blueprint, and a diverging run
//! that stops alone.

use super::common::*;
use drape::record::read::Recording;

#[test]
fn compare_puts_each_integrator_in_its_own_offset_subtree() {
    let dir = scratch("compare");
    let o = run_in(
        &dir,
        &[
            "compare",
            "--integrators",
            "explicit,symplectic,implicit",
            "--duration",
            "2",
            "--save",
            "c.rrd",
            "--summary",
            "c.json",
            "--set",
            "simulation.substeps=1",
            "--set",
            "cloth.stiffness=4000",
        ],
    );
    // Explicit Euler diverges here, so the comparison exits 3 (as `run` does), with a whole recording.
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let table = stdout(&o);
    assert!(table.contains("integrator") && table.contains("implicit"), "{table}");
    let rec = Recording::read(&dir.join("c.rrd")).unwrap();
    assert!(!rec.blueprint_entities.is_empty(), "blueprint sent");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("c.json")).unwrap()).unwrap();
    let runs = s["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    let mut offsets = Vec::new();
    for run in runs {
        let name = run["integrator"].as_str().unwrap();
        for leaf in ["world/cloth", "world/cloth/pinned", "metrics/energy/total", "metrics/strain/max", "events"] {
            rec.entity(&format!("{name}/{leaf}")).unwrap();
        }
        let world = rec.entity(&format!("{name}/world")).unwrap();
        let t = world.statics.get("Transform3D:translation").expect("a Transform3D on each world").numbers();
        offsets.push(t[0]);
        let last = rec.entity(&format!("{name}/world/cloth")).unwrap().frames_with("Mesh3D:vertex_positions");
        match run["diverged"].as_object() {
            Some(d) => {
                let f = d["frame"].as_i64().unwrap();
                assert_eq!(*last.last().unwrap(), f - 1, "{name} stops at the reported frame");
                let ev =
                    rec.entity(&format!("{name}/events")).unwrap().at(f, "TextLog:text").unwrap().texts().join("|");
                assert!(ev.contains("diverged"), "{ev}");
            }
            None => assert_eq!(*last.last().unwrap(), 120, "{name} reaches the end"),
        }
        assert_eq!(run["frames"].as_i64().unwrap(), *last.last().unwrap(), "summary matches the recording");
    }
    assert!(runs.iter().any(|r| r["integrator"] == "implicit" && r["diverged"].is_null()));
    assert!(runs.iter().any(|r| r["diverged"].is_object()), "at least one explicit scheme diverges here");
    offsets.sort_by(f64::total_cmp);
    assert!(offsets.windows(2).all(|w| w[1] - w[0] > 10.0), "side by side, spaced by the cloth's extent: {offsets:?}");
}

/// Issue 32: plain `drape compare` included explicit Euler, so it exited 3 on an ordinary scene. The default
/// set is symplectic, rk4 and implicit, and it passes on the built-in scene.
#[test]
fn plain_compare_compares_the_default_integrators_without_diverging() {
    let dir = scratch("compare_default");
    let o = run_in(&dir, &["compare", "--duration", "0.2", "--save", "c.rrd", "--summary", "c.json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("c.json")).unwrap()).unwrap();
    let names: Vec<&str> = s["variants"].as_array().unwrap().iter().map(|v| v["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["symplectic", "rk4", "implicit"]);
}
