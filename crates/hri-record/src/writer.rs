//! An MCAP file being written: ROS 2 channels (`ros2msg` schema, `cdr` messages, rosbag2's
//! `offered_qos_profiles`), JSON channels (`jsonschema` schema, `json` messages) and metadata
//! records, in LZ4-compressed chunks with the summary section readers use to seek.
//!
//! The file is written to a temporary file beside its destination and renamed onto it by
//! [`McapFile::finish`]: a reader never sees a half-written recording, and an unfinished one
//! (an error, a panic, an interrupted run) leaves no file behind.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::msg::{encode_cdr, RosMessage};
use crate::RecordError;

/// rosbag2's QoS profile of a volatile, reliable publisher (keep last), as YAML.
const QOS_VOLATILE: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";
/// The same with transient-local durability: a latched topic (`/robot_description`).
const QOS_LATCHED: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";

/// A ROS 2 channel of message type `T` in an [`McapFile`].
#[derive(Debug)]
pub struct Channel<T> {
    id: u16,
    seq: u32,
    _t: PhantomData<fn(&T)>,
}

/// A JSON channel in an [`McapFile`].
#[derive(Debug)]
pub struct JsonChannel {
    id: u16,
    seq: u32,
}

/// An MCAP file being written; see the module docs.
pub struct McapFile {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    tmp: Option<tempfile::TempPath>,
    dst: PathBuf,
    buf: Vec<u8>,
}

impl std::fmt::Debug for McapFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapFile").field("dst", &self.dst).finish()
    }
}

impl McapFile {
    /// Starts a recording that [`McapFile::finish`] will move to `dst` (its folder must exist).
    pub fn create(dst: &Path) -> Result<McapFile, RecordError> {
        let dir = match dst.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let io = |e: std::io::Error| RecordError::Io {
            path: dst.to_path_buf(),
            msg: e.to_string(),
        };
        let tmp = tempfile::Builder::new()
            .prefix(".recording-")
            .suffix(".mcap.tmp")
            .tempfile_in(&dir)
            .map_err(io)?;
        let (file, path) = tmp.into_parts();
        let opts = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("pvrnn-hri hri-record ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Lz4))
            .chunk_size(Some(1 << 20));
        let writer = opts
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(|e| mcap_err(dst, e))?;
        Ok(McapFile {
            writer: Some(writer),
            tmp: Some(path),
            dst: dst.to_path_buf(),
            buf: Vec::with_capacity(4096),
        })
    }

    /// The destination path.
    pub fn path(&self) -> &Path {
        &self.dst
    }

    fn w(&mut self) -> &mut mcap::Writer<BufWriter<File>> {
        self.writer.as_mut().expect("writer present until finish")
    }

    /// Adds a ROS 2 channel of type `T` on `topic`; `latched` gives it rosbag2's
    /// transient-local QoS (a late subscriber, or a viewer seeking, still gets its message).
    pub fn ros2_channel<T: RosMessage>(
        &mut self,
        topic: &str,
        latched: bool,
    ) -> Result<Channel<T>, RecordError> {
        let dst = self.dst.clone();
        let w = self.w();
        let schema = w
            .add_schema(T::TYPE_NAME, "ros2msg", T::definition().as_bytes())
            .map_err(|e| mcap_err(&dst, e))?;
        let mut meta = BTreeMap::new();
        meta.insert(
            "offered_qos_profiles".to_string(),
            if latched { QOS_LATCHED } else { QOS_VOLATILE }.to_string(),
        );
        let id = w
            .add_channel(schema, topic, "cdr", &meta)
            .map_err(|e| mcap_err(&dst, e))?;
        Ok(Channel {
            id,
            seq: 0,
            _t: PhantomData,
        })
    }

    /// Adds a JSON channel on `topic` whose messages follow the JSON schema `schema` (named
    /// `schema_name`).
    pub fn json_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &serde_json::Value,
    ) -> Result<JsonChannel, RecordError> {
        let dst = self.dst.clone();
        let w = self.w();
        let text = serde_json::to_vec(schema).map_err(|e| RecordError::Encode {
            topic: topic.to_string(),
            msg: e.to_string(),
        })?;
        let sid = w
            .add_schema(schema_name, "jsonschema", &text)
            .map_err(|e| mcap_err(&dst, e))?;
        let id = w
            .add_channel(sid, topic, "json", &BTreeMap::new())
            .map_err(|e| mcap_err(&dst, e))?;
        Ok(JsonChannel { id, seq: 0 })
    }

    fn put(&mut self, id: u16, seq: u32, time_ns: u64) -> Result<(), RecordError> {
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: seq,
            log_time: time_ns,
            publish_time: time_ns,
        };
        let (w, buf) = (
            self.writer.as_mut().expect("writer present until finish"),
            &self.buf,
        );
        w.write_to_known_channel(&header, buf)
            .map_err(|e| mcap_err(&self.dst, e))
    }

    /// Writes `msg` on `ch` at `time_ns` (log and publish time, ns).
    pub fn write<T: RosMessage>(
        &mut self,
        ch: &mut Channel<T>,
        time_ns: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        encode_cdr(msg, &mut self.buf)?;
        ch.seq = ch.seq.wrapping_add(1);
        self.put(ch.id, ch.seq, time_ns)
    }

    /// Writes `value` as JSON on `ch` at `time_ns`.
    pub fn write_json<T: Serialize>(
        &mut self,
        ch: &mut JsonChannel,
        time_ns: u64,
        value: &T,
    ) -> Result<(), RecordError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value).map_err(|e| RecordError::Encode {
            topic: format!("channel {}", ch.id),
            msg: e.to_string(),
        })?;
        ch.seq = ch.seq.wrapping_add(1);
        self.put(ch.id, ch.seq, time_ns)
    }

    /// Writes a metadata record `name` with string entries.
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        let dst = self.dst.clone();
        self.w()
            .write_metadata(&mcap::records::Metadata {
                name: name.to_string(),
                metadata: entries,
            })
            .map_err(|e| mcap_err(&dst, e))
    }

    /// Writes the summary, syncs the file and renames it onto the destination.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        let dst = self.dst.clone();
        let mut w = self.writer.take().expect("writer present until finish");
        w.finish().map_err(|e| mcap_err(&dst, e))?;
        let buf = w.into_inner();
        let file = buf.into_inner().map_err(|e| RecordError::Io {
            path: dst.clone(),
            msg: e.error().to_string(),
        })?;
        file.sync_all().map_err(|e| RecordError::Io {
            path: dst.clone(),
            msg: e.to_string(),
        })?;
        drop(file);
        let tmp = self.tmp.take().expect("temp path present until finish");
        tmp.persist(&dst).map_err(|e| RecordError::Io {
            path: dst.clone(),
            msg: e.error.to_string(),
        })?;
        Ok(dst)
    }
}

fn mcap_err(path: &Path, e: mcap::McapError) -> RecordError {
    RecordError::Mcap {
        path: path.to_path_buf(),
        msg: e.to_string(),
    }
}
