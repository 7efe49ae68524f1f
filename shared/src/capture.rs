//! MCAP captures and logs as the contract fixes them: plain profile, schema encoding
//! `jsonschema` with the generated JSON Schema of each type, message encoding `json`, chunked and
//! zstd-compressed, with summary, chunk indexes and statistics; `log_time` = `t_ns`.
//!
//! [`CaptureWriter`] is used by the simulator and by the logger; [`read_capture`] by
//! sensor-bridge, the report and the tests. A reader ignores fields it does not know, and rejects
//! a message that lacks a field it needs with an error that names the file, the topic and the
//! field. A file whose end is missing (a logger that lost power) is read up to its last complete
//! chunk by [`read_capture_lenient`], which says how far it got.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, Write};
use std::ops::ControlFlow;
use std::path::Path;

use crate::messages::{
    Air, Anemometer, Controls, EstimatorState, Health, Imu, Ins, Message, NotchStatus, Progress,
    RotorSpeed, TruthState, TruthWind, WindEstimate, WindReport,
};
use crate::topics;

/// Chunks are closed at this uncompressed size; the logger also closes them on a timer.
pub const CHUNK_SIZE_BYTES: u64 = 256 * 1024;

/// zstd level of every chunk: 1 (zstd's "fast" strategy). Against the library default 3
/// (`doubleFast`) it wrote the committed 30 s capture 15 % faster and 5 % smaller (1.45 MB
/// against 1.53 MB) in 256 KiB chunks: `cargo bench -p heliwind-shared --bench capture_write`.
pub const COMPRESSION_LEVEL: u32 = 1;

/// The reader refuses to decompress more message bytes than this many times the file's size:
/// heliwind's own captures and logs expand about 6× (JSON under zstd), so a file that expands
/// further is corrupt or built to exhaust memory (a "zip bomb"), and is read only up to there.
pub const MAX_EXPANSION: u64 = 64;

/// A capture or log that could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// The file could not be opened or read. The OS error is part of the message (not a
    /// `source`), so a report of the whole chain says it once.
    #[error("{file}: {error}")]
    Io {
        /// The file.
        file: String,
        /// Why.
        error: std::io::Error,
    },
    /// Writing failed (a full disk: "No space left on device").
    #[error("{file}: cannot write: {reason}")]
    Write {
        /// The file.
        file: String,
        /// What the OS or the encoder said.
        reason: String,
    },
    /// The file does not start with the MCAP magic bytes: it is no MCAP file at all.
    #[error("{file}: not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap {
        /// The file.
        file: String,
    },
    /// The MCAP structure is broken (truncated, corrupt chunk, bad magic, …).
    #[error("{file}: not a readable MCAP file after {messages} messages: {reason}")]
    Mcap {
        /// The file.
        file: String,
        /// Messages read before the problem.
        messages: usize,
        /// What the MCAP reader said.
        reason: String,
    },
    /// A message does not decode as its topic's schema.
    #[error("{file}: topic `{topic}`, message {index}: {reason}")]
    Decode {
        /// The file.
        file: String,
        /// The topic.
        topic: String,
        /// Index of the message within its topic.
        index: usize,
        /// What is wrong (names the field).
        reason: String,
    },
    /// A topic carries a schema other than the contract's.
    #[error("{file}: topic `{topic}` has schema `{found}`, the contract says `{expected}`")]
    WrongSchema {
        /// The file.
        file: String,
        /// The topic.
        topic: String,
        /// The schema name in the file.
        found: String,
        /// The schema name of the contract.
        expected: String,
    },
    /// A topic the capture must hold is absent.
    #[error("{file}: the capture has no `{topic}` messages")]
    MissingTopic {
        /// The file.
        file: String,
        /// The missing topic.
        topic: String,
    },
}

