//! Checksums in every Arrow file rled writes, and reading that never
//! decodes a damaged byte (and never panics).
//!
//! # What is stored
//!
//! - Every record batch message carries, in the IPC `Message`'s own
//!   `custom_metadata` (a standard field of the Arrow format that other
//!   readers — arrow-rs, pyarrow, polars — ignore), the key
//!   [`BATCH_KEY`]: a CRC-32 of the schema (field names, types,
//!   nullability, the schema's metadata, `rled.run` included), of the
//!   batch's index in the file, of its header (row count, every column's
//!   length and null count, every buffer's offset and length) and of its
//!   whole body (the bytes a reader decodes). A checkpoint, read back after
//!   a SIGKILL without a footer, is checked batch by batch in this way.
//! - A finished file's footer carries [`FOOTER_KEY`]: the number of
//!   batches and a CRC-32 of the footer's schema and of its custom metadata
//!   (`rled.incomplete`, `rled.check_dt`, …).
//!
//! CRC-32 (IEEE) from `crc32fast`: a well-kept crate (the checksum of
//! flate2, zip and png, all in this build already), SIMD-accelerated, and a
//! CRC detects every single-bit, double-bit and ≤ 32-bit burst error in a
//! message of our sizes, which is what a damaged copy or disk produces. It
//! is not a defence against forgery (nothing short of a signature is).
//!
//! # Reading
//!
//! [`read_file`] and [`read_stream`] parse the IPC structure themselves with
//! bounds checks (flatbuffers are verified by their generated readers),
//! accept only the column types rled writes (the Arrow schema decoder
//! panics on some others, "Type NONE not supported"), check every checksum,
//! and only then let arrow-rs decode the batch, with its full validation,
//! inside a `catch_unwind` as a last line. Files without checksums (written
//! by an rled before them, or by another program) are refused with a
//! message saying to regenerate them: nothing they hold can be told from
//! damage.

use arrow_array::RecordBatch;
use arrow_buffer::Buffer;
use arrow_ipc::writer::{write_message, CompressionContext, DictionaryTracker, EncodedData, IpcDataGenerator, IpcWriteOptions};
use arrow_schema::{ArrowError, DataType, Schema, SchemaRef};
use std::collections::HashMap;
use std::io::Write;
use std::sync::Arc;

/// An Arrow IPC file read whole: schema, batches, metadata.
pub(crate) type ArrowContents = (SchemaRef, Vec<RecordBatch>, HashMap<String, String>);

/// The key of a batch's checksum in its message's custom metadata.
pub(crate) const BATCH_KEY: &str = "rled.crc32";
/// The key of the footer's checksum record in its custom metadata.
pub(crate) const FOOTER_KEY: &str = "rled.integrity";

const MAGIC: &[u8; 6] = b"ARROW1";
const CONTINUATION: [u8; 4] = [0xff; 4];
const ALIGNMENT: usize = 64;

fn pad(len: usize) -> usize {
    (ALIGNMENT - len % ALIGNMENT) % ALIGNMENT
}

// The canonical bytes are gathered in a buffer and hashed at once (CRC-32
// is fastest over long runs).

fn put(h: &mut Vec<u8>, bytes: &[u8]) {
    h.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    h.extend_from_slice(bytes);
}

/// The schema as a reader decodes it, in a canonical byte form.
fn hash_schema(h: &mut Vec<u8>, schema: &Schema) {
    h.extend_from_slice(b"rled schema v1");
    h.extend_from_slice(&(schema.fields().len() as u64).to_le_bytes());
    for f in schema.fields() {
        put(h, f.name().as_bytes());
        put(h, f.data_type().to_string().as_bytes());
        h.push(f.is_nullable() as u8);
        put_map(h, f.metadata());
    }
    put_map(h, schema.metadata());
}

fn put_map(h: &mut Vec<u8>, m: &HashMap<String, String>) {
    let mut kv: Vec<_> = m.iter().collect();
    kv.sort();
    h.extend_from_slice(&(kv.len() as u64).to_le_bytes());
    for (k, v) in kv {
        put(h, k.as_bytes());
        put(h, v.as_bytes());
    }
}

