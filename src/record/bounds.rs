//! Every length a recording claims, bounded by the bytes that hold it, before Rerun's decoder reads it.
//!
//! Rerun's decoder (`re_log_encoding` 0.36.3) and Arrow's IPC reader under it (`arrow-ipc` 58.4.2) allocate
//! a buffer of the size the data *says* before they read the bytes that fill it. A damaged length of a
//! terabyte is then an allocation that fails, and a failed allocation aborts the process (exit 134, no
//! message; it cannot be caught). So every command that reads a recording first walks it here, the way
//! the decoder will, and a length that cannot be true is damage (exit 1, saying which message and what is
//! wrong) instead of an allocation. What the decoder reads without allocating from a claim (protobuf,
//! whose lengths `prost` checks against the bytes; flatbuffers, which `root_as_message` verifies) is left
//! to it: where it will fail anyway, the walk stops and lets it say why.
//!
//! ```text
//! claimed length (where)                          allocated by                          bound (else damage)
//! message length (16-byte header: kind, len)      ByteChunkBuffer::try_read: len bytes  the bytes left in the file
//! number of footers (stream footer, u32 at 28)    StreamFooter decode: a Vec of them    1 (32 bytes hold one entry)
//! ArrowMsg.uncompressed_size (LZ4 payload)        decode_arrow: Vec::resize             255 x the compressed bytes
//! DataframePart.uncompressed_size (the footer)    record_batch_from_ipc_bytes: same     255 x the compressed bytes
//! IPC metadata length (i32 after 0xFFFFFFFF)      MessageReader: buf.resize             the bytes left in the payload
//! IPC Message.bodyLength (i64)                    MutableBuffer::from_len_zeroed        the bytes after the metadata
//! RecordBatch buffers (offset, length)            slices of the body                    inside the body
//! RecordBatch.length, FieldNode.length (rows)     arrays of that many rows downstream   8 rows per body byte + 64
//! FieldNode.null_count                            null bitmaps                          the node's length
//! RecordBatch.compression (per-buffer codec)      Vec::with_capacity(8-byte prefix)     none: Rerun never writes it
//! ```
//!
//! Why these bounds:
//! - **LZ4**: a block is sequences of a token, literals and a match; a match of length `4 + 15 + sum e_i`
//!   costs one extension byte `e_i <= 255` per 255 bytes it writes, and every other byte writes at most one
//!   (literals) or a fixed 19 (token and 2-byte offset: 3 bytes). So `n` compressed bytes decompress to at
//!   most `255 n` (the LZ4 block format, lz4.github.io/lz4/lz4_Block_format); a claim above that is damage.
//!   It is a bound, not the exact size: a claim within it is allocated as Rerun would (at most 255 times
//!   the message's own bytes).
//! - **Rows**: every array that holds data spends at least one bit per row in a buffer of the body (a
//!   validity or boolean bitmap; values, offsets and ids more), and every Rerun chunk has a row-id column
//!   (16 bytes a row). Only arrays without buffers (Null, zero-width) can be longer than their bytes, and
//!   a null array of 1e15 rows is what downstream code allocates per row from. So no node and no batch may
//!   claim more than `8 * body + 64` rows (64: a batch of a few rows in an empty body).
//! - **Walk order**: the `.rrd` framing as `re_log_encoding`'s state machine reads it (stream header,
//!   message headers and payloads, after an end message a 32-byte stream footer, then maybe another
//!   stream), and in an Arrow payload the IPC messages as `StreamReader` reads them: the schema, then
//!   dictionary batches up to the first record batch (Rerun reads one), or the schema alone for a footer's
//!   schema.

use re_log_encoding::external::lz4_flex;
use re_protos::common::v1alpha1::ext::Compression;
use re_protos::common::v1alpha1::{Compression as ProtoCompression, DataframePart, EncoderVersion};
use re_protos::external::prost::{bytes::Bytes, Message as _};
use re_protos::log_msg::v1alpha1::{ArrowMsg, Encoding, RrdFooter};
use rerun::external::arrow::ipc;
use std::borrow::Cow;
use std::io::{Read, Seek, SeekFrom};

