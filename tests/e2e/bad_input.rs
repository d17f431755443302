//! The catalogue in `tests/bad_scenes/`: each file says, in its first lines, the message fragment it must
//! produce (`# expect: ...`) and any extra arguments (`# args: ...`). Each is run through the real binary:
//! exit status 2, one clear message naming the file, and no output file created.

use super::common::*;

struct Case {
    path: std::path::PathBuf,
    expect: String,
    args: Vec<String>,
}

fn catalogue() -> Vec<Case> {
    let dir = root().join("tests/bad_scenes");
    let mut cases: Vec<Case> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|path| {
            let text = std::fs::read_to_string(&path).unwrap();
            let header = |tag: &str| text.lines().find_map(|l| l.strip_prefix(tag)).map(str::to_owned);
            let expect = header("# expect: ").unwrap_or_else(|| panic!("{} has no `# expect:` line", path.display()));
            let args =
                header("# args: ").map(|a| a.split_whitespace().map(str::to_owned).collect()).unwrap_or_default();
            Case { path, expect, args }
        })
        .collect();
    cases.sort_by(|a, b| a.path.cmp(&b.path));
    cases
}

#[test]
fn every_bad_scene_exits_2_with_its_message_and_writes_nothing() {
    let cases = catalogue();
    assert!(cases.len() >= 25, "the catalogue has {} cases", cases.len());
    let dir = scratch("bad_scenes");
    // An existing recording must not be touched either.
    std::fs::write(dir.join("keep.rrd"), b"old").unwrap();
    for case in &cases {
        let path = case.path.to_str().unwrap();
        let mut args = vec!["run", path, "--save", "out.rrd", "--summary", "out.json"];
        args.extend(case.args.iter().map(String::as_str));
        let o = run_in(&dir, &args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{path}: exit status, stderr:\n{err}");
        assert!(err.contains(&case.expect), "{path}: expected `{}` in:\n{err}", case.expect);
        assert!(err.contains(path), "{path}: the message names the file:\n{err}");
        assert_eq!(err.trim().lines().count(), 1, "{path}: one message:\n{err}");
        assert_eq!(listing(&dir), vec!["keep.rrd".to_owned()], "{path}: nothing written");
        // The same file overwriting an existing recording leaves it alone.
        let mut args = vec!["run", path, "--save", "keep.rrd"];
        args.extend(case.args.iter().map(String::as_str));
        assert_eq!(run_in(&dir, &args).status.code(), Some(2));
        assert_eq!(std::fs::read(dir.join("keep.rrd")).unwrap(), b"old", "{path}: existing output untouched");
        // `drape check` gives the same verdict.
        let mut args = vec!["check", path];
        args.extend(case.args.iter().map(String::as_str));
        assert_eq!(run_in(&dir, &args).status.code(), Some(2), "{path}: check");
    }
}

#[test]
fn errors_name_the_line_where_toml_gives_it() {
    let dir = scratch("bad_lines");
    let o = run_in(&dir, &["check", root().join("tests/bad_scenes/negative_damping.toml").to_str().unwrap()]);
    assert!(stderr(&o).contains("negative_damping.toml:4: cloth.damping"), "{}", stderr(&o));
    let o = run_in(&dir, &["check", root().join("tests/bad_scenes/unknown_key.toml").to_str().unwrap()]);
    assert!(stderr(&o).contains("unknown_key.toml:4: cloth.stifness"), "{}", stderr(&o));
}

#[test]
fn bad_integrator_on_the_command_line_lists_the_valid_ones() {
    let dir = scratch("bad_integrator_flag");
    let o = run_in(&dir, &["run", "--integrator", "euler"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("valid integrators are \"explicit\""), "{}", stderr(&o));
    let o = run_in(&dir, &["run", "--duration", "-1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--duration: must be a positive number of seconds, got -1"), "{}", stderr(&o));
    assert!(listing(&dir).is_empty());
}

#[test]
fn unwritable_outputs_fail_before_simulating() {
    let dir = scratch("unwritable");
    std::fs::create_dir(dir.join("folder")).unwrap();
    for (save, fragment) in [("missing/x.rrd", "does not exist"), ("folder", "is a folder")] {
        let o = run_in(&dir, &["run", "--save", save]);
        assert_eq!(o.status.code(), Some(2), "{save}: {}", stderr(&o));
        assert!(stderr(&o).contains(fragment), "{save}: {}", stderr(&o));
        assert!(!stderr(&o).contains("frames"), "no simulation ran: {}", stderr(&o));
    }
    assert_eq!(listing(&dir), vec!["folder".to_owned()]);
    // No permission: a read-only folder (root ignores permissions, so only check when they apply).
    let ro = dir.join("ro");
    std::fs::create_dir(&ro).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    if std::fs::File::create(ro.join("probe")).is_err() {
        let o = run_in(&dir, &["run", "--save", "ro/x.rrd"]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        assert!(stderr(&o).contains("cannot write"), "{}", stderr(&o));
    } else {
        let _ = std::fs::remove_file(ro.join("probe"));
    }
}

/// Issue 32: `[cloth]`'s keys written after `[simulation]` (the header forgotten) gave only
/// "simulation.material: unknown key"; the message now says the `[cloth]` header is missing.
#[test]
fn a_cloth_key_under_another_table_says_the_cloth_header_is_missing() {
    let scene = root().join("tests/bad_scenes/missing_cloth_header.toml");
    let o = drape().args(["check", scene.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("simulation.mesh") || e.contains("simulation.material"), "{e}");
    assert!(
        e.contains("is a key of [cloth], not in [simulation]: is the `[cloth]` table header missing above it?"),
        "{e}"
    );
}

/// Issue 32: `check --help` listed `--threads`, which check then refused. A command's help lists only the
/// shared options it takes; given anyway, they are still refused with the reason.
#[test]
fn each_command_help_lists_only_the_options_it_takes() {
    for (command, refused) in [("check", "--threads"), ("compare", "--integrator "), ("bench", "--duration")] {
        let o = drape().args([command, "--help"]).output().unwrap();
        assert!(o.status.success());
        let help = stdout(&o);
        assert!(!help.contains(refused), "`drape {command} --help` lists {refused}:\n{help}");
        assert!(help.contains("--set"), "{help}");
    }
    let o = drape().args(["check", "--threads", "2"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--threads: does not apply to `drape check`"), "{}", stderr(&o));
}
