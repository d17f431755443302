//! Every command as sturdy as `run` (issue 16): compare's exit codes, table and summary; verify on diverged
//! runs; no half-written file left on any path, and stale ones of dead processes removed; Ctrl-C and SIGTERM
//! during `compare` and `run --all`, and a signal delivered twice in a moment (as `timeout` does).

use super::common::*;
use drape::record::read::Recording;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// The hanging scene at 100 times its stiffness and one step per frame: explicit and symplectic Euler
/// diverge within a few frames, implicit Euler does not.
const STIFF: [&str; 6] = ["--set", "simulation.substeps=1", "--set", "cloth.stiffness=40000", "--duration", "1"];

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn partials(dir: &Path) -> Vec<String> {
    listing(dir).into_iter().filter(|f| f.contains(".partial")).collect()
}

/// Used to exit 0 with `NaN` in the table and no word on stderr.
#[test]
fn compare_exits_3_naming_each_diverged_integrator_its_frame_and_reason() {
    let dir = scratch("compare_diverged");
    let mut args = vec!["compare", "--integrators", "explicit,symplectic,implicit", "--save", "c.rrd"];
    args.extend(["--summary", "c.json"]);
    args.extend(STIFF);
    let o = run_in(&dir, &args);
    let (err, out) = (stderr(&o), stdout(&o));
    assert_eq!(o.status.code(), Some(3), "stderr:\n{err}");
    assert!(err.contains("warning: ") && err.contains("explicit: ") && err.contains("stability"), "{err}");
    let s = json(&dir.join("c.json"));
    let diverged: Vec<&str> = s["diverged"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(diverged.contains(&"explicit") && !diverged.contains(&"implicit"), "{s}");
    assert_eq!(s["interrupted"], false);
    let rec = Recording::read(&dir.join("c.rrd")).expect("the recording is complete");
    for run in s["runs"].as_array().unwrap() {
        let name = run["integrator"].as_str().unwrap();
        let row = out.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("{name} in the table:\n{out}"));
        assert!(!row.contains("NaN"), "no NaN in the table: {row}");
        let last = rec.entity(&format!("{name}/world/cloth")).unwrap().frames_with("Mesh3D:vertex_positions");
        match run["diverged"].as_object() {
            Some(d) => {
                let frame = d["frame"].as_u64().unwrap();
                let line = format!("diverged at frame {frame} (t = ");
                let said = err.lines().find(|l| l.starts_with(&line) && l.contains(&format!("with {name}: ")));
                assert!(said.is_some_and(|l| l.len() > line.len() + 20), "{name}: frame and reason on stderr:\n{err}");
                assert!(row.contains(&format!("diverged at frame {frame}")), "{row}");
                assert_eq!(run["status"], format!("diverged at frame {frame}"));
                assert_eq!(*last.last().unwrap() as u64, frame - 1, "{name} recorded up to the frame before");
            }
            None => {
                assert!(row.contains(" ok "), "{row}");
                assert_eq!(*last.last().unwrap(), 60, "{name} reaches the end");
            }
        }
    }
    assert!(partials(&dir).is_empty());

    // `drape verify` says the recording is valid, and that runs in it diverged.
    let v = run_in(&dir, &["verify", "c.rrd"]);
    assert!(v.status.success(), "{}", stderr(&v));
    assert!(stdout(&v).contains("explicit diverged at frame"), "{}", stdout(&v));
}

