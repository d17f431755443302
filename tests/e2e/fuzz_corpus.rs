//! The fuzzers' interesting inputs, replayed on every `cargo test`: each file in `tests/fuzz_corpus/<target>/`
//! goes through exactly what the cargo-fuzz target runs (`fuzz/harness.rs` for `scene`, `set`, `vary` and
//! `obj`; `fuzz-record/harness.rs` for `recording`).
//! Errors are fine; a panic or a broken invariant fails, naming the file. Inputs that once crashed are named
//! for what broke; the rest are a small minimised corpus that covers the parsers' branches.

#[path = "../../fuzz/harness.rs"]
mod harness;
#[path = "../../fuzz-record/harness.rs"]
mod record_harness;

use super::common::root;
use std::panic::{catch_unwind, AssertUnwindSafe};

fn replay(kind: &str, run: fn(&[u8])) {
    let dir = root().join("tests/fuzz_corpus").join(kind);
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 5, "{}: the corpus is there ({} files)", dir.display(), files.len());
    let failed: Vec<String> = files
        .iter()
        .filter(|f| catch_unwind(AssertUnwindSafe(|| run(&std::fs::read(f).unwrap()))).is_err())
        .map(|f| f.display().to_string())
        .collect();
    assert!(failed.is_empty(), "these {kind} inputs panic (see the messages above):\n{}", failed.join("\n"));
}

#[test]
fn fuzz_corpus_scenes_parse_build_and_step_without_panics() {
    replay("scene", harness::scene);
}

#[test]
fn fuzz_corpus_obj_meshes_load_and_step_without_panics() {
    replay("obj", harness::obj);
}

#[test]
fn fuzz_corpus_set_values_apply_check_and_step_without_panics() {
    replay("set", harness::set);
}

#[test]
fn fuzz_corpus_vary_axes_make_variants_that_load_or_name_vary() {
    replay("vary", harness::vary);
}

#[test]
fn fuzz_corpus_recordings_read_back_without_panics() {
    replay("recording", record_harness::recording);
}
