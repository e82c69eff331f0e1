//! An MCAP file being written: ROS 2 channels (`ros2msg` schema, `cdr` messages, rosbag2's
//! `offered_qos_profiles`; JSON texts as `std_msgs/msg/String`) and metadata
//! records, in LZ4-compressed chunks with the summary section readers use to seek. A writer
//! thread per file does the chunking, compression and I/O.
//!
//! The file is written atomically ([`hri_common::AtomicFile`]): to a temporary file beside its
//! destination, synced and renamed onto it by [`McapFile::finish`]. A reader never sees a
//! half-written recording, and an unfinished one (an error, a panic, an interrupted run) leaves
//! no file behind.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::mpsc;

use hri_common::{strip_path, AtomicFile};
use serde::Serialize;

use crate::msg::{
    append_cdr, JointState, JointStateCdr, RosMessage, StringMsg, Time, CDR_LE_HEADER,
};
use crate::RecordError;

/// rosbag2's QoS profile of a volatile, reliable publisher (keep last), as YAML.
pub(crate) const QOS_VOLATILE: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";
/// The same with transient-local durability: a latched topic (`/robot_description`).
pub(crate) const QOS_LATCHED: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";

/// A ROS 2 channel of message type `T` in an [`McapFile`].
#[derive(Debug)]
pub struct Channel<T> {
    id: u16,
    seq: u32,
    _t: PhantomData<fn(&T)>,
}

impl<T> Channel<T> {
    /// Messages written on the channel so far.
    pub fn count(&self) -> u32 {
        self.seq
    }
}

/// Messages encoded on the caller's thread, waiting for the writer thread: payloads back to
/// back in `data`, one `(channel, sequence, time ns, end offset)` per message.
#[derive(Default)]
struct Batch {
    data: Vec<u8>,
    index: Vec<(u16, u32, u64, usize)>,
}

/// A batch is handed to the writer thread once its payloads reach this many bytes.
const BATCH_BYTES: usize = 1 << 18;
/// The same for a file streamed live ([`McapFile::with_live`]): about 10 ms of a trial's
/// channels, so a viewer lags by no more.
const LIVE_BATCH_BYTES: usize = 1 << 13;

/// A channel's live twin: the server's channel, and whether its last message is latched.
type LiveChannel = (std::sync::Arc<foxglove::RawChannel>, bool);
/// Batches in flight before the caller waits for the writer thread.
const BATCHES_IN_FLIGHT: usize = 2;

/// What the caller's thread asks of the writer thread, in order.
enum Cmd {
    Batch(Batch),
    Schema {
        name: String,
        encoding: &'static str,
        data: Vec<u8>,
        reply: mpsc::Sender<Result<u16, String>>,
    },
    Channel {
        schema: u16,
        topic: String,
        encoding: &'static str,
        meta: BTreeMap<String, String>,
        live: Option<LiveChannel>,
        reply: mpsc::Sender<Result<u16, String>>,
    },
    Metadata(mcap::records::Metadata),
    /// Answered once every command before it is applied.
    Drain(mpsc::Sender<()>),
}

type McapWriter = mcap::Writer<BufWriter<AtomicFile>>;

