//! `run --all --shard K/N`: shards 1..=N together run every scene exactly once (and a shard with nothing to
//! do succeeds); a job array's variables stand in for `--shard`; bad specs are bad input and write
//! nothing; `drape report` over the shards' folders makes one report.

use super::common::*;
use super::report::SMALL;
use std::collections::BTreeMap;

const SCENES: [&str; 5] = ["e", "a", "d", "b", "c"];

fn scenes(dir: &std::path::Path) {
    std::fs::create_dir_all(dir.join("scenes")).unwrap();
    for s in SCENES {
        std::fs::write(dir.join(format!("scenes/{s}.toml")), format!("name = \"{s}\"\n{SMALL}")).unwrap();
    }
}

fn recordings(dir: &std::path::Path) -> Vec<String> {
    listing(dir).into_iter().filter_map(|f| f.strip_suffix(".rrd").map(str::to_owned)).collect()
}

#[test]
fn shards_cover_every_scene_exactly_once_and_report_as_one() {
    let dir = scratch("shard");
    scenes(&dir);
    for n in [1usize, 2, 3, 7] {
        let mut seen: BTreeMap<String, usize> = BTreeMap::new();
        for k in 1..=n {
            let out = format!("n{n}/shard-{k}");
            let spec = format!("{k}/{n}");
            let o = run_in(&dir, &["run", "--all", "scenes", "--out-dir", &out, "--shard", &spec, "--no-thumbnails"]);
            assert!(o.status.success(), "{spec}: {}", stderr(&o));
            let mine = recordings(&dir.join(&out));
            assert!(stderr(&o).contains(&format!("shard {spec} (from --shard): {} of 5 scenes", mine.len())));
            for s in mine {
                *seen.entry(s).or_default() += 1;
            }
        }
        assert_eq!(seen.keys().cloned().collect::<Vec<_>>(), ["a", "b", "c", "d", "e"], "N = {n}");
        assert!(seen.values().all(|&c| c == 1), "N = {n}: each scene once: {seen:?}");
    }
    // Round-robin over the sorted list: shard 2/3 holds the 2nd and 5th scenes.
    assert_eq!(recordings(&dir.join("n3/shard-2")), ["b", "e"]);

    // Slurm's variables (0-based task ids here), and the generic pair, stand in for --shard.
    let o = drape()
        .args(["run", "--all", "scenes", "--out-dir", "slurm", "-q", "--no-thumbnails"])
        .current_dir(&dir)
        .envs([("SLURM_ARRAY_TASK_ID", "1"), ("SLURM_ARRAY_TASK_COUNT", "3"), ("SLURM_ARRAY_TASK_MIN", "0")])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(recordings(&dir.join("slurm")), ["b", "e"]);
    let o = drape()
        .args(["run", "--all", "scenes", "--out-dir", "generic", "-q", "--no-thumbnails"])
        .current_dir(&dir)
        .envs([("DRAPE_SHARD_INDEX", "3"), ("DRAPE_SHARD_COUNT", "3")])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(recordings(&dir.join("generic")), ["c"]);

    // One report over the shards' folders.
    let o = run_in(&dir, &["report", "n3", "--no-viewer"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("5 of 5 runs passed"), "{}", stderr(&o));
    let html = std::fs::read_to_string(dir.join("n3/index.html")).unwrap();
    for (s, k) in [("a", 1), ("b", 2), ("c", 3), ("d", 1), ("e", 2)] {
        assert!(html.contains(&format!("data-rrd=\"shard-{k}/{s}.rrd\"")), "{s} from shard {k}");
    }
    let md = std::fs::read_to_string(dir.join("n3/summary.md")).unwrap();
    assert_eq!(md.lines().filter(|l| l.starts_with("| ✅ |")).count(), 5, "{md}");
}

#[test]
fn bad_shard_specs_are_bad_input_and_write_nothing() {
    let dir = scratch("shard_bad");
    scenes(&dir);
    for spec in ["0/3", "4/3", "1/0", "junk", "2", "1/-3"] {
        let o = run_in(&dir, &["run", "--all", "scenes", "--out-dir", "out", "--shard", spec]);
        assert_eq!(o.status.code(), Some(2), "{spec}: {}", stderr(&o));
        assert!(stderr(&o).contains("error: --shard: ") && stderr(&o).contains("K/N"), "{spec}: {}", stderr(&o));
        assert!(!dir.join("out").exists(), "{spec}: nothing written");
    }
    let o = drape()
        .args(["run", "--all", "scenes", "--out-dir", "out"])
        .current_dir(&dir)
        .envs([("SLURM_ARRAY_TASK_ID", "3"), ("SLURM_ARRAY_TASK_COUNT", "3")])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("SLURM_ARRAY_TASK_ID"), "{}", stderr(&o));
    let o = run_in(&dir, &["run", "scenes/a.toml", "--shard", "1/2"]);
    assert_eq!(o.status.code(), Some(2), "--shard needs --all: {}", stderr(&o));
}

/// `compare --shard K/N`: shards 1..=N together run every variant exactly once, each into its own file;
/// bad specs are bad input.
#[test]
fn compare_shards_cover_every_variant_exactly_once() {
    use drape::record::read::Recording;
    let dir = scratch("compare_shard");
    let all = "rk4,explicit,implicit,symplectic,verlet";
    for n in [1usize, 2, 3] {
        let mut seen: BTreeMap<String, usize> = BTreeMap::new();
        for k in 1..=n {
            let spec = format!("{k}/{n}");
            let o = run_in(&dir, &["compare", "--integrators", all, "--duration", "0.1", "--shard", &spec]);
            assert!(o.status.success(), "{spec}: {}", stderr(&o));
            let file = dir.join(format!("hanging-compare-{k}of{n}.rrd"));
            let rec = Recording::read(&file).unwrap_or_else(|e| panic!("{spec}: {e:#}"));
            let variants: Vec<String> =
                rec.entities.keys().filter_map(|p| p.strip_suffix("/world/cloth").map(str::to_owned)).collect();
            assert!(stderr(&o).contains(&format!("shard {spec} (from --shard): {} of 5 variants", variants.len())));
            for v in variants {
                *seen.entry(v).or_default() += 1;
            }
        }
        let names: Vec<String> = seen.keys().cloned().collect();
        assert_eq!(names, ["explicit", "implicit", "rk4", "symplectic", "verlet"], "N = {n}");
        assert!(seen.values().all(|&c| c == 1), "N = {n}: each variant once: {seen:?}");
    }
    for bad in ["0/3", "4/3", "1/0", "junk"] {
        let o = run_in(&dir, &["compare", "--integrators", all, "--shard", bad]);
        assert_eq!(o.status.code(), Some(2), "--shard {bad}: {}", stderr(&o));
        assert!(stderr(&o).contains("--shard"), "{}", stderr(&o));
    }
}