/// What is wrong with a recording, in words: which message, what it claims and what holds it.
pub type Damage = String;

/// The 12-byte stream header: `RRF2`, the writer's version, the options (compression 0 or 1, serializer 2).
const STREAM_HEADER: u64 = 12;
/// A message header: kind, then length (little-endian u64s).
const MESSAGE_HEADER: u64 = 16;
/// After an end message: one footer entry (start, length, crc: 20 bytes), then `RRF2`, `FOOT`, a count.
const STREAM_FOOTER: u64 = 32;
/// The LZ4 block format's largest expansion: one compressed byte writes at most 255.
const LZ4_MAX_RATIO: u64 = 255;

/// Walks the recording in `source` (`size` bytes, starting with its stream header) as Rerun's decoder will
/// read it, and says the first length that does not fit in the bytes that hold it.
pub fn check(source: &mut (impl Read + Seek), size: u64) -> Result<(), Damage> {
    let mut source = Cursor { source, pos: None };
    let source = &mut source;
    let mut at = 0;
    let mut header = [0u8; MESSAGE_HEADER as usize];
    'streams: loop {
        // A stream header; where there is none, the decoder stops (or, on the first, fails).
        if size.saturating_sub(at) < STREAM_HEADER || !read_at(source, at, &mut header[..12]) {
            return Ok(());
        }
        if header[..4] != *b"RRF2" || !matches!(header[8..12], [0 | 1, 2, 0, 0]) {
            return Ok(());
        }
        at += STREAM_HEADER;
        loop {
            if size - at < MESSAGE_HEADER || !read_at(source, at, &mut header) {
                return Ok(());
            }
            let kind = u64::from_le_bytes(header[..8].try_into().expect("8 bytes"));
            let len = u64::from_le_bytes(header[8..].try_into().expect("8 bytes"));
            // 0 (the end), 1 (store info), 2 (Arrow data), 3 (blueprint activation); a header that does
            // not decode is read again as a stream header (recordings can be concatenated).
            if kind > 3 {
                continue 'streams;
            }
            let left = size - at - MESSAGE_HEADER;
            if len > left {
                return Err(format!(
                    "the message at byte {at} says it is {len} bytes long, but only {left} bytes follow its header"
                ));
            }
            if kind == 2 || (kind == 0 && len > 0) {
                // `len` is at most the rest of the file, so reading it allocates only bytes that are there.
                let mut payload = vec![0u8; len as usize];
                if !read_at(source, at + MESSAGE_HEADER, &mut payload) {
                    return Ok(());
                }
                let payload = Bytes::from(payload);
                if kind == 2 {
                    arrow_msg(payload, at)?;
                } else {
                    footer(payload, at)?;
                }
            }
            at += MESSAGE_HEADER + len;
            if kind == 0 {
                break;
            }
        }
        // The stream footer after an end message; the decoder stops where it is not one.
        let mut foot = [0u8; STREAM_FOOTER as usize];
        if size - at < STREAM_FOOTER || !read_at(source, at, &mut foot) {
            return Ok(());
        }
        if foot[20..24] != *b"RRF2" || foot[24..28] != *b"FOOT" {
            return Ok(());
        }
        let entries = u32::from_le_bytes(foot[28..32].try_into().expect("4 bytes"));
        if entries > 1 {
            return Err(format!(
                "the stream footer at byte {at} says it points to {entries} footers, but it has room for one"
            ));
        }
        at += STREAM_FOOTER;
    }
}

/// A source and where it stands, so that reading on from there does not seek (a seek empties a
/// `BufReader`).
struct Cursor<'a, R> {
    source: &'a mut R,
    pos: Option<u64>,
}

/// Reads `buf.len()` bytes at `at`; false where the source cannot give them (the decoder then stops too).
fn read_at(source: &mut Cursor<impl Read + Seek>, at: u64, buf: &mut [u8]) -> bool {
    if source.pos != Some(at) && source.source.seek(SeekFrom::Start(at)).is_err() {
        source.pos = None;
        return false;
    }
    let ok = source.source.read_exact(buf).is_ok();
    source.pos = ok.then_some(at + buf.len() as u64);
    ok
}

