//! Nothing lost in a `--max` replay, whatever the input's gaps (issue 11, section 2): holes of
//! 0.3, 2 and 10 s in `/sensors/imu`, a hole in `/sensors/ins`, 500 IMU samples rejected in a
//! row, every INS sample rejected. In each, every published input is logged exactly once, every
//! IMU sample is filtered and is one filter step, no service drops anything, the bridge gives up
//! on nobody, and the command exits 0 — a replay that lost data exits non-zero.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use heliwind_shared::capture::{AnyMessage, Capture, read_capture};
use heliwind_shared::messages::Health;
use heliwind_tests::{
    Proc, bin, children_of, edited_capture, project_root, replay_max_args, run_bounded,
};

const SECOND_NS: u64 = 1_000_000_000;

fn data(name: &str) -> PathBuf {
    project_root().join("tests/data").join(name)
}

/// The committed 30 s capture, edited; returns its path.
fn capture_with(
    dir: &Path,
    edit: impl FnMut(&str, AnyMessage, usize) -> Option<AnyMessage>,
) -> PathBuf {
    edited_capture(
        &data("paper-closed-30s.mcap"),
        &dir.join("capture.mcap"),
        edit,
    )
}

/// Whether `m` falls in `[from_s, from_s + length_s)` of the flight (from its first sample).
fn within(m: &AnyMessage, first_ns: u64, from_s: f64, length_s: f64) -> bool {
    let t = m.t_ns().saturating_sub(first_ns) as f64 / SECOND_NS as f64;
    (from_s..from_s + length_s).contains(&t)
}

fn first_t_ns() -> u64 {
    let capture = read_capture(&data("paper-closed-30s.mcap")).unwrap();
    capture
        .records
        .iter()
        .map(|r| r.message.t_ns())
        .min()
        .unwrap()
}

/// Replays `capture` with `--max`; the log and everything the command printed.
fn replay(capture: &Path) -> (Capture, String) {
    let log = capture.with_file_name("log.mcap");
    let args = replay_max_args(capture, &data("r50-60kg.toml"), &log);
    let ran = run_bounded(&bin("heliwind"), &args, Duration::from_secs(240));
    assert_eq!(ran.code, Some(0), "the replay failed:\n{}", ran.output());
    assert!(
        !ran.output().contains("DATA LOST"),
        "exit 0 after losing data:\n{}",
        ran.output()
    );
    (read_capture(&log).unwrap(), ran.output())
}

/// Which samples of each raw topic sensor-bridge accepts: those with finite fields.
fn accepted(capture: &Path) -> BTreeMap<String, usize> {
    let capture = read_capture(capture).unwrap();
    let mut n = BTreeMap::new();
    for r in &capture.records {
        let valid = match r.message {
            AnyMessage::Imu(m) => m
                .gyro_radps
                .iter()
                .chain(&m.accel_mps2)
                .all(|v| v.is_finite()),
            AnyMessage::Ins(m) => m
                .vel_ned_mps
                .iter()
                .chain(&m.euler_rad)
                .all(|v| v.is_finite()),
            _ => true,
        };
        if valid {
            *n.entry(r.topic.clone()).or_insert(0) += 1;
        }
    }
    n
}

/// Every accepted input is in the log exactly once (sensor-bridge numbers what it publishes
/// 0, 1, 2, …), every IMU sample is filtered, the estimates are `estimates` (given the IMU
/// sample count), and the last health of every service says it dropped nothing.
fn assert_nothing_lost(
    capture: &Path,
    log: &Capture,
    output: &str,
    estimates: impl Fn(usize) -> usize,
) {
    let accepted = accepted(capture);
    let logged = log.counts();
    for (topic, n) in &accepted {
        assert_eq!(
            logged.get(topic).copied().unwrap_or(0),
            *n,
            "{topic}: every input once\n{output}"
        );
        let mut seqs: Vec<u64> = log.on(topic).map(|r| r.message.seq()).collect();
        seqs.sort_unstable();
        assert_eq!(
            seqs,
            (0..*n as u64).collect::<Vec<_>>(),
            "{topic}: seq 0…{n} once each"
        );
    }
    let imu = accepted.get("/sensors/imu").copied().unwrap_or(0);
    assert!(imu > 1000, "the test capture has IMU samples");
    assert_eq!(
        logged.get("/filtered/imu").copied().unwrap_or(0),
        imu,
        "every IMU sample filtered"
    );
    assert_eq!(
        logged.get("/estimate/wind").copied().unwrap_or(0),
        estimates(imu),
        "estimates for {imu} IMU samples\n{output}"
    );
    let mut last: BTreeMap<String, Health> = BTreeMap::new();
    for r in &log.records {
        if let AnyMessage::Health(h) = r.message {
            last.insert(r.topic.clone(), h);
        }
    }
    assert_eq!(
        last.len(),
        5,
        "the five services' health: {:?}",
        last.keys()
    );
    for (topic, h) in &last {
        assert_eq!(h.dropped, 0, "{topic} dropped samples\n{output}");
    }
}

