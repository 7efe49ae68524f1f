//! `heliwind run --live PORT`: the pipeline served to Foxglove over its WebSocket protocol
//! (`foxglove.sdk.v1`), watched here through `heliwind_shared::live`'s client: every observed
//! topic is advertised with the contract's schema, the estimates arrive as the contract's JSON,
//! a client that subscribes to everything and never reads slows nothing down, and
//! `heliwind record` keeps the stream as a log that reports.

use std::path::Path;
use std::time::{Duration, Instant};

use heliwind_shared::capture::{AnyMessage, read_capture};
use heliwind_shared::live::{Channel, Event, LiveClient};
use heliwind_shared::messages::{Health, Message, WindEstimate, WindReport};
use heliwind_shared::taps::OBSERVED;
use heliwind_tests::{Proc, bin, project_root, run_args, run_bounded, unique_namespace};
use serde_json::Value;

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// `heliwind run --live PORT` on the 30 s closed-loop capture, logging into `log`.
fn live_run(ns: &str, log: &Path, port: u16) -> Proc {
    let mut args = run_args(
        ns,
        &project_root().join("tests/data/paper-closed-30s.mcap"),
        &project_root().join("tests/data/r50-60kg.toml"),
        log,
    );
    args.extend(["--live".into(), port.to_string().into()]);
    Proc::start(&bin("heliwind"), &args).unwrap()
}

/// Connects as Foxglove does and waits (until `deadline`) for every observed topic's channel.
fn connect(port: u16, deadline: Instant) -> LiveClient {
    let mut client = LiveClient::connect(&format!("ws://127.0.0.1:{port}"), deadline)
        .unwrap_or_else(|e| panic!("{e}"));
    while client.channels().len() < OBSERVED.len() {
        assert!(
            Instant::now() < deadline,
            "advertised {} channels",
            client.channels().len()
        );
        client.poll().unwrap();
    }
    client
}

fn subscribe(client: &mut LiveClient, topics: &[&str]) {
    let ids: Vec<u32> = client
        .channels()
        .iter()
        .filter(|c| topics.is_empty() || topics.contains(&c.topic.as_str()))
        .map(|c| c.id)
        .collect();
    assert!(!ids.is_empty());
    client.subscribe(&ids).unwrap();
}

fn channel<'a>(client: &'a LiveClient, topic: &str) -> &'a Channel {
    client
        .channels()
        .iter()
        .find(|c| c.topic == topic)
        .unwrap_or_else(|| panic!("{topic} not advertised"))
}