/// The hasher that has taken in `schema` (every batch's checksum starts with it).
fn schema_state(schema: &Schema) -> crc32fast::Hasher {
    let mut bytes = Vec::new();
    hash_schema(&mut bytes, schema);
    let mut h = crc32fast::Hasher::new();
    h.update(&bytes);
    h
}

/// The checksum of batch `index` of a file whose schema `schema_state`
/// holds: its header and body.
fn batch_crc(schema_state: &crc32fast::Hasher, index: u64, rb: &arrow_ipc::RecordBatch, body: &[u8]) -> u32 {
    let mut h = Vec::with_capacity(256);
    h.extend_from_slice(b"batch");
    h.extend_from_slice(&index.to_le_bytes());
    h.extend_from_slice(&rb.length().to_le_bytes());
    if let Some(nodes) = rb.nodes() {
        h.extend_from_slice(&(nodes.len() as u64).to_le_bytes());
        for n in nodes {
            h.extend_from_slice(&n.length().to_le_bytes());
            h.extend_from_slice(&n.null_count().to_le_bytes());
        }
    }
    if let Some(buffers) = rb.buffers() {
        h.extend_from_slice(&(buffers.len() as u64).to_le_bytes());
        for b in buffers {
            h.extend_from_slice(&b.offset().to_le_bytes());
            h.extend_from_slice(&b.length().to_le_bytes());
        }
    }
    h.push(rb.compression().is_some() as u8);
    h.extend_from_slice(&(body.len() as u64).to_le_bytes());
    let mut crc = schema_state.clone();
    crc.update(&h);
    crc.update(body);
    crc.finalize()
}

/// The checksum of a footer: its schema (in `schema_state`) and its custom
/// metadata (less [`FOOTER_KEY`]).
fn footer_crc(schema_state: &crc32fast::Hasher, metadata: &HashMap<String, String>) -> u32 {
    let mut bytes = b"footer".to_vec();
    let mut m = metadata.clone();
    m.remove(FOOTER_KEY);
    put_map(&mut bytes, &m);
    let mut h = schema_state.clone();
    h.update(&bytes);
    h.finalize()
}

fn crc_text(crc: u32) -> String {
    format!("{crc:08x}")
}

#[derive(serde::Serialize, serde::Deserialize)]
struct FooterRecord {
    algorithm: String,
    batches: u64,
    footer: String,
}

// ------------------------------------------------------------------ writer

/// An Arrow IPC file writer (the API of arrow-ipc's `FileWriter` that rled
/// uses) whose batches and footer carry checksums. The file is a standard
/// Arrow IPC file: the checksums are in custom-metadata fields readers skip.
pub(crate) struct FileWriter<W: Write> {
    writer: W,
    schema: SchemaRef,
    options: IpcWriteOptions,
    data_gen: IpcDataGenerator,
    tracker: DictionaryTracker,
    compression: CompressionContext,
    offset: usize,
    blocks: Vec<arrow_ipc::Block>,
    custom_metadata: HashMap<String, String>,
    finished: bool,
    schema_state: crc32fast::Hasher,
}

impl<W: Write> FileWriter<W> {
    pub(crate) fn try_new(mut writer: W, schema: &Schema) -> Result<Self, ArrowError> {
        let options = IpcWriteOptions::default();
        let data_gen = IpcDataGenerator::default();
        let mut tracker = DictionaryTracker::new(true);
        writer.write_all(MAGIC)?;
        writer.write_all(&[0u8; ALIGNMENT][..pad(MAGIC.len())])?;
        let encoded = data_gen.schema_to_bytes_with_dictionary_tracker(schema, &mut tracker, &options);
        let (meta, data) = write_message(&mut writer, encoded, &options)?;
        Ok(FileWriter {
            writer,
            schema: Arc::new(schema.clone()),
            options,
            data_gen,
            tracker,
            compression: CompressionContext::default(),
            offset: MAGIC.len() + pad(MAGIC.len()) + meta + data,
            blocks: Vec::new(),
            custom_metadata: HashMap::new(),
            finished: false,
            schema_state: schema_state(schema),
        })
    }

