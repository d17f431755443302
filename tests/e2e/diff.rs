//! `drape diff`: exit 0 for the same run twice (bit-identical), 4 when the motion changed (with the first
//! frame, the largest deviation and where, checked against the recordings read back), 0 again within a
//! large enough tolerance, and 2 for files that are not recordings of one scene.

use super::common::*;
use super::report::SMALL;
use drape::record::read::Recording;

fn record(dir: &std::path::Path, name: &str, extra: &[&str]) {
    let mut args = vec!["run", "scene.toml", "--save", name, "-q"];
    args.extend(extra);
    let o = run_in(dir, &args);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// The largest node distance over common frames, computed here from the decoded recordings.
fn largest_deviation(a: &Recording, b: &Recording) -> (f64, i64) {
    let (ea, eb) = (a.entity("world/cloth").unwrap(), b.entity("world/cloth").unwrap());
    let mut best = (0.0, -1);
    for f in ea.frames_with("Mesh3D:vertex_positions") {
        let (Some(x), Some(y)) = (ea.at(f, "Mesh3D:vertex_positions"), eb.at(f, "Mesh3D:vertex_positions")) else {
            continue;
        };
        for (p, q) in x.numbers().chunks(3).zip(y.numbers().chunks(3)) {
            let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
            if d > best.0 {
                best = (d, f);
            }
        }
    }
    best
}

#[test]
fn diff_says_same_for_a_rerun_and_different_with_exit_4_for_changed_physics() {
    let dir = scratch("diff");
    std::fs::write(dir.join("scene.toml"), format!("name = \"swing\"\n{SMALL}")).unwrap();
    record(&dir, "a.rrd", &[]);
    record(&dir, "b.rrd", &["--threads", "2"]);
    record(&dir, "stiffer.rrd", &["--set", "cloth.stiffness=420"]);

    let o = run_in(&dir, &["diff", "a.rrd", "b.rrd", "--summary", "same.json"]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("same: bit-identical cloth positions at all 31 frames"), "{}", stdout(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("same.json")).unwrap()).unwrap();
    assert_eq!((s["identical"].as_bool(), s["max_deviation"]["distance"].as_f64()), (Some(true), Some(0.0)));

    let o = run_in(&dir, &["diff", "a.rrd", "stiffer.rrd", "--summary", "changed.json"]);
    assert_eq!(o.status.code(), Some(4), "{}{}", stdout(&o), stderr(&o));
    assert!(stderr(&o).starts_with("DIFFERENT: cloth motion changed from frame 1 on"), "{}", stderr(&o));
    assert!(stdout(&o).contains("first difference: frame 1, world/cloth node"), "{}", stdout(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("changed.json")).unwrap()).unwrap();
    let (a, c) = (Recording::read(&dir.join("a.rrd")).unwrap(), Recording::read(&dir.join("stiffer.rrd")).unwrap());
    let (expected, at) = largest_deviation(&a, &c);
    assert!(expected > 0.0);
    assert_eq!(s["identical"], false);
    assert_eq!(s["first_difference"]["frame"], 1, "frame 0 is the same initial state");
    assert_eq!(s["max_deviation"]["distance"].as_f64(), Some(expected), "{s}");
    assert_eq!(s["max_deviation"]["frame"].as_i64(), Some(at));
    assert_eq!(s["max_deviation"]["entity"], "world/cloth");
    assert!(stderr(&o).contains(&format!("largest deviation {expected:.3e} m at frame {at}")), "{}", stderr(&o));

    // Within a tolerance larger than the change: the same.
    let tol = format!("{}", expected * 1.01);
    let o = run_in(&dir, &["diff", "a.rrd", "stiffer.rrd", "--tolerance", &tol]);
    assert_eq!(o.status.code(), Some(0), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("same within"), "{}", stdout(&o));

    // A run cut short holds fewer frames: different.
    record(&dir, "short.rrd", &["--duration", "0.25"]);
    let o = run_in(&dir, &["diff", "a.rrd", "short.rrd"]);
    assert_eq!(o.status.code(), Some(4), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("only in A: frames 16..=30 (15)"), "{}", stdout(&o));
}

#[test]
fn diff_rejects_files_that_are_not_recordings_of_one_scene_with_exit_2() {
    let dir = scratch("diff_bad");
    std::fs::write(dir.join("scene.toml"), format!("name = \"swing\"\n{SMALL}")).unwrap();
    std::fs::write(dir.join("other.toml"), format!("name = \"other\"\n{SMALL}")).unwrap();
    record(&dir, "a.rrd", &[]);
    record(&dir, "finer.rrd", &["--set", "cloth.mesh.grid.cells=[5,5]"]);
    let o = run_in(&dir, &["run", "other.toml", "--save", "other.rrd", "-q"]);
    assert!(o.status.success());
    let cases: [(&[&str], &str); 6] = [
        (&["diff", "a.rrd", "scene.toml"], "B scene.toml: not a Rerun recording"),
        (&["diff", "a.rrd", "missing.rrd"], "B missing.rrd: cannot open it"),
        (&["diff", "a.rrd", "finer.rrd"], "`world/cloth` has 25 nodes in a.rrd and 36 in finer.rrd"),
        (&["diff", "a.rrd", "other.rrd"], "recordings of different scenes"),
        (&["diff", "a.rrd", "a.rrd", "--entity", "world/fixers/0"], "--entity: a.rrd has no cloth positions at"),
        (&["diff", "a.rrd", "a.rrd", "--tolerance", "-1"], "--tolerance: must be a distance in metres"),
    ];
    for (args, message) in cases {
        let o = run_in(&dir, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(message), "{args:?}: {}", stderr(&o));
    }
}