#[test]
fn the_live_view_serves_every_topic_and_a_client_that_never_reads_slows_nothing() {
    let ns = unique_namespace("live");
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("log.mcap");
    let port = free_port();
    let mut run = live_run(&ns, &log, port);
    let deadline = Instant::now() + Duration::from_secs(30);

    // A client that subscribes to everything and then never reads again.
    let mut stalled = connect(port, deadline);
    subscribe(&mut stalled, &[]);

    let mut client = connect(port, deadline);
    for spec in OBSERVED {
        let c = channel(&client, spec.name);
        assert_eq!(c.encoding, "json", "{}", spec.name);
        assert_eq!(c.schema_name, spec.schema, "{}", spec.name);
        assert_eq!(c.schema_encoding, "jsonschema", "{}", spec.name);
        let schema: Value = serde_json::from_str(&c.schema).unwrap();
        assert_eq!(
            Some(schema),
            AnyMessage::schema_json(spec.schema),
            "{}",
            spec.name
        );
    }
    let estimate_id = channel(&client, "/estimate/wind").id;
    let report_id = channel(&client, "/wind/report").id;
    subscribe(&mut client, &["/estimate/wind", "/wind/report"]);

    let mut estimates: Vec<WindEstimate> = Vec::new();
    let mut reports = 0;
    let wanted = Instant::now() + Duration::from_secs(20);
    while estimates.len() < 600 || reports < 2 {
        assert!(
            Instant::now() < wanted,
            "{} estimates and {reports} reports in 20 s",
            estimates.len()
        );
        let Some(Event::Message {
            channel, payload, ..
        }) = client.poll().unwrap()
        else {
            continue;
        };
        if channel == estimate_id {
            estimates.push(WindEstimate::from_json(&payload).unwrap());
        } else if channel == report_id {
            WindReport::from_json(&payload).unwrap();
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
    let logged = read_capture(&log).unwrap();
    let logged_estimates: Vec<WindEstimate> = logged.messages("/estimate/wind");
    for e in &estimates {
        assert!(
            logged_estimates.contains(e),
            "estimate at {} not in the log",
            e.t_ns
        );
    }
    for h in logged.messages::<Health>("/health/estimator") {
        assert_eq!(h.dropped, 0);
    }
    let live: Vec<Health> = logged.messages("/health/foxglove");
    assert!(live.last().is_some_and(|h| h.published > 0), "{live:?}");
}

#[test]
fn heliwind_record_keeps_the_live_stream_as_a_log_that_reports() {
    let ns = unique_namespace("record");
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("log.mcap");
    let recorded = dir.path().join("recorded.mcap");
    let port = free_port();
    let mut run = live_run(&ns, &log, port);
    let url = format!("ws://127.0.0.1:{port}");
    let out = recorded.to_str().unwrap();
    let record = run_bounded(
        &bin("heliwind"),
        &["record", &url, "--out", out, "--seconds", "8"],
        Duration::from_secs(30),
    );
    run.signal(libc::SIGTERM);
    assert_eq!(record.code, Some(0), "{}", record.output());
    assert_eq!(run.wait_timeout(Duration::from_secs(20)), Ok(Some(0)));
    assert!(
        record.stdout.starts_with("recorded "),
        "{}",
        record.output()
    );

    // Every observed topic that the pipeline published was recorded, each message as the
    // pipeline logged it (no downlink runs here).
    let kept = read_capture(&recorded).unwrap();
    let logged = read_capture(&log).unwrap();
    for spec in OBSERVED
        .iter()
        .filter(|s| logged.on(s.name).next().is_some())
    {
        let mine: Vec<&heliwind_shared::capture::Record> = kept.on(spec.name).collect();
        assert!(!mine.is_empty(), "{} not recorded", spec.name);
        let theirs: Vec<&heliwind_shared::capture::Record> = logged.on(spec.name).collect();
        for r in &mine {
            assert!(
                theirs.iter().any(|l| l.message == r.message),
                "{} at {} not in the log",
                spec.name,
                r.message.t_ns()
            );
        }
    }
    let estimates: Vec<WindEstimate> = kept.messages("/estimate/wind");
    assert!(estimates.len() > 200, "{} estimates", estimates.len());
    assert!(estimates.windows(2).all(|w| w[0].seq + 1 == w[1].seq));

    // heliwind report reads it as any log.
    let report = dir.path().join("report");
    let judge = run_bounded(
        &bin("heliwind"),
        &["report", out, "--out", report.to_str().unwrap()],
        Duration::from_secs(60),
    );
    assert_eq!(judge.code, Some(0), "{}", judge.output());
    assert!(report.join("wind_time.png").is_file());
}

#[test]
fn heliwind_record_without_a_live_view_fails_naming_the_address() {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("ws://127.0.0.1:{}", free_port());
    let out = dir.path().join("recorded.mcap");
    let record = run_bounded(
        &bin("heliwind"),
        &[
            "record",
            url.as_str(),
            "--out",
            out.to_str().unwrap(),
            "--connect-timeout",
            "0.5",
        ],
        Duration::from_secs(10),
    );
    assert!(
        matches!(record.code, Some(c) if c != 0),
        "{}",
        record.output()
    );
    assert!(
        record.output().contains(&format!("no live view at {url}")),
        "{}",
        record.output()
    );
}
