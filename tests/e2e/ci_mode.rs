//! CI mode: `drape run --all DIR --out-dir OUT` writes one recording and one summary per scene, prints a
//! table, and exits non-zero when a scene diverges or is invalid; `drape thumbnail` says clearly when the
//! viewer is missing.

use super::common::*;
use drape::record::read::Recording;

const SMALL: &str = "[simulation]\nduration = 0.5\n[cloth]\nmesh = { grid = { size = [1.0, 1.0], cells = [4, 4] } }\n\
                     [[fixers]]\ncenter = [-0.5, 0.0, 0.0]\nhalf_extents = [0.01, 0.01, 0.6]\n";

#[test]
fn run_all_writes_a_recording_and_summary_per_scene_and_fails_on_divergence() {
    let dir = scratch("run_all");
    let scenes = dir.join("scenes");
    std::fs::create_dir(&scenes).unwrap();
    std::fs::write(scenes.join("a.toml"), format!("name = \"a\"\n{SMALL}")).unwrap();
    std::fs::write(scenes.join("b.toml"), format!("name = \"b\"\n{SMALL}")).unwrap();
    let o = run_in(&dir, &["run", "--all", "scenes", "--out-dir", "out", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let runs = |d: &str| -> Vec<String> {
        listing(&dir.join(d)).into_iter().filter(|f| f.ends_with(".rrd") || f.ends_with(".summary.json")).collect()
    };
    assert_eq!(runs("out"), ["a.rrd", "a.summary.json", "b.rrd", "b.summary.json"]);
    assert!(dir.join("out/index.html").is_file() && dir.join("out/summary.md").is_file(), "and the report");
    let table = stdout(&o);
    assert!(table.lines().filter(|l| l.contains(" ok")).count() == 2, "{table}");
    for name in ["a", "b"] {
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(format!("out/{name}.summary.json"))).unwrap())
                .unwrap();
        assert_eq!(s["scene"], name);
        assert_eq!(s["frames"], 30);
        assert!(s["diverged"].is_null());
        let rec = Recording::read(&dir.join(format!("out/{name}.rrd"))).unwrap();
        assert_eq!(rec.last_frame(), Some(30));
        let last_total = rec.entity("metrics/energy/total").unwrap().at(30, "Scalars:scalars").unwrap().numbers()[0];
        assert_eq!(s["final_energy"]["total"].as_f64().unwrap(), last_total);
        assert_eq!(s["output"].as_str().unwrap(), format!("out/{name}.rrd"));
    }
    // A diverging scene makes the whole run fail with exit 3, but every scene still gets its files.
    std::fs::write(
        scenes.join("c.toml"),
        format!(
            "name = \"c\"\n{}",
            SMALL
                .replace("duration = 0.5", "duration = 0.5\nsubsteps = 1\nintegrator = \"explicit\"")
                .replace("[[fixers]]", "stiffness = 40000.0\ndamping = 0.0\n[[fixers]]")
        ),
    )
    .unwrap();
    let o = run_in(&dir, &["run", "--all", "scenes", "--out-dir", "out2", "--quiet"]);
    assert_eq!(o.status.code(), Some(3), "{}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).contains("diverged at frame"), "{}", stdout(&o));
    assert_eq!(runs("out2").len(), 6);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out2/c.summary.json")).unwrap()).unwrap();
    assert!(s["diverged"]["frame"].as_u64().unwrap() >= 1);
    Recording::read(&dir.join("out2/c.rrd")).unwrap();
    // An invalid scene: exit 2.
    std::fs::remove_file(scenes.join("c.toml")).unwrap();
    std::fs::write(scenes.join("d.toml"), "[cloth]\n").unwrap();
    let o = run_in(&dir, &["run", "--all", "scenes", "--out-dir", "out3", "--quiet"]);
    assert_eq!(o.status.code(), Some(2), "{}{}", stdout(&o), stderr(&o));
    assert!(stderr(&o).contains("d.toml"), "{}", stderr(&o));
}

#[test]
fn thumbnail_says_clearly_when_the_viewer_is_not_installed() {
    let dir = scratch("thumbnail_missing");
    assert!(run_in(&dir, &["run", "--duration", "0.1", "--save", "x.rrd", "-q"]).status.success());
    let o = drape().args(["thumbnail", "x.rrd"]).current_dir(&dir).env("PATH", "/nonexistent").output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("the Rerun viewer is not installed"), "{}", stderr(&o));
    assert!(!dir.join("x.png").exists());
}

#[test]
fn verify_rejects_a_truncated_recording() {
    let dir = scratch("verify_truncated");
    assert!(run_in(&dir, &["run", "--duration", "0.5", "--save", "x.rrd", "-q"]).status.success());
    assert!(run_in(&dir, &["verify", "x.rrd"]).status.success());
    let bytes = std::fs::read(dir.join("x.rrd")).unwrap();
    std::fs::write(dir.join("cut.rrd"), &bytes[..bytes.len() / 2]).unwrap();
    let o = run_in(&dir, &["verify", "cut.rrd"]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stderr(&o).contains("INVALID"), "{}", stderr(&o));
}