macro_rules! any_message {
    ($($variant:ident),* $(,)?) => {
        /// A decoded message of any contract type.
        #[derive(Debug, Clone, Copy, PartialEq)]
        #[allow(missing_docs)]
        // The variants are the payloads themselves, copied by value on purpose: no boxing.
        #[allow(clippy::large_enum_variant)]
        pub enum AnyMessage { $($variant($variant)),* }

        impl AnyMessage {
            /// Decodes `json` as the schema named `schema`; `None` for a schema heliwind does not know.
            pub fn decode(schema: &str, json: &[u8]) -> Option<Result<AnyMessage, serde_json::Error>> {
                $( if schema == <$variant as Message>::SCHEMA_NAME {
                    return Some(<$variant as Message>::from_json(json).map(AnyMessage::$variant));
                } )*
                None
            }

            /// The JSON Schema of the schema named `schema` ([`Message::schema_json`]); `None`
            /// for a schema heliwind does not know.
            pub fn schema_json(schema: &str) -> Option<serde_json::Value> {
                $( if schema == <$variant as Message>::SCHEMA_NAME {
                    return Some(<$variant as Message>::schema_json());
                } )*
                None
            }

            /// The message as a file holds it ([`Message::to_json`]).
            ///
            /// # Errors
            /// What `serde_json` says (it cannot fail on these types).
            pub fn to_json(&self) -> serde_json::Result<Vec<u8>> {
                match self { $(AnyMessage::$variant(m) => m.to_json()),* }
            }

            /// The message's `t_ns`.
            pub fn t_ns(&self) -> u64 {
                match self { $(AnyMessage::$variant(m) => m.t_ns()),* }
            }

            /// The message's `seq` (its publisher's counter).
            pub fn seq(&self) -> u64 {
                match self { $(AnyMessage::$variant(m) => m.seq()),* }
            }

            /// Sets the message's `seq`.
            pub fn set_seq(&mut self, seq: u64) {
                match self { $(AnyMessage::$variant(m) => m.set_seq(seq)),* }
            }

            /// The message's `ingest_ns` (host time its raw sample entered the pipeline).
            pub fn ingest_ns(&self) -> u64 {
                match self { $(AnyMessage::$variant(m) => m.ingest_ns()),* }
            }

            /// Sets the message's `ingest_ns` (sensor-bridge, on a raw sample it publishes).
            pub fn set_ingest_ns(&mut self, ingest_ns: u64) {
                match self { $(AnyMessage::$variant(m) => m.set_ingest_ns(ingest_ns)),* }
            }

            /// The message's schema name.
            pub fn schema(&self) -> &'static str {
                match self { $(AnyMessage::$variant(_) => <$variant as Message>::SCHEMA_NAME),* }
            }

            /// Writes the message to `writer` on `topic`.
            pub fn write_to<W: Write + Seek>(&self, writer: &mut CaptureWriter<W>, topic: &str, publish_time_ns: u64) -> Result<(), CaptureError> {
                match self { $(AnyMessage::$variant(m) => writer.write_at(topic, m, publish_time_ns)),* }
            }
        }

        $( impl From<$variant> for AnyMessage {
            fn from(m: $variant) -> Self { AnyMessage::$variant(m) }
        }
        impl TryFrom<AnyMessage> for $variant {
            type Error = ();
            fn try_from(m: AnyMessage) -> Result<Self, ()> {
                match m { AnyMessage::$variant(x) => Ok(x), _ => Err(()) }
            }
        } )*
    };
}

any_message!(
    Imu,
    Ins,
    Air,
    Controls,
    Anemometer,
    TruthWind,
    TruthState,
    WindEstimate,
    EstimatorState,
    WindReport,
    Health,
    RotorSpeed,
    Progress,
    NotchStatus,
);

/// Writes a contract MCAP file.
pub struct CaptureWriter<W: Write + Seek = BufWriter<File>> {
    inner: mcap::Writer<W>,
    file: String,
    channels: BTreeMap<String, (u16, u32)>,
    schemas: BTreeMap<&'static str, u16>,
    /// Added to `t_ns` to make `log_time` (0: `log_time` = `t_ns`, the contract's).
    log_time_offset_ns: u64,
    /// The JSON of the message being written, kept between messages.
    json: Vec<u8>,
}

impl<W: Write + Seek> core::fmt::Debug for CaptureWriter<W> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("CaptureWriter")
            .field("file", &self.file)
            .field("channels", &self.channels.len())
            .finish()
    }
}

impl CaptureWriter<BufWriter<File>> {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> Result<Self, CaptureError> {
        let file = path.display().to_string();
        let handle = File::create(path).map_err(|error| CaptureError::Write {
            file: file.clone(),
            reason: error.to_string(),
        })?;
        CaptureWriter::new(BufWriter::new(handle), &file)
    }
}

impl<W: Write + Seek> CaptureWriter<W> {
    /// Writes to any seekable sink; `file` names it in errors.
    pub fn new(sink: W, file: &str) -> Result<Self, CaptureError> {
        Self::with_compression_level(sink, file, COMPRESSION_LEVEL)
    }

    /// [`CaptureWriter::new`] with another zstd level (1–22), for measuring the trade-off.
    pub fn with_compression_level(sink: W, file: &str, level: u32) -> Result<Self, CaptureError> {
        let inner = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(level)
            .chunk_size(Some(CHUNK_SIZE_BYTES))
            // Multi-threaded zstd was measured slower on the 2-core target; one thread.
            .compression_threads(0)
            .profile("")
            .library(concat!("heliwind/", env!("CARGO_PKG_VERSION")))
            .create(sink)
            .map_err(|e| write_error(file, e))?;
        Ok(CaptureWriter {
            inner,
            file: file.to_owned(),
            channels: BTreeMap::new(),
            schemas: BTreeMap::new(),
            log_time_offset_ns: 0,
            json: Vec::with_capacity(1024),
        })
    }

