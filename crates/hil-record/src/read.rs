//! Reading a recording back: every record in file order, tolerant of a cut file (it reads up
//! to the last whole record and says where it stopped), strict about a foreign or corrupt one.

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{RUN_METADATA, SUMMARY_METADATA};

/// Why a file could not be read as a recording.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not an MCAP file (no MCAP magic at the start).
    #[error("{path} is not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// An MCAP file, but not a hil-cli recording.
    #[error(
        "{path} is an MCAP file but not a hil-cli recording (no `{RUN_METADATA}` metadata record)"
    )]
    Foreign {
        /// The file.
        path: PathBuf,
    },
    /// A record could not be decoded before anything useful was read.
    #[error("{path} is corrupt: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// A message does not decode against its channel's schema.
    #[error("{path}: message {index} on {topic} does not decode: {message}")]
    BadMessage {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's index on its channel.
        index: usize,
        /// The decoder's message.
        message: String,
    },
}

/// A channel of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    /// Channel id.
    pub id: u16,
    /// Topic.
    pub topic: String,
    /// Message encoding (`json`, `protobuf`).
    pub message_encoding: String,
    /// Schema name (empty: none).
    pub schema_name: String,
    /// Schema encoding (`jsonschema`, `protobuf`).
    pub schema_encoding: String,
    /// Schema data.
    pub schema_data: Vec<u8>,
}

/// One message.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedMessage {
    /// Channel id.
    pub channel_id: u16,
    /// Sequence number.
    pub sequence: u32,
    /// Log time, ns.
    pub log_time_ns: u64,
    /// Publish time, ns.
    pub publish_time_ns: u64,
    /// Payload.
    pub data: Vec<u8>,
}

/// A recording as read back.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// The run's description and config ([`RUN_METADATA`]).
    pub run: BTreeMap<String, String>,
    /// The summary ([`SUMMARY_METADATA`]); absent in a cut file.
    pub summary: Option<BTreeMap<String, String>>,
    /// Channels by id.
    pub channels: BTreeMap<u16, ChannelInfo>,
    /// Every message, in file order.
    pub messages: Vec<RecordedMessage>,
    /// Why reading stopped before the file's end (`None`: the file is complete).
    pub cut: Option<String>,
}

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// The largest uncompressed chunk read, bytes (the writer's chunks hold about 4 MiB).
pub const MAX_CHUNK_BYTES: usize = 1 << 28;

/// Every record of a file in order, chunks flattened. Each chunk's CRC is checked before any
/// of its records is read, and no record or chunk may claim more than [`MAX_CHUNK_BYTES`] (or
/// the file's size): a damaged chunk is an error, not garbage records or a huge allocation.
struct Records<'a> {
    buf: &'a [u8],
    at: usize,
    reader: LinearReader,
    done: bool,
}

impl<'a> Records<'a> {
    fn new(buf: &'a [u8]) -> Self {
        Records {
            buf,
            at: 0,
            reader: LinearReader::new_with_options(
                LinearReaderOptions::default()
                    .with_skip_end_magic(true)
                    .with_prevalidate_chunk_crcs(true)
                    .with_record_length_limit(MAX_CHUNK_BYTES.max(buf.len())),
            ),
            done: false,
        }
    }
}

