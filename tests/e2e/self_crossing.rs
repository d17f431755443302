//! A cloth that passes through itself is a result the user cannot miss: with self-collision enabled, `run`,
//! `compare` and `run --all` exit 5 with every frame recorded, the summary's `self_crossings` gives the first
//! frame, its pairs and the most seen, and the report's card says so as a failure; with `enabled = false` the
//! run only warns and exits 0.
//!
//! The crossing is the documented exception of the motion bound: a fixer drives its plate down through a
//! sheet that a second fixer holds still, so neither can give way.

use super::common::*;
use drape::record::read::Recording;
use drape::scene::Scene;
use drape::sim::Simulation;
use serde_json::Value;
use std::path::Path;

/// A 0.4 m sheet held flat at y = 1 m, and a 0.2 m plate standing on edge above it that its fixer drives down
/// to y = 0.8 m by 0.3 s, through the sheet; 30 frames, no gravity.
const PUNCH: &str = r#"name = "punch"
[simulation]
integrator = "implicit"
frame_rate = 60
substeps = 4
duration = 0.5
gravity = [0.0, 0.0, 0.0]

[[cloth]]
name = "sheet"
mesh = { grid = { size = [0.4, 0.4], cells = [4, 4] } }
position = [0.0, 1.0, 0.0]

[[cloth]]
name = "plate"
mesh = { grid = { size = [0.2, 0.2], cells = [2, 2] } }
position = [0.0, 1.2, 0.0]
rotation = [90.0, 0.0, 0.0]

[[fixers]]
center = [0.0, 1.0, 0.0]
half_extents = [0.25, 0.01, 0.25]

[[fixers]]
center = [0.0, 1.2, 0.0]
half_extents = [0.15, 0.15, 0.15]
keyframes = [ { time = 0.3, center = [0.0, 0.8, 0.0] } ]

[self_collision]
thickness = 0.01
"#;