/// The writer thread: applies the commands to the MCAP writer (chunking, CRC, LZ4 and file
/// I/O happen here, off the control loop) and returns spent batches for reuse. On the first
/// error it stops and returns the error; when the queue closes it returns the writer.
fn run_writer(
    mut w: McapWriter,
    rx: mpsc::Receiver<Cmd>,
    spent: mpsc::Sender<Batch>,
    server: Option<std::sync::Arc<crate::LiveServer>>,
) -> Result<McapWriter, String> {
    // The live twins by MCAP channel id (ids are small and dense).
    let mut live: Vec<Option<LiveChannel>> = Vec::new();
    for cmd in rx {
        match cmd {
            Cmd::Batch(mut b) => {
                let mut from = 0;
                for &(channel_id, sequence, t, to) in &b.index {
                    let header = mcap::records::MessageHeader {
                        channel_id,
                        sequence,
                        log_time: t,
                        publish_time: t,
                    };
                    let payload = &b.data[from..to];
                    w.write_to_known_channel(&header, payload)
                        .map_err(|e| e.to_string())?;
                    if let Some(Some((ch, latched))) = live.get(usize::from(channel_id)) {
                        ch.log_with_meta(payload, foxglove::PartialMetadata::with_log_time(t));
                        if let (true, Some(s)) = (*latched, &server) {
                            s.latch(ch, payload);
                        }
                    }
                    from = to;
                }
                b.data.clear();
                b.index.clear();
                let _ = spent.send(b);
            }
            Cmd::Schema {
                name,
                encoding,
                data,
                reply,
            } => {
                let r = w
                    .add_schema(&name, encoding, &data)
                    .map_err(|e| e.to_string());
                let failed = r.as_ref().err().cloned();
                let _ = reply.send(r);
                if let Some(e) = failed {
                    return Err(e);
                }
            }
            Cmd::Channel {
                schema,
                topic,
                encoding,
                meta,
                live: twin,
                reply,
            } => {
                let r = w
                    .add_channel(schema, &topic, encoding, &meta)
                    .map_err(|e| e.to_string());
                if let (Ok(id), Some(twin)) = (&r, twin) {
                    let i = usize::from(*id);
                    if live.len() <= i {
                        live.resize(i + 1, None);
                    }
                    live[i] = Some(twin);
                }
                let failed = r.as_ref().err().cloned();
                let _ = reply.send(r);
                if let Some(e) = failed {
                    return Err(e);
                }
            }
            Cmd::Metadata(m) => w.write_metadata(&m).map_err(|e| e.to_string())?,
            Cmd::Drain(reply) => {
                let _ = reply.send(());
            }
        }
    }
    Ok(w)
}

/// An MCAP file being written; see the module docs. Messages are encoded on the caller's
/// thread and written (chunked, checksummed, compressed) by a writer thread of the file's own,
/// so a control loop that records pays for the encoding only; the file's bytes are the same
/// as a single-threaded writer's (one queue, in order).
pub struct McapFile {
    tx: Option<mpsc::SyncSender<Cmd>>,
    worker: Option<std::thread::JoinHandle<Result<McapWriter, String>>>,
    spent: mpsc::Receiver<Batch>,
    batch: Batch,
    dst: PathBuf,
    live: Option<std::sync::Arc<crate::LiveServer>>,
    batch_bytes: usize,
}

impl std::fmt::Debug for McapFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapFile").field("dst", &self.dst).finish()
    }
}

impl Drop for McapFile {
    /// An unfinished recording: the writer thread is stopped and joined, the temporary file
    /// removed (with the [`AtomicFile`] the writer owns).
    fn drop(&mut self) {
        self.tx.take();
        if let Some(h) = self.worker.take() {
            let _ = h.join();
        }
    }
}

impl McapFile {
    /// Starts a recording that [`McapFile::finish`] will move to `dst` (its folder must exist).
    pub fn create(dst: &Path) -> Result<McapFile, RecordError> {
        Self::create_live(dst, None)
    }