    pub(crate) fn schema(&self) -> &SchemaRef {
        &self.schema
    }

    pub(crate) fn write_metadata(&mut self, key: impl Into<String>, value: impl Into<String>) {
        self.custom_metadata.insert(key.into(), value.into());
    }

    pub(crate) fn write(&mut self, batch: &RecordBatch) -> Result<(), ArrowError> {
        if self.finished {
            return Err(ArrowError::IpcError("the file is finished".into()));
        }
        let (dictionaries, encoded) = self.data_gen.encode(batch, &mut self.tracker, &self.options, &mut self.compression)?;
        if !dictionaries.is_empty() {
            return Err(ArrowError::IpcError("rled writes no dictionary columns".into()));
        }
        let encoded = with_checksum(&self.schema_state, self.blocks.len() as u64, encoded)?;
        let (meta, data) = write_message(&mut self.writer, encoded, &self.options)?;
        self.blocks.push(arrow_ipc::Block::new(self.offset as i64, meta as i32, data as i64));
        self.offset += meta + data;
        Ok(())
    }

    /// The end-of-stream marker and the footer (with [`FOOTER_KEY`]).
    pub(crate) fn finish(&mut self) -> Result<(), ArrowError> {
        if self.finished {
            return Err(ArrowError::IpcError("the file is finished".into()));
        }
        let record = FooterRecord {
            algorithm: "crc32".into(),
            batches: self.blocks.len() as u64,
            footer: crc_text(footer_crc(&self.schema_state, &self.custom_metadata)),
        };
        self.custom_metadata.insert(FOOTER_KEY.into(), serde_json::to_string(&record).expect("JSON"));
        self.writer.write_all(&CONTINUATION)?;
        self.writer.write_all(&0i32.to_le_bytes())?;
        let mut fbb = flatbuffers::FlatBufferBuilder::new();
        let dictionaries = fbb.create_vector::<arrow_ipc::Block>(&[]);
        let batches = fbb.create_vector(&self.blocks);
        let schema = arrow_ipc::convert::IpcSchemaEncoder::new().schema_to_fb_offset(&mut fbb, &self.schema);
        let metadata = arrow_ipc::convert::metadata_to_fb(&mut fbb, &self.custom_metadata);
        let root = {
            let mut b = arrow_ipc::FooterBuilder::new(&mut fbb);
            b.add_version(arrow_ipc::MetadataVersion::V5);
            b.add_schema(schema);
            b.add_dictionaries(dictionaries);
            b.add_recordBatches(batches);
            b.add_custom_metadata(metadata);
            b.finish()
        };
        fbb.finish(root, None);
        let footer = fbb.finished_data();
        self.writer.write_all(footer)?;
        self.writer.write_all(&(footer.len() as i32).to_le_bytes())?;
        self.writer.write_all(MAGIC)?;
        self.writer.flush()?;
        self.finished = true;
        Ok(())
    }

    pub(crate) fn get_ref(&self) -> &W {
        &self.writer
    }

    pub(crate) fn flush(&mut self) -> Result<(), ArrowError> {
        self.writer.flush()?;
        Ok(())
    }

    pub(crate) fn into_inner(mut self) -> Result<W, ArrowError> {
        if !self.finished {
            self.finish()?;
        }
        Ok(self.writer)
    }
}