/// `-q` used to print the table anyway.
#[test]
fn compare_quiet_prints_nothing_and_a_clean_compare_exits_0() {
    let dir = scratch("compare_quiet");
    let o =
        run_in(&dir, &["compare", "--integrators", "symplectic,xpbd", "--duration", "0.2", "--save", "c.rrd", "-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!((stdout(&o), stderr(&o)), (String::new(), String::new()));
    assert_eq!(listing(&dir), vec!["c.rrd".to_owned()]);
}

/// `verify` of a diverged run used to say only `ok`.
#[test]
fn verify_says_a_run_diverged() {
    let dir = scratch("verify_diverged");
    let mut args = vec!["run", "--integrator", "explicit", "--save", "d.rrd"];
    args.extend(STIFF);
    assert_eq!(run_in(&dir, &args).status.code(), Some(3));
    let v = run_in(&dir, &["verify", "d.rrd"]);
    assert!(v.status.success(), "{}", stderr(&v));
    let out = stdout(&v);
    assert!(out.contains("d.rrd: ok") && out.contains("; the run diverged at frame "), "{out}");
}

/// `bench --record` on a scene that diverges used to leave its `.partial` file.
#[test]
fn bench_record_on_a_diverging_scene_leaves_no_partial_file() {
    let dir = scratch("bench_diverged");
    let mut args = vec!["bench", "--integrator", "explicit", "--record", "--save", "b.rrd", "--frames", "200"];
    args.extend(&STIFF[..4]);
    let o = run_in(&dir, &args);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("diverged at frame"), "{}", stderr(&o));
    assert_eq!(listing(&dir), Vec::<String>::new(), "nothing left");
}

/// A failure after the output was opened (here: the summary's folder is missing) leaves nothing behind.
#[test]
fn a_failure_after_the_output_is_opened_leaves_no_partial_file() {
    let dir = scratch("cleanup_paths");
    for args in [
        &["run", "--save", "r.rrd", "--summary", "missing/r.json"][..],
        &["compare", "--save", "c.rrd", "--summary", "missing/c.json"][..],
        &["compare", "--save", "c.rrd", "--springs", "some"][..],
    ] {
        let o = run_in(&dir, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert_eq!(listing(&dir), Vec::<String>::new(), "{args:?}: nothing left");
    }
}

/// The id of a process that has exited (so no process runs with it, barring reuse).
fn dead_pid() -> u32 {
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    pid
}

/// A run killed with SIGKILL cannot clean up; the next run writing the same output removes what it left,
/// and leaves alone the partial files of processes that still run.
#[test]
fn stale_partial_files_of_dead_processes_are_removed_by_the_next_run() {
    let dir = scratch("stale_partials");
    let mut child = drape()
        .args(["run", "--save", "k.rrd", "--duration", "600", "--set", "cloth.mesh.grid.cells=[60,60]"])
        .args(["--set", "cloth.node_mass=0.03", "--set", "cloth.stiffness=400.0"])
        .current_dir(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for_partial(&dir, &mut child);
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let left = partials(&dir);
    assert_eq!(left.len(), 1, "SIGKILL leaves the partial file: {:?}", listing(&dir));
    // One of a running process (this test) stays; one of another output stays.
    let mine = format!(".k.rrd.{}.abcdef.partial", std::process::id());
    let other = format!(".other.rrd.{}.abcdef.partial", dead_pid());
    std::fs::write(dir.join(&mine), b"").unwrap();
    std::fs::write(dir.join(&other), b"").unwrap();
    let o = run_in(&dir, &["run", "--save", "k.rrd", "--duration", "0.1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains(&format!("note: removed ./{}", left[0])), "{}", stderr(&o));
    let mut expected = vec![mine, other, "k.rrd".to_owned()];
    expected.sort();
    assert_eq!(listing(&dir), expected);
    Recording::read(&dir.join("k.rrd")).expect("the new recording is whole");
}

fn wait_for_partial(dir: &Path, child: &mut Child) {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("drape exited ({status}) before it could be interrupted");
        }
        let writing = walk(dir).iter().any(|f| f.contains(".partial"));
        if writing && start.elapsed() > Duration::from_millis(1500) {
            return;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "nothing written after 120 s: {:?}", walk(dir));
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Every file under `dir`, relative.
fn walk(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for f in listing(dir) {
        let p = dir.join(&f);
        if p.is_dir() {
            out.extend(walk(&p).into_iter().map(|g| format!("{f}/{g}")));
        } else {
            out.push(f);
        }
    }
    out
}

/// Spawns drape with `args` in `dir`, waits until it writes, sends `signals` (`kill` names) `gap` apart,
/// and returns its exit code and stderr.
fn interrupt(dir: &Path, args: &[&str], signals: &[&str], gap: Duration) -> (Option<i32>, String) {
    let mut child = drape().args(args).current_dir(dir).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    wait_for_partial(dir, &mut child);
    for (i, s) in signals.iter().enumerate() {
        if i > 0 {
            std::thread::sleep(gap);
        }
        let sent = std::process::Command::new("kill").args([&format!("-{s}"), &child.id().to_string()]).status();
        assert!(sent.unwrap().success());
    }
    let out = child.wait_with_output().unwrap();
    (out.status.code(), stderr(&out))
}

fn compare_interrupted_by(signal: &str) {
    let dir = scratch(&format!("compare_{signal}"));
    let mut args = vec!["compare", "--integrators", "symplectic,verlet", "--save", "c.rrd", "--summary", "c.json"];
    args.extend(LONG_RUN);
    let (code, err) = interrupt(&dir, &args, &[signal], Duration::ZERO);
    assert_eq!(code, Some(130), "SIG{signal}: stderr:\n{err}");
    assert!(err.contains("interrupted: symplectic interrupted at frame "), "{err}");
    assert_eq!(listing(&dir), vec!["c.json".to_owned(), "c.rrd".to_owned()]);
    let s = json(&dir.join("c.json"));
    assert_eq!(s["interrupted"], true, "{s}");
    let rec = Recording::read(&dir.join("c.rrd")).expect("an interrupted comparison's recording is valid");
    for run in s["runs"].as_array().unwrap() {
        let name = run["integrator"].as_str().unwrap();
        let frame = run["frames"].as_i64().unwrap();
        assert_eq!(run["interrupted"], true);
        assert_eq!(run["status"], format!("interrupted at frame {frame}"));
        let cloth = rec.entity(&format!("{name}/world/cloth")).unwrap();
        assert_eq!(cloth.frames_with("Mesh3D:vertex_positions"), (0..=frame).collect::<Vec<_>>(), "{name}");
    }
}

#[test]
fn compare_interrupted_by_sigint_exits_130_with_a_whole_recording() {
    compare_interrupted_by("INT");
}

#[test]
fn compare_interrupted_by_sigterm_exits_130_with_a_whole_recording() {
    compare_interrupted_by("TERM");
}

fn run_all_interrupted_by(signal: &str) {
    let dir = scratch(&format!("run_all_{signal}"));
    std::fs::create_dir(dir.join("scenes")).unwrap();
    let scene = std::fs::read_to_string(root().join("scenes/hanging.toml")).unwrap();
    for name in ["a", "b"] {
        let text = scene.replace("name = \"hanging\"", &format!("name = \"{name}\""));
        std::fs::write(dir.join(format!("scenes/{name}.toml")), text).unwrap();
    }
    let mut args = vec!["run", "--all", "scenes", "--out-dir", "out", "-q"];
    args.extend(LONG_RUN);
    let (code, err) = interrupt(&dir, &args, &[signal], Duration::ZERO);
    assert_eq!(code, Some(130), "SIG{signal}: stderr:\n{err}");
    assert!(err.contains("interrupted during a.toml at frame "), "{err}");
    assert!(err.contains("the scenes after it were not run"), "{err}");
    // The recording and summary of the scene that was running, and the report of what ran.
    let written: Vec<String> =
        listing(&dir.join("out")).into_iter().filter(|f| f.ends_with(".rrd") || f.ends_with(".json")).collect();
    assert_eq!(written, vec!["a.rrd".to_owned(), "a.summary.json".to_owned()]);
    assert!(dir.join("out/index.html").is_file(), "the report is written too");
    let s = json(&dir.join("out/a.summary.json"));
    assert_eq!(
        (s["interrupted"].as_bool(), s["status"].as_str().map(|t| t.starts_with("interrupted"))),
        (Some(true), Some(true))
    );
    let rec = Recording::read(&dir.join("out/a.rrd")).expect("valid");
    assert_eq!(rec.last_frame(), s["frames"].as_i64());
}

#[test]
fn run_all_interrupted_by_sigint_exits_130_with_whole_files() {
    run_all_interrupted_by("INT");
}

#[test]
fn run_all_interrupted_by_sigterm_exits_130_with_whole_files() {
    run_all_interrupted_by("TERM");
}

/// `timeout` signals the process and then its group, so a run got SIGTERM twice in a moment and exited at
/// once without its recording (`interrupted twice`). Twice within the window is one request; a second
/// signal well after the first still stops at once, removing the half-written file.
#[test]
fn a_signal_twice_in_a_moment_still_keeps_the_recording_and_a_later_second_one_stops_at_once() {
    let dir = scratch("signal_twice");
    let mut args = vec!["run", "--save", "t.rrd"];
    args.extend(LONG_RUN);
    let (code, err) = interrupt(&dir, &args, &["TERM", "TERM"], Duration::from_millis(50));
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("interrupted at frame ") && !err.contains("twice"), "{err}");
    assert_eq!(listing(&dir), vec!["t.rrd".to_owned()]);
    Recording::read(&dir.join("t.rrd")).expect("valid");

    // A user who presses Ctrl-C again after the window means it. 1.5 s is past the window and well before
    // a 60 x 60 cloth's ten minutes are recorded... but not before the current frame ends, which is what
    // the first signal waits for: so the second one must find the process still closing, or gone.
    let dir = scratch("signal_twice_late");
    let mut child = drape().args(&args).current_dir(&dir).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    wait_for_partial(&dir, &mut child);
    let pid = child.id().to_string();
    // SIGSTOP holds the process between the two signals, so the first cannot finish the run before the
    // second arrives; SIGCONT lets both be handled.
    let kill = |s: &str| assert!(std::process::Command::new("kill").args([s, &pid]).status().unwrap().success());
    kill("-INT");
    std::thread::sleep(Duration::from_millis(100));
    kill("-STOP");
    std::thread::sleep(Duration::from_millis(1200));
    kill("-INT");
    kill("-CONT");
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(130));
    let err = stderr(&out);
    if err.contains("interrupted twice") {
        assert_eq!(listing(&dir), Vec::<String>::new(), "stopped at once, nothing half-written left: {err}");
    } else {
        // The first signal's frame had already ended and the file was closed before the second one came.
        assert_eq!(listing(&dir), vec!["t.rrd".to_owned()], "{err}");
    }
}

/// A subnormal stiffness with xpbd made 1/(k h^2) infinite and every position NaN at frame 1; it now acts
/// as k = 0. Plane normals whose length overflows or underflows are normalised, not turned to NaN.
#[test]
fn odd_but_legal_values_give_finite_runs() {
    let dir = scratch("odd_values");
    let tablecloth = root().join("scenes/tablecloth.toml").display().to_string();
    for (scene, set) in [
        (None, "cloth.stiffness=1e-310"),
        (Some(tablecloth.as_str()), "colliders.0.normal=[1e200,1e200,0]"),
        (Some(tablecloth.as_str()), "colliders.0.normal=[1e-320,0,0]"),
    ] {
        let mut args: Vec<&str> = scene.into_iter().collect();
        args.splice(0..0, ["run"]);
        args.extend(["--integrator", "xpbd", "--duration", "0.3", "--set", set, "--save", "o.rrd", "-q"]);
        let o = run_in(&dir, &args);
        assert_eq!(o.status.code(), Some(0), "{set}: {}", stderr(&o));
        let rec = Recording::read(&dir.join("o.rrd")).unwrap();
        let cloth = rec.entity("world/cloth").unwrap();
        let last = cloth.last_frame().unwrap();
        assert_eq!(last, 18, "{set}: every frame");
        let x = cloth.at(last, "Mesh3D:vertex_positions").unwrap().numbers();
        assert!(x.iter().all(|v| v.is_finite()), "{set}: finite positions");
    }
}

/// `check` on a 3000 x 3000 grid used to build the whole cloth (9 million nodes, tens of seconds and
/// gigabytes) although it runs nothing; it now counts what it would build, the same counts a build gives.
/// (A 2000 x 2000 grid here: 3000 x 3000 needs about 21 GiB, which `check` refuses on a machine with less
/// memory free, as it should; that made the test depend on what else the machine was running.)
#[test]
fn check_on_a_huge_grid_estimates_without_building() {
    let dir = scratch("check_huge");
    let o = run_in(&dir, &["check", "--set", "cloth.mesh.grid.cells=[2000,2000]"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    // 2001^2 nodes; every triangle edge a structural spring (3 * 2000^2 + 2 * 2000); cotton bends through
    // the curvature energy, with no bending springs.
    assert!(out.contains("nodes        4004001 ("), "{out}");
    assert!(out.contains("triangles    8000000"), "{out}");
    assert!(out.contains("springs      12004000 (12004000 structural)"), "{out}");
    assert!(out.contains("estimated    4004001 nodes, more than 1000000: counted without building"), "{out}");
    assert!(out.contains("recording    about 32.9 GiB"), "{out}");
}

/// Lengths inside well-framed messages that Rerun's decoder or Arrow under it allocated before reading (each
/// of these aborted the process, exit 134, "memory allocation of ... bytes failed"): every command that reads
/// recordings says which message claims what (exit 1). The inputs are the fuzz corpus's.
#[test]
fn lengths_inside_messages_are_damage_not_an_abort() {
    let dir = scratch("claimed_lengths");
    let o = run_in(&dir, &["run", "--duration", "0.2", "--save", "ok.rrd", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let cases = [
        (
            "arrow_ipc_body_claims_1099511627648_bytes",
            "the Arrow message at byte 568: its IPC message 1 (at byte 1536 of the Arrow data) says its body is \
             1099511627648 bytes, but only 392 bytes follow its metadata",
        ),
        (
            "lz4_uncompressed_size_claims_1099511627776_bytes",
            "the Arrow message at byte 568 says it is 1099511627776 bytes once LZ4-decompressed, but its 1290 \
             compressed bytes make at most 328950 (255 per byte)",
        ),
        (
            "stream_footer_claims_4294967295_footers",
            "the stream footer at byte 28 says it points to 4294967295 footers, but it has room for one",
        ),
        (
            "second_stream_after_a_footer_length_5e18",
            "the message at byte 72 says it is 5000000000000000000 bytes long, but only 16 bytes follow its header",
        ),
    ];
    for (file, why) in cases {
        std::fs::copy(root().join("tests/fuzz_corpus/recording").join(file), dir.join(file)).unwrap();
        for args in [&["verify", file][..], &["diff", "ok.rrd", file], &["thumbnail", file]] {
            let o = run_in(&dir, args);
            let said = format!("{}{}", stdout(&o), stderr(&o));
            assert_eq!(o.status.code(), Some(1), "{args:?}: {said}");
            assert!(said.contains(file) && said.contains(&format!("damaged recording: {why}")), "{args:?}: {said}");
        }
    }
    assert!(!dir.join("arrow_ipc_body_claims_1099511627648_bytes.png").exists());
}

/// A message header whose length is corrupt (5e18 bytes): Rerun's decoder would try to allocate it and abort
/// the process; every command that reads recordings says the file is damaged instead (exit 1), whichever
/// message it is.
#[test]
fn a_corrupt_message_length_is_damage_not_an_abort() {
    let dir = scratch("corrupt_length");
    let o = run_in(&dir, &["run", "--duration", "0.2", "--save", "ok.rrd", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let good = std::fs::read(dir.join("ok.rrd")).unwrap();
    for nth in [0usize, 4] {
        // Walk the framing: a 12-byte stream header, then (kind u64, length u64) headers and their bytes.
        let mut at = 12;
        for _ in 0..nth {
            let len = u64::from_le_bytes(good[at + 8..at + 16].try_into().unwrap()) as usize;
            at += 16 + len;
        }
        let mut bad = good.clone();
        bad[at + 8..at + 16].copy_from_slice(&5_000_000_000_000_000_000u64.to_le_bytes());
        std::fs::write(dir.join("bad.rrd"), &bad).unwrap();
        for args in [&["verify", "bad.rrd"][..], &["diff", "ok.rrd", "bad.rrd"][..]] {
            let o = run_in(&dir, args);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
            let said = format!("{}{}", stdout(&o), stderr(&o));
            assert!(
                said.contains(&format!("the message at byte {at} says it is 5000000000000000000 bytes long")),
                "{said}"
            );
        }
    }
}