    /// [`McapFile::create`], streaming every channel to `live` as well when given (module
    /// [`crate::live`]): the channels added afterwards are advertised there and the writer
    /// thread sends each message to its subscribers as it writes it.
    pub fn create_live(
        dst: &Path,
        live: Option<std::sync::Arc<crate::LiveServer>>,
    ) -> Result<McapFile, RecordError> {
        let io = |e: std::io::Error| RecordError::Io {
            path: dst.to_path_buf(),
            msg: strip_path(e).to_string(),
        };
        let file = AtomicFile::create(dst).map_err(io)?;
        let opts = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("pvrnn-hri hri-record ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Lz4))
            .chunk_size(Some(1 << 20));
        let writer = opts
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(|e| mcap_err(dst, e))?;
        let (tx, rx) = mpsc::sync_channel(BATCHES_IN_FLIGHT);
        let (spent_tx, spent) = mpsc::channel();
        let server = live.clone();
        let worker = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || run_writer(writer, rx, spent_tx, server))
            .map_err(io)?;
        let batch_bytes = if live.is_some() {
            LIVE_BATCH_BYTES
        } else {
            BATCH_BYTES
        };
        Ok(McapFile {
            tx: Some(tx),
            worker: Some(worker),
            spent,
            batch: Batch::default(),
            dst: dst.to_path_buf(),
            live,
            batch_bytes,
        })
    }

    /// The destination path.
    pub fn path(&self) -> &Path {
        &self.dst
    }

    /// The writer thread's error once it has stopped (its queue refused a command).
    fn worker_failed(&mut self) -> RecordError {
        self.tx.take();
        let msg = match self.worker.take().map(|h| h.join()) {
            Some(Ok(Err(e))) => e,
            Some(Err(_)) => "the writer thread panicked".to_string(),
            _ => "the writer thread stopped".to_string(),
        };
        RecordError::Mcap {
            path: self.dst.clone(),
            msg,
        }
    }

    fn send(&mut self, cmd: Cmd) -> Result<(), RecordError> {
        let sent = match &self.tx {
            Some(tx) => tx.send(cmd).is_ok(),
            None => false,
        };
        if sent {
            Ok(())
        } else {
            Err(self.worker_failed())
        }
    }

    /// Hands the pending messages to the writer thread (a no-op when there are none).
    fn flush(&mut self) -> Result<(), RecordError> {
        if self.batch.index.is_empty() {
            return Ok(());
        }
        let next = self.spent.try_recv().unwrap_or_default();
        let full = std::mem::replace(&mut self.batch, next);
        self.send(Cmd::Batch(full))
    }

    /// Sends a command that answers with an id and waits for the answer.
    fn ask(
        &mut self,
        cmd: impl FnOnce(mpsc::Sender<Result<u16, String>>) -> Cmd,
    ) -> Result<u16, RecordError> {
        self.flush()?;
        let (reply, answer) = mpsc::channel();
        self.send(cmd(reply))?;
        match answer.recv() {
            Ok(Ok(id)) => Ok(id),
            Ok(Err(msg)) => Err(RecordError::Mcap {
                path: self.dst.clone(),
                msg,
            }),
            Err(_) => Err(self.worker_failed()),
        }
    }

    /// Adds a ROS 2 channel of type `T` on `topic`; `latched` gives it rosbag2's
    /// transient-local QoS (a late subscriber, or a viewer seeking, still gets its message).
    pub fn ros2_channel<T: RosMessage>(
        &mut self,
        topic: &str,
        latched: bool,
    ) -> Result<Channel<T>, RecordError> {
        let schema = self.ask(|reply| Cmd::Schema {
            name: T::TYPE_NAME.to_string(),
            encoding: "ros2msg",
            data: T::definition().into_bytes(),
            reply,
        })?;
        let mut meta = BTreeMap::new();
        meta.insert(
            "offered_qos_profiles".to_string(),
            if latched { QOS_LATCHED } else { QOS_VOLATILE }.to_string(),
        );
        let live = match &self.live {
            Some(s) => Some((s.channel(topic, T::TYPE_NAME, T::definition())?, latched)),
            None => None,
        };
        let id = self.ask(|reply| Cmd::Channel {
            schema,
            topic: topic.to_string(),
            encoding: "cdr",
            meta,
            live,
            reply,
        })?;
        Ok(Channel {
            id,
            seq: 0,
            _t: PhantomData,
        })
    }

