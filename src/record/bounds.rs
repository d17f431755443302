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
//! RecordBatch.compression (per-buffer codec)      Vec::with_capacity(8-byte prefix) *   none: Rerun never writes it
//!                                                 * with arrow-ipc's lz4/zstd features, which this build has not
//! ```
//!
//! Why these bounds:
//! - **LZ4**: a block is sequences of a token byte, literal-length extension bytes, the literals, a 2-byte
//!   offset and match-length extension bytes. A sequence writes its literals (one byte each) and a match
//!   of `4 + 15 + sum e_i` bytes, every extension byte `e_i <= 255`: the 3 fixed bytes write at most 19,
//!   every other byte at most 255. So `n` compressed bytes make at most `255 n` (the LZ4 block format,
//!   lz4.github.io/lz4/lz4_Block_format); a claim above that is damage. It is a bound, not the exact size:
//!   a claim within it is allocated as Rerun would (at most 255 times the message's own bytes).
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
//! - **No false alarms**: each bound refuses only what the decoder would fail on, panic on or abort on
//!   anyway (a body past the bytes fails its read, a buffer outside the body panics in a slice, too many
//!   nulls fail Arrow's validation, a stream footer of two entries panics), except the row bound, which
//!   also refuses a batch of bufferless columns longer than its bytes: never a Rerun chunk, which has a
//!   row-id column. Real recordings of every shipped scene pass (and `bounds`' tests check one).
//! - **Cost**: the file is read twice, and LZ4 payloads decompressed twice (Rerun's decoder gives no hook
//!   between its protobuf and its Arrow steps). On the tablecloth's recording (64 MB, 183 messages)
//!   `drape verify` took 0.16 s of CPU before and 0.19 s after (medians of 9 runs), 0.15 and 0.19 s with
//!   `--compress` (34 MB).

use re_log_encoding::external::lz4_flex;
use re_protos::common::v1alpha1::ext::Compression;
use re_protos::common::v1alpha1::{Compression as ProtoCompression, DataframePart, EncoderVersion};
use re_protos::external::prost::bytes::{Bytes, BytesMut};
use re_protos::external::prost::Message as _;
use re_protos::log_msg::v1alpha1::{ArrowMsg, Encoding, RrdFooter};
use rerun::external::arrow::ipc;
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
    // One buffer for every payload and one for every decompressed payload, reused: a fresh allocation of
    // each message's size costs page faults that are most of the walk's time.
    let (mut buf, mut lz4) = (BytesMut::new(), Vec::new());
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
                buf.clear();
                buf.resize(len as usize, 0);
                if !read_at(source, at + MESSAGE_HEADER, &mut buf) {
                    return Ok(());
                }
                // Decoded without a copy (prost slices a `Bytes` payload); dropped before the next message,
                // so that `buf` has its allocation back.
                let payload = buf.split().freeze();
                if kind == 2 {
                    arrow_msg(payload, at, &mut lz4)?;
                } else {
                    footer(payload, at, &mut lz4)?;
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
fn arrow_msg(payload: Bytes, at: u64, lz4: &mut Vec<u8>) -> Result<(), Damage> {
    let Ok(msg) = ArrowMsg::decode(payload) else { return Ok(()) };
    if msg.encoding() != Encoding::ArrowIpc {
        return Ok(());
    }
    let what = format!("the Arrow message at byte {at}");
    let Some(data) = decompressed(&msg.payload, msg.compression().into(), msg.uncompressed_size, &what, lz4)? else {
        return Ok(());
    };
    ipc_stream(data, Reads::FirstBatch).map_err(|e| format!("{what}: {e}"))
}

/// The end message's payload (the footer): each manifest's schema and data are Arrow IPC streams too,
/// decoded by `rrd_manifests()`.
fn footer(payload: Bytes, at: u64, lz4: &mut Vec<u8>) -> Result<(), Damage> {
    let Ok(footer) = RrdFooter::decode(payload) else { return Ok(()) };
    for (i, manifest) in footer.manifests.iter().enumerate() {
        let what = format!("the footer (the end message at byte {at}), manifest {i}");
        if let Some(schema) = manifest.sorbet_schema.as_ref().and_then(|s| s.arrow_schema.as_ref()) {
            ipc_stream(schema, Reads::Schema).map_err(|e| format!("{what}, its schema: {e}"))?;
        }
        if let Some(data) = &manifest.data {
            dataframe_part(data, &format!("{what}, its data"), lz4)?;
        }
    }
    Ok(())
}

/// A footer manifest's data, decoded as `re_protos` does (`TryFrom<&DataframePart> for RecordBatch`).
fn dataframe_part(part: &DataframePart, what: &str, lz4: &mut Vec<u8>) -> Result<(), Damage> {
    let (EncoderVersion::V0, Some(payload)) = (part.encoder_version(), &part.payload) else { return Ok(()) };
    let Ok(compression) = ProtoCompression::try_from(part.compression) else { return Ok(()) };
    let Some(data) = decompressed(payload, compression.into(), part.uncompressed_size, what, lz4)? else {
        return Ok(());
    };
    ipc_stream(data, Reads::FirstBatch).map_err(|e| format!("{what}: {e}"))
}

/// The bytes Arrow will read: the payload itself, or for LZ4 a buffer of the claimed size decompressed
/// into, as Rerun makes it (in `lz4`; `None` where LZ4 fails: the decoder says so). Damage when the
/// claimed size is more than LZ4 can make of the payload.
fn decompressed<'a>(
    payload: &'a [u8],
    compression: Compression,
    claimed: u64,
    what: &str,
    lz4: &'a mut Vec<u8>,
) -> Result<Option<&'a [u8]>, Damage> {
    if compression == Compression::Off {
        return Ok(Some(payload));
    }
    let most = payload.len() as u64 * LZ4_MAX_RATIO;
    if claimed > most {
        return Err(format!(
            "{what} says it is {claimed} bytes once LZ4-decompressed, but its {} compressed bytes make at most \
             {most} (255 per byte)",
            payload.len()
        ));
    }
    // Zeros where LZ4 writes less, as in Rerun's buffer.
    lz4.clear();
    lz4.resize(claimed as usize, 0);
    Ok(lz4_flex::block::decompress_into(payload, lz4).ok().map(|_| &lz4[..]))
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

