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
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use crate::messages::{
    Air, Anemometer, Controls, EstimatorState, Health, Imu, Ins, Message, NotchStatus, Progress,
    RotorSpeed, TruthState, TruthWind, WindEstimate, WindReport,
};
use crate::topics;

/// Chunks are closed at this uncompressed size; the logger also closes them on a timer.
pub const CHUNK_SIZE_BYTES: u64 = 256 * 1024;

/// A capture or log that could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CaptureError {
    /// The file could not be opened, read or written.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// Why.
        #[source]
        source: std::io::Error,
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
                    return Some(serde_json::from_slice::<$variant>(json).map(AnyMessage::$variant));
                } )*
                None
            }

            /// The message's `t_ns`.
            pub fn t_ns(&self) -> u64 {
                match self { $(AnyMessage::$variant(m) => m.t_ns()),* }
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
        let handle = File::create(path).map_err(|source| CaptureError::Io {
            file: file.clone(),
            source,
        })?;
        CaptureWriter::new(BufWriter::new(handle), &file)
    }
}

impl<W: Write + Seek> CaptureWriter<W> {
    /// Writes to any seekable sink; `file` names it in errors.
    pub fn new(sink: W, file: &str) -> Result<Self, CaptureError> {
        let inner = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE_BYTES))
            // Multi-threaded zstd was measured slower on the 2-core target; one thread.
            .compression_threads(0)
            .profile("")
            .library(concat!("heliwind/", env!("CARGO_PKG_VERSION")))
            .create(sink)
            .map_err(|e| mcap_error(file, 0, e))?;
        Ok(CaptureWriter {
            inner,
            file: file.to_owned(),
            channels: BTreeMap::new(),
            schemas: BTreeMap::new(),
        })
    }

    /// Writes `msg` on `topic` with `log_time` = `publish_time` = `t_ns` (a capture).
    pub fn write<T: Message>(&mut self, topic: &str, msg: &T) -> Result<(), CaptureError> {
        self.write_at(topic, msg, msg.t_ns())
    }

    /// Writes `msg` on `topic` with `log_time` = `t_ns` and the given `publish_time` (a log).
    pub fn write_at<T: Message>(
        &mut self,
        topic: &str,
        msg: &T,
        publish_time_ns: u64,
    ) -> Result<(), CaptureError> {
        let json = serde_json::to_vec(msg).map_err(|e| CaptureError::Io {
            file: self.file.clone(),
            source: std::io::Error::other(e),
        })?;
        let (channel_id, sequence) = self.channel::<T>(topic)?;
        self.inner
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence,
                    log_time: msg.t_ns(),
                    publish_time: publish_time_ns,
                },
                &json,
            )
            .map_err(|e| mcap_error(&self.file, 0, e))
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
            .map_err(|e| mcap_error(&self.file, 0, e))
    }

    /// Closes the current chunk so that everything written so far survives a crash.
    pub fn flush(&mut self) -> Result<(), CaptureError> {
        self.inner.flush().map_err(|e| mcap_error(&self.file, 0, e))
    }

    /// Writes the summary, indexes and footer.
    pub fn finish(mut self) -> Result<W, CaptureError> {
        self.inner
            .finish()
            .map_err(|e| mcap_error(&self.file, 0, e))?;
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
                        .map_err(|e| CaptureError::Io {
                            file: self.file.clone(),
                            source: std::io::Error::other(e),
                        })?;
                    let id = self
                        .inner
                        .add_schema(T::SCHEMA_NAME, "jsonschema", &schema)
                        .map_err(|e| mcap_error(&self.file, 0, e))?;
                    self.schemas.insert(T::SCHEMA_NAME, id);
                    id
                }
            };
        let id = self
            .inner
            .add_channel(schema_id, topic, "json", &BTreeMap::new())
            .map_err(|e| mcap_error(&self.file, 0, e))?;
        self.channels.insert(topic.to_owned(), (id, 1));
        Ok((id, 0))
    }
}

fn mcap_error(file: &str, messages: usize, e: mcap::McapError) -> CaptureError {
    CaptureError::Mcap {
        file: file.to_owned(),
        messages,
        reason: e.to_string(),
    }
}

/// One message of a capture.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Its topic.
    pub topic: String,
    /// MCAP `log_time` (= `t_ns`), ns.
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

/// Reads a whole capture; any structural or decoding problem is an error.
pub fn read_capture(path: &Path) -> Result<Capture, CaptureError> {
    let (capture, problem) = read_capture_lenient(path)?;
    match problem {
        Some(e) => Err(e),
        None => Ok(capture),
    }
}

/// Reads a capture as far as it is readable: the messages up to the first structural problem,
/// and that problem. Decoding errors (a message lacking a field, a wrong schema) are still
/// returned as `Err`: they are bad input, not damage.
pub fn read_capture_lenient(path: &Path) -> Result<(Capture, Option<CaptureError>), CaptureError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| CaptureError::Io {
        file: file.clone(),
        source,
    })?;
    read_capture_bytes(&bytes, &file)
}

/// [`read_capture_lenient`] on bytes in memory; `file` names them in errors.
pub fn read_capture_bytes(
    bytes: &[u8],
    file: &str,
) -> Result<(Capture, Option<CaptureError>), CaptureError> {
    let mut capture = Capture::default();
    let stream = match mcap::MessageStream::new(bytes) {
        Ok(s) => s,
        Err(e) => return Ok((capture, Some(mcap_error(file, 0, e)))),
    };
    let mut per_topic: BTreeMap<String, usize> = BTreeMap::new();
    for item in stream {
        let message = match item {
            Ok(m) => m,
            Err(e) => {
                let n = capture.records.len();
                return Ok((capture, Some(mcap_error(file, n, e))));
            }
        };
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
        let Some(schema) = schema_name
            .as_deref()
            .or_else(|| topics::schema_of(&topic))
            .map(str::to_owned)
        else {
            *capture.ignored.entry(topic).or_insert(0) += 1;
            continue;
        };
        match AnyMessage::decode(&schema, &message.data) {
            None => {
                *capture.ignored.entry(topic).or_insert(0) += 1;
            }
            Some(Err(e)) => {
                return Err(CaptureError::Decode {
                    file: file.to_owned(),
                    topic,
                    index,
                    reason: e.to_string(),
                });
            }
            Some(Ok(decoded)) => capture.records.push(Record {
                topic,
                log_time: message.log_time,
                publish_time: message.publish_time,
                sequence: message.sequence,
                message: decoded,
            }),
        }
    }
    Ok((capture, None))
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
    fn a_truncated_capture_reads_up_to_the_damage() {
        let bytes = sample_capture();
        let cut = &bytes[..bytes.len() / 2];
        let (_cap, problem) = read_capture_bytes(cut, "cut.mcap").unwrap();
        let problem = problem.expect("truncation must be reported");
        assert!(problem.to_string().contains("cut.mcap"), "{problem}");
    }
}
