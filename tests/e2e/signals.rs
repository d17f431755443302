//! Ctrl-C and SIGTERM: the real binary, sent a signal mid-run, stops at the end of the current frame, closes
//! the recording and moves it into place, says where it stopped and exits 130. The file reads back whole:
//! every frame from 0 to the reported one, and the last one is the state the simulation had reached.

use super::common::*;
use drape::record::read::Recording;
use drape::scene::Scene;
use drape::sim::Simulation;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// Waits until the run is writing its recording (so the signal handler is installed and frames are being
/// simulated), then about a second more.
fn wait_until_recording(dir: &Path, child: &mut std::process::Child) {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("drape exited ({status}) before it could be interrupted");
        }
        let partial = listing(dir).into_iter().any(|f| f.ends_with(".partial"));
        if partial && start.elapsed() > Duration::from_secs(1) {
            return;
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("no recording was started after 120 s: {:?}", listing(dir));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Runs the long scene, sends `signal` (a `kill` name such as `INT`), and checks everything the issue asks of
/// an interrupted run.
fn interrupt_with(signal: &str) {
    let dir = scratch(&format!("signal_{signal}"));
    let mut args = vec!["run", "--save", "long.rrd", "--summary", "long.json"];
    args.extend(LONG_RUN);
    let mut child = drape()
        .args(&args)
        .current_dir(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the drape binary starts");
    wait_until_recording(&dir, &mut child);
    let sent = std::process::Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]).status();
    assert!(sent.unwrap().success(), "kill -{signal} was delivered");
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(130), "SIG{signal}: exit status 130, stderr:\n{err}");

    let line = err.lines().find(|l| l.starts_with("interrupted at frame ")).unwrap_or_else(|| panic!("{err}"));
    let frame: u64 = line["interrupted at frame ".len()..].split_whitespace().next().unwrap().parse().unwrap();
    assert!(line.contains(&format!("the recording holds frames 0 to {frame}")), "{line}");
    assert!(frame > 0 && frame < 36_000, "stopped mid-run: {line}");

    // The recording was closed and renamed; nothing temporary is left behind.
    assert_eq!(listing(&dir), vec!["long.json".to_owned(), "long.rrd".to_owned()], "SIG{signal}: files left");
    let rec = Recording::read(&dir.join("long.rrd")).expect("an interrupted run's recording is valid");
    assert_eq!(rec.last_frame(), Some(frame as i64), "the last frame is the one reported");
    let cloth = rec.entity("world/cloth").unwrap();
    let positions = "Mesh3D:vertex_positions";
    assert_eq!(cloth.frames_with(positions), (0..=frame as i64).collect::<Vec<_>>(), "every frame 0..=F");
    let events = rec.entity("events").unwrap();
    let last_events = events.at(frame as i64, "TextLog:text").map(|v| v.texts().join("|")).unwrap_or_default();
    assert!(last_events.contains(&format!("run interrupted at frame {frame}")), "{last_events}");

    // The last recorded frame is the simulation's state at that frame (the frame was finished, not torn).
    let overrides: Vec<String> = vec![
        "simulation.duration=600.0".into(),
        "cloth.mesh.grid.cells=[60,60]".into(),
        "cloth.node_mass=0.03".into(),
        "cloth.stiffness=400.0".into(),
    ];
    let mut sim = Simulation::build(Scene::default_scene(&overrides).unwrap()).unwrap();
    for _ in 0..frame {
        sim.advance_frame().unwrap();
    }
    let recorded = cloth.at(frame as i64, positions).unwrap().numbers();
    let expected: Vec<f64> = sim.state.x.iter().flat_map(|p| p.as_vec3().to_array()).map(f64::from).collect();
    assert!(recorded == expected.as_slice(), "frame {frame}: the recorded positions are the simulation's");

    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("long.json")).unwrap()).unwrap();
    assert_eq!((s["interrupted"].as_bool(), s["frames"].as_u64()), (Some(true), Some(frame)), "summary: {s}");
}

#[test]
fn sigint_stops_at_the_end_of_a_frame_with_a_whole_recording() {
    interrupt_with("INT");
}

#[test]
fn sigterm_stops_at_the_end_of_a_frame_with_a_whole_recording() {
    interrupt_with("TERM");
}