/// An Arrow message (kind 2): its payload, decompressed as Rerun will, and the IPC stream in it.
fn arrow_msg(payload: Bytes, at: u64) -> Result<(), Damage> {
    let Ok(msg) = ArrowMsg::decode(payload) else { return Ok(()) };
    if msg.encoding() != Encoding::ArrowIpc {
        return Ok(());
    }
    let what = format!("the Arrow message at byte {at}");
    let Some(data) = decompressed(&msg.payload, msg.compression().into(), msg.uncompressed_size, &what)? else {
        return Ok(());
    };
    ipc_stream(&data, Reads::FirstBatch).map_err(|e| format!("{what}: {e}"))
}

/// The end message's payload (the footer): each manifest's schema and data are Arrow IPC streams too,
/// decoded by `rrd_manifests()`.
fn footer(payload: Bytes, at: u64) -> Result<(), Damage> {
    let Ok(footer) = RrdFooter::decode(payload) else { return Ok(()) };
    for (i, manifest) in footer.manifests.iter().enumerate() {
        let what = format!("the footer (the end message at byte {at}), manifest {i}");
        if let Some(schema) = manifest.sorbet_schema.as_ref().and_then(|s| s.arrow_schema.as_ref()) {
            ipc_stream(schema, Reads::Schema).map_err(|e| format!("{what}, its schema: {e}"))?;
        }
        if let Some(data) = &manifest.data {
            dataframe_part(data, &format!("{what}, its data"))?;
        }
    }
    Ok(())
}

/// A footer manifest's data, decoded as `re_protos` does (`TryFrom<&DataframePart> for RecordBatch`).
fn dataframe_part(part: &DataframePart, what: &str) -> Result<(), Damage> {
    let (EncoderVersion::V0, Some(payload)) = (part.encoder_version(), &part.payload) else { return Ok(()) };
    let Ok(compression) = ProtoCompression::try_from(part.compression) else { return Ok(()) };
    let Some(data) = decompressed(payload, compression.into(), part.uncompressed_size, what)? else {
        return Ok(());
    };
    ipc_stream(&data, Reads::FirstBatch).map_err(|e| format!("{what}: {e}"))
}

/// The bytes Arrow will read: the payload itself, or for LZ4 a buffer of the claimed size decompressed
/// into, as Rerun makes it (`None` where LZ4 fails: the decoder says so). Damage when the claimed size is
/// more than LZ4 can make of the payload.
fn decompressed<'a>(
    payload: &'a [u8],
    compression: Compression,
    claimed: u64,
    what: &str,
) -> Result<Option<Cow<'a, [u8]>>, Damage> {
    if compression == Compression::Off {
        return Ok(Some(Cow::Borrowed(payload)));
    }
    let most = payload.len() as u64 * LZ4_MAX_RATIO;
    if claimed > most {
        return Err(format!(
            "{what} says it is {claimed} bytes once LZ4-decompressed, but its {} compressed bytes make at most \
             {most} (255 per byte)",
            payload.len()
        ));
    }
    let mut out = vec![0u8; claimed as usize];
    Ok(lz4_flex::block::decompress_into(payload, &mut out).ok().map(|_| Cow::Owned(out)))
}

/// How far Arrow's `StreamReader` reads an IPC stream.
#[derive(Clone, Copy, PartialEq)]
enum Reads {
    /// The schema message alone (`re_sorbet::migrated_schema_from_ipc`).
    Schema,
    /// The schema, then messages up to the first record batch (`StreamReader::next` once).
    FirstBatch,
}