/// The record batch message of `encoded`, rebuilt with its checksum in the
/// message's custom metadata.
fn with_checksum(schema_state: &crc32fast::Hasher, index: u64, encoded: EncodedData) -> Result<EncodedData, ArrowError> {
    let bad = |what: &str| ArrowError::IpcError(format!("the encoded batch has no {what}"));
    let message = arrow_ipc::root_as_message(&encoded.ipc_message).map_err(|e| ArrowError::IpcError(e.to_string()))?;
    let rb = message.header_as_record_batch().ok_or_else(|| bad("record batch header"))?;
    if rb.compression().is_some() {
        return Err(ArrowError::IpcError("rled writes no compressed batches".into()));
    }
    let crc = batch_crc(schema_state, index, &rb, &encoded.arrow_data);
    let mut fbb = flatbuffers::FlatBufferBuilder::new();
    let nodes: Vec<arrow_ipc::FieldNode> = rb.nodes().ok_or_else(|| bad("field nodes"))?.iter().copied().collect();
    let buffers: Vec<arrow_ipc::Buffer> = rb.buffers().ok_or_else(|| bad("buffers"))?.iter().copied().collect();
    let variadic: Option<Vec<i64>> = rb.variadicBufferCounts().map(|v| v.iter().collect());
    let nodes = fbb.create_vector(&nodes);
    let buffers = fbb.create_vector(&buffers);
    let variadic = variadic.map(|v| fbb.create_vector(&v));
    let header = {
        let mut b = arrow_ipc::RecordBatchBuilder::new(&mut fbb);
        b.add_length(rb.length());
        b.add_nodes(nodes);
        b.add_buffers(buffers);
        if let Some(v) = variadic {
            b.add_variadicBufferCounts(v);
        }
        b.finish()
    };
    let metadata = arrow_ipc::convert::metadata_to_fb(&mut fbb, &HashMap::from([(BATCH_KEY.to_string(), crc_text(crc))]));
    let root = {
        let mut b = arrow_ipc::MessageBuilder::new(&mut fbb);
        b.add_version(message.version());
        b.add_header_type(arrow_ipc::MessageHeader::RecordBatch);
        b.add_header(header.as_union_value());
        b.add_bodyLength(message.bodyLength());
        b.add_custom_metadata(metadata);
        b.finish()
    };
    fbb.finish(root, None);
    Ok(EncodedData { ipc_message: fbb.finished_data().to_vec(), arrow_data: encoded.arrow_data })
}

// ------------------------------------------------------------------ reader

/// What is wrong with a file (the caller adds its path).
pub(crate) type Damage = String;

fn le_i32(b: &[u8], at: usize) -> Option<i32> {
    Some(i32::from_le_bytes(b.get(at..at.checked_add(4)?)?.try_into().ok()?))
}

/// The column types rled writes; the schema decoder of arrow-ipc panics on
/// some others, so nothing else reaches it.
fn check_fb_schema(fb: &arrow_ipc::Schema) -> Result<(), Damage> {
    // arrow-rs ignores the byte order a schema declares; other readers
    // would swap every value's bytes.
    if fb.endianness() != arrow_ipc::Endianness::Little {
        return Err("its schema declares big-endian data, which rled never writes".into());
    }
    let fields = fb.fields().ok_or("its schema has no fields")?;
    for (i, f) in fields.iter().enumerate() {
        let name = f.name().ok_or_else(|| format!("column {i} of its schema has no name"))?;
        let ok = match f.type_type() {
            arrow_ipc::Type::Bool | arrow_ipc::Type::Utf8 => true,
            arrow_ipc::Type::Int => f.type_as_int().is_some_and(|t| t.bitWidth() == 64 && !t.is_signed()),
            arrow_ipc::Type::FloatingPoint => f.type_as_floating_point().is_some_and(|t| t.precision() == arrow_ipc::Precision::DOUBLE),
            _ => false,
        };
        if !ok || f.dictionary().is_some() || f.children().is_some_and(|c| !c.is_empty()) {
            return Err(format!("column {i} (`{name}`) of its schema has a type rled does not write ({:?})", f.type_type()));
        }
    }
    Ok(())
}