#[cfg(test)]
mod tests {
    use super::*;
    use rerun::external::arrow::array::{ArrayRef, Int32Array, NullArray, RecordBatch};
    use rerun::external::arrow::ipc::reader::StreamReader;
    use rerun::external::arrow::ipc::writer::StreamWriter;
    use std::sync::Arc;

    /// A real Arrow IPC stream of one batch (the schema, the batch, the end marker), as Rerun writes one:
    /// an Int32 column and a Null column of `rows` rows.
    fn ipc_bytes(rows: usize) -> Vec<u8> {
        let x: ArrayRef = Arc::new(Int32Array::from_iter_values(0..rows as i32));
        let n: ArrayRef = Arc::new(NullArray::new(rows));
        let batch = RecordBatch::try_from_iter([("x", x), ("n", n)]).unwrap();
        let mut out = Vec::new();
        let mut writer = StreamWriter::try_new(&mut out, &batch.schema()).unwrap();
        writer.write(&batch).unwrap();
        writer.finish().unwrap();
        drop(writer);
        out
    }

    /// Where IPC message `k`'s metadata starts in `data`, and how long it is.
    fn metadata_of(data: &[u8], k: usize) -> (usize, usize) {
        let mut at = 0;
        for i in 0..=k {
            assert_eq!(data[at..at + 4], [0xff; 4], "the writer writes the continuation marker");
            let len = i32::from_le_bytes(data[at + 4..at + 8].try_into().unwrap()) as usize;
            if i == k {
                return (at + 8, len);
            }
            at += 8 + len + ipc::root_as_message(&data[at + 8..at + 8 + len]).unwrap().bodyLength() as usize;
        }
        unreachable!()
    }

    /// `data` with the i64 that `place` finds in IPC message `k`'s metadata (a byte offset into it) set to
    /// `value`: a flatbuffer field changed where it is stored, so the message still verifies.
    fn with_i64(mut data: Vec<u8>, k: usize, value: i64, place: fn(ipc::Message, &[u8]) -> usize) -> Vec<u8> {
        let (start, len) = metadata_of(&data, k);
        let meta = &data[start..start + len];
        let at = start + place(ipc::root_as_message(meta).unwrap(), meta);
        data[at..at + 8].copy_from_slice(&value.to_le_bytes());
        assert!(ipc::root_as_message(&data[start..start + len]).is_ok(), "still a valid flatbuffer");
        data
    }

    fn body_length(m: ipc::Message, _: &[u8]) -> usize {
        stored(m._tab.loc(), m._tab.vtable().get(ipc::Message::VT_BODYLENGTH))
    }

    fn row_count(m: ipc::Message, _: &[u8]) -> usize {
        let table = m.header_as_record_batch().unwrap()._tab;
        stored(table.loc(), table.vtable().get(ipc::RecordBatch::VT_LENGTH))
    }

    /// Where a table's scalar field is: the table's place plus the field's offset in its vtable (0 for a
    /// field at its default, which is not stored at all).
    fn stored(table: usize, offset: u16) -> usize {
        assert_ne!(offset, 0, "the field is stored");
        table + offset as usize
    }

