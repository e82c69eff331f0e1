//! A viewer of a live trial ([`Viewer`]): a WebSocket client of Foxglove's protocol
//! (subprotocol `foxglove.sdk.v1`, what Foxglove's app speaks) reduced to what the tests and the
//! trial-step bench need: the channels a server advertises, subscriptions, and message data.

use std::net::TcpStream;
use std::time::Duration;

use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// A channel a server advertised.
#[derive(Clone, Debug, PartialEq)]
pub struct Advertised {
    /// The server's channel id.
    pub id: u64,
    /// The topic.
    pub topic: String,
    /// The schema's name (`sensor_msgs/msg/JointState`).
    pub schema_name: String,
    /// The message encoding (`cdr`).
    pub encoding: String,
}

/// What one read gave.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// Channels advertised.
    Advertise(Vec<Advertised>),
    /// A message on a subscription: its id and the payload (the message's bytes).
    Message {
        /// The subscription id the client chose.
        subscription: u32,
        /// The payload.
        payload: Vec<u8>,
    },
    /// Nothing within the read timeout, or a frame of no interest.
    Idle,
}

/// A connected viewer.
pub struct Viewer {
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
}

impl Viewer {
    /// Connects to `ws://127.0.0.1:port`; a read waits at most `read_timeout`.
    ///
    /// # Panics
    /// If the connection or the handshake fails (a test helper).
    pub fn connect(port: u16, read_timeout: Duration) -> Viewer {
        let mut req = format!("ws://127.0.0.1:{port}")
            .into_client_request()
            .expect("a valid URL");
        req.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            "foxglove.sdk.v1".parse().expect("a valid header"),
        );
        let (ws, _) = tungstenite::connect(req).expect("the viewer connects");
        if let MaybeTlsStream::Plain(s) = ws.get_ref() {
            s.set_read_timeout(Some(read_timeout))
                .expect("a read timeout");
        }
        Viewer { ws }
    }

    /// Subscribes to channels: `(subscription id, channel id)` pairs.
    ///
    /// # Panics
    /// If the message cannot be sent.
    pub fn subscribe(&mut self, subs: &[(u32, u64)]) {
        let list: Vec<serde_json::Value> = subs
            .iter()
            .map(|(id, ch)| serde_json::json!({"id": id, "channelId": ch}))
            .collect();
        let msg = serde_json::json!({"op": "subscribe", "subscriptions": list});
        self.ws
            .send(Message::Text(msg.to_string().into()))
            .expect("the subscription is sent");
    }

    /// Reads one frame.
    ///
    /// # Panics
    /// On a WebSocket error other than the read timeout, or a malformed frame.
    pub fn read(&mut self) -> Event {
        match self.ws.read() {
            Ok(Message::Text(t)) => {
                let v: serde_json::Value = serde_json::from_str(&t).expect("JSON");
                if v["op"] != "advertise" {
                    return Event::Idle;
                }
                let text = |c: &serde_json::Value, k: &str| {
                    c[k].as_str().expect("a string field").to_string()
                };
                let channels = v["channels"].as_array().cloned().unwrap_or_default();
                Event::Advertise(
                    channels
                        .iter()
                        .map(|c| Advertised {
                            id: c["id"].as_u64().expect("a channel id"),
                            topic: text(c, "topic"),
                            schema_name: text(c, "schemaName"),
                            encoding: text(c, "encoding"),
                        })
                        .collect(),
                )
            }
            // Message data: opcode 1, subscription id (u32 LE), log time (u64 LE), payload.
            Ok(Message::Binary(b)) if b.first() == Some(&1) && b.len() >= 13 => Event::Message {
                subscription: u32::from_le_bytes(b[1..5].try_into().expect("4 bytes")),
                payload: b[13..].to_vec(),
            },
            Ok(_) => Event::Idle,
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                Event::Idle
            }
            Err(e) => panic!("websocket: {e}"),
        }
    }
}
