//! A client of the live view (`heliwind-foxglove`): Foxglove's WebSocket protocol
//! (`foxglove.sdk.v1`) as far as a viewer that only watches needs it — the channels the server
//! advertises, subscriptions, and the message data of the subscribed ones.
//!
//! A frame of message data is binary: op `1`, the subscription id (u32, little-endian), the
//! server's log time (u64 ns, little-endian), then the message in the channel's encoding (the
//! contract's JSON). This client subscribes every channel under its own id.

use std::net::TcpStream;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use thiserror::Error;
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message as Frame, WebSocket};

/// The subprotocol `heliwind-foxglove` speaks.
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// How long one read waits before [`LiveClient::poll`] returns `Ok(None)`.
const READ_TIMEOUT: Duration = Duration::from_millis(200);

/// A channel the server advertised.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub id: u32,
    pub topic: String,
    /// Message encoding (`json` for every heliwind topic).
    pub encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
    /// The schema itself (a JSON Schema document for `jsonschema`).
    pub schema: String,
}

/// What arrived from the server.
#[derive(Debug)]
pub enum Event {
    /// New channels, now known to [`LiveClient::channel`].
    Advertised(Vec<Channel>),
    /// One message of a subscribed channel.
    Message {
        channel: u32,
        /// The server's log time of the message (ns; `heliwind-foxglove` stamps the host's
        /// realtime clock, the vehicle clock is the message's own `t_ns`).
        log_time_ns: u64,
        payload: Vec<u8>,
    },
    /// The server closed the connection.
    Closed,
}

#[derive(Debug, Error)]
pub enum LiveError {
    #[error("no live view at {url}: {source}")]
    Connect {
        url: String,
        source: Box<tungstenite::Error>,
    },
    #[error("live view {url}: {source}")]
    Connection {
        url: String,
        source: Box<tungstenite::Error>,
    },
    #[error("live view {url}: {what}")]
    Protocol { url: String, what: String },
}

/// A connection to a live view.
pub struct LiveClient {
    url: String,
    socket: WebSocket<MaybeTlsStream<TcpStream>>,
    channels: Vec<Channel>,
}

impl LiveClient {
    /// Connects to `url` (`ws://host:port`), retrying while nothing listens there yet, until
    /// `deadline`.
    pub fn connect(url: &str, deadline: Instant) -> Result<Self, LiveError> {
        loop {
            let mut request = url
                .into_client_request()
                .map_err(|e| connect_error(url, e))?;
            request.headers_mut().insert(
                "Sec-WebSocket-Protocol",
                SUBPROTOCOL.parse().expect("a valid header value"),
            );
            match tungstenite::connect(request) {
                Ok((socket, _)) => {
                    if let MaybeTlsStream::Plain(s) = socket.get_ref() {
                        s.set_read_timeout(Some(READ_TIMEOUT))
                            .map_err(|e| connect_error(url, e.into()))?;
                    }
                    return Ok(LiveClient {
                        url: url.to_owned(),
                        socket,
                        channels: Vec::new(),
                    });
                }
                Err(e) if Instant::now() >= deadline => return Err(connect_error(url, e)),
                Err(_) => std::thread::sleep(Duration::from_millis(100)),
            }
        }
    }

    /// Every channel advertised so far.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// The advertised channel `id`.
    pub fn channel(&self, id: u32) -> Option<&Channel> {
        self.channels.iter().find(|c| c.id == id)
    }

    /// Subscribes to `channels` (each under its own id as the subscription id).
    pub fn subscribe(&mut self, channels: &[u32]) -> Result<(), LiveError> {
        let subscriptions: Vec<Value> = channels
            .iter()
            .map(|id| json!({ "id": id, "channelId": id }))
            .collect();
        let op = json!({ "op": "subscribe", "subscriptions": subscriptions });
        self.socket
            .send(Frame::text(op.to_string()))
            .map_err(|e| self.connection_error(e))
    }

    /// The next event, or `None` when nothing came within the read timeout (200 ms). Text
    /// frames other than advertisements (server info, status) are passed over.
    pub fn poll(&mut self) -> Result<Option<Event>, LiveError> {
        let frame = match self.socket.read() {
            Ok(frame) => frame,
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return Ok(None);
            }
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                return Ok(Some(Event::Closed));
            }
            Err(e) => return Err(self.connection_error(e)),
        };
        match frame {
            Frame::Text(text) => self.text(&text),
            Frame::Binary(data) => self.binary(&data),
            Frame::Close(_) => Ok(Some(Event::Closed)),
            _ => Ok(None),
        }
    }

    fn text(&mut self, text: &str) -> Result<Option<Event>, LiveError> {
        let op: Value = serde_json::from_str(text)
            .map_err(|e| self.protocol_error(format!("a text frame is not JSON: {e}")))?;
        if op["op"] != "advertise" {
            return Ok(None);
        }
        let Some(list) = op["channels"].as_array() else {
            return Err(self.protocol_error("an advertisement without `channels`".into()));
        };
        let mut added = Vec::with_capacity(list.len());
        for c in list {
            let field = |name: &str| {
                c[name].as_str().map(str::to_owned).ok_or_else(|| {
                    self.protocol_error(format!("an advertised channel without `{name}`: {c}"))
                })
            };
            let id = c["id"]
                .as_u64()
                .and_then(|id| u32::try_from(id).ok())
                .ok_or_else(|| self.protocol_error(format!("a channel without a u32 `id`: {c}")))?;
            added.push(Channel {
                id,
                topic: field("topic")?,
                encoding: field("encoding")?,
                schema_name: field("schemaName")?,
                schema_encoding: field("schemaEncoding")?,
                schema: field("schema")?,
            });
        }
        self.channels
            .retain(|c| !added.iter().any(|a| a.id == c.id));
        self.channels.extend(added.iter().cloned());
        Ok(Some(Event::Advertised(added)))
    }

    fn binary(&self, data: &[u8]) -> Result<Option<Event>, LiveError> {
        match data.first() {
            Some(1) if data.len() >= 13 => Ok(Some(Event::Message {
                channel: u32::from_le_bytes(data[1..5].try_into().expect("4 bytes")),
                log_time_ns: u64::from_le_bytes(data[5..13].try_into().expect("8 bytes")),
                payload: data[13..].to_vec(),
            })),
            Some(1) => Err(self.protocol_error(format!(
                "a message-data frame of {} bytes (header 13)",
                data.len()
            ))),
            // Other binary ops (time, service responses, ...) are not for a watcher.
            _ => Ok(None),
        }
    }

    fn connection_error(&self, e: tungstenite::Error) -> LiveError {
        LiveError::Connection {
            url: self.url.clone(),
            source: Box::new(e),
        }
    }

    fn protocol_error(&self, what: String) -> LiveError {
        LiveError::Protocol {
            url: self.url.clone(),
            what,
        }
    }
}

impl std::fmt::Debug for LiveClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveClient")
            .field("url", &self.url)
            .field("channels", &self.channels.len())
            .finish_non_exhaustive()
    }
}

fn connect_error(url: &str, e: tungstenite::Error) -> LiveError {
    LiveError::Connect {
        url: url.to_owned(),
        source: Box::new(e),
    }
}
