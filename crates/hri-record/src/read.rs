//! Reading a recording back with the `mcap` reader: the channels and their counts, the decoded
//! messages of a topic (CDR for ROS 2 channels, JSON for JSON channels) and the metadata.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::msg::{decode_cdr, RosMessage};
use crate::RecordError;

/// A channel of a recording as its summary describes it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Topic.
    pub topic: String,
    /// Schema name (the ROS 2 type for ROS 2 channels).
    pub schema: String,
    /// Schema encoding (`ros2msg`, `jsonschema`).
    pub schema_encoding: String,
    /// Message encoding (`cdr`, `json`).
    pub message_encoding: String,
    /// Messages on the channel.
    pub count: u64,
}

/// A recording read into memory.
#[derive(Clone, Debug)]
pub struct Recording {
    path: PathBuf,
    bytes: Vec<u8>,
}

impl Recording {
    /// Reads `path`.
    pub fn open(path: &Path) -> Result<Recording, RecordError> {
        let bytes = std::fs::read(path).map_err(|e| RecordError::Io {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })?;
        Ok(Recording {
            path: path.to_path_buf(),
            bytes,
        })
    }

    fn err(&self, msg: impl Into<String>) -> RecordError {
        RecordError::Content {
            path: self.path.clone(),
            msg: msg.into(),
        }
    }

    fn summary(&self) -> Result<mcap::read::Summary, RecordError> {
        mcap::read::Summary::read(&self.bytes)
            .map_err(|e| self.err(format!("MCAP: {e}")))?
            .ok_or_else(|| self.err("no summary section (an unfinished recording?)"))
    }

    /// The channels, sorted by topic.
    pub fn channels(&self) -> Result<Vec<ChannelInfo>, RecordError> {
        let s = self.summary()?;
        let counts = s
            .stats
            .as_ref()
            .map(|st| st.channel_message_counts.clone())
            .unwrap_or_default();
        let mut out: Vec<ChannelInfo> = s
            .channels
            .values()
            .map(|c| ChannelInfo {
                topic: c.topic.clone(),
                schema: c
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default(),
                schema_encoding: c
                    .schema
                    .as_ref()
                    .map(|s| s.encoding.clone())
                    .unwrap_or_default(),
                message_encoding: c.message_encoding.clone(),
                count: counts.get(&c.id).copied().unwrap_or(0),
            })
            .collect();
        out.sort_by(|a, b| a.topic.cmp(&b.topic));
        Ok(out)
    }

    /// The metadata record `name`.
    pub fn metadata(&self, name: &str) -> Result<BTreeMap<String, String>, RecordError> {
        let s = self.summary()?;
        let idx = s
            .metadata_indexes
            .iter()
            .find(|m| m.name == name)
            .ok_or_else(|| self.err(format!("no metadata record '{name}'")))?;
        mcap::read::metadata(&self.bytes, idx)
            .map(|m| m.metadata)
            .map_err(|e| self.err(format!("metadata '{name}': {e}")))
    }

    fn raw(&self, topic: &str, encoding: &str) -> Result<Vec<(u64, Vec<u8>)>, RecordError> {
        let mut out = Vec::new();
        let mut seen = false;
        let stream = mcap::MessageStream::new(&self.bytes).map_err(|e| self.err(e.to_string()))?;
        for m in stream {
            let m = m.map_err(|e| self.err(format!("MCAP: {e}")))?;
            if m.channel.topic != topic {
                continue;
            }
            if m.channel.message_encoding != encoding {
                return Err(self.err(format!(
                    "{topic}: message encoding '{}', expected '{encoding}'",
                    m.channel.message_encoding
                )));
            }
            seen = true;
            out.push((m.log_time, m.data.into_owned()));
        }
        if !seen && !self.channels()?.iter().any(|c| c.topic == topic) {
            return Err(self.err(format!("no channel '{topic}'")));
        }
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

    /// The messages of the JSON channel `topic` with their log times (ns).
    pub fn json(&self, topic: &str) -> Result<Vec<(u64, serde_json::Value)>, RecordError> {
        self.raw(topic, "json")?
            .into_iter()
            .map(|(t, b)| {
                serde_json::from_slice(&b)
                    .map(|v| (t, v))
                    .map_err(|e| self.err(format!("{topic} at {t} ns: {e}")))
            })
            .collect()
    }
}