    /// Node 1 (the Null column): a FieldNode is (length, null_count), 16 bytes.
    fn null_column_length(m: ipc::Message, meta: &[u8]) -> usize {
        let nodes = m.header_as_record_batch().unwrap().nodes().unwrap();
        nodes.bytes().as_ptr() as usize - meta.as_ptr() as usize + 16
    }

    fn null_column_null_count(m: ipc::Message, meta: &[u8]) -> usize {
        null_column_length(m, meta) + 8
    }

    /// Buffer 1 (the Int32 values): a Buffer is (offset, length), 16 bytes.
    fn values_buffer_length(m: ipc::Message, meta: &[u8]) -> usize {
        let buffers = m.header_as_record_batch().unwrap().buffers().unwrap();
        buffers.bytes().as_ptr() as usize - meta.as_ptr() as usize + 16 + 8
    }

    fn damage(data: &[u8]) -> String {
        ipc_stream(data, Reads::FirstBatch).expect_err("damage")
    }

    /// A Null column beside real data is no false alarm, and Arrow reads the same bytes.
    #[test]
    fn a_real_ipc_stream_passes() {
        for rows in [0, 1, 1000] {
            let data = ipc_bytes(rows);
            assert_eq!(ipc_stream(&data, Reads::FirstBatch), Ok(()));
            assert_eq!(ipc_stream(&data, Reads::Schema), Ok(()));
            let batch = StreamReader::try_new(&data[..], None).unwrap().next().unwrap().unwrap();
            assert_eq!(batch.num_rows(), rows);
        }
    }

    /// The finding of 15 Dec 2026: a body of a terabyte, which Arrow allocates before reading it (the
    /// process aborted). Negative lengths too (Arrow casts them to usize).
    #[test]
    fn an_ipc_body_longer_than_the_bytes_after_it_is_damage() {
        let good = ipc_bytes(10);
        let (start, len) = metadata_of(&good, 1);
        let body = ipc::root_as_message(&good[start..start + len]).unwrap().bodyLength();
        let left = good.len() - start - len;
        for claim in [1 << 40, left as i64 + 1, -1] {
            let e = damage(&with_i64(good.clone(), 1, claim, body_length));
            let said = format!("says its body is {claim} bytes, but only {left} bytes follow its metadata");
            assert!(e.starts_with(&format!("its IPC message 1 (at byte {}", start - 8)) && e.ends_with(&said), "{e}");
        }
        // Exactly what follows is allowed (the end marker then counts as body: Arrow reads it so).
        assert_eq!(ipc_stream(&with_i64(good.clone(), 1, left as i64, body_length), Reads::FirstBatch), Ok(()));
        assert!(body < left as i64);
    }

    #[test]
    fn ipc_metadata_longer_than_the_bytes_after_it_is_damage() {
        let mut bad = ipc_bytes(10);
        let (start, _) = metadata_of(&bad, 1);
        bad[start - 4..start].copy_from_slice(&i32::MAX.to_le_bytes());
        let left = bad.len() - start;
        assert_eq!(
            damage(&bad),
            format!(
                "its IPC message 1 (at byte {}) says its metadata is 2147483647 bytes, but only {left} bytes follow",
                start - 8
            )
            .replace(") says", " of the Arrow data) says")
        );
    }

    /// A batch or an array claiming 1e15 rows in a body of a few bytes: a Null array of that length needs no
    /// bytes, and what reads it allocates per row.
    #[test]
    fn rows_beyond_what_the_body_holds_are_damage() {
        let good = ipc_bytes(10);
        let (start, len) = metadata_of(&good, 1);
        let body = ipc::root_as_message(&good[start..start + len]).unwrap().bodyLength();
        let most = 8 * body + 64;
        let e = damage(&with_i64(good.clone(), 1, 1_000_000_000_000_000, row_count));
        assert!(
            e.ends_with(&format!("says it has 1000000000000000 rows, but its {body}-byte body holds at most {most}")),
            "{e}"
        );
        let e = damage(&with_i64(good.clone(), 1, most + 1, null_column_length));
        assert!(
            e.ends_with(&format!(
                "says its array 1 has {} rows, but its {body}-byte body holds at most {most}",
                most + 1
            )),
            "{e}"
        );
        let e = damage(&with_i64(good.clone(), 1, -5, row_count));
        assert!(e.contains("says it has -5 rows"), "{e}");
        // At the bound it is not this check's business (Arrow then finds the columns of another length).
        assert_eq!(ipc_stream(&with_i64(good.clone(), 1, most, null_column_length), Reads::FirstBatch), Ok(()));
        let e = damage(&with_i64(good, 1, 11, null_column_null_count));
        assert!(e.ends_with("says its array 1 of 10 rows has 11 nulls"), "{e}");
    }

