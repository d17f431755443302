//! The `.rrd` file a recording streams to: Rerun's own encoder, with the choice of compression that
//! Rerun's `FileSink` does not give, and writes that happen on a thread the caller chooses.
//!
//! Rerun's `FileSink` LZ4-compresses every message's Arrow payload, on a writer thread of its own. Both cost
//! a run whose cores all simulate. On a cloth's positions and normals (f32 vectors that change every frame)
//! compression makes the file about 45 % smaller at 128^2 nodes (42.7 against 23.9 MB for 100 frames) for
//! about 0.6 ms of CPU per frame (writing a frame takes 0.34 ms uncompressed, 0.94 ms compressed). And a
//! writer thread that wakes every frame preempts a simulation thread in the middle of a step, where every
//! other thread then waits for it at the step's join. So [`RrdFile`] keeps the messages Rerun hands it and
//! writes them when [`Pump::write_pending`] is called: the recorder calls it once a frame, as a task beside
//! its own passes, while the simulation waits anyway. A flush writes what is pending too, and so does
//! [`LogSink::send`] itself when more than [`PENDING_BYTES`] wait (nobody pumping), so memory stays
//! bounded. The file is the same stream `FileSink` writes (header, messages, footer with the chunk
//! manifest), compressed or not; Rerun reads both.
//!
//! The first write error is kept: every later flush and pump returns it. The file is finished (pending
//! messages, footer, buffer) when the sink is dropped, which is when the recording stream is.

use rerun::external::re_build_info::CrateVersion;
use rerun::log::LogMsg;
use rerun::sink::{LogSink, SinkFlushError};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

/// Bytes of messages that may wait for a pump before `send` writes them itself.
pub const PENDING_BYTES: usize = 16 << 20;

/// Bytes buffered between the encoder and the file.
const BUFFER: usize = 256 << 10;

type Encoder = re_log_encoding::Encoder<BufWriter<std::fs::File>>;

struct Shared {
    path: PathBuf,
    /// `None` once finished.
    encoder: Mutex<Option<Encoder>>,
    pending: Mutex<(Vec<LogMsg>, usize)>,
    error: Mutex<Option<String>>,
}

/// A Rerun log sink writing one `.rrd` file.
pub struct RrdFile(Arc<Shared>);

/// Writes what an [`RrdFile`] holds, from the caller's thread.
#[derive(Clone)]
pub struct Pump(Arc<Shared>);

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl RrdFile {
    /// Creates (truncates) `path` and writes the stream header; `compress` LZ4-compresses the payloads.
    pub fn create(path: &Path, compress: bool) -> anyhow::Result<(RrdFile, Pump)> {
        use anyhow::Context;
        let file = std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let options = if compress {
            re_log_encoding::EncodingOptions::PROTOBUF_COMPRESSED
        } else {
            re_log_encoding::EncodingOptions::PROTOBUF_UNCOMPRESSED
        };
        let encoder = Encoder::new_eager(CrateVersion::LOCAL, options, BufWriter::with_capacity(BUFFER, file))
            .with_context(|| format!("cannot write {}", path.display()))?;
        let shared = Arc::new(Shared {
            path: path.to_owned(),
            encoder: Mutex::new(Some(encoder)),
            pending: Mutex::new((Vec::new(), 0)),
            error: Mutex::new(None),
        });
        Ok((RrdFile(shared.clone()), Pump(shared)))
    }
}

impl Shared {
    fn fail(&self, e: impl std::fmt::Display) {
        lock(&self.error).get_or_insert_with(|| format!("cannot write {}: {e}", self.path.display()));
    }

    fn result(&self) -> Result<(), String> {
        lock(&self.error).clone().map_or(Ok(()), Err)
    }

