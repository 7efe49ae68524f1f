//! Each of the seven service binaries alone: it starts, opens its ports, publishes
//! `/health/<service>` at 1 Hz and exits 0 within a second of SIGTERM.

use std::time::{Duration, Instant};

use heliwind_shared::ipc::Context;
use heliwind_shared::topics;
use heliwind_tests::{Proc, bin, project_root, unique_namespace};

#[test]
fn every_service_publishes_health_at_1_hz_and_stops_cleanly_on_sigterm() {
    let capture = project_root().join("tests/data/paper-closed-30s.mcap");
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("log.mcap");
    for service in topics::SERVICES {
        let ns = unique_namespace(service);
        let watcher = Context::new("test-watcher", &ns, None).unwrap();
        let health = watcher
            .subscriber(topics::health_topic(service).unwrap(), false)
            .unwrap();
        let mut args = vec![
            "--namespace".to_string(),
            ns.to_string(),
            "--log".into(),
            "warn".into(),
        ];
        match service {
            "sensor-bridge" => args.extend(
                [
                    "--capture",
                    capture.to_str().unwrap(),
                    "--rate",
                    "1",
                    "--pace-on",
                    "",
                ]
                .map(String::from),
            ),
            "logger" => args.extend(["--out".to_string(), log.display().to_string()]),
            // A ground station port that nobody listens on: the downlink runs all the same.
            "downlink" => args.extend(["--to".to_string(), "udpout:127.0.0.1:9".into()]),
            // Any free port: tests run side by side.
            "foxglove" => args.extend(["--port".to_string(), "0".into()]),
            _ => {}
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let mut proc = Proc::start(&bin(&format!("heliwind-{service}")), &args).unwrap();
        // Three health samples take a little over two seconds at 1 Hz.
        let started = Instant::now();
        let mut stamps = Vec::new();
        while stamps.len() < 3 && started.elapsed() < Duration::from_secs(6) {
            while let Ok(Some(h)) = health.receive() {
                stamps.push(h.ingest_ns);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(
            stamps.len() >= 3,
            "{service}: {} health samples in 6 s",
            stamps.len()
        );
        for pair in stamps.windows(2) {
            let period = (pair[1] - pair[0]) as f64 * 1e-9;
            assert!(
                (0.9..1.6).contains(&period),
                "{service}: health period {period:.3} s"
            );
        }
        proc.signal(libc::SIGTERM);
        let stopping = Instant::now();
        assert_eq!(
            proc.wait_timeout(Duration::from_secs(1)),
            Ok(Some(0)),
            "{service}: exit status on SIGTERM"
        );
        eprintln!(
            "{service}: stopped {:.0} ms after SIGTERM",
            stopping.elapsed().as_secs_f64() * 1e3
        );
    }
}

#[test]
fn every_binary_answers_help() {
    for name in [
        "heliwind",
        "heliwind-sensor-bridge",
        "heliwind-notch-filter",
        "heliwind-estimator",
        "heliwind-wind-stats",
        "heliwind-logger",
        "heliwind-downlink",
    ] {
        let out = std::process::Command::new(bin(name))
            .arg("--help")
            .output()
            .unwrap();
        assert!(out.status.success(), "{name} --help");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("Usage"), "{name}: {text}");
        if name == "heliwind" {
            for sub in ["demo", "replay", "sim", "report", "run"] {
                assert!(text.contains(sub), "heliwind --help lacks {sub}");
            }
        }
    }
}