fn decode_schema(fb: arrow_ipc::Schema) -> Result<Schema, Damage> {
    check_fb_schema(&fb)?;
    let schema = guarded(|| arrow_ipc::convert::fb_to_schema(fb)).map_err(|p| format!("its schema cannot be decoded ({p})"))?;
    for f in schema.fields() {
        if !matches!(f.data_type(), DataType::Boolean | DataType::Utf8 | DataType::UInt64 | DataType::Float64) {
            return Err(format!("column `{}` has a type rled does not write ({})", f.name(), f.data_type()));
        }
    }
    Ok(schema)
}

static CAUGHT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// How many panics [`guarded`] has turned into errors in this process (the
/// bit-flip test holds it at 0: the checks before decoding leave the last
/// line nothing to catch).
pub fn panics_caught() -> usize {
    CAUGHT.load(std::sync::atomic::Ordering::Relaxed)
}

/// Runs `f`, turning a panic into an error (the last line of defence: with
/// the checks above nothing is known to panic). The panic hook's message is
/// silenced for it.
pub(crate) fn guarded<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    static QUIET: std::sync::Once = std::sync::Once::new();
    thread_local!(static GUARDED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) });
    QUIET.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !GUARDED.with(|g| g.get()) {
                previous(info)
            }
        }));
    });
    let was = GUARDED.with(|g| g.replace(true));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    GUARDED.with(|g| g.set(was));
    result.map_err(|p| {
        CAUGHT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        p.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| p.downcast_ref::<String>().cloned()).unwrap_or_else(|| "a panic".into())
    })
}

/// The message at `offset` of `bytes`: its flatbuffer and where its body
/// starts. None when it runs past `end` (a torn write).
struct Framed<'a> {
    message: arrow_ipc::Message<'a>,
    start: usize,
    body_start: usize,
    end: usize,
}

enum Frame<'a> {
    Message(Framed<'a>),
    /// The end-of-stream marker.
    End,
    /// The bytes end inside the message.
    Torn,
}

fn frame(bytes: &[u8], offset: usize, end: usize) -> Result<Frame<'_>, Damage> {
    let bytes = &bytes[..end];
    let Some(marker) = bytes.get(offset..offset + 4) else { return Ok(Frame::Torn) };
    if marker != CONTINUATION {
        return Err(format!("no message starts at byte {offset} (no continuation marker)"));
    }
    let Some(len) = le_i32(bytes, offset + 4) else { return Ok(Frame::Torn) };
    if len == 0 {
        return Ok(Frame::End);
    }
    let len = usize::try_from(len).map_err(|_| format!("the message at byte {offset} has a negative length"))?;
    let meta_end = offset + 8 + len;
    if meta_end > bytes.len() {
        return Ok(Frame::Torn);
    }
    let message = arrow_ipc::root_as_message(&bytes[offset + 8..meta_end])
        .map_err(|e| format!("the message at byte {offset} is unreadable ({e})"))?;
    let body = usize::try_from(message.bodyLength()).map_err(|_| format!("the message at byte {offset} has a negative body length"))?;
    let body_end = meta_end.checked_add(body).ok_or_else(|| format!("the message at byte {offset} has an impossible body length"))?;
    if body_end > bytes.len() {
        return Ok(Frame::Torn);
    }
    Ok(Frame::Message(Framed { message, start: offset, body_start: meta_end, end: body_end }))
}