/// The first frame at which the plain exact count (no collision code) finds crossing pairs, and their number.
fn first_crossing() -> (u64, usize) {
    let scene = Scene::parse(PUNCH, "punch.toml", &root(), "punch", &[]).unwrap();
    let mut sim = Simulation::build(scene).unwrap();
    while sim.frame < sim.last_frame() {
        sim.advance_frame().unwrap();
        let c = drape::measure::crossing::count(&sim.state.x, &sim.cloth.triangles);
        if c.pairs > 0 {
            return (sim.frame, c.pairs);
        }
    }
    panic!("the plate never crossed the sheet: the scene tests nothing");
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The summary's `self_crossings` agrees with the exact count, and the run was not cut short.
fn check_summary(s: &Value, enabled: bool) {
    let (frame, pairs) = first_crossing();
    let c = &s["self_crossings"];
    assert_eq!(c["first_frame"], frame, "{s}");
    assert_eq!(c["pairs"], pairs, "{s}");
    assert_eq!(c["enabled"], enabled, "{s}");
    assert_eq!(s["frames"], 30, "every frame is recorded: {s}");
    if enabled {
        assert!(c["max_pairs"].as_u64().unwrap() >= pairs as u64, "{s}");
        assert!(c["max_frame"].as_u64().unwrap() >= frame, "{s}");
        assert_eq!(s["status"], format!("passed through itself at frame {frame}"));
    } else {
        assert_eq!(c["max_pairs"], Value::Null, "the check stops at the first crossing: {s}");
        assert_eq!(s["status"], "ok");
    }
}

#[test]
fn run_exits_5_when_the_cloth_passes_through_itself_and_only_warns_with_self_collision_off() {
    let dir = scratch("self_crossing_run");
    std::fs::write(dir.join("punch.toml"), PUNCH).unwrap();
    let o = run_in(&dir, &["run", "punch.toml", "--save", "p.rrd", "--summary", "p.json", "-q"]);
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    let err = stderr(&o);
    let (frame, _) = first_crossing();
    let line = format!("passed through itself at frame {frame} (t = ");
    assert!(err.lines().any(|l| l.starts_with(&line) && l.contains("with implicit: ")), "{err}");
    check_summary(&read_json(&dir.join("p.json")), true);
    // The recording is whole: every frame, and the warning among the events of the first crossing.
    let rec = Recording::read(&dir.join("p.rrd")).expect("the recording is valid");
    assert_eq!(rec.last_frame(), Some(30));
    let events = rec.entity("events").unwrap().at(frame as i64, "TextLog:text").unwrap().texts().join("|");
    assert!(events.contains("self-collision failed to keep them apart"), "{events}");

    let o = run_in(
        &dir,
        &["run", "punch.toml", "--set", "self_collision.enabled=false", "--save", "q.rrd", "--summary", "q.json", "-q"],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning: ") && stderr(&o).contains("self_collision.enabled = false"),
        "{}",
        stderr(&o)
    );
    check_summary(&read_json(&dir.join("q.json")), false);
}

#[test]
fn compare_exits_5_when_a_run_passes_through_itself() {
    let dir = scratch("self_crossing_compare");
    std::fs::write(dir.join("punch.toml"), PUNCH).unwrap();
    let args = ["compare", "punch.toml", "--integrators", "implicit,xpbd", "--save", "c.rrd", "--summary", "c.json"];
    let o = run_in(&dir, &[&args[..], &["-q"]].concat());
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    let err = stderr(&o);
    for kind in ["implicit", "xpbd"] {
        assert!(
            err.lines().any(|l| l.starts_with("passed through itself") && l.contains(&format!("with {kind}:"))),
            "{err}"
        );
    }
    let s = read_json(&dir.join("c.json"));
    let runs = s["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    assert!(runs.iter().all(|r| r["self_crossings"]["enabled"] == true), "{s}");
}

#[test]
fn run_all_exits_5_names_the_scene_and_the_report_shows_the_crossing_as_a_failure() {
    let dir = scratch("self_crossing_all");
    let scenes = dir.join("scenes");
    std::fs::create_dir_all(&scenes).unwrap();
    std::fs::write(scenes.join("punch.toml"), PUNCH).unwrap();
    // The same scene with the plate held still above the sheet: nothing crosses.
    let calm = PUNCH
        .replace("name = \"punch\"", "name = \"calm\"")
        .replace("keyframes = [ { time = 0.3, center = [0.0, 0.8, 0.0] } ]", "");
    std::fs::write(scenes.join("calm.toml"), calm).unwrap();
    let o = drape()
        .args(["run", "--all", "scenes", "--out-dir", "out", "--no-thumbnails", "-q"])
        .env("DRAPE_NO_VIEWER", "1")
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    let err = stderr(&o);
    let last = err.lines().last().unwrap_or_default();
    assert_eq!(
        last,
        "run --all: 1 of 2 scenes ran ok; 1 crossed itself (punch.toml) (exit 5: invalid before diverged before \
         crossed before failed)"
    );
    check_summary(&read_json(&dir.join("out/punch.summary.json")), true);
    assert_eq!(read_json(&dir.join("out/calm.summary.json"))["self_crossings"], Value::Null);
    let (frame, _) = first_crossing();
    let page = std::fs::read_to_string(dir.join("out/index.html")).unwrap();
    let card = &page[page.find("<h2>punch ").expect("punch's card")..];
    let card = &card[..card.find("</article>").unwrap_or(card.len())];
    assert!(card.contains("<span class=\"badge\">failed</span>"), "{card}");
    assert!(card.contains(&format!("passed through itself at frame {frame} (")), "{card}");
    let md = std::fs::read_to_string(dir.join("out/summary.md")).unwrap();
    assert!(md.contains("**1 of 2 runs passed**"), "{md}");
    assert!(md.lines().any(|l| l.starts_with("| ❌ | punch |")), "{md}");
}
