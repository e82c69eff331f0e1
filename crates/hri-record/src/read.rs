//! Reading a recording back: the channels and their counts, the decoded messages of a topic
//! (CDR for ROS 2 channels, JSON for JSON channels) and the metadata, through the bounded
//! reader [`crate::scan`] (every size read from the file is checked before it is used).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::msg::{decode_cdr, RosMessage, StringMsg};
use crate::scan::{walk, Budget, Record};
use crate::RecordError;

/// The default limit of [`Recording::open`] on the bytes a recording may take in memory (the
/// file and its decompressed chunks): 4 GiB. [`Recording::open_with_limit`] takes another
/// (e.g. the memory limit of `experiment::io::memory`).
pub const DEFAULT_READ_LIMIT: u64 = 4 << 30;

/// A channel of a recording as its summary describes it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Topic.
    pub topic: String,
    /// Schema name (the ROS 2 type for ROS 2 channels).
    pub schema: String,
    /// Schema encoding (`ros2msg`; `jsonschema` in recordings before issue 26).
    pub schema_encoding: String,
    /// Message encoding (`cdr`, `json`).
    pub message_encoding: String,
    /// Messages on the channel.
    pub count: u64,
}

/// A recording read into memory and checked: every record and chunk of the file was read
/// once at [`Recording::open`].
#[derive(Clone, Debug)]
pub struct Recording {
    path: PathBuf,
    bytes: Vec<u8>,
    limit: u64,
    /// Channels by id: topic, schema id, message encoding, message count.
    channels: BTreeMap<u16, (String, u16, String, u64)>,
    /// Schemas by id: name, encoding.
    schemas: BTreeMap<u16, (String, String)>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
}

impl Recording {
    /// Reads and checks `path` with the limit [`DEFAULT_READ_LIMIT`].
    pub fn open(path: &Path) -> Result<Recording, RecordError> {
        Recording::open_with_limit(path, DEFAULT_READ_LIMIT)
    }

    /// Reads and checks `path`: the file and its decompressed chunks may take at most `limit`
    /// bytes. A file that is not a complete MCAP recording, or whose sizes do not fit, is an
    /// error naming the file.
    pub fn open_with_limit(path: &Path, limit: u64) -> Result<Recording, RecordError> {
        let io = |e: std::io::Error| RecordError::Io {
            path: path.to_path_buf(),
            msg: e.to_string(),
        };
        let len = std::fs::metadata(path).map_err(io)?.len();
        let content = |msg: String| RecordError::Content {
            path: path.to_path_buf(),
            msg,
        };
        if len > limit {
            return Err(content(format!(
                "{len} bytes, above the read limit of {limit} bytes"
            )));
        }
        let bytes = std::fs::read(path).map_err(io)?;
        let mut r = Recording {
            path: path.to_path_buf(),
            bytes,
            limit,
            channels: BTreeMap::new(),
            schemas: BTreeMap::new(),
            metadata: BTreeMap::new(),
        };
        let (mut channels, mut schemas, mut metadata) =
            (BTreeMap::new(), BTreeMap::new(), BTreeMap::new());
        r.walk(&mut |rec| index(rec, &mut channels, &mut schemas, &mut metadata))?;
        r.channels = channels;
        r.schemas = schemas;
        r.metadata = metadata;
        Ok(r)
    }

    fn err(&self, msg: impl Into<String>) -> RecordError {
        RecordError::Content {
            path: self.path.clone(),
            msg: msg.into(),
        }
    }

