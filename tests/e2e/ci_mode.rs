//! CI mode: `drape run --all DIR --out-dir OUT` writes one recording and one summary per scene, prints a
//! table, and exits non-zero when a scene diverges or is invalid (2 before 3 before 1, the last line naming
//! each class); a reused OUT shows that run only; `drape thumbnail` says clearly when the viewer is missing,
//! and its picture is the 3D view of the run, a diverged run's included.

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

/// Issue 32: `run --all ci --out-dir out` with an invalid and a diverging scene, then again after deleting
/// both. The second run's report used to still say "3 of 5 runs passed (1 failed, 1 diverged)" with cards
/// for the deleted scenes and an old picture beside the new recording; the first exited 3 and said only
/// "some scenes diverged".
#[test]
fn a_reused_out_dir_shows_this_run_only_and_the_exit_code_names_each_class() {
    let dir = scratch("run_all_reused");
    let ci = dir.join("ci");
    std::fs::create_dir(&ci).unwrap();
    for name in ["a", "b", "c"] {
        std::fs::write(ci.join(format!("{name}.toml")), format!("name = \"{name}\"\n{SMALL}")).unwrap();
    }
    std::fs::write(ci.join("bad.toml"), "[cloth]\nstifness = 3\n").unwrap();
    let boom = SMALL
        .replace("duration = 0.5", "duration = 0.5\nsubsteps = 1\nintegrator = \"explicit\"")
        .replace("[[fixers]]", "stiffness = 40000.0\ndamping = 0.0\n[[fixers]]");
    std::fs::write(ci.join("boom.toml"), format!("name = \"boom\"\n{boom}")).unwrap();
    let o = run_in(&dir, &["run", "--all", "ci", "--out-dir", "out", "--no-thumbnails"]);
    assert_eq!(o.status.code(), Some(2), "invalid before diverged: {}", stderr(&o));
    let last = stderr(&o).lines().last().unwrap_or("").to_owned();
    assert!(last.contains("3 of 5 scenes ran ok; 1 invalid (bad.toml), 1 diverged (boom.toml)"), "{last}");
    let md = std::fs::read_to_string(dir.join("out/summary.md")).unwrap();
    assert!(md.contains("3 of 5 runs passed** (1 failed, 1 diverged)"), "{md}");
    // As `drape thumbnail` would have: a picture beside each recording.
    for name in ["a", "boom"] {
        std::fs::write(dir.join(format!("out/{name}.png")), "an old picture").unwrap();
    }

    for gone in ["bad.toml", "boom.toml"] {
        std::fs::remove_file(ci.join(gone)).unwrap();
    }
    let o = run_in(&dir, &["run", "--all", "ci", "--out-dir", "out", "--no-thumbnails"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("note: removed the 13 files the previous run --all left in out"), "{}", stderr(&o));
    let files: Vec<String> =
        listing(&dir.join("out")).into_iter().filter(|f| !f.starts_with('.') && f != "viewer").collect();
    let expected: Vec<String> = ["a", "b", "c"]
        .iter()
        .flat_map(|n| [format!("{n}.rrd"), format!("{n}.summary.json")])
        .chain(["index.html".into(), "summary.md".into()])
        .collect();
    let mut expected = expected;
    expected.sort();
    assert_eq!(files, expected, "this run's files only: no old summaries, no old pictures");
    let md = std::fs::read_to_string(dir.join("out/summary.md")).unwrap();
    assert!(md.contains("**3 of 3 runs passed**") && !md.contains("boom") && !md.contains("bad"), "{md}");

    // A picture older than its recording is never shown beside it.
    let png = dir.join("out/a.png");
    std::fs::write(&png, "a picture of an earlier run").unwrap();
    let file = std::fs::File::options().write(true).open(&png).unwrap();
    file.set_modified(std::time::SystemTime::now() - std::time::Duration::from_secs(3600)).unwrap();
    assert!(run_in(&dir, &["report", "out", "--no-viewer"]).status.success());
    let html = std::fs::read_to_string(dir.join("out/index.html")).unwrap();
    assert!(!html.contains("src=\"a.png\""), "the stale picture is not shown");

    // Files run --all did not write are refused, unless --force.
    std::fs::write(dir.join("out/notes.txt"), "mine").unwrap();
    let o = run_in(&dir, &["run", "--all", "ci", "--out-dir", "out", "--no-thumbnails"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("holds 1 file that run --all did not write (notes.txt)"), "{}", stderr(&o));
    assert!(dir.join("out/a.rrd").is_file(), "a refusal removes nothing");
    let o = run_in(&dir, &["run", "--all", "ci", "--out-dir", "out", "--no-thumbnails", "--force", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join("out/notes.txt").is_file());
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

/// A missing --out-dir is made, as run --all makes its own (it used to fail: "the folder f60 does not exist").
#[test]
#[ignore = "needs the Rerun viewer: .ci/run runs it (cargo test --release -- --include-ignored)"]
fn thumbnail_makes_a_missing_out_dir() {
    super::tools::rerun_viewer("thumbnail_out_dir");
    let dir = scratch("thumbnail_out_dir");
    assert!(run_in(&dir, &["run", "--duration", "0.1", "--save", "x.rrd", "-q"]).status.success());
    let o = run_in(&dir, &["thumbnail", "x.rrd", "--out-dir", "f60"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.join("f60/x.png").is_file());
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