impl Iterator for Records<'_> {
    type Item = mcap::McapResult<Record<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        loop {
            match self.reader.next_event()? {
                Ok(LinearReadEvent::ReadRequest(n)) => {
                    let n = n.min(self.buf.len() - self.at);
                    self.reader
                        .insert(n)
                        .copy_from_slice(&self.buf[self.at..self.at + n]);
                    self.reader.notify_read(n);
                    self.at += n;
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    return Some(mcap::parse_record(opcode, data).map(Record::into_owned));
                }
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

/// A recording being read: what its records so far hold.
struct Reading {
    /// The recording so far.
    rec: Recording,
    /// The schemas by id: name, encoding, data.
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    /// The MCAP footer was read.
    saw_footer: bool,
    /// The run's metadata record was read.
    saw_run: bool,
}

impl Reading {
    /// Takes one record: the run's and the summary's metadata, a schema, a channel (with its
    /// schema, read before it), a message, the footer; any other record is passed over.
    fn take(&mut self, r: Record<'static>) {
        let rec = &mut self.rec;
        match r {
            Record::Metadata(m) if m.name == RUN_METADATA => {
                rec.run = m.metadata;
                self.saw_run = true;
            }
            Record::Metadata(m) if m.name == SUMMARY_METADATA => rec.summary = Some(m.metadata),
            Record::Schema { header, data } => {
                self.schemas
                    .insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                let (name, enc, data) = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                rec.channels.insert(
                    c.id,
                    ChannelInfo {
                        id: c.id,
                        topic: c.topic,
                        message_encoding: c.message_encoding,
                        schema_name: name,
                        schema_encoding: enc,
                        schema_data: data,
                    },
                );
            }
            Record::Message { header, data } => rec.messages.push(RecordedMessage {
                channel_id: header.channel_id,
                sequence: header.sequence,
                log_time_ns: header.log_time,
                publish_time_ns: header.publish_time,
                data: data.into_owned(),
            }),
            Record::Footer(_) => self.saw_footer = true,
            _ => {}
        }
    }
}

impl Recording {
    /// Reads `path`.
    pub fn read(path: &Path) -> Result<Recording, ReadError> {
        let buf = std::fs::read(path).map_err(|source| ReadError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(path, &buf)
    }

    /// Reads a recording from its bytes (`path` names it in errors).
    pub fn from_bytes(path: &Path, buf: &[u8]) -> Result<Recording, ReadError> {
        if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
            return Err(ReadError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        let complete_magic = buf.len() >= 2 * MAGIC.len() && buf.ends_with(MAGIC);
        let mut reading = Reading {
            rec: Recording {
                path: path.to_path_buf(),
                run: BTreeMap::new(),
                summary: None,
                channels: BTreeMap::new(),
                messages: Vec::new(),
                cut: None,
            },
            schemas: BTreeMap::new(),
            saw_footer: false,
            saw_run: false,
        };
        for r in Records::new(buf) {
            match r {
                Ok(r) => reading.take(r),
                Err(e) => {
                    if !reading.saw_run {
                        return Err(ReadError::Corrupt {
                            path: path.to_path_buf(),
                            message: e.to_string(),
                        });
                    }
                    reading.rec.cut = Some(format!(
                        "the file is cut or damaged after {} messages: {e}",
                        reading.rec.messages.len()
                    ));
                    break;
                }
            }
        }
        let Reading {
            mut rec,
            saw_footer,
            saw_run,
            ..
        } = reading;
        if !saw_run {
            return Err(ReadError::Foreign {
                path: path.to_path_buf(),
            });
        }
        if rec.cut.is_none() && !(saw_footer && complete_magic) {
            rec.cut = Some(format!(
                "the file ends after {} messages without the MCAP footer (the run was cut)",
                rec.messages.len()
            ));
        }
        Ok(rec)
    }

    /// The channel of a topic.
    pub fn channel(&self, topic: &str) -> Option<&ChannelInfo> {
        self.channels.values().find(|c| c.topic == topic)
    }

    /// The messages of a topic, in order.
    pub fn messages_on<'a>(&'a self, topic: &str) -> impl Iterator<Item = &'a RecordedMessage> {
        let id = self.channel(topic).map(|c| c.id);
        self.messages
            .iter()
            .filter(move |m| Some(m.channel_id) == id)
    }

    /// The messages of a JSON topic, decoded.
    pub fn decode<T: serde::de::DeserializeOwned>(&self, topic: &str) -> Result<Vec<T>, ReadError> {
        self.messages_on(topic)
            .enumerate()
            .map(|(i, m)| {
                serde_json::from_slice(&m.data).map_err(|e| ReadError::BadMessage {
                    path: self.path.clone(),
                    topic: topic.to_string(),
                    index: i,
                    message: e.to_string(),
                })
            })
            .collect()
    }

    /// A value of the run's description.
    pub fn run_value(&self, key: &str) -> Option<&str> {
        self.run.get(key).map(String::as_str)
    }
}
