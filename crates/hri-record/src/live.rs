//! Watching a trial live: the channels of a recording streamed to Foxglove (or any client of
//! the Foxglove WebSocket protocol, subprotocol `foxglove.sdk.v1`) while they are written. A
//! [`LiveServer`] listens on a TCP address; every [`crate::McapFile`] given it
//! ([`crate::McapFile::with_live`]) advertises its ROS 2 channels there (same topics, `ros2msg`
//! schemas and `cdr` messages as the file) and its writer thread sends each message to the
//! subscribed clients as it writes it, so the control loop pays nothing more than for the
//! recording. Trials recorded one after another stream onto the same channels; the latched
//! topics (`/robot_description`) are sent again to a client that subscribes later.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelBuilder, ChannelId, Context, RawChannel, Schema, WebSocketServer};

use crate::RecordError;

/// A shared [`LiveServer`] as a recording's setting ([`crate::RecordConfig::live`]): equal when
/// it is the same server.
#[derive(Clone, Debug)]
pub struct Live(pub Arc<LiveServer>);

impl PartialEq for Live {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// A Foxglove WebSocket server the recordings of a run stream to.
pub struct LiveServer {
    ctx: Arc<Context>,
    port: u16,
    handle: Mutex<Option<foxglove::WebSocketServerHandle>>,
    channels: Mutex<HashMap<String, Arc<RawChannel>>>,
    latched: Arc<Latched>,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("port", &self.port)
            .finish()
    }
}

/// A latched channel and its last message.
type LastMessage = (Arc<RawChannel>, Vec<u8>);

/// The last message of each latched channel, replayed to a client that subscribes.
#[derive(Default)]
struct Latched {
    last: Mutex<HashMap<ChannelId, LastMessage>>,
}

impl ServerListener for Latched {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((ch, msg)) = last.get(&channel.id()) {
            ch.log_to_sink(msg, client.sink_id());
        }
    }
}

impl LiveServer {
    /// Listens on `addr` (`host:port`; port 0 picks a free one, [`LiveServer::port`]).
    pub fn start(addr: &str) -> Result<Arc<LiveServer>, RecordError> {
        let bad = |msg: String| RecordError::Live {
            addr: addr.to_string(),
            msg,
        };
        let (host, port) = addr
            .rsplit_once(':')
            .ok_or_else(|| bad("must be HOST:PORT (e.g. 127.0.0.1:8765)".into()))?;
        let port: u16 = port
            .parse()
            .map_err(|_| bad(format!("port `{port}` is not a number in 0..=65535")))?;
        let ctx = Context::new();
        let latched = Arc::new(Latched::default());
        let handle = WebSocketServer::new()
            .name("pvrnn-hri")
            .bind(host, port)
            .context(&ctx)
            .listener(latched.clone())
            .start_blocking()
            .map_err(|e| bad(e.to_string()))?;
        Ok(Arc::new(LiveServer {
            ctx,
            port: handle.port(),
            handle: Mutex::new(Some(handle)),
            channels: Mutex::new(HashMap::new()),
            latched,
        }))
    }

    /// The port the server listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        let h = self.handle.lock().unwrap_or_else(|e| e.into_inner());
        h.as_ref().map_or(0, |h| h.client_count())
    }

    /// Waits up to `timeout` for a client to connect; true once one has.
    pub fn wait_for_client(&self, timeout: std::time::Duration) -> bool {
        let t0 = std::time::Instant::now();
        while self.clients() == 0 {
            if t0.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        true
    }

    /// The channel of `topic` (created on first use; one per topic for the server's life).
    pub(crate) fn channel(
        &self,
        topic: &str,
        type_name: &str,
        definition: String,
    ) -> Result<Arc<RawChannel>, RecordError> {
        let mut map = self.channels.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(ch) = map.get(topic) {
            return Ok(ch.clone());
        }
        let ch = ChannelBuilder::new(topic)
            .message_encoding("cdr")
            .schema(Schema::new(type_name, "ros2msg", definition.into_bytes()))
            .context(&self.ctx)
            .build_raw()
            .map_err(|e| RecordError::Live {
                addr: format!("port {}", self.port),
                msg: format!("channel {topic}: {e}"),
            })?;
        map.insert(topic.to_string(), ch.clone());
        Ok(ch)
    }

    /// Keeps `msg` as the latched message of `ch`, for clients that subscribe later.
    pub(crate) fn latch(&self, ch: &Arc<RawChannel>, msg: &[u8]) {
        let mut last = self.latched.last.lock().unwrap_or_else(|e| e.into_inner());
        last.insert(ch.id(), (ch.clone(), msg.to_vec()));
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        let h = self
            .handle
            .get_mut()
            .unwrap_or_else(|e| e.into_inner())
            .take();
        if let Some(h) = h {
            h.stop().wait_blocking();
        }
    }
}
