//! `--log-time utc`: a log whose MCAP `log_time` is on the realtime clock (viewers show the
//! flight's date and real duration), while every message's `t_ns` stays the vehicle clock; each
//! file records the offset, and the log still reports and replays like one on the vehicle clock.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use heliwind_shared::capture::read_capture;
use heliwind_tests::{bin, project_root, replay_max_args, run_bounded};

fn realtime_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

#[test]
fn a_utc_log_is_on_the_realtime_clock_and_still_reports_and_replays() {
    let dir = tempfile::tempdir().unwrap();
    let capture = project_root().join("tests/data/paper-closed-30s.mcap");
    let vehicle = project_root().join("tests/data/r50-60kg.toml");
    let log = dir.path().join("utc.mcap");
    let mut args = replay_max_args(&capture, &vehicle, &log);
    args.extend(["--log-time".into(), "utc".into()]);
    let before = realtime_ns();
    let ran = run_bounded(&bin("heliwind"), &args, Duration::from_secs(120));
    assert_eq!(ran.code, Some(0), "{}", ran.output());
    let after = realtime_ns();

    let read = read_capture(&log).unwrap();
    let (_, time) = read
        .metadata
        .iter()
        .find(|(name, _)| name == "heliwind.time")
        .expect("a heliwind.time record");
    assert_eq!(time["log_time"], "\"utc\"");
    let origin: u64 = time["origin_ns"].parse().unwrap();
    assert!(read.records.len() > 10_000, "{}", read.records.len());
    for r in &read.records {
        assert_eq!(r.log_time, r.message.t_ns() + origin, "{}", r.topic);
    }
    // The first message is logged between the start and the end of the replay, on the
    // realtime clock; the log spans the flight's own 30 s, not the replay's few.
    let first = read.records.iter().map(|r| r.log_time).min().unwrap();
    let last = read.records.iter().map(|r| r.log_time).max().unwrap();
    assert!(
        (before..=after).contains(&first),
        "{before} {first} {after}"
    );
    assert!(
        (29e9..31e9).contains(&((last - first) as f64)),
        "{}",
        last - first
    );

    let report = dir.path().join("report");
    let ran = run_bounded(
        &bin("heliwind"),
        &[
            "report".as_ref(),
            log.as_os_str(),
            "--out".as_ref(),
            report.as_os_str(),
        ],
        Duration::from_secs(120),
    );
    assert_eq!(ran.code, Some(0), "{}", ran.output());
    assert!(report.join("summary.json").exists());

    let again = dir.path().join("again.mcap");
    let ran = run_bounded(
        &bin("heliwind"),
        &replay_max_args(&log, &vehicle, &again),
        Duration::from_secs(120),
    );
    assert_eq!(ran.code, Some(0), "{}", ran.output());
    let replayed = read_capture(&again).unwrap();
    let estimates = |c: &heliwind_shared::capture::Capture| {
        c.on("/estimate/wind")
            .map(|r| r.message)
            .map(|m| match m {
                heliwind_shared::capture::AnyMessage::WindEstimate(e) => (e.t_ns, e.wind_ned_mps),
                _ => unreachable!(),
            })
            .collect::<Vec<_>>()
    };
    let (a, b) = (estimates(&read), estimates(&replayed));
    assert!(!a.is_empty());
    assert_eq!(a, b, "replaying the UTC log gives the same estimates");
}