    /// From now on `log_time` = `t_ns` + `offset_ns` (a log on the UTC axis: the offset is the
    /// realtime clock minus the vehicle clock); 0, the default, is the contract's `t_ns`.
    pub fn set_log_time_offset(&mut self, offset_ns: u64) {
        self.log_time_offset_ns = offset_ns;
    }

    /// Writes `msg` on `topic` with `log_time` = `publish_time` = `t_ns` (a capture).
    pub fn write<T: Message>(&mut self, topic: &str, msg: &T) -> Result<(), CaptureError> {
        self.write_at(topic, msg, msg.t_ns())
    }

    /// Writes `msg` on `topic` with `log_time` = `t_ns` (plus the offset, if one is set) and
    /// the given `publish_time` (a log).
    pub fn write_at<T: Message>(
        &mut self,
        topic: &str,
        msg: &T,
        publish_time_ns: u64,
    ) -> Result<(), CaptureError> {
        msg.write_json(&mut self.json)
            .map_err(|e| CaptureError::Write {
                file: self.file.clone(),
                reason: e.to_string(),
            })?;
        let (channel_id, sequence) = self.channel::<T>(topic)?;
        self.inner
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence,
                    log_time: msg.t_ns().saturating_add(self.log_time_offset_ns),
                    publish_time: publish_time_ns,
                },
                &self.json,
            )
            .map_err(|e| write_error(&self.file, e))
    }

    /// Writes a metadata record (e.g. the scenario and seed of a simulated capture).
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), CaptureError> {
        self.inner
            .write_metadata(&mcap::records::Metadata {
                name: name.to_owned(),
                metadata: entries,
            })
            .map_err(|e| write_error(&self.file, e))
    }

    /// Closes the current chunk so that everything written so far survives a crash.
    pub fn flush(&mut self) -> Result<(), CaptureError> {
        self.inner.flush().map_err(|e| write_error(&self.file, e))
    }

    /// Writes the summary, indexes and footer.
    pub fn finish(mut self) -> Result<W, CaptureError> {
        self.inner
            .finish()
            .map_err(|e| write_error(&self.file, e))?;
        Ok(self.inner.into_inner())
    }

    fn channel<T: Message>(&mut self, topic: &str) -> Result<(u16, u32), CaptureError> {
        if let Some((id, seq)) = self.channels.get_mut(topic) {
            let out = (*id, *seq);
            *seq = seq.wrapping_add(1);
            return Ok(out);
        }
        let schema_id =
            match self.schemas.get(T::SCHEMA_NAME) {
                Some(id) => *id,
                None => {
                    let schema = serde_json::to_vec_pretty(&<T as Message>::schema_json())
                        .map_err(|e| CaptureError::Write {
                            file: self.file.clone(),
                            reason: e.to_string(),
                        })?;
                    let id = self
                        .inner
                        .add_schema(T::SCHEMA_NAME, "jsonschema", &schema)
                        .map_err(|e| write_error(&self.file, e))?;
                    self.schemas.insert(T::SCHEMA_NAME, id);
                    id
                }
            };
        let id = self
            .inner
            .add_channel(schema_id, topic, "json", &BTreeMap::new())
            .map_err(|e| write_error(&self.file, e))?;
        self.channels.insert(topic.to_owned(), (id, 1));
        Ok((id, 0))
    }
}

/// What the MCAP library said, with the OS error of an I/O failure (its own message omits it).
fn mcap_reason(e: &mcap::McapError) -> String {
    match e {
        mcap::McapError::Io(io) => io.to_string(),
        other => other.to_string(),
    }
}

fn mcap_error(file: &str, messages: usize, e: mcap::McapError) -> CaptureError {
    CaptureError::Mcap {
        file: file.to_owned(),
        messages,
        reason: mcap_reason(&e),
    }
}

fn write_error(file: &str, e: mcap::McapError) -> CaptureError {
    CaptureError::Write {
        file: file.to_owned(),
        reason: mcap_reason(&e),
    }
}

/// One message of a capture.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Its topic.
    pub topic: String,
    /// MCAP `log_time`, ns: `t_ns` in a capture; in a log written with `--log-time utc`,
    /// `t_ns` plus the offset its `heliwind.time` record gives.
    pub log_time: u64,
    /// MCAP `publish_time`, ns.
    pub publish_time: u64,
    /// MCAP `sequence` of its channel.
    pub sequence: u32,
    /// The decoded message.
    pub message: AnyMessage,
}

