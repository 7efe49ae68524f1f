//! The MAVLink path against an independent peer (pymavlink, `tests/data/mavlink_peer.py`): an
//! autopilot plays a capture over UDP at real time into `heliwind run --mavlink`, a ground
//! station records what `heliwind-downlink` sends back.
//!
//! - What the live path estimates equals what a replay of the same samples estimates (the
//!   samples as sensor-bridge published them, read back from the log), bit for bit, and every
//!   `WIND_COV` the ground station got decodes to the estimate of its time.
//! - The samples the bridge published are the capture's, rounded to MAVLink's single precision.
//! - Lost, duplicated and reordered packets, a 3 s silence and an autopilot reboot are counted;
//!   nothing crashes, estimates resume after the silence and after the reboot, reordered
//!   samples are put back in time order; with the ground station's port closed, the pipeline's
//!   estimates are still those of the replay.

use std::collections::BTreeMap;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use heliwind_shared::capture::{AnyMessage, Capture, CaptureWriter, read_capture};
use heliwind_shared::ipc::Context;
use heliwind_shared::messages::{WindEstimate, health_status};
use heliwind_shared::topics;
use heliwind_shared::vehicle::DEFAULT_VEHICLE_TOML;
use heliwind_tests::{
    Proc, bin, project_root, python, replay_max_args, run_bounded, unique_namespace,
};

const RAW: [&str; 4] = [
    "/sensors/imu",
    "/sensors/ins",
    "/sensors/air",
    "/fcs/controls",
];

fn peer() -> PathBuf {
    project_root().join("tests/data/mavlink_peer.py")
}

fn capture() -> PathBuf {
    project_root().join("tests/data/paper-closed-30s.mcap")
}

/// A UDP port nobody uses right now on 127.0.0.1.
fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The built-in R-50 with a `[mavlink]` table: the PX4-style one, or with `ardupilot` the
/// outputs from `SERVO_OUTPUT_RAW` and the airspeed from `VFR_HUD`.
fn vehicle(dir: &Path, ardupilot: bool) -> PathBuf {
    let mavlink_table =
        std::fs::read_to_string(project_root().join("tests/data/mavlink-table.toml")).unwrap();
    let (name, table) = if ardupilot {
        let table = mavlink_table
            .replace("\"actuator_output_status\"", "\"servo_output_raw\"")
            .replace("\"scaled_pressure\"", "\"vfr_hud\"");
        ("r50-ardupilot.toml", table)
    } else {
        ("r50-mavlink.toml", mavlink_table)
    };
    let path = dir.join(name);
    std::fs::write(&path, format!("{DEFAULT_VEHICLE_TOML}\n{table}")).unwrap();
    path
}