    fn walk(
        &self,
        visit: &mut dyn FnMut(Record<'_>) -> Result<(), String>,
    ) -> Result<(), RecordError> {
        let mut budget = Budget::new(self.limit - self.bytes.len() as u64);
        walk(&self.bytes, &mut budget, visit).map_err(|e| self.err(format!("MCAP: {e}")))
    }

    /// The channels, sorted by topic.
    pub fn channels(&self) -> Result<Vec<ChannelInfo>, RecordError> {
        let mut out: Vec<ChannelInfo> = self
            .channels
            .values()
            .map(|(topic, schema_id, enc, count)| {
                let schema = self.schemas.get(schema_id);
                ChannelInfo {
                    topic: topic.clone(),
                    schema: schema.map(|s| s.0.clone()).unwrap_or_default(),
                    schema_encoding: schema.map(|s| s.1.clone()).unwrap_or_default(),
                    message_encoding: enc.clone(),
                    count: *count,
                }
            })
            .collect();
        out.sort_by(|a, b| a.topic.cmp(&b.topic));
        Ok(out)
    }

    /// The metadata record `name`.
    pub fn metadata(&self, name: &str) -> Result<BTreeMap<String, String>, RecordError> {
        self.metadata
            .get(name)
            .cloned()
            .ok_or_else(|| self.err(format!("no metadata record '{name}'")))
    }

    fn raw(&self, topic: &str, encoding: &str) -> Result<Vec<(u64, Vec<u8>)>, RecordError> {
        let ids: Vec<u16> = self
            .channels
            .iter()
            .filter(|(_, c)| c.0 == topic)
            .map(|(id, _)| *id)
            .collect();
        if ids.is_empty() {
            return Err(self.err(format!("no channel '{topic}'")));
        }
        for id in &ids {
            let enc = &self.channels[id].2;
            if enc != encoding {
                return Err(self.err(format!(
                    "{topic}: message encoding '{enc}', expected '{encoding}'"
                )));
            }
        }
        let mut out = Vec::new();
        self.walk(&mut |rec| {
            if let Record::Message {
                channel_id,
                log_time,
                data,
            } = rec
            {
                if ids.contains(&channel_id) {
                    out.push((log_time, data.to_vec()));
                }
            }
            Ok(())
        })?;
        Ok(out)
    }

    /// The messages of the ROS 2 channel `topic`, decoded as `T`, with their log times (ns).
    /// The channel's schema must be `T`'s type.
    pub fn messages<T: RosMessage>(&self, topic: &str) -> Result<Vec<(u64, T)>, RecordError> {
        if let Some(c) = self.channels()?.iter().find(|c| c.topic == topic) {
            if c.schema != T::TYPE_NAME {
                return Err(self.err(format!(
                    "{topic} carries {}, not {}",
                    c.schema,
                    T::TYPE_NAME
                )));
            }
        }
        self.raw(topic, "cdr")?
            .into_iter()
            .map(|(t, b)| {
                decode_cdr::<T>(&b)
                    .map(|m| (t, m))
                    .map_err(|e| self.err(format!("{topic} at {t} ns: {e}")))
            })
            .collect()
    }

    /// The JSON messages of `topic` with their log times (ns): the texts of a
    /// `std_msgs/msg/String` channel (as recordings write them), or a JSON channel's messages
    /// (as recordings before issue 26 wrote them).
    pub fn json(&self, topic: &str) -> Result<Vec<(u64, serde_json::Value)>, RecordError> {
        let parse = |t: u64, b: &[u8]| {
            serde_json::from_slice(b)
                .map(|v| (t, v))
                .map_err(|e| self.err(format!("{topic} at {t} ns: {e}")))
        };
        let cdr = self
            .channels()?
            .iter()
            .any(|c| c.topic == topic && c.message_encoding == "cdr");
        if cdr {
            return self
                .messages::<StringMsg>(topic)?
                .into_iter()
                .map(|(t, m)| parse(t, m.data.as_bytes()))
                .collect();
        }
        self.raw(topic, "json")?
            .into_iter()
            .map(|(t, b)| parse(t, &b))
            .collect()
    }
}

type Channels = BTreeMap<u16, (String, u16, String, u64)>;

/// Collects the channels (counting their messages), schemas and metadata of a walk; a message
/// on an unknown channel, a channel of an unknown schema or a channel id reused for another
/// channel is an error.
fn index(
    rec: Record<'_>,
    channels: &mut Channels,
    schemas: &mut BTreeMap<u16, (String, String)>,
    metadata: &mut BTreeMap<String, BTreeMap<String, String>>,
) -> Result<(), String> {
    match rec {
        Record::Schema { id, name, encoding } => {
            if let Some(old) = schemas.get(&id) {
                if old.0 != name || old.1 != encoding {
                    return Err(format!("schema id {id} is '{}' and '{name}'", old.0));
                }
            }
            schemas.insert(id, (name, encoding));
        }
        Record::Channel {
            id,
            schema_id,
            topic,
            message_encoding,
        } => {
            if schema_id != 0 && !schemas.contains_key(&schema_id) {
                return Err(format!(
                    "channel {id} ('{topic}') refers to schema {schema_id}, which no schema record \
                     precedes"
                ));
            }
            match channels.get(&id) {
                Some(old) if old.0 != topic || old.1 != schema_id || old.2 != message_encoding => {
                    return Err(format!("channel id {id} is '{}' and '{topic}'", old.0))
                }
                Some(_) => {}
                None => {
                    channels.insert(id, (topic, schema_id, message_encoding, 0));
                }
            }
        }
        Record::Message { channel_id, .. } => match channels.get_mut(&channel_id) {
            Some(c) => c.3 += 1,
            None => {
                return Err(format!(
                    "a message on channel {channel_id}, which no channel record precedes"
                ))
            }
        },
        Record::Metadata { name, entries } => {
            metadata.entry(name).or_insert(entries);
        }
    }
    Ok(())
}