/// Checks the checksum of batch `index` framed in `f`, then decodes it.
fn checked_batch(buf: &Buffer, f: &Framed, schema: &SchemaRef, state: &crc32fast::Hasher, index: u64) -> Result<RecordBatch, Damage> {
    let at = format!("batch {index}");
    let rb = f.message.header_as_record_batch().ok_or_else(|| format!("{at} is not a record batch"))?;
    if f.message.version() != arrow_ipc::MetadataVersion::V5 {
        return Err(format!("{at} declares format version {:?}, where rled writes V5: it is damaged", f.message.version()));
    }
    let body = &buf.as_slice()[f.body_start..f.end];
    let stored = f
        .message
        .custom_metadata()
        .and_then(|m| m.iter().find(|kv| kv.key() == Some(BATCH_KEY)).and_then(|kv| kv.value()))
        .ok_or_else(|| format!("{at} has no checksum: the file was written by an rled without checksums or by another program; regenerate it with this rled"))?;
    let crc = crc_text(batch_crc(state, index, &rb, body));
    if stored != crc {
        return Err(format!("{at} is damaged: its checksum is {stored}, its bytes give {crc}"));
    }
    // Bounds the decoder would otherwise meet with a panic.
    if rb.compression().is_some() {
        return Err(format!("{at} is compressed, which rled never writes"));
    }
    for b in rb.buffers().into_iter().flatten() {
        let end = b.offset().checked_add(b.length());
        if b.offset() < 0 || b.length() < 0 || end.is_none_or(|e| e as u64 > body.len() as u64) {
            return Err(format!("{at} has a buffer outside its body"));
        }
    }
    if rb.length() < 0 || rb.nodes().into_iter().flatten().any(|n| n.length() < 0 || n.null_count() < 0) {
        return Err(format!("{at} has a negative length"));
    }
    let decoder = arrow_ipc::reader::FileDecoder::new(schema.clone(), arrow_ipc::MetadataVersion::V5);
    // The decoder reads the message from the start of `block`'s bytes.
    let start = f.start;
    let block = arrow_ipc::Block::new(0, (f.body_start - start) as i32, (f.end - f.body_start) as i64);
    let slice = buf.slice_with_length(start, f.end - start);
    let batch = guarded(|| decoder.read_record_batch(&block, &slice))
        .map_err(|p| format!("{at} cannot be decoded ({p})"))?
        .map_err(|e| format!("{at} cannot be decoded ({e})"))?
        .ok_or_else(|| format!("{at} is empty"))?;
    Ok(batch)
}