    #[test]
    fn a_buffer_outside_the_body_is_damage() {
        let good = ipc_bytes(10);
        let (start, len) = metadata_of(&good, 1);
        let body = ipc::root_as_message(&good[start..start + len]).unwrap().bodyLength();
        for claim in [1 << 40, body + 1, -1, i64::MAX] {
            let e = damage(&with_i64(good.clone(), 1, claim, values_buffer_length));
            assert!(e.contains(&format!("says its buffer 1 is {claim} bytes from byte ")), "{e}");
            assert!(e.ends_with(&format!("of its body, which is {body} bytes")), "{e}");
        }
    }

    /// An Arrow message (kind 2) as Rerun writes it with `--compress`: LZ4 of an IPC stream.
    fn lz4_msg(ipc: &[u8], claimed: u64) -> Bytes {
        let msg = ArrowMsg {
            compression: ProtoCompression::Lz4 as i32,
            uncompressed_size: claimed,
            encoding: Encoding::ArrowIpc as i32,
            payload: lz4_flex::block::compress(ipc).into(),
            ..Default::default()
        };
        msg.encode_to_vec().into()
    }

    /// Rerun resizes a buffer to the claimed size before decompressing into it; LZ4 makes at most 255 bytes
    /// of one, so a claim above that is damage, and the stream inside is walked after decompressing.
    #[test]
    fn an_lz4_size_above_255_per_compressed_byte_is_damage() {
        let data = ipc_bytes(1000);
        let packed = lz4_flex::block::compress(&data).len() as u64;
        let most = 255 * packed;
        assert_eq!(arrow_msg(lz4_msg(&data, data.len() as u64), 12, &mut Vec::new()), Ok(()));
        // Within the bound (zeros after the stream: Arrow reads the end marker first).
        assert_eq!(arrow_msg(lz4_msg(&data, most), 12, &mut Vec::new()), Ok(()));
        for claim in [most + 1, 1 << 40, u64::MAX] {
            let e = arrow_msg(lz4_msg(&data, claim), 12, &mut Vec::new()).unwrap_err();
            let said = format!(
                "the Arrow message at byte 12 says it is {claim} bytes once LZ4-decompressed, but its {packed} \
                 compressed bytes make at most {most} (255 per byte)"
            );
            assert_eq!(e, said);
        }
        // The IPC stream inside the LZ4 block is bounded too.
        let bad = with_i64(data, 1, 1 << 40, body_length);
        let e = arrow_msg(lz4_msg(&bad, bad.len() as u64), 12, &mut Vec::new()).unwrap_err();
        assert!(
            e.starts_with("the Arrow message at byte 12: its IPC message 1 ") && e.contains("body is 1099511627776"),
            "{e}"
        );
    }

    /// A real recording, written by drape's sink (LZ4 or not), passes; a stream footer that says it points
    /// to 4e9 footers (Rerun collects a Vec of that many entries: about 100 GB) is damage; a second stream
    /// after the first is walked too.
    #[test]
    fn a_real_recording_passes_and_its_stream_footer_and_a_second_stream_are_bounded() {
        let dir = std::env::temp_dir().join(format!("drape-bounds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for compress in [false, true] {
            let path = dir.join(format!("b-{compress}.rrd"));
            crate::record::sink::write_five_points(&path, compress);
            let good = std::fs::read(&path).unwrap();
            let check = |b: &[u8]| super::check(&mut std::io::Cursor::new(b), b.len() as u64);
            assert_eq!(check(&good), Ok(()), "compress {compress}");
            let n = good.len();
            assert_eq!((&good[n - 12..n - 8], &good[n - 8..n - 4]), (&b"RRF2"[..], &b"FOOT"[..]));
            let mut bad = good.clone();
            bad[n - 4..].copy_from_slice(&u32::MAX.to_le_bytes());
            let said = format!(
                "the stream footer at byte {} says it points to 4294967295 footers, but it has room for one",
                n - 32
            );
            assert_eq!(check(&bad), Err(said));
            // Two recordings one after the other (`cat a.rrd b.rrd`): the second is read as well.
            let twice = [good.clone(), good.clone()].concat();
            assert_eq!(check(&twice), Ok(()));
            let mut bad = twice;
            bad[n + 12 + 8..n + 12 + 16].copy_from_slice(&5_000_000_000_000_000_000u64.to_le_bytes());
            let e = check(&bad).unwrap_err();
            assert!(
                e.starts_with(&format!("the message at byte {} says it is 5000000000000000000 bytes", n + 12)),
                "{e}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