fn imu_hole(length_s: f64) {
    let dir = tempfile::tempdir().unwrap();
    let first = first_t_ns();
    let capture = capture_with(dir.path(), |topic, m, _| {
        (topic != "/sensors/imu" || !within(&m, first, 10.0, length_s)).then_some(m)
    });
    let (log, output) = replay(&capture);
    // The estimator steps across a short hole and restarts from the last INS after one longer
    // than its max_dt_s: one estimate per IMU sample either way.
    assert_nothing_lost(&capture, &log, &output, |imu| imu);
}

#[test]
fn an_imu_hole_of_300_ms_loses_nothing() {
    imu_hole(0.3);
}

#[test]
fn an_imu_hole_of_2_s_loses_nothing() {
    imu_hole(2.0);
}

#[test]
fn an_imu_hole_of_10_s_loses_nothing() {
    imu_hole(10.0);
}

#[test]
fn an_ins_hole_loses_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let first = first_t_ns();
    let capture = capture_with(dir.path(), |topic, m, _| {
        (topic != "/sensors/ins" || !within(&m, first, 8.0, 3.0)).then_some(m)
    });
    let (log, output) = replay(&capture);
    assert_nothing_lost(&capture, &log, &output, |imu| imu);
}

#[test]
fn five_hundred_rejected_imu_samples_in_a_row_lose_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let capture = capture_with(dir.path(), |topic, m, i| match m {
        AnyMessage::Imu(mut imu) if topic == "/sensors/imu" && (2000..2500).contains(&i) => {
            imu.accel_mps2[2] = f64::NAN;
            Some(AnyMessage::Imu(imu))
        }
        _ => Some(m),
    });
    let (log, output) = replay(&capture);
    assert!(
        output.contains("rejected by sensor-bridge: 500"),
        "the 500 are counted:\n{output}"
    );
    assert_nothing_lost(&capture, &log, &output, |imu| imu);
}

#[test]
fn every_ins_sample_rejected_loses_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let capture = capture_with(dir.path(), |topic, m, _| match m {
        AnyMessage::Ins(mut ins) if topic == "/sensors/ins" => {
            ins.vel_ned_mps[0] = f64::NAN;
            Some(AnyMessage::Ins(ins))
        }
        _ => Some(m),
    });
    let (log, output) = replay(&capture);
    // Without an INS solution the filter cannot start: no estimate, and nothing else lost.
    assert!(
        !log.counts().contains_key("/sensors/ins"),
        "no INS sample is published"
    );
    assert_nothing_lost(&capture, &log, &output, |_| 0);
}

/// A consumer that stops answering (SIGSTOP) for longer than sensor-bridge's stall limit (10 s)
/// is given up on; the samples it then misses are lost, and the command says so and exits 1.
#[test]
fn a_replay_that_loses_data_says_so_and_fails() {
    use heliwind_shared::ipc::Context;
    use heliwind_shared::topics;

    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("log.mcap");
    let args = replay_max_args(&data("paper-closed-30s.mcap"), &data("r50-60kg.toml"), &log);
    let mut replay = Proc::start(&bin("heliwind"), &args).unwrap();
    // The replay's private namespace; the first estimate says the estimator is in the flow.
    let watcher = Context::new("test-watcher", &format!("hwr{}", replay.pid()), None).unwrap();
    let estimates = watcher.subscriber(topics::ESTIMATE_WIND, false).unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    while estimates.receive().unwrap().is_none() {
        assert!(Instant::now() < deadline, "no estimate within 60 s");
        std::thread::sleep(Duration::from_millis(1));
    }
    let estimator = children_of(replay.pid())["heliwind-estima"];
    // SAFETY: kill(2) on a child of the replay this test started, found by its parent's pid.
    unsafe {
        libc::kill(estimator as libc::pid_t, libc::SIGSTOP);
    }
    let status = replay.wait_timeout(Duration::from_secs(120));
    // SAFETY: as above; the process may be gone already (the replay kills what does not stop).
    unsafe {
        libc::kill(estimator as libc::pid_t, libc::SIGCONT);
    }
    let output = replay
        .collect_until(Duration::from_secs(1), |_| false)
        .join("\n");
    assert_eq!(status, Ok(Some(1)), "the replay must fail:\n{output}");
    // This test's node kept the replay's namespace in use: its files are the test's to remove.
    let namespace = format!("hwr{}", replay.pid());
    drop((estimates, watcher));
    heliwind_tests::remove_namespace(&namespace);
}
