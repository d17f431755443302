//! `run --all`'s output folder shows that run only.
//!
//! `run --all` lists the names of the outputs it is about to write in `OUT/.drape-run-all`, one name a line.
//! The next `run --all` into the same OUT first removes what that list names: each `<name>.rrd`,
//! `<name>.summary.json`, and what other commands put beside them (`<name>.png` from `drape thumbnail`,
//! `<name>.diff.json` from `drape diff`), and the report's `index.html` and `summary.md`. Rerun's web viewer
//! in `OUT/viewer/` stays (the report reuses it). Anything else in OUT, which `run --all` did not write,
//! is refused unless `--force` is given: its summaries would otherwise show in this run's report.

use super::Failure;
use std::path::Path;

/// The list of a `run --all`'s outputs, in OUT.
pub const MANIFEST: &str = ".drape-run-all";

/// What is written beside each name: by `run --all` itself, `drape thumbnail` and `drape diff`.
const SUFFIXES: [&str; 4] = [".rrd", ".summary.json", ".png", ".diff.json"];

/// The report's pages.
const PAGES: [&str; 2] = ["index.html", "summary.md"];

/// Makes `out` ready for a `run --all` that writes the outputs called `names`: creates it, removes what the
/// previous `run --all` listed, refuses other files unless `force`, and lists `names`. Returns how many
/// files it removed.
pub fn prepare(out: &Path, names: &[String], force: bool) -> Result<usize, Failure> {
    let shown = out.display();
    std::fs::create_dir_all(out).map_err(|e| Failure::Input(format!("--out-dir {shown}: cannot create it: {e}")))?;
    let previous: Vec<String> = std::fs::read_to_string(out.join(MANIFEST))
        .map(|text| {
            text.lines()
                .filter(|n| !n.is_empty() && !n.contains(['/', '\\']) && *n != "." && *n != "..")
                .flat_map(|n| SUFFIXES.map(|s| format!("{n}{s}")))
                .chain(PAGES.map(str::to_owned))
                .collect()
        })
        .unwrap_or_default();
    if !force {
        let mut others: Vec<String> = std::fs::read_dir(out)
            .map_err(|e| Failure::Input(format!("--out-dir {shown}: cannot read it: {e}")))?
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| !n.starts_with('.') && n != "viewer" && !previous.contains(n))
            .collect();
        others.sort();
        if !others.is_empty() {
            let n = others.len();
            let some: Vec<String> = others.iter().take(3).cloned().collect();
            return Err(Failure::Input(format!(
                "--out-dir {shown}: holds {n} file{} that run --all did not write ({}{}); give an empty or new \
                 folder, or --force to write beside them (their summaries then show in the report too)",
                super::plural(n),
                some.join(", "),
                if n > 3 { ", ..." } else { "" }
            )));
        }
    }
    let mut removed = 0;
    for f in &previous {
        match std::fs::remove_file(out.join(f)) {
            Ok(()) => removed += 1,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => {
                return Err(Failure::Input(format!(
                    "--out-dir {shown}: cannot remove {f}, left by the previous run --all: {e}"
                )))
            }
        }
    }
    let mut list = names.to_vec();
    list.sort();
    list.dedup();
    let text: String = list.iter().map(|n| format!("{n}\n")).collect();
    std::fs::write(out.join(MANIFEST), text)
        .map_err(|e| Failure::Input(format!("--out-dir {shown}: cannot write {MANIFEST} in it: {e}")))?;
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn files(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn the_previous_runs_files_go_and_others_are_refused_unless_forced() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        assert_eq!(prepare(&out, &["a".into(), "b".into()], false).unwrap(), 0, "a new folder");
        for f in ["a.rrd", "a.summary.json", "a.png", "b.summary.json", "b.diff.json", "index.html", "summary.md"] {
            std::fs::write(out.join(f), "x").unwrap();
        }
        std::fs::create_dir(out.join("viewer")).unwrap();
        assert_eq!(prepare(&out, &["c".into()], false).unwrap(), 7);
        assert_eq!(files(&out), [MANIFEST, "viewer"]);
        assert_eq!(std::fs::read_to_string(out.join(MANIFEST)).unwrap(), "c\n");
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        let e = prepare(&out, &["c".into()], false).unwrap_err().message();
        assert!(e.contains("holds 1 file that run --all did not write (notes.txt)") && e.contains("--force"), "{e}");
        prepare(&out, &["c".into()], true).unwrap();
        assert!(out.join("notes.txt").is_file(), "--force keeps the user's files");
    }
}