/// Waits (at most 30 s) until each of `services` has published health in namespace `ns`.
fn wait_for_health(ns: &str, services: &[&str]) {
    let watcher = Context::new("test-watcher", ns, None).unwrap();
    let subs: Vec<_> = services
        .iter()
        .map(|s| {
            watcher
                .subscriber(topics::health_topic(s).unwrap(), false)
                .unwrap()
        })
        .collect();
    let mut heard = vec![false; services.len()];
    let deadline = Instant::now() + Duration::from_secs(30);
    while heard.iter().any(|h| !h) {
        assert!(
            Instant::now() < deadline,
            "not up within 30 s: {:?}",
            services
                .iter()
                .zip(&heard)
                .filter(|(_, h)| !**h)
                .collect::<Vec<_>>()
        );
        for (sub, h) in subs.iter().zip(heard.iter_mut()) {
            if let Ok(Some(_)) = sub.receive() {
                *h = true;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// One live run: the ground station, `heliwind run --mavlink … [--downlink …]`, the autopilot
/// with `peer_args`; stops the run when the autopilot is done. The log and the ground station's
/// lines (when it listened).
struct Live {
    log: Capture,
    received: Vec<serde_json::Value>,
    run_stdout: Vec<String>,
    /// The autopilot's summary line.
    autopilot: serde_json::Value,
}

fn fly(dir: &Path, tag: &str, peer_args: &[&str], downlink: Downlink) -> Live {
    let ardupilot = peer_args.contains(&"servo");
    let ns = unique_namespace(tag);
    let py = python();
    let log_path = dir.join(format!("{tag}.mcap"));
    let received_path = dir.join(format!("{tag}-gcs.jsonl"));
    let autopilot_port = free_port();
    let gcs_port = free_port();
    let mut gcs = match downlink {
        Downlink::ToGroundStation => {
            let mut gcs = Proc::start(
                &py,
                &[
                    peer().display().to_string(),
                    "gcs".into(),
                    "--listen".into(),
                    format!("udpin:127.0.0.1:{gcs_port}"),
                    "--out".into(),
                    received_path.display().to_string(),
                    "--duration".into(),
                    "120".into(),
                ],
            )
            .unwrap();
            let lines = gcs.collect_until(Duration::from_secs(30), |l| {
                l.iter().any(|l| l == "listening")
            });
            assert!(lines.iter().any(|l| l == "listening"), "gcs: {lines:?}");
            Some(gcs)
        }
        // Nobody listens on that port: the datagrams are refused.
        Downlink::ToClosedPort => None,
    };
    let mut run = Proc::start(
        &bin("heliwind"),
        &[
            "run".to_string(),
            "--namespace".into(),
            ns.to_string(),
            "--mavlink".into(),
            format!("udpin:127.0.0.1:{autopilot_port}"),
            "--downlink".into(),
            format!("udpout:127.0.0.1:{gcs_port}"),
            "--vehicle".into(),
            vehicle(dir, ardupilot).display().to_string(),
            "--out".into(),
            log_path.display().to_string(),
        ],
    )
    .unwrap();
    // Every service it runs, the downlink included (not the live view).
    let running: Vec<&str> = topics::SERVICES
        .into_iter()
        .filter(|s| *s != "foxglove")
        .collect();
    wait_for_health(&ns, &running);
    let mut autopilot: Vec<String> = vec![
        peer().display().to_string(),
        "autopilot".into(),
        "--capture".into(),
        capture().display().to_string(),
        "--to".into(),
        format!("udpout:127.0.0.1:{autopilot_port}"),
    ];
    autopilot.extend(peer_args.iter().map(|s| s.to_string()));
    let flown = run_bounded(&py, &autopilot, Duration::from_secs(90));
    assert_eq!(flown.code, Some(0), "autopilot: {}", flown.output());
    println!("{tag}: autopilot {}", flown.stdout.trim());
    let autopilot: serde_json::Value = serde_json::from_str(flown.stdout.trim()).unwrap();
    print_cpu(run.pid(), autopilot["wall_s"].as_f64().unwrap());
    // Let the last samples through the pipeline, then stop it as an operator would.
    std::thread::sleep(Duration::from_millis(1500));
    run.signal(libc::SIGTERM);
    let code = run.wait_timeout(Duration::from_secs(20)).unwrap();
    let run_stdout = run.collect_until(Duration::from_millis(200), |_| false);
    assert_eq!(code, Some(0), "heliwind run: {run_stdout:?}");
    if let Some(gcs) = &mut gcs {
        gcs.signal(libc::SIGTERM);
        assert_eq!(gcs.wait_timeout(Duration::from_secs(10)).unwrap(), Some(0));
    }
    // `run` keeps its namespace's files for a restart: the test's namespace removes them when
    // it is dropped.
    let received = std::fs::read_to_string(&received_path)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    Live {
        log: read_capture(&log_path).unwrap(),
        received,
        run_stdout,
        autopilot,
    }
}

/// CPU time so far of the two MAVLink processes under `heliwind run` (a measurement printed,
/// not asserted).
fn print_cpu(run: u32, flown_s: f64) {
    let tick = 100.0; // USER_HZ on Linux
    for (name, pid) in heliwind_tests::children_of(run) {
        if !(name.starts_with("heliwind-sensor") || name.starts_with("heliwind-downli")) {
            continue;
        }
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        let fields: Vec<&str> = stat
            .rsplit(')')
            .next()
            .unwrap_or("")
            .split_whitespace()
            .collect();
        let cpu = |i: usize| {
            fields
                .get(i)
                .and_then(|v| v.parse::<f64>().ok())
                .unwrap_or(0.0)
        };
        // After the `comm)`: field 14 utime and 15 stime of stat(5) are at 11 and 12.
        let cpu_s = (cpu(11) + cpu(12)) / tick;
        println!(
            "{name}: {cpu_s:.2} s CPU over the {flown_s:.1} s flight ({:.1} % of a core)",
            100.0 * cpu_s / flown_s
        );
    }
}

#[derive(Clone, Copy)]
enum Downlink {
    ToGroundStation,
    ToClosedPort,
}

/// The raw samples of a log as a capture of their own, replayed with `--max`: its estimates.
fn replayed(dir: &Path, tag: &str, log: &Capture) -> Vec<WindEstimate> {
    let raw = dir.join(format!("{tag}-raw.mcap"));
    let mut w = CaptureWriter::create(&raw).unwrap();
    for r in log
        .records
        .iter()
        .filter(|r| RAW.contains(&r.topic.as_str()))
    {
        r.message
            .write_to(&mut w, &r.topic, r.publish_time)
            .unwrap();
    }
    w.finish().unwrap();
    let out = dir.join(format!("{tag}-replayed.mcap"));
    let ran = run_bounded(
        &bin("heliwind"),
        &replay_max_args(&raw, &vehicle(dir, false), &out),
        Duration::from_secs(120),
    );
    assert_eq!(ran.code, Some(0), "replay: {}", ran.output());
    read_capture(&out)
        .unwrap()
        .messages::<WindEstimate>(topics::ESTIMATE_WIND.name())
}

/// The live estimates equal the replayed ones: same times, same wind, same σ, same status.
fn assert_same_estimates(live: &[WindEstimate], replay: &[WindEstimate]) {
    assert!(live.len() > 1000, "only {} live estimates", live.len());
    assert_eq!(live.len(), replay.len(), "estimate counts live vs replay");
    for (a, b) in live.iter().zip(replay) {
        assert_eq!(
            (a.t_ns, a.wind_ned_mps, a.wind_ned_std_mps, a.status),
            (b.t_ns, b.wind_ned_mps, b.wind_ned_std_mps, b.status),
            "live and replayed estimates differ"
        );
    }
}

fn f32_of(v: &serde_json::Value) -> f64 {
    v.as_f64()
        .or_else(|| v.as_str().and_then(|s| s.parse().ok()))
        .unwrap()
}

#[test]
fn the_live_mavlink_path_estimates_what_a_replay_of_its_samples_does_and_wind_cov_carries_it() {
    let dir = tempfile::tempdir().unwrap();
    let live = fly(
        dir.path(),
        "mavlink-live",
        &["--duration", "20"],
        Downlink::ToGroundStation,
    );
    let estimates = live
        .log
        .messages::<WindEstimate>(topics::ESTIMATE_WIND.name());
    assert_same_estimates(&estimates, &replayed(dir.path(), "mavlink-live", &live.log));

    // The bridge published the capture's samples, each rounded to f32 (MAVLink floats).
    let original = read_capture(&capture()).unwrap();
    let sent: Vec<_> = original
        .on(topics::SENSORS_IMU.name())
        .filter(|r| r.message.t_ns() < 20_000_000_000)
        .collect();
    let published: Vec<_> = live.log.on(topics::SENSORS_IMU.name()).collect();
    assert_eq!(published.len(), sent.len(), "IMU samples through MAVLink");
    for (a, b) in sent.iter().zip(&published) {
        let (AnyMessage::Imu(a), AnyMessage::Imu(b)) = (a.message, b.message) else {
            panic!("not IMU samples");
        };
        assert_eq!(a.t_ns, b.t_ns);
        assert_eq!(a.gyro_radps.map(|v| f64::from(v as f32)), b.gyro_radps);
        assert_eq!(a.accel_mps2.map(|v| f64::from(v as f32)), b.accel_mps2);
    }
    for topic in [
        topics::SENSORS_INS.name(),
        topics::SENSORS_AIR.name(),
        topics::FCS_CONTROLS.name(),
    ] {
        let n = original
            .on(topic)
            .filter(|r| r.message.t_ns() < 20_000_000_000)
            .count();
        assert_eq!(
            live.log.on(topic).count(),
            n,
            "{topic} samples through MAVLink"
        );
    }

    // Every WIND_COV decodes to the estimate of its time; they come at about 5 Hz.
    let by_time: BTreeMap<u64, &WindEstimate> =
        estimates.iter().map(|e| (e.t_ns / 1_000, e)).collect();
    let covs: Vec<_> = live
        .received
        .iter()
        .filter(|m| m["type"] == "WIND_COV")
        .collect();
    assert!(covs.len() >= 80, "{} WIND_COV in 20 s", covs.len());
    for m in &covs {
        let f = &m["fields"];
        let e = by_time[&f["time_usec"].as_u64().unwrap()];
        let [n, ea, d] = e.wind_ned_mps.map(|v| f64::from(v as f32));
        assert_eq!(
            [
                f32_of(&f["wind_x"]),
                f32_of(&f["wind_y"]),
                f32_of(&f["wind_z"])
            ],
            [n, ea, d]
        );
        let [sn, se, sd] = e.wind_ned_std_mps;
        assert_eq!(f32_of(&f["horiz_accuracy"]), f64::from(sn.hypot(se) as f32));
        assert_eq!(f32_of(&f["vert_accuracy"]), f64::from(sd as f32));
        assert!(f32_of(&f["wind_alt"]).is_nan());
        assert_eq!(m["sysid"], 1);
        assert_eq!(m["compid"], 191);
    }
    let named: Vec<_> = live
        .received
        .iter()
        .filter(|m| m["type"] == "NAMED_VALUE_FLOAT")
        .map(|m| m["fields"]["name"].as_str().unwrap_or_default().to_string())
        .collect();
    for name in ["wind_kt", "wind_dir", "turb_cls"] {
        assert!(
            named.iter().any(|n| n == name),
            "no NAMED_VALUE_FLOAT {name}: {named:?}"
        );
    }
    assert!(
        live.received
            .iter()
            .any(|m| m["type"] == "HEARTBEAT" && m["fields"]["type"] == 18),
        "no HEARTBEAT of an onboard controller"
    );
    // Latency from the autopilot sending HIGHRES_IMU to the ground station receiving the
    // WIND_COV of that sample's time (one clock: both peers on this machine).
    let start = live.autopilot["start_mono_ns"].as_u64().unwrap();
    let mut latency_ms: Vec<f64> = covs
        .iter()
        .map(|m| {
            let due = start + m["fields"]["time_usec"].as_u64().unwrap() * 1_000;
            (m["recv_mono_ns"].as_u64().unwrap() as f64 - due as f64) * 1e-6
        })
        .collect();
    latency_ms.sort_by(f64::total_cmp);
    let q = |p: f64| latency_ms[((latency_ms.len() - 1) as f64 * p) as usize];
    println!(
        "HIGHRES_IMU sent → WIND_COV of its time received: p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms ({} WIND_COV)",
        q(0.5),
        q(0.99),
        q(1.0),
        latency_ms.len()
    );
    assert!(
        q(0.0) > 0.0,
        "a WIND_COV arrived before its IMU sample was sent"
    );
}

/// The sensor-bridge summary `heliwind run` printed when it stopped.
fn bridge_summary(live: &Live) -> serde_json::Value {
    let summary = live
        .run_stdout
        .iter()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|v| v.get("mavlink").is_some())
        .unwrap_or_else(|| panic!("no sensor-bridge summary in {:?}", live.run_stdout));
    println!("sensor-bridge: {summary}");
    summary
}

#[test]
fn loss_duplicates_a_silence_and_a_reboot_are_counted_estimates_resume_and_match_the_replay() {
    let dir = tempfile::tempdir().unwrap();
    let live = fly(
        dir.path(),
        "mavlink-impaired",
        &[
            "--rate",
            "2",
            "--duration",
            "28",
            "--loss",
            "0.05",
            "--duplicate",
            "0.02",
            "--silence-at",
            "8",
            "--silence-s",
            "3",
            "--reboot-at",
            "18",
        ],
        Downlink::ToClosedPort,
    );
    let summary = bridge_summary(&live);
    let packets = summary["packets"].as_u64().unwrap();
    let lost = summary["lost"].as_u64().unwrap();
    assert!(
        (0.03..0.08).contains(&(lost as f64 / (packets + lost) as f64)),
        "lost {lost} of {}",
        packets + lost
    );
    assert!(summary["duplicated"].as_u64().unwrap() > 0);
    assert_eq!(summary["clock_resets"], 1);
    // The 3 s silence (1.5 s at twice real time), and the end of the flight.
    assert!(summary["silences"].as_u64().unwrap() >= 1);

    let healths: Vec<_> = live
        .log
        .on("/health/sensor-bridge")
        .filter_map(|r| match r.message {
            AnyMessage::Health(h) => Some(h),
            _ => None,
        })
        .collect();
    assert!(
        healths
            .iter()
            .any(|h| h.status & health_status::LINK_SILENT != 0),
        "the silence never showed in sensor-bridge's health"
    );
    assert!(
        healths.iter().all(|h| h.restarts == 0),
        "sensor-bridge restarted"
    );

    // Estimates before the silence, between it and the reboot, and after the reboot (the
    // pipeline's clock goes on 1 s after the last sample before it).
    let estimates = live
        .log
        .messages::<WindEstimate>(topics::ESTIMATE_WIND.name());
    let s = 1_000_000_000u64;
    for (from, to) in [(2 * s, 8 * s), (12 * s, 18 * s), (19 * s, 30 * s)] {
        assert!(
            estimates
                .iter()
                .filter(|e| (from..to).contains(&e.t_ns))
                .count()
                > 500,
            "too few estimates in [{from}, {to}) ns"
        );
    }
    // Lost and duplicated packets leave the samples in time order: the live estimates are
    // those of the replay, bit for bit, and a ground station that is not there changes nothing.
    assert_same_estimates(
        &estimates,
        &replayed(dir.path(), "mavlink-impaired", &live.log),
    );
}

#[test]
fn reordered_packets_are_counted_and_put_back_in_time_order() {
    let dir = tempfile::tempdir().unwrap();
    let live = fly(
        dir.path(),
        "mavlink-reordered",
        &["--rate", "2", "--duration", "12", "--reorder", "0.05"],
        Downlink::ToClosedPort,
    );
    let summary = bridge_summary(&live);
    let reordered = summary["reordered"].as_u64().unwrap();
    assert!(reordered > 100, "{reordered} reordered");
    // Held 25 ms of vehicle time, every late sample found its place: none refused, every
    // sample published, the estimates those of a replay (which sorts by time).
    assert_eq!(summary["rejected_total"], 0, "late samples were refused");
    assert_eq!(summary["published"]["/sensors/imu"], 2400);
    let estimates = live
        .log
        .messages::<WindEstimate>(topics::ESTIMATE_WIND.name());
    assert_same_estimates(
        &estimates,
        &replayed(dir.path(), "mavlink-reordered", &live.log),
    );
}

#[test]
fn an_ardupilot_style_stream_scaled_imu_servo_outputs_and_vfr_hud_gives_the_samples() {
    let dir = tempfile::tempdir().unwrap();
    let live = fly(
        dir.path(),
        "mavlink-ardupilot",
        &[
            "--rate",
            "2",
            "--duration",
            "10",
            "--imu",
            "scaled",
            "--controls",
            "servo",
            "--airspeed",
            "vfr_hud",
        ],
        Downlink::ToClosedPort,
    );
    let original = read_capture(&capture()).unwrap();
    let within = |topic: &str| {
        original
            .on(topic)
            .filter(|r| r.message.t_ns() < 10_000_000_000)
            .map(|r| r.message)
            .collect::<Vec<_>>()
    };
    // SCALED_IMU: milli-g and mrad/s, rounded.
    let sent = within(topics::SENSORS_IMU.name());
    let got: Vec<_> = live
        .log
        .on(topics::SENSORS_IMU.name())
        .map(|r| r.message)
        .collect();
    assert_eq!(got.len(), sent.len(), "IMU samples");
    for (a, b) in sent.iter().zip(&got) {
        let (AnyMessage::Imu(a), AnyMessage::Imu(b)) = (a, b) else {
            panic!("not IMU samples")
        };
        assert_eq!(a.t_ns, b.t_ns);
        for i in 0..3 {
            assert!((a.accel_mps2[i] - b.accel_mps2[i]).abs() <= 0.5e-3 * 9.80665 + 1e-9);
            assert!((a.gyro_radps[i] - b.gyro_radps[i]).abs() <= 0.5e-3 + 1e-9);
        }
    }
    // SERVO_OUTPUT_RAW: whole µs, 0.5 units of B per 500 µs.
    let sent = within(topics::FCS_CONTROLS.name());
    let got: Vec<_> = live
        .log
        .on(topics::FCS_CONTROLS.name())
        .map(|r| r.message)
        .collect();
    assert_eq!(got.len(), sent.len(), "control samples");
    for (a, b) in sent.iter().zip(&got) {
        let (AnyMessage::Controls(a), AnyMessage::Controls(b)) = (a, b) else {
            panic!("not control samples")
        };
        assert_eq!(a.t_ns, b.t_ns);
        for i in 0..4 {
            assert!((a.controls[i] - b.controls[i]).abs() <= 0.5e-3 + 1e-9);
        }
    }
    // VFR_HUD: the true airspeed back from the indicated one; no time stamp, so the sample
    // takes the latest IMU time (the peer sends air before the IMU of the same time).
    let sent = within(topics::SENSORS_AIR.name());
    let got: Vec<_> = live
        .log
        .on(topics::SENSORS_AIR.name())
        .map(|r| r.message)
        .collect();
    // The first comes before any IMU sample: it has no time and is dropped.
    assert_eq!(got.len() + 1, sent.len(), "air samples");
    let sent: BTreeMap<u64, f64> = sent
        .iter()
        .filter_map(|m| match m {
            AnyMessage::Air(a) => Some((a.t_ns, a.airspeed_mps)),
            _ => None,
        })
        .collect();
    for b in &got {
        let AnyMessage::Air(b) = b else {
            panic!("not an air sample")
        };
        let a = sent[&(b.t_ns + 5_000_000)];
        assert!(
            (a - b.airspeed_mps).abs() < 1e-4 * a.max(1.0),
            "{a} {}",
            b.airspeed_mps
        );
    }
    let estimates = live
        .log
        .messages::<WindEstimate>(topics::ESTIMATE_WIND.name());
    assert!(estimates.len() > 1500, "{} estimates", estimates.len());
}