/// Walks the IPC messages of `data` as Arrow's `MessageReader` reads them: an optional continuation marker
/// `0xFFFFFFFF`, an i32 metadata length (0: the end), the flatbuffer `Message`, then its `bodyLength` bytes.
fn ipc_stream(data: &[u8], reads: Reads) -> Result<(), Damage> {
    let (mut at, mut k) = (0usize, 0usize);
    loop {
        let rest = &data[at..];
        let Some(word) = rest.get(..4) else { return Ok(()) };
        let prefix = if word == [0xff; 4] { 8 } else { 4 };
        let Some(meta_len) = rest.get(prefix - 4..prefix) else { return Ok(()) };
        let meta_len = i32::from_le_bytes(meta_len.try_into().expect("4 bytes"));
        // 0 ends the stream; a negative length is Arrow's error.
        let Ok(meta_len @ 1..) = usize::try_from(meta_len) else { return Ok(()) };
        let what = format!("its IPC message {k} (at byte {at} of the Arrow data)");
        let left = rest.len() - prefix;
        if meta_len > left {
            return Err(format!("{what} says its metadata is {meta_len} bytes, but only {left} bytes follow"));
        }
        // A flatbuffer that does not verify is Arrow's error, before it allocates anything.
        let Ok(message) = ipc::root_as_message(&rest[prefix..prefix + meta_len]) else { return Ok(()) };
        let left = left - meta_len;
        let body = message.bodyLength();
        let Some(body) = usize::try_from(body).ok().filter(|b| *b <= left) else {
            return Err(format!("{what} says its body is {body} bytes, but only {left} bytes follow its metadata"));
        };
        let kind = message.header_type();
        let batch = match kind {
            ipc::MessageHeader::Schema if k == 0 => None,
            ipc::MessageHeader::RecordBatch if k > 0 => message.header_as_record_batch(),
            ipc::MessageHeader::DictionaryBatch if k > 0 => message.header_as_dictionary_batch().and_then(|d| d.data()),
            // Arrow fails on anything else (after allocating the body, which is bounded above).
            _ => return Ok(()),
        };
        match batch {
            Some(batch) => record_batch(batch, body).map_err(|e| format!("{what} says {e}"))?,
            None if k > 0 => return Ok(()),
            None => {}
        }
        if reads == Reads::Schema || kind == ipc::MessageHeader::RecordBatch {
            return Ok(());
        }
        at += prefix + meta_len + body;
        k += 1;
    }
}

/// A record batch (or a dictionary's) whose body is `body` bytes: its buffers inside the body, its rows and
/// every array's length within what the body can hold, no per-buffer compression. The error completes
/// "... says".
fn record_batch(batch: ipc::RecordBatch, body: usize) -> Result<(), Damage> {
    let most = 8 * body as u64 + 64;
    let rows = batch.length();
    if u64::try_from(rows).map_or(true, |r| r > most) {
        return Err(format!("it has {rows} rows, but its {body}-byte body holds at most {most}"));
    }
    for (i, node) in batch.nodes().into_iter().flatten().enumerate() {
        let (len, nulls) = (node.length(), node.null_count());
        if u64::try_from(len).map_or(true, |l| l > most) {
            return Err(format!("its array {i} has {len} rows, but its {body}-byte body holds at most {most}"));
        }
        if nulls < 0 || nulls > len {
            return Err(format!("its array {i} of {len} rows has {nulls} nulls"));
        }
    }
    let buffers = batch.buffers().map_or(0, |b| b.len());
    for (i, buffer) in batch.buffers().into_iter().flatten().enumerate() {
        let (offset, len) = (buffer.offset(), buffer.length());
        let end = offset.checked_add(len).filter(|_| offset >= 0 && len >= 0);
        if end.is_none_or(|end| end as u64 > body as u64) {
            return Err(format!("its buffer {i} is {len} bytes from byte {offset} of its body, which is {body} bytes"));
        }
    }
    let variadic = batch
        .variadicBufferCounts()
        .into_iter()
        .flatten()
        .fold(0u64, |sum, c| sum.saturating_add(c.try_into().unwrap_or(u64::MAX)));
    if variadic > buffers as u64 {
        return Err(format!("it has {variadic} variadic buffers, but it lists {buffers} buffers"));
    }
    if batch.compression().is_some() {
        return Err("its buffers are compressed one by one (Arrow's LZ4 or ZSTD), which Rerun never writes".into());
    }
    Ok(())
}
