//! The catalogue in `tests/bad_commands.txt`: bad command lines, each with the exit code and the message it
//! must give, run through the real binary. Every case leaves its folder as it was (nothing written, no
//! `.partial` file, no folder made) and never panics (a panic exits 101).

use super::common::*;
use std::path::Path;

struct Case {
    line: usize,
    code: i32,
    args: Vec<String>,
    expect: String,
}

fn catalogue() -> Vec<Case> {
    let text = std::fs::read_to_string(root().join("tests/bad_commands.txt")).unwrap();
    let scenes = root().join("scenes").display().to_string();
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|(i, l)| {
            let parts: Vec<&str> = l.splitn(3, " | ").collect();
            assert_eq!(parts.len(), 3, "bad_commands.txt:{}: `exit | arguments | message`", i + 1);
            Case {
                line: i + 1,
                code: parts[0].trim().parse().unwrap(),
                args: parts[1].split_whitespace().map(|a| a.replace("{scenes}", &scenes)).collect(),
                expect: parts[2].trim().to_owned(),
            }
        })
        .collect()
}

/// The folder every case runs in: a real recording, half of it, random bytes, two scenes of one name.
fn fixtures(dir: &Path) {
    let o = run_in(dir, &["run", "--duration", "0.5", "--save", "ok.rrd", "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(dir.join("ok.rrd")).unwrap();
    std::fs::write(dir.join("half.rrd"), &bytes[..bytes.len() / 2]).unwrap();
    // xorshift: the same "random" bytes every run.
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    let random: Vec<u8> = (0..4096)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect();
    std::fs::write(dir.join("random.bin"), random).unwrap();
    std::fs::create_dir(dir.join("dup")).unwrap();
    let scene = std::fs::read_to_string(root().join("scenes/hanging.toml"))
        .unwrap()
        .replace("name = \"hanging\"", "name = \"same\"");
    std::fs::write(dir.join("dup/a.toml"), &scene).unwrap();
    std::fs::write(dir.join("dup/b.toml"), &scene).unwrap();
}

#[test]
fn every_bad_command_line_gets_its_exit_code_and_message_and_writes_nothing() {
    let cases = catalogue();
    assert!(cases.len() >= 30, "the catalogue has {} cases", cases.len());
    let dir = scratch("cli_catalogue");
    fixtures(&dir);
    let before = listing(&dir);
    let mut failures = Vec::new();
    for case in &cases {
        let args: Vec<&str> = case.args.iter().map(String::as_str).collect();
        let o = run_in(&dir, &args);
        let err = stderr(&o);
        let shown = format!("bad_commands.txt:{}: drape {}", case.line, case.args.join(" "));
        if o.status.code() != Some(case.code) {
            failures.push(format!("{shown}: exit {:?}, expected {}; stderr:\n{err}", o.status.code(), case.code));
        } else if !err.contains(&case.expect) {
            failures.push(format!("{shown}: expected `{}` in stderr:\n{err}", case.expect));
        } else if err.contains("panicked") {
            failures.push(format!("{shown}: panicked:\n{err}"));
        } else if listing(&dir) != before {
            failures.push(format!("{shown}: the folder changed: {:?} -> {:?}", before, listing(&dir)));
        }
        // Restore the folder for the next case whatever this one did.
        for f in listing(&dir) {
            if !before.contains(&f) {
                let p = dir.join(&f);
                let _ = std::fs::remove_file(&p).or_else(|_| std::fs::remove_dir_all(&p));
            }
        }
    }
    assert!(failures.is_empty(), "{} of {} cases failed:\n\n{}", failures.len(), cases.len(), failures.join("\n\n"));
}