/// Reads a finished Arrow IPC file rled wrote: the schema (from the
/// footer), every batch, and the metadata (the schema's, overridden by the
/// footer's), each checksum checked before anything is decoded.
pub fn read_file(bytes: Vec<u8>) -> Result<ArrowContents, Damage> {
    let buf = Buffer::from_vec(bytes);
    let b = buf.as_slice();
    if b.len() < 8 || &b[..6] != MAGIC {
        return Err("not an Arrow IPC file (no ARROW1 at its start)".into());
    }
    if b.len() < 10 + 8 || &b[b.len() - 6..] != MAGIC {
        return Err("not a complete Arrow IPC file (no ARROW1 at its end: it is truncated, or a checkpoint)".into());
    }
    let footer_len = le_i32(b, b.len() - 10).ok_or("no footer length")?;
    let footer_start = usize::try_from(footer_len)
        .ok()
        .and_then(|l| (b.len() - 10).checked_sub(l))
        .filter(|&s| s >= 8)
        .ok_or("its footer length is impossible: it is damaged")?;
    let footer = arrow_ipc::root_as_footer(&b[footer_start..b.len() - 10]).map_err(|e| format!("its footer is unreadable ({e})"))?;
    if footer.version() != arrow_ipc::MetadataVersion::V5 {
        return Err(format!("its footer declares format version {:?}, where rled writes V5: it is damaged", footer.version()));
    }
    let schema = Arc::new(decode_schema(footer.schema().ok_or("its footer has no schema")?).map_err(|e| format!("footer: {e}"))?);
    let mut custom = HashMap::new();
    for kv in footer.custom_metadata().into_iter().flatten() {
        if let (Some(k), Some(v)) = (kv.key(), kv.value()) {
            custom.insert(k.to_string(), v.to_string());
        }
    }
    let record = custom.get(FOOTER_KEY).ok_or(
        "its footer has no checksums: the file was written by an rled without checksums or by another program; regenerate it with this rled",
    )?;
    let parsed: FooterRecord = serde_json::from_str(record).map_err(|_| format!("its footer's `{FOOTER_KEY}` is damaged"))?;
    // Exactly as written: every byte of the record counts.
    if parsed.algorithm != "crc32" || serde_json::to_string(&parsed).ok().as_deref() != Some(record.as_str()) {
        return Err(format!("its footer's `{FOOTER_KEY}` is damaged"));
    }
    let record = parsed;
    let state = schema_state(&schema);
    let crc = crc_text(footer_crc(&state, &custom));
    if record.footer != crc {
        return Err(format!("its footer is damaged: its checksum is {}, its contents give {crc}", record.footer));
    }
    // The stream's own schema (what a stream reader sees) must be the footer's.
    let start = MAGIC.len() + pad(MAGIC.len());
    match frame(b, start, footer_start)? {
        Frame::Message(f) => {
            let fb = f.message.header_as_schema().ok_or("its first message is not a schema")?;
            if f.message.version() != arrow_ipc::MetadataVersion::V5 {
                return Err("its schema message declares another format version than rled writes: it is damaged".into());
            }
            let s = decode_schema(fb)?;
            if s != *schema.as_ref() {
                return Err("the schema at its start differs from its footer's: it is damaged".into());
            }
        }
        _ => return Err("it has no schema at its start".into()),
    }
    if footer.dictionaries().is_some_and(|d| !d.is_empty()) {
        return Err("it has dictionaries, which rled never writes".into());
    }
    let blocks = footer.recordBatches().ok_or("its footer lists no batches")?;
    if blocks.len() as u64 != record.batches {
        return Err(format!("its footer lists {} batches where its checksum record says {}", blocks.len(), record.batches));
    }
    let mut batches = Vec::with_capacity(blocks.len());
    for (i, block) in blocks.iter().enumerate() {
        let offset = usize::try_from(block.offset()).map_err(|_| format!("batch {i}: its offset is negative"))?;
        let f = match frame(b, offset, footer_start).map_err(|e| format!("batch {i}: {e}"))? {
            Frame::Message(f) => f,
            _ => return Err(format!("batch {i}: its footer entry points outside the file")),
        };
        if block.metaDataLength() as i64 != (f.body_start - f.start) as i64 || block.bodyLength() != (f.end - f.body_start) as i64 {
            return Err(format!("batch {i}: its footer entry does not match the batch's message: the footer is damaged"));
        }
        batches.push(checked_batch(&buf, &f, &schema, &state, i as u64)?);
    }
    let mut metadata = schema.metadata().clone();
    metadata.extend(custom);
    Ok((schema, batches, metadata))
}

/// Reads the stream of an Arrow IPC file rled wrote, finished or not (a
/// checkpoint): its schema and every complete batch, each checksum checked.
/// A torn last batch (the process died writing it) ends the stream; a
/// complete batch that fails its checksum is damage.
pub fn read_stream(bytes: Vec<u8>) -> Result<(SchemaRef, Vec<RecordBatch>), Damage> {
    let buf = Buffer::from_vec(bytes);
    let b = buf.as_slice();
    if b.len() < 8 || &b[..6] != MAGIC {
        return Err("not an Arrow IPC file (no ARROW1 at its start)".into());
    }
    let start = MAGIC.len() + pad(MAGIC.len());
    let (schema, mut at) = match frame(b, start, b.len())? {
        Frame::Message(f) => {
            let fb = f.message.header_as_schema().ok_or("its first message is not a schema")?;
            if f.message.version() != arrow_ipc::MetadataVersion::V5 {
                return Err("its schema message declares another format version than rled writes: it is damaged".into());
            }
            (Arc::new(decode_schema(fb)?), f.end)
        }
        _ => return Err("it has no complete schema after the Arrow magic".into()),
    };
    let mut batches = Vec::new();
    let state = schema_state(&schema);
    loop {
        let i = batches.len();
        match frame(b, at, b.len()).map_err(|e| format!("batch {i}: {e}"))? {
            Frame::Torn | Frame::End => break,
            Frame::Message(f) => {
                at = f.end;
                batches.push(checked_batch(&buf, &f, &schema, &state, i as u64)?);
            }
        }
    }
    Ok((schema, batches))
}