    /// Queues the payload just appended to the batch on channel `id`.
    fn put(&mut self, id: u16, seq: u32, time_ns: u64) -> Result<(), RecordError> {
        self.batch
            .index
            .push((id, seq, time_ns, self.batch.data.len()));
        if self.batch.data.len() >= self.batch_bytes {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes `msg` on `ch` at `time_ns` (log and publish time, ns).
    pub fn write<T: RosMessage>(
        &mut self,
        ch: &mut Channel<T>,
        time_ns: u64,
        msg: &T,
    ) -> Result<(), RecordError> {
        let start = self.batch.data.len();
        if let Err(e) = append_cdr(msg, &mut self.batch.data) {
            self.batch.data.truncate(start);
            return Err(e.into());
        }
        ch.seq = ch.seq.wrapping_add(1);
        self.put(ch.id, ch.seq, time_ns)
    }

    /// Writes a joint state encoded by `enc` (its frame and names) with these positions,
    /// velocities and efforts on `ch` at `time_ns`, stamped with the same time: the bytes of
    /// [`McapFile::write`] for the same message.
    pub fn write_joint_state(
        &mut self,
        ch: &mut Channel<JointState>,
        time_ns: u64,
        enc: &JointStateCdr,
        arrays: [&[f64]; 3],
    ) -> Result<(), RecordError> {
        let [p, v, e] = arrays;
        enc.append(Time::from_nanos(time_ns), p, v, e, &mut self.batch.data);
        ch.seq = ch.seq.wrapping_add(1);
        self.put(ch.id, ch.seq, time_ns)
    }

    /// Writes `value` as JSON text in a `std_msgs/msg/String` on `ch` at `time_ns`: the
    /// bytes of [`McapFile::write`] for `StringMsg { data: serde_json::to_string(value) }`,
    /// serialised in place (no allocation beyond the batch's growth). A ROS 2 tool reads the
    /// channel as any string topic; the reader's [`crate::read::Recording::json`] parses it.
    pub fn write_json_string<T: Serialize>(
        &mut self,
        ch: &mut Channel<StringMsg>,
        time_ns: u64,
        value: &T,
    ) -> Result<(), RecordError> {
        let start = self.batch.data.len();
        self.batch.data.extend_from_slice(&CDR_LE_HEADER);
        let len_at = self.batch.data.len();
        self.batch.data.extend_from_slice(&[0; 4]);
        if let Err(e) = serde_json::to_writer(&mut self.batch.data, value) {
            self.batch.data.truncate(start);
            return Err(RecordError::Encode {
                topic: format!("channel {}", ch.id),
                msg: e.to_string(),
            });
        }
        self.batch.data.push(0);
        let n = u32::try_from(self.batch.data.len() - len_at - 4).map_err(|_| {
            self.batch.data.truncate(start);
            RecordError::Encode {
                topic: format!("channel {}", ch.id),
                msg: "a JSON text above 4 GiB".into(),
            }
        })?;
        self.batch.data[len_at..len_at + 4].copy_from_slice(&n.to_le_bytes());
        ch.seq = ch.seq.wrapping_add(1);
        self.put(ch.id, ch.seq, time_ns)
    }

    /// Waits until the writer thread has taken in every message written so far (compressed
    /// into its current chunk or written out); the file's bytes do not change. A bench or a
    /// caller that accounts CPU time per step calls it to leave no backlog behind.
    pub fn drain(&mut self) -> Result<(), RecordError> {
        self.flush()?;
        let (reply, done) = mpsc::channel();
        self.send(Cmd::Drain(reply))?;
        done.recv().map_err(|_| self.worker_failed())
    }

    /// Writes a metadata record `name` with string entries.
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RecordError> {
        self.flush()?;
        self.send(Cmd::Metadata(mcap::records::Metadata {
            name: name.to_string(),
            metadata: entries,
        }))
    }

    /// Writes the pending messages and the summary, syncs the file, renames it onto the
    /// destination and syncs the folder ([`AtomicFile::commit`]).
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        self.flush()?;
        self.tx.take();
        let dst = self.dst.clone();
        let mut w = match self.worker.take().map(|h| h.join()) {
            Some(Ok(Ok(w))) => w,
            Some(Ok(Err(msg))) => return Err(RecordError::Mcap { path: dst, msg }),
            _ => {
                return Err(RecordError::Mcap {
                    path: dst,
                    msg: "the writer thread panicked".into(),
                })
            }
        };
        w.finish().map_err(|e| mcap_err(&dst, e))?;
        let buf = w.into_inner();
        let file = buf.into_inner().map_err(|e| RecordError::Io {
            path: dst.clone(),
            msg: e.error().to_string(),
        })?;
        file.commit().map_err(|e| RecordError::Io {
            path: dst.clone(),
            msg: strip_path(e).to_string(),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{JointState, StringMsg};
    use crate::read::Recording;

    /// A finished recording is readable like any file written by `File::create` (not the
    /// owner-only mode of a temporary file); a missing folder is named once.
    #[test]
    fn the_recording_gets_a_plain_mode_and_a_missing_folder_is_named_once() {
        let dir = tempfile::tempdir().unwrap();
        let dst = dir.path().join("r.mcap");
        McapFile::create(&dst).unwrap().finish().unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let plain = dir.path().join("plain");
            std::fs::File::create(&plain).unwrap();
            let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode(&dst), mode(&plain));
        }
        let missing = dir.path().join("no/r.mcap");
        let e = McapFile::create(&missing).unwrap_err().to_string();
        let shown = missing.display().to_string();
        assert!(e.starts_with(&format!("{shown}: ")), "{e}");
        assert_eq!(e.matches(&shown).count(), 1, "{e}");
        assert!(e.ends_with("does not exist"), "{e}");
    }

    /// Several batches (2.2 MB, about 8 x [`BATCH_BYTES`]) on two channels, a channel added and a
    /// metadata record written between them after a drain: every message reads back, in order, unchanged.
    #[test]
    fn messages_across_many_batches_read_back_in_order() {
        let dir = tempfile::tempdir().unwrap();
        let dst = dir.path().join("many.mcap");
        let mut f = McapFile::create(&dst).unwrap();
        let mut js = f
            .ros2_channel::<JointState>("/joint_states", false)
            .unwrap();
        let n = 6000u64;
        let msg = |k: u64| JointState {
            name: (0..16).map(|j| format!("joint_{j}")).collect(),
            position: (0..16).map(|j| (k * 16 + j) as f64).collect(),
            ..JointState::default()
        };
        for k in 0..n / 2 {
            f.write(&mut js, k, &msg(k)).unwrap();
        }
        f.drain().unwrap();
        f.metadata("middle", BTreeMap::from([("k".into(), "v".into())]))
            .unwrap();
        let mut late = f.ros2_channel::<StringMsg>("/late", false).unwrap();
        for k in n / 2..n {
            f.write(&mut js, k, &msg(k)).unwrap();
            if k % 1000 == 0 {
                let data = format!("at {k}");
                f.write(&mut late, k, &StringMsg { data }).unwrap();
            }
        }
        assert_eq!(f.finish().unwrap(), dst);
        let rec = Recording::open(&dst).unwrap();
        let got = rec.messages::<JointState>("/joint_states").unwrap();
        assert_eq!(got.len() as u64, n);
        for (k, (t, m)) in got.iter().enumerate() {
            assert_eq!(*t, k as u64);
            assert_eq!(*m, msg(k as u64));
        }
        let late: Vec<String> = rec
            .messages::<StringMsg>("/late")
            .unwrap()
            .into_iter()
            .map(|(_, m)| m.data)
            .collect();
        assert_eq!(late, ["at 3000", "at 4000", "at 5000"]);
        assert_eq!(rec.metadata("middle").unwrap()["k"], "v");
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "only the recording, no temporary file");
    }
}
