//! `drape verify`: read recordings back with Rerun's decoder and report what they hold, and how the run they
//! hold ended (a divergence or an interruption is said, though the file itself is valid).
//!
//! Exit 2 when a file cannot be read or is not a Rerun recording at all (it does not start with an `.rrd`
//! header), exit 1 when it is one but damaged (cut short, unreadable messages, no footer).

use super::{Failure, VerifyArgs};
use crate::record::read::Recording;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// The FourCC headers of `.rrd` files (Rerun's current one and its earlier ones).
const RRD_HEADERS: [&[u8; 4]; 3] = [b"RRF2", b"RRF1", b"RRF0"];

/// Reads a recording for any command: a missing file or one that is not a recording is bad input (exit 2),
/// a damaged recording a failure (exit 1). Every length in it is bounded before it is decoded
/// ([`crate::record::bounds`]), so damage is said, never allocated.
pub fn read(path: &Path) -> Result<Recording, Failure> {
    let shown = path.display().to_string();
    let mut file = std::fs::File::open(path).map_err(|e| Failure::Input(format!("{shown}: cannot open it: {e}")))?;
    if path.is_dir() {
        return Err(Failure::Input(format!("{shown}: is a folder, not a recording")));
    }
    let cannot = |e: std::io::Error| Failure::Input(format!("{shown}: cannot read it: {e}"));
    let mut head = Vec::with_capacity(4);
    (&mut file).take(4).read_to_end(&mut head).map_err(cannot)?;
    not_a_recording(&head, &shown)?;
    let size = file.metadata().map_err(cannot)?.len();
    file.seek(SeekFrom::Start(0)).map_err(cannot)?;
    damaged(Recording::load(file, size, &shown), &shown)
}

/// Decodes the bytes of a recording named `shown` (the fuzz target's name for its input) by `read`'s rules:
/// exit 2 when they do not start with an `.rrd` header, exit 1 when they are damaged (a length that does
/// not fit in the bytes is damage, not an allocation).
pub fn decode(data: &[u8], shown: &str) -> Result<Recording, Failure> {
    not_a_recording(&data[..data.len().min(4)], shown)?;
    damaged(Recording::load(std::io::Cursor::new(data), data.len() as u64, shown), shown)
}

/// A recording that does not decode is damaged: exit 1.
fn damaged(read: anyhow::Result<Recording>, shown: &str) -> Result<Recording, Failure> {
    read.map_err(|e| Failure::Other(anyhow::anyhow!("{shown}: damaged recording: {e:#}")))
}

/// Exit 2 unless `head` (the first 4 bytes) is an `.rrd` header.
fn not_a_recording(head: &[u8], shown: &str) -> Result<(), Failure> {
    if head.len() == 4 && RRD_HEADERS.iter().any(|h| **h == *head) {
        return Ok(());
    }
    // Text as text (`[simul`), anything else as bytes (`68 f3 08 e2`).
    let start = if head.iter().all(|b| b.is_ascii_graphic() || *b == b' ') {
        format!("`{}`", String::from_utf8_lossy(head))
    } else {
        head.iter().map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(" ")
    };
    let start = if head.is_empty() { "nothing: it is empty".to_owned() } else { start };
    Err(Failure::Input(format!(
        "{shown}: not a Rerun recording (an .rrd file starts with `RRF2`; this one starts with {start})"
    )))
}

/// How the runs in a recording ended, from its events: `diverged at frame ...` and `run interrupted at
/// frame ...`, each with the run it is about in a comparison.
pub fn endings(rec: &Recording) -> Vec<String> {
    let mut out = Vec::new();
    for (path, entity) in &rec.entities {
        let Some(run) = path.strip_suffix("events") else { continue };
        let run = run.trim_end_matches('/');
        for values in entity.frames.values() {
            for text in values.get("TextLog:text").map(|v| v.texts()).unwrap_or_default() {
                let who = if run.is_empty() { "the run" } else { run };
                if text.starts_with("diverged at frame") {
                    out.push(format!("{who} {text}"));
                } else if let Some(rest) = text.strip_prefix("run interrupted at frame") {
                    out.push(format!("{who} was interrupted at frame{rest}"));
                }
            }
        }
    }
    out
}

pub(super) fn verify(args: VerifyArgs) -> Result<(), Failure> {
    let mut worst: Option<Failure> = None;
    let mut bad = 0;
    for f in &args.files {
        match read(f) {
            Ok(r) => {
                let frames = r.last_frame().map_or("none".to_owned(), |l| l.to_string());
                let ended = endings(&r);
                let ended = if ended.is_empty() { String::new() } else { format!("; {}", ended.join("; ")) };
                outln!(
                    "{}: ok, {} entities, last frame {frames}, {} messages, blueprint {}{ended}",
                    f.display(),
                    r.entities.len(),
                    r.messages,
                    if r.blueprint_entities.is_empty() { "missing" } else { "present" }
                );
            }
            Err(e) => {
                bad += 1;
                eprintln!(
                    "{}: INVALID: {}",
                    f.display(),
                    e.message().trim_start_matches(&format!("{}: ", f.display()))
                );
                if worst.as_ref().is_none_or(|w| e.code() > w.code()) {
                    worst = Some(e);
                }
            }
        }
    }
    let n = args.files.len();
    match worst {
        None => Ok(()),
        Some(Failure::Input(_)) => {
            Err(Failure::Input(format!("{bad} of {n} file{} {}", super::plural(n), not_valid(bad))))
        }
        Some(_) => Err(Failure::Other(anyhow::anyhow!("{bad} of {n} file{} {}", super::plural(n), not_valid(bad)))),
    }
}

fn not_valid(bad: usize) -> &'static str {
    if bad == 1 {
        "is not a valid recording"
    } else {
        "are not valid recordings"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An `.rrd` stream header (version 0, options: uncompressed, protobuf) and one message header of `kind`
    /// and `len`, then `body` bytes.
    fn bytes(kind: u64, len: u64, body: usize) -> Vec<u8> {
        let mut out = b"RRF2".to_vec();
        out.extend_from_slice(&[0, 0, 0, 0, 0, 2, 0, 0]);
        out.extend_from_slice(&kind.to_le_bytes());
        out.extend_from_slice(&len.to_le_bytes());
        out.extend(std::iter::repeat_n(0u8, body));
        out
    }

    #[test]
    fn decode_on_bytes_says_a_length_past_the_end_is_damage() {
        for len in [5_000_000_000_000_000_000, u64::MAX, 11] {
            let Err(e) = decode(&bytes(1, len, 10), "b.rrd") else { panic!("{len}: refused") };
            assert_eq!(e.code(), 1, "{len}");
            let said = format!("the message at byte 12 says it is {len} bytes long, but only 10 bytes follow");
            assert!(e.message().contains(&said), "{}", e.message());
        }
        // Not an `.rrd` at all stays exit 2, whatever follows.
        let mut text = bytes(1, 5_000_000_000_000_000_000, 10);
        text[..4].copy_from_slice(b"[sim");
        let Err(e) = decode(&text, "t.rrd") else { panic!("refused") };
        assert_eq!(e.code(), 2);
    }
}