/// A capture or log read into memory, in file order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Capture {
    /// Every message heliwind knows, in file order.
    pub records: Vec<Record>,
    /// Topics present with a schema heliwind does not know (ignored), and their message counts.
    pub ignored: BTreeMap<String, usize>,
    /// The file's metadata records, in file order (heliwind writes each entry's value as a
    /// JSON document).
    pub metadata: Vec<MetadataRecord>,
}

impl Capture {
    /// Messages on `topic`.
    pub fn on<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a Record> + 'a {
        self.records.iter().filter(move |r| r.topic == topic)
    }

    /// Count of messages per topic.
    pub fn counts(&self) -> BTreeMap<String, usize> {
        let mut out = BTreeMap::new();
        for r in &self.records {
            *out.entry(r.topic.clone()).or_insert(0) += 1;
        }
        out
    }

    /// The typed messages on `topic` (those of type `T`).
    pub fn messages<T: Message + TryFrom<AnyMessage>>(&self, topic: &str) -> Vec<T> {
        self.on(topic)
            .filter_map(|r| T::try_from(r.message).ok())
            .collect()
    }

    /// Checks that every raw input topic of the contract is present.
    pub fn require_raw_inputs(&self, file: &str) -> Result<(), CaptureError> {
        for topic in topics::RAW_INPUTS {
            if self.on(topic).next().is_none() {
                return Err(CaptureError::MissingTopic {
                    file: file.to_owned(),
                    topic: topic.to_owned(),
                });
            }
        }
        Ok(())
    }
}

/// An MCAP metadata record: its name and its entries.
pub type MetadataRecord = (String, BTreeMap<String, String>);

/// Reads a whole capture; any structural or decoding problem is an error.
pub fn read_capture(path: &Path) -> Result<Capture, CaptureError> {
    let (capture, problem) = read_capture_lenient(path)?;
    match problem {
        Some(e) => Err(e),
        None => Ok(capture),
    }
}

/// The messages of an in-memory MCAP file, in file order, with the checks of
/// `mcap::MessageStream` (schemas and channels linked, conflicting redefinitions refused). Unlike
/// it, every record's length (inside chunks too) is bounded by [`MAX_EXPANSION`] times the
/// file's size, and a schema or channel record whose length-prefixed fields do not fit in the
/// record is damage — the MCAP parser would reserve the prefix's length first, so one corrupt
/// byte could make it allocate gigabytes (found by the fuzz tests). Records other than schemas,
/// channels and messages are not parsed.
struct Messages<R: Read> {
    reader: mcap::sans_io::LinearReader,
    channels: mcap::read::ChannelAccumulator<'static>,
    source: R,
    past_data_end: bool,
    done: bool,
    /// The metadata records met so far.
    metadata: Vec<MetadataRecord>,
}

impl<R: Read> Messages<R> {
    /// The messages of the MCAP file `source`, `len` bytes long.
    fn new(source: R, len: u64) -> Self {
        let limit = MAX_EXPANSION.saturating_mul(len);
        let options = mcap::sans_io::LinearReaderOptions::default()
            .with_emit_chunks(false)
            .with_record_length_limit(usize::try_from(limit).unwrap_or(usize::MAX));
        Messages {
            reader: mcap::sans_io::LinearReader::new_with_options(options),
            channels: mcap::read::ChannelAccumulator::default(),
            source,
            past_data_end: false,
            done: false,
            metadata: Vec::new(),
        }
    }

    fn next_inner(&mut self) -> Option<Result<mcap::Message<'static>, mcap::McapError>> {
        use mcap::records::{Record, op};
        use mcap::sans_io::LinearReadEvent;
        loop {
            let event = match self.reader.next_event()? {
                Ok(event) => event,
                Err(e) => return Some(Err(e)),
            };
            let (opcode, data) = match event {
                LinearReadEvent::ReadRequest(need) => {
                    let n = loop {
                        match self.source.read(self.reader.insert(need)) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            Err(e) => return Some(Err(mcap::McapError::Io(e))),
                        }
                    };
                    self.reader.notify_read(n);
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data),
            };
            if opcode == op::DATA_END {
                // The summary repeats schemas and channels: read on to the end magic (a cut
                // summary is still reported) without parsing.
                self.past_data_end = true;
                continue;
            }
            if self.past_data_end
                || ![op::SCHEMA, op::CHANNEL, op::MESSAGE, op::METADATA].contains(&opcode)
            {
                continue;
            }
            if !length_prefixes_fit(opcode, data) {
                return Some(Err(mcap::McapError::UnexpectedEoc));
            }
            match mcap::read::parse_record(opcode, data) {
                Err(e) => return Some(Err(e)),
                Ok(Record::Schema { header, data }) => {
                    if let Err(e) = self.channels.add_schema_from_slice(header, &data) {
                        return Some(Err(e));
                    }
                }
                Ok(Record::Channel(channel)) => {
                    if let Err(e) = self.channels.add_channel(channel) {
                        return Some(Err(e));
                    }
                }
                Ok(Record::Metadata(m)) => self.metadata.push((m.name, m.metadata)),
                Ok(Record::Message { header, data }) => {
                    let Some(channel) = self.channels.get(header.channel_id) else {
                        return Some(Err(mcap::McapError::UnknownChannel(
                            header.sequence,
                            header.channel_id,
                        )));
                    };
                    return Some(Ok(mcap::Message {
                        channel,
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: std::borrow::Cow::Owned(data.into_owned()),
                    }));
                }
                Ok(_) => {}
            }
        }
    }
}