    /// Encodes every pending message, in the order they came. The encoder's lock is taken first, so two
    /// threads writing at once still write in order.
    fn write_pending(&self) -> Result<(), String> {
        let mut encoder = lock(&self.encoder);
        let messages = {
            let mut pending = lock(&self.pending);
            pending.1 = 0;
            std::mem::take(&mut pending.0)
        };
        if let Some(encoder) = encoder.as_mut() {
            for msg in &messages {
                if let Err(e) = encoder.append(msg) {
                    self.fail(e);
                    break;
                }
            }
        }
        drop(encoder);
        // The messages (and the batcher's count of bytes in flight) are released after the lock.
        drop(messages);
        self.result()
    }

    fn flush(&self) -> Result<(), String> {
        self.write_pending()?;
        if let Some(encoder) = lock(&self.encoder).as_mut() {
            if let Err(e) = encoder.flush_blocking() {
                self.fail(e);
            }
        }
        self.result()
    }

    /// Pending messages, footer, buffer: the file is complete.
    fn finish(&self) {
        let _ = self.write_pending();
        if let Some(mut encoder) = lock(&self.encoder).take() {
            let done = encoder.finish().map_err(|e| e.to_string()).and_then(|()| {
                let mut out = encoder.into_inner().map_err(|e| e.to_string())?;
                out.flush().map_err(|e| e.to_string())
            });
            if let Err(e) = done {
                self.fail(e);
            }
        }
    }
}

impl Pump {
    /// Writes the messages waiting in the file's sink; the file's first write error if it has failed.
    pub fn write_pending(&self) -> anyhow::Result<()> {
        self.0.write_pending().map_err(anyhow::Error::msg)
    }
}

impl Drop for RrdFile {
    fn drop(&mut self) {
        self.0.finish();
    }
}

impl LogSink for RrdFile {
    fn send(&self, msg: LogMsg) {
        let size = match &msg {
            LogMsg::ArrowMsg(_, m) => m.batch.get_array_memory_size(),
            _ => 0,
        };
        let mut pending = lock(&self.0.pending);
        pending.0.push(msg);
        pending.1 += size;
        let full = pending.1 > PENDING_BYTES;
        drop(pending);
        if full {
            let _ = self.0.write_pending();
        }
    }

    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        self.0.flush().map_err(SinkFlushError::failed)
    }

    fn defers_finalization_to_shutdown(&self) -> bool {
        true
    }
}

/// Writes a small recording through the sink (tests): five frames of one point at `p`, pumped and flushed.
#[cfg(test)]
pub fn write_five_points(path: &Path, compress: bool) {
    let (file, pump) = RrdFile::create(path, compress).unwrap();
    let rec = rerun::RecordingStreamBuilder::new("drape-test").buffered().unwrap();
    rec.set_sink(Box::new(file));
    for frame in 0..5 {
        rec.set_time_sequence("frame", frame);
        rec.log("p", &rerun::Points3D::new([[frame as f32, 0.0, 0.0]])).unwrap();
        rec.flush_blocking().unwrap();
        pump.write_pending().unwrap();
    }
    rec.flush_blocking().unwrap();
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stream through the sink, compressed or not, reads back with Rerun's own decoder; pumped messages
    /// and flushed ones land alike, and the footer is there.
    #[test]
    fn both_encodings_read_back() {
        let dir = std::env::temp_dir().join(format!("drape-sink-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for compress in [false, true] {
            let path = dir.join(format!("s-{compress}.rrd"));
            write_five_points(&path, compress);
            let chunks = crate::record::read::Recording::read(&path).unwrap();
            assert_eq!(chunks.entity("p").unwrap().frames_with("Points3D:positions").len(), 5, "compress {compress}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_write_error_is_kept_and_returned() {
        let path = std::env::temp_dir().join(format!("drape-sink-full-{}.rrd", std::process::id()));
        let (file, pump) = RrdFile::create(&path, false).unwrap();
        file.0.fail("disk full");
        assert!(pump.write_pending().unwrap_err().to_string().contains("disk full"));
        assert!(file.flush_blocking(Duration::from_secs(1)).is_err());
        drop(file);
        std::fs::remove_file(&path).unwrap();
    }
}
