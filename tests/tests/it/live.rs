//! `heliwind run --live PORT`: the pipeline served to Foxglove over its WebSocket protocol
//! (`foxglove.sdk.v1`), spoken here by a plain WebSocket client: every observed topic is
//! advertised with the contract's schema, the estimates arrive as the contract's JSON, and a
//! client that subscribes to everything and never reads slows nothing down.

use std::net::TcpStream;
use std::time::{Duration, Instant};

use heliwind_shared::capture::{AnyMessage, read_capture};
use heliwind_shared::messages::{Message, WindEstimate, WindReport};
use heliwind_shared::taps::OBSERVED;
use heliwind_tests::{Proc, bin, project_root, run_args, unique_namespace};
use serde_json::{Value, json};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message as Frame, WebSocket};

type Client = WebSocket<MaybeTlsStream<TcpStream>>;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Connects as Foxglove does, retrying until the server is up (bounded by `deadline`).
fn connect(port: u16, deadline: Instant) -> Client {
    loop {
        let mut request = format!("ws://127.0.0.1:{port}")
            .into_client_request()
            .unwrap();
        request
            .headers_mut()
            .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        match tungstenite::connect(request) {
            Ok((client, _)) => {
                if let MaybeTlsStream::Plain(s) = client.get_ref() {
                    s.set_read_timeout(Some(Duration::from_millis(200)))
                        .unwrap();
                }
                return client;
            }
            Err(e) => {
                assert!(Instant::now() < deadline, "no live view on {port}: {e}");
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
}

/// The next frame, or `None` when none came within the read timeout.
fn next(client: &mut Client) -> Option<Frame> {
    match client.read() {
        Ok(frame) => Some(frame),
        Err(tungstenite::Error::Io(e))
            if matches!(
                e.kind(),
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
            ) =>
        {
            None
        }
        Err(e) => panic!("live view connection: {e}"),
    }
}

/// The channels the server advertised, by topic: (id, the whole advertisement).
fn advertised(client: &mut Client, deadline: Instant) -> Vec<(u64, Value)> {
    let mut channels = Vec::new();
    while channels.len() < OBSERVED.len() {
        assert!(
            Instant::now() < deadline,
            "advertised {} channels",
            channels.len()
        );
        if let Some(Frame::Text(text)) = next(client) {
            let msg: Value = serde_json::from_str(&text).unwrap();
            if msg["op"] == "advertise" {
                for c in msg["channels"].as_array().unwrap() {
                    channels.push((c["id"].as_u64().unwrap(), c.clone()));
                }
            }
        }
    }
    channels
}

fn subscribe(client: &mut Client, channels: &[(u64, Value)], topics: &[&str]) {
    let subscriptions: Vec<Value> = channels
        .iter()
        .filter(|(_, c)| topics.is_empty() || topics.iter().any(|t| c["topic"] == *t))
        .map(|(id, _)| json!({ "id": id, "channelId": id }))
        .collect();
    assert!(!subscriptions.is_empty());
    let op = json!({ "op": "subscribe", "subscriptions": subscriptions });
    client.send(Frame::text(op.to_string())).unwrap();
}

#[test]
fn the_live_view_serves_every_topic_and_a_client_that_never_reads_slows_nothing() {
    let ns = unique_namespace("live");
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("log.mcap");
    let port = free_port();
    let mut args = run_args(
        &ns,
        &project_root().join("tests/data/paper-closed-30s.mcap"),
        &project_root().join("tests/data/r50-60kg.toml"),
        &log,
    );
    args.extend(["--live".into(), port.to_string().into()]);
    let mut run = Proc::start(&bin("heliwind"), &args).unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);

    // A client that subscribes to everything and then never reads again.
    let mut stalled = connect(port, deadline);
    let channels = advertised(&mut stalled, deadline);
    subscribe(&mut stalled, &channels, &[]);

    let mut client = connect(port, deadline);
    let channels = advertised(&mut client, deadline);
    for spec in OBSERVED {
        let (_, c) = channels
            .iter()
            .find(|(_, c)| c["topic"] == spec.name)
            .unwrap_or_else(|| panic!("{} not advertised", spec.name));
        assert_eq!(c["encoding"], "json", "{}", spec.name);
        assert_eq!(c["schemaName"], spec.schema, "{}", spec.name);
        assert_eq!(c["schemaEncoding"], "jsonschema", "{}", spec.name);
        let schema: Value = serde_json::from_str(c["schema"].as_str().unwrap()).unwrap();
        assert_eq!(
            Some(schema),
            AnyMessage::schema_json(spec.schema),
            "{}",
            spec.name
        );
    }
    let id_of = |topic: &str| {
        channels
            .iter()
            .find(|(_, c)| c["topic"] == topic)
            .map(|(id, _)| *id as u32)
            .unwrap()
    };
    subscribe(&mut client, &channels, &["/estimate/wind", "/wind/report"]);

    // Binary message data: op 1, subscription id (u32 LE), log time (u64 LE), the JSON.
    let mut estimates: Vec<WindEstimate> = Vec::new();
    let mut reports = 0;
    let wanted = Instant::now() + Duration::from_secs(20);
    while estimates.len() < 600 || reports < 2 {
        assert!(
            Instant::now() < wanted,
            "{} estimates and {reports} reports in 20 s",
            estimates.len()
        );
        let Some(Frame::Binary(data)) = next(&mut client) else {
            continue;
        };
        assert_eq!(data[0], 1, "message data");
        let subscription = u32::from_le_bytes(data[1..5].try_into().unwrap());
        let payload = &data[13..];
        if subscription == id_of("/estimate/wind") {
            estimates.push(WindEstimate::from_json(payload).unwrap());
        } else if subscription == id_of("/wind/report") {
            WindReport::from_json(payload).unwrap();
            reports += 1;
        }
    }
    assert!(estimates.windows(2).all(|w| w[0].t_ns < w[1].t_ns));
    assert!(
        estimates
            .iter()
            .all(|e| e.wind_ned_mps.iter().all(|v| v.is_finite()))
    );

    run.signal(libc::SIGTERM);
    assert_eq!(run.wait_timeout(Duration::from_secs(20)), Ok(Some(0)));
    drop(stalled);
    // What the viewer got is what the pipeline logged, and the pipeline lost nothing to the
    // client that never read.
    let logged: Vec<WindEstimate> = read_capture(&log).unwrap().messages("/estimate/wind");
    for e in &estimates {
        assert!(logged.contains(e), "estimate at {} not in the log", e.t_ns);
    }
    let health = read_capture(&log).unwrap();
    for h in health.messages::<heliwind_shared::messages::Health>("/health/estimator") {
        assert_eq!(h.dropped, 0);
    }
    let live: Vec<heliwind_shared::messages::Health> = health.messages("/health/foxglove");
    assert!(live.last().is_some_and(|h| h.published > 0), "{live:?}");
}