impl<R: Read> Iterator for Messages<R> {
    type Item = Result<mcap::Message<'static>, mcap::McapError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let item = self.next_inner();
        if !matches!(item, Some(Ok(_))) {
            self.done = true;
        }
        item
    }
}

/// Whether the length-prefixed fields of a schema, channel or metadata record lie inside the
/// record: schema `id:u16 name:str encoding:str data:bytes`, channel `id:u16 schema_id:u16
/// topic:str message_encoding:str metadata:map<str,str>`, metadata `name:str
/// metadata:map<str,str>` (each `str`, `bytes` and `map` a u32 length, the map's holding `str`
/// pairs).
fn length_prefixes_fit(opcode: u8, data: &[u8]) -> bool {
    use mcap::records::op;
    /// Skips a u32-length-prefixed field at `*at`; false when it does not fit in `data`.
    fn field(data: &[u8], at: &mut usize) -> Option<usize> {
        let len_bytes: [u8; 4] = data.get(*at..*at + 4)?.try_into().ok()?;
        let len = u32::from_le_bytes(len_bytes) as usize;
        let start = *at + 4;
        let end = start.checked_add(len).filter(|e| *e <= data.len())?;
        *at = end;
        Some(start)
    }
    let check = || -> Option<()> {
        match opcode {
            op::SCHEMA => {
                let mut at = 2;
                for _ in 0..3 {
                    field(data, &mut at)?;
                }
            }
            op::CHANNEL | op::METADATA => {
                let mut at = if opcode == op::CHANNEL { 4 } else { 0 };
                let strings = if opcode == op::CHANNEL { 2 } else { 1 };
                for _ in 0..strings {
                    field(data, &mut at)?;
                }
                let start = field(data, &mut at)?;
                let map = &data[start..at];
                let mut m = 0;
                while m < map.len() {
                    field(map, &mut m)?;
                    field(map, &mut m)?;
                }
            }
            _ => {}
        }
        Some(())
    };
    check().is_some()
}

/// Reads a capture as far as it is readable: the messages up to the first structural problem,
/// and that problem. Decoding errors (a message lacking a field, a wrong schema) and a file that
/// is no MCAP at all are still returned as `Err`: they are bad input, not damage.
pub fn read_capture_lenient(path: &Path) -> Result<(Capture, Option<CaptureError>), CaptureError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|error| CaptureError::Io {
        file: file.clone(),
        error,
    })?;
    read_capture_bytes(&bytes, &file)
}

/// [`read_capture_lenient`] on bytes in memory; `file` names them in errors.
pub fn read_capture_bytes(
    bytes: &[u8],
    file: &str,
) -> Result<(Capture, Option<CaptureError>), CaptureError> {
    read_capture_bytes_from(bytes, file, 0..u64::MAX)
        .map(|(capture, problem, _)| (capture, problem))
}

/// The earliest message time of an MCAP file, from its summary's statistics record, without
/// reading the messages; `None` when the file has no summary or no statistics.
pub fn first_log_time(bytes: &[u8]) -> Option<u64> {
    mcap::Summary::read(bytes)
        .ok()
        .flatten()?
        .stats
        .map(|s| s.message_start_time)
}

/// Like [`read_capture_bytes`], but only the messages whose `log_time` is in `window` are
/// decoded; those before it are counted (the third value), those after it left out: a
/// restarted player skips what is already past without paying for it, and decodes the near
/// future first. By the contract `log_time` is the message's `t_ns` in a capture; the caller
/// checks that the decoded ones agree.
pub fn read_capture_bytes_from(
    bytes: &[u8],
    file: &str,
    window: std::ops::Range<u64>,
) -> Result<(Capture, Option<CaptureError>, u64), CaptureError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(CaptureError::NotMcap {
            file: file.to_owned(),
        });
    }
    let mut records = Vec::new();
    let visited = visit(
        bytes,
        bytes.len() as u64,
        file,
        window,
        &mut |_, _| true,
        |r| {
            records.push(r);
            ControlFlow::Continue(())
        },
    )?;
    let capture = Capture {
        records,
        ignored: visited.ignored,
        metadata: visited.metadata,
    };
    Ok((capture, visited.problem, visited.skipped))
}

