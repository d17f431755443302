//! What every fuzz input of the `recording` target goes through, shared by `fuzz_targets/recording.rs` and by
//! the corpus regression test (`tests/e2e/fuzz_corpus.rs`), so a saved input replays exactly the code that
//! found it. A verdict is fine; a panic, or a broken promise asserted here, is a finding.
//!
//! ```text
//! recording   bytes -> cli::verify::decode (the `.rrd` header, every claimed length bounded by
//!             record::bounds as for a file, then Rerun's decoder and record::read's flattening of every
//!             chunk) -> what verify prints (entities, last frame, how the runs ended)
//! ```

use drape::cli::verify;

/// The reader `drape verify`, `thumbnail` and `diff` use, on bytes instead of a file.
pub fn recording(data: &[u8]) {
    match verify::decode(data, "fuzz.rrd") {
        Ok(rec) => {
            // What a recording that reads back promises: messages, and frames and times that make sense.
            assert!(rec.messages > 0, "a recording that reads has messages");
            let _ = rec.last_frame();
            for entity in rec.entities.values() {
                let _ = entity.last_frame();
            }
            let _ = verify::endings(&rec);
        }
        Err(e) => {
            // Not a recording (exit 2) or a damaged one (exit 1), said in one message.
            assert!(matches!(e.code(), 1 | 2), "a bad recording is exit 1 or 2, not {}", e.code());
            assert!(!e.message().is_empty(), "a bad recording gets a message");
        }
    }
}