/// What a streaming pass over a capture met besides the records it handed over.
#[derive(Debug, Default)]
pub struct Streamed {
    /// Messages per topic, decoded or not.
    pub counts: BTreeMap<String, usize>,
    /// Topics with a schema heliwind does not know, and their message counts.
    pub ignored: BTreeMap<String, usize>,
    /// The file's metadata records, in file order.
    pub metadata: Vec<MetadataRecord>,
}

/// Reads a capture or log one record at a time, handing each message of a topic that `decode`
/// accepts to `each` in file order (the others are counted, not decoded), with the checks of
/// [`read_capture`]: any structural or decoding problem is an error, after the records before
/// it were handed over. Memory does not grow with the file: one chunk is held at a time.
pub fn stream_capture(
    path: &Path,
    decode: &dyn Fn(&str) -> bool,
    mut each: impl FnMut(Record),
) -> Result<Streamed, CaptureError> {
    stream_capture_where(path, &mut |topic, _| decode(topic), |record| {
        each(record);
        ControlFlow::Continue(())
    })
}

/// [`stream_capture`] with the choice made per message: `decode(topic, log_time)` says whether
/// it is decoded, and `each` may end the pass early ([`ControlFlow::Break`]; what was read is
/// then returned as if the file ended there).
pub fn stream_capture_where(
    path: &Path,
    decode: &mut dyn FnMut(&str, u64) -> bool,
    each: impl FnMut(Record) -> ControlFlow<()>,
) -> Result<Streamed, CaptureError> {
    let (mut handle, len, file) = open_for_reading(path)?;
    let io = io_error(&file);
    let mut magic = [0u8; 8];
    let starts = handle.read_exact(&mut magic).is_ok() && magic.starts_with(mcap::MAGIC);
    if !starts {
        return Err(CaptureError::NotMcap {
            file: file.to_owned(),
        });
    }
    handle.rewind().map_err(io)?;
    let visited = visit(
        BufReader::new(handle),
        len,
        &file,
        0..u64::MAX,
        decode,
        each,
    )?;
    match visited.problem {
        Some(e) => Err(e),
        None => Ok(Streamed {
            counts: visited.counts,
            ignored: visited.ignored,
            metadata: visited.metadata,
        }),
    }
}

/// Opens `path` for reading: the handle, the file's length, and its name for errors.
fn open_for_reading(path: &Path) -> Result<(File, u64, String), CaptureError> {
    let file = path.display().to_string();
    let opened = File::open(path).and_then(|h| Ok((h.metadata()?.len(), h)));
    match opened {
        Ok((len, handle)) => Ok((handle, len, file)),
        Err(error) => Err(CaptureError::Io { file, error }),
    }
}

/// An I/O error on `file` as a [`CaptureError`].
fn io_error(file: &str) -> impl Fn(std::io::Error) -> CaptureError + '_ {
    move |error| CaptureError::Io {
        file: file.to_owned(),
        error,
    }
}

/// What the summary section of a capture says before any message is read.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CaptureIndex {
    /// Messages per topic (of every channel on it), from the statistics record.
    pub counts: BTreeMap<String, u64>,
    /// The earliest message `log_time`, ns.
    pub first_log_time: u64,
}

/// Reads the summary section of the MCAP file at `path` — it seeks to the end, reads no
/// message — for the messages per topic and the first message time of its statistics. `None`
/// when the file has no summary, a summary without statistics, or one that does not parse (a
/// file cut short has none: its messages are then read to find where it ends). The summary's
/// records are bounded by the file's size.
///
/// # Errors
/// The file cannot be opened or read.
pub fn read_index(path: &Path) -> Result<Option<CaptureIndex>, CaptureError> {
    use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    let (mut handle, len, file) = open_for_reading(path)?;
    let io = &io_error(&file);
    let options = SummaryReaderOptions::default()
        .with_file_size(len)
        .with_record_length_limit(usize::try_from(len).unwrap_or(usize::MAX));
    let mut reader = SummaryReader::new_with_options(options);
    while let Some(event) = reader.next_event() {
        match event {
            Ok(SummaryReadEvent::ReadRequest(n)) => {
                let read = handle.read(reader.insert(n)).map_err(io)?;
                reader.notify_read(read);
            }
            Ok(SummaryReadEvent::SeekRequest(to)) => {
                let at = handle.seek(to).map_err(io)?;
                reader.notify_seeked(at);
            }
            Err(_) => return Ok(None),
        }
    }
    let Some(summary) = reader.finish() else {
        return Ok(None);
    };
    let Some(stats) = summary.stats else {
        return Ok(None);
    };
    let mut counts = BTreeMap::new();
    for (id, n) in &stats.channel_message_counts {
        let Some(channel) = summary.channels.get(id) else {
            return Ok(None);
        };
        *counts.entry(channel.topic.clone()).or_insert(0) += n;
    }
    Ok(Some(CaptureIndex {
        counts,
        first_log_time: stats.message_start_time,
    }))
}

/// The messages of `topics` only, read in one streaming pass (the others are counted, not
/// decoded or kept), with the file's metadata: what an analysis of a few topics needs, in a
/// fraction of [`read_capture`]'s memory.
pub fn read_topics(path: &Path, topics: &[&str]) -> Result<Capture, CaptureError> {
    let mut records = Vec::new();
    let streamed = stream_capture(path, &|t| topics.contains(&t), |r| records.push(r))?;
    Ok(Capture {
        records,
        ignored: streamed.ignored,
        metadata: streamed.metadata,
    })
}

/// One pass of the reader: each decoded record in `window` to `each`.
struct Visited {
    ignored: BTreeMap<String, usize>,
    metadata: Vec<MetadataRecord>,
    /// The structural problem the pass stopped at, if any.
    problem: Option<CaptureError>,
    skipped: u64,
    /// Records handed over.
    records: usize,
    /// Messages per topic in the window, decoded or not.
    counts: BTreeMap<String, usize>,
}

fn visit<R: Read>(
    source: R,
    len: u64,
    file: &str,
    window: std::ops::Range<u64>,
    decode: &mut dyn FnMut(&str, u64) -> bool,
    mut each: impl FnMut(Record) -> ControlFlow<()>,
) -> Result<Visited, CaptureError> {
    let mut visited = Visited {
        ignored: BTreeMap::new(),
        metadata: Vec::new(),
        problem: None,
        skipped: 0,
        records: 0,
        counts: BTreeMap::new(),
    };
    let mut stream = Messages::new(source, len);
    let mut per_topic: BTreeMap<String, usize> = BTreeMap::new();
    let mut expanded: u64 = 0;
    let expansion_limit = MAX_EXPANSION.saturating_mul(len);
    for item in stream.by_ref() {
        let message = match item {
            Ok(m) => m,
            Err(e) => {
                visited.problem = Some(mcap_error(file, visited.records, e));
                break;
            }
        };
        if message.log_time < window.start {
            visited.skipped += 1;
            continue;
        }
        // `..u64::MAX` is the whole file.
        if message.log_time >= window.end && window.end != u64::MAX {
            continue;
        }
        expanded += message.data.len() as u64 + message.channel.topic.len() as u64;
        if expanded > expansion_limit {
            visited.problem = Some(CaptureError::Mcap {
                file: file.to_owned(),
                messages: visited.records,
                reason: format!(
                    "its messages decompress to more than {MAX_EXPANSION}× the file's size (corrupt, or built to exhaust memory)"
                ),
            });
            break;
        }
        let topic = message.channel.topic.clone();
        let index = {
            let count = per_topic.entry(topic.clone()).or_insert(0);
            *count += 1;
            *count - 1
        };
        let schema_name = message.channel.schema.as_ref().map(|s| s.name.clone());
        if let Some(expected) = topics::schema_of(&topic)
            && let Some(found) = &schema_name
            && found != expected
        {
            return Err(CaptureError::WrongSchema {
                file: file.to_owned(),
                topic,
                found: found.clone(),
                expected: expected.to_owned(),
            });
        }
        match visited.counts.get_mut(&topic) {
            Some(n) => *n += 1,
            None => {
                visited.counts.insert(topic.clone(), 1);
            }
        }
        if !decode(&topic, message.log_time) {
            continue;
        }
        let Some(schema) = schema_name
            .as_deref()
            .or_else(|| topics::schema_of(&topic))
            .map(str::to_owned)
        else {
            *visited.ignored.entry(topic).or_insert(0) += 1;
            continue;
        };
        match AnyMessage::decode(&schema, &message.data) {
            None => {
                *visited.ignored.entry(topic).or_insert(0) += 1;
            }
            Some(Err(e)) => {
                return Err(CaptureError::Decode {
                    file: file.to_owned(),
                    topic,
                    index,
                    reason: e.to_string(),
                });
            }
            Some(Ok(decoded)) => {
                visited.records += 1;
                let flow = each(Record {
                    topic,
                    log_time: message.log_time,
                    publish_time: message.publish_time,
                    sequence: message.sequence,
                    message: decoded,
                });
                if flow.is_break() {
                    break;
                }
            }
        }
    }
    visited.metadata = std::mem::take(&mut stream.metadata);
    Ok(visited)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn sample_capture() -> Vec<u8> {
        let mut w = CaptureWriter::new(Cursor::new(Vec::new()), "mem").unwrap();
        for i in 0..100u64 {
            let imu = Imu {
                t_ns: i * 5_000_000,
                gyro_radps: [0.01, 0.0, 0.0],
                accel_mps2: [0.0, 0.0, -9.81],
                ..Default::default()
            };
            w.write("/sensors/imu", &imu).unwrap();
            if i % 4 == 0 {
                let ins = Ins {
                    t_ns: i * 5_000_000,
                    ..Default::default()
                };
                w.write("/sensors/ins", &ins).unwrap();
            }
        }
        w.finish().unwrap().into_inner()
    }

    #[test]
    fn a_streamed_capture_hands_over_the_decoded_topics_in_order_and_counts_every_topic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.mcap");
        std::fs::write(&path, sample_capture()).unwrap();
        let whole = read_capture(&path).unwrap();
        let mut handed = Vec::new();
        let streamed = stream_capture(&path, &|t| t == "/sensors/ins", |r| handed.push(r)).unwrap();
        assert_eq!(streamed.counts, whole.counts());
        assert_eq!(
            streamed.counts,
            BTreeMap::from([("/sensors/imu".into(), 100), ("/sensors/ins".into(), 25)])
        );
        let ins: Vec<Record> = whole.on("/sensors/ins").cloned().collect();
        assert_eq!(handed, ins);

        // A file that is not MCAP, and one cut short, are errors naming the file.
        std::fs::write(&path, b"not an mcap file").unwrap();
        let e = stream_capture(&path, &|_| true, |_| {}).unwrap_err();
        assert!(matches!(e, CaptureError::NotMcap { .. }), "{e}");
        let bytes = sample_capture();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let e = stream_capture(&path, &|_| true, |_| {}).unwrap_err();
        assert!(e.to_string().contains("c.mcap"), "{e}");
    }

    #[test]
    fn a_window_of_a_capture_decodes_only_its_time_and_counts_what_came_before() {
        let bytes = sample_capture();
        assert_eq!(first_log_time(&bytes), Some(0));
        // IMU every 5 ms, INS every 20 ms; the window [100 ms, 200 ms).
        let (cap, problem, before) =
            read_capture_bytes_from(&bytes, "mem", 100_000_000..200_000_000).unwrap();
        assert!(problem.is_none());
        assert_eq!(before, 20 + 5);
        assert_eq!(cap.records.len(), 20 + 5);
        assert!(
            cap.records
                .iter()
                .all(|r| (100_000_000..200_000_000).contains(&r.message.t_ns()))
        );
        let (all, _, none) = read_capture_bytes_from(&bytes, "mem", 0..u64::MAX).unwrap();
        assert_eq!((all.records.len(), none), (125, 0));
    }

    #[test]
    fn a_written_capture_reads_back_identically() {
        let bytes = sample_capture();
        let (cap, problem) = read_capture_bytes(&bytes, "mem").unwrap();
        assert!(problem.is_none());
        assert_eq!(cap.on("/sensors/imu").count(), 100);
        assert_eq!(cap.on("/sensors/ins").count(), 25);
        for r in &cap.records {
            assert_eq!(r.log_time, r.message.t_ns());
        }
        let imu: Vec<Imu> = cap.messages("/sensors/imu");
        assert_eq!(imu[3].t_ns, 15_000_000);
        assert_eq!(imu[3].accel_mps2, [0.0, 0.0, -9.81]);
    }

    #[test]
    fn a_file_that_is_not_mcap_is_an_error_not_damage() {
        let err = read_capture_bytes(b"name = \"a vehicle file\"\n", "v.toml").unwrap_err();
        assert!(matches!(err, CaptureError::NotMcap { .. }), "{err:?}");
        assert!(
            err.to_string().starts_with("v.toml: not an MCAP file"),
            "{err}"
        );
    }

    #[test]
    fn a_full_disk_says_no_space_left_with_the_path() {
        // /dev/full accepts the open and fails every write with ENOSPC.
        let full = Path::new("/dev/full");
        assert!(full.exists(), "the test needs /dev/full (Linux)");
        let mut w = CaptureWriter::create(full).unwrap();
        let imu = Imu::default();
        let err = (0..100_000)
            .find_map(|_| w.write("/sensors/imu", &imu).err())
            .or_else(|| w.finish().err())
            .expect("writing to /dev/full must fail");
        let text = err.to_string();
        assert!(text.starts_with("/dev/full: cannot write: "), "{text}");
        assert!(text.contains("No space left on device"), "{text}");
    }

    #[test]
    fn a_truncated_capture_reads_up_to_the_damage() {
        let bytes = sample_capture();
        let cut = &bytes[..bytes.len() / 2];
        let (_cap, problem) = read_capture_bytes(cut, "cut.mcap").unwrap();
        let problem = problem.expect("truncation must be reported");
        assert!(problem.to_string().contains("cut.mcap"), "{problem}");
    }
}
