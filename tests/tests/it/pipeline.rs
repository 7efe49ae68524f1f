//! The whole pipeline as five real processes: replays of a committed capture, determinism, bad
//! captures, the independent reader of the logs, and services killed under `heliwind run`.

use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use heliwind_shared::capture::{
    AnyMessage, Capture, CaptureWriter, read_capture, read_capture_lenient,
};
use heliwind_shared::messages::{Imu, WindEstimate};
use heliwind_tests::{
    Proc, bin, children_of, edited_capture, project_root, python, replay_max_args, run_args,
    run_bounded, unique_namespace,
};

fn data(name: &str) -> PathBuf {
    project_root().join("tests/data").join(name)
}

fn replay(capture: &Path, log: &Path) -> (Option<i32>, String, String) {
    let args = replay_max_args(capture, &data("r50-60kg.toml"), log);
    let ran = run_bounded(&bin("heliwind"), &args, Duration::from_secs(180));
    (ran.code, ran.stdout, ran.stderr)
}

fn estimates(log: &Capture) -> Vec<WindEstimate> {
    log.messages("/estimate/wind")
}

#[test]
fn a_replay_logs_every_input_once_and_one_estimate_per_imu_sample() {
    let dir = tempfile::tempdir().unwrap();
    let log_path = dir.path().join("log.mcap");
    let capture = read_capture(&data("paper-closed-30s.mcap")).unwrap();
    let (status, stdout, stderr) = replay(&data("paper-closed-30s.mcap"), &log_path);
    assert_eq!(status, Some(0), "{stdout}\n{stderr}");
    let log = read_capture(&log_path).unwrap();
    let inputs = capture.counts();
    let logged = log.counts();
    for (topic, n) in &inputs {
        assert_eq!(
            logged.get(topic),
            Some(n),
            "{topic}: every input exactly once"
        );
        // Exactly once: sensor-bridge numbers what it republishes 0, 1, 2, …
        let seqs: Vec<u64> = log.on(topic).map(|r| r.message.seq()).collect();
        let mut sorted = seqs.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..*n as u64).collect::<Vec<_>>(), "{topic}");
    }
    let imu = inputs["/sensors/imu"];
    assert_eq!(logged.get("/filtered/imu"), Some(&imu));
    let est = estimates(&log);
    assert_eq!(est.len(), imu, "one /estimate/wind per IMU sample");
    assert!(
        est.iter()
            .all(|e| e.wind_ned_mps.iter().all(|w| w.is_finite()))
    );
    for s in [
        "sensor-bridge",
        "notch-filter",
        "estimator",
        "wind-stats",
        "logger",
    ] {
        assert!(
            logged.get(&format!("/health/{s}")).is_some_and(|n| *n >= 1),
            "/health/{s}"
        );
    }
    assert!(logged.get("/wind/report").is_some_and(|n| *n >= 20));

    // Accuracy against truth over the last 10 s (the filter has converged by then).
    let truth: Vec<heliwind_shared::messages::TruthWind> = log.messages("/truth/wind");
    let t_end = est.last().unwrap().t_ns;
    let window = |t: u64| t + 10_000_000_000 > t_end;
    let mean = |xs: &mut dyn Iterator<Item = [f64; 3]>| {
        let (mut s, mut n) = ([0.0; 3], 0.0);
        for x in xs {
            for i in 0..3 {
                s[i] += x[i];
            }
            n += 1.0;
        }
        s.map(|v| v / n)
    };
    let e = mean(
        &mut est
            .iter()
            .filter(|e| window(e.t_ns))
            .map(|e| e.wind_ned_mps),
    );
    let t = mean(
        &mut truth
            .iter()
            .filter(|w| window(w.t_ns))
            .map(|w| w.wind_ned_mps),
    );
    let horizontal = ((e[0] - t[0]).powi(2) + (e[1] - t[1]).powi(2)).sqrt();
    assert!(
        horizontal < 0.6,
        "10 s mean horizontal wind error {horizontal:.3} m/s (est {e:?}, truth {t:?})"
    );
    assert!((e[2] - t[2]).abs() < 0.5, "vertical {e:?} vs {t:?}");
}

#[test]
fn two_max_replays_give_the_same_estimates_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let mut runs = Vec::new();
    for i in 0..2 {
        let log_path = dir.path().join(format!("log{i}.mcap"));
        let (status, stdout, stderr) = replay(&data("paper-closed-30s.mcap"), &log_path);
        assert_eq!(status, Some(0), "{stdout}\n{stderr}");
        let est: Vec<_> = estimates(&read_capture(&log_path).unwrap())
            .into_iter()
            .map(|e| {
                let mut e = e;
                // Host times and counters differ between runs by nature; the values may not.
                e.ingest_ns = 0;
                e.seq = 0;
                e
            })
            .collect();
        runs.push(est);
    }
    // Two empty logs would be "identical": each run must hold one estimate per IMU sample.
    let imus = read_capture(&data("paper-closed-30s.mcap"))
        .unwrap()
        .messages::<Imu>("/sensors/imu")
        .len();
    assert!(imus > 0);
    assert_eq!(runs[0].len(), imus);
    assert_eq!(runs[1].len(), imus);
    for (i, (a, b)) in runs[0].iter().zip(&runs[1]).enumerate() {
        assert_eq!(
            serde_json::to_string(a).unwrap(),
            serde_json::to_string(b).unwrap(),
            "estimate {i} differs between two runs"
        );
        assert!(
            a.wind_ned_mps
                .iter()
                .zip(b.wind_ned_mps)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
    }
}

#[test]
fn the_python_mcap_reader_opens_every_log_and_each_message_validates() {
    let dir = tempfile::tempdir().unwrap();
    let log_path = dir.path().join("log.mcap");
    let (status, stdout, stderr) = replay(&data("paper-closed-30s.mcap"), &log_path);
    assert_eq!(status, Some(0), "{stdout}\n{stderr}");
    for file in [data("paper-closed-30s.mcap"), log_path] {
        let out = Command::new(python())
            .arg(data("validate_mcap.py"))
            .arg(&file)
            .output()
            .expect("the tests' Python environment runs");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}: {text}{}",
            file.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(text.starts_with("OK "), "{text}");
    }
}

fn rejected_count(stdout: &str) -> u64 {
    stdout
        .lines()
        .find_map(|l| l.trim().strip_prefix("rejected by sensor-bridge: "))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no rejection line in:\n{stdout}"))
}

#[test]
fn bad_captures_are_refused_with_status_2_and_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read(data("paper-closed-30s.mcap")).unwrap();
    let truncated = dir.path().join("truncated.mcap");
    std::fs::write(&truncated, &good[..good.len() / 2]).unwrap();
    let corrupt = dir.path().join("corrupt.mcap");
    let mut bytes = good.clone();
    let mid = bytes.len() / 3;
    for b in &mut bytes[mid..mid + 4096] {
        *b = b.wrapping_mul(31).wrapping_add(7);
    }
    std::fs::write(&corrupt, &bytes).unwrap();
    let missing = edited_capture(
        &data("paper-closed-30s.mcap"),
        &dir.path().join("missing.mcap"),
        |topic, m, _| (topic != "/sensors/air").then_some(m),
    );
    let wrong_schema = {
        let path = dir.path().join("wrong-schema.mcap");
        let mut w = CaptureWriter::new(Cursor::new(Vec::new()), "mem").unwrap();
        w.write(
            "/sensors/imu",
            &heliwind_shared::messages::Air {
                t_ns: 1,
                ..Default::default()
            },
        )
        .unwrap();
        std::fs::write(&path, w.finish().unwrap().into_inner()).unwrap();
        path
    };
    for (path, needle) in [
        (&truncated, "truncated.mcap"),
        (&corrupt, "corrupt.mcap"),
        (&missing, "/sensors/air"),
        (&wrong_schema, "heliwind.Imu"),
    ] {
        let log = dir.path().join("never.mcap");
        let (status, stdout, stderr) = replay(path, &log);
        assert_eq!(status, Some(2), "{}: {stdout}\n{stderr}", path.display());
        assert!(
            stderr.contains(needle),
            "{}: the error must name {needle}: {stderr}",
            path.display()
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

#[test]
fn nan_bursts_and_time_going_backwards_are_rejected_and_counted_not_fatal() {
    let dir = tempfile::tempdir().unwrap();
    let path = edited_capture(
        &data("paper-closed-30s.mcap"),
        &dir.path().join("faulty.mcap"),
        |topic, m, i| match (topic, m) {
            // A NaN burst of 20 IMU samples, and one INS sample whose clock jumps back.
            ("/sensors/imu", AnyMessage::Imu(mut imu)) if (2000..2020).contains(&i) => {
                imu.gyro_radps[1] = f64::NAN;
                Some(AnyMessage::Imu(imu))
            }
            ("/sensors/ins", AnyMessage::Ins(mut ins)) if i == 700 => {
                ins.t_ns -= 500_000_000;
                Some(AnyMessage::Ins(ins))
            }
            _ => Some(m),
        },
    );
    let log_path = dir.path().join("log.mcap");
    let (status, stdout, stderr) = replay(&path, &log_path);
    assert_eq!(status, Some(0), "{stdout}\n{stderr}");
    assert_eq!(rejected_count(&stdout), 21, "{stdout}");
    let log = read_capture(&log_path).unwrap();
    let est = estimates(&log);
    let imu: Vec<Imu> = read_capture(&path).unwrap().messages("/sensors/imu");
    assert_eq!(
        est.len(),
        imu.len() - 20,
        "every valid IMU sample is a filter step"
    );
    assert!(
        est.iter().all(|e| e
            .wind_ned_mps
            .iter()
            .chain(&e.wind_ned_std_mps)
            .all(|w| w.is_finite())),
        "no NaN out"
    );
}

#[test]
fn under_heliwind_run_each_killed_service_is_restarted_and_estimates_resume() {
    use heliwind_shared::ipc::{Context, mono_ns};
    use heliwind_shared::topics;

    let dir = tempfile::tempdir().unwrap();
    let ns = unique_namespace("run");
    let log = dir.path().join("live.mcap");
    let args = run_args(
        &ns,
        &data("paper-closed-30s.mcap"),
        &data("r50-60kg.toml"),
        &log,
    );
    let supervisor = Proc::start(&bin("heliwind"), &args).unwrap();
    let watcher = Context::new("test-watcher", &ns, None).unwrap();
    let estimates = watcher.subscriber(topics::ESTIMATE_WIND, false).unwrap();
    // Every estimate time the watcher saw, in arrival order, and the latest ingest stamp (the
    // host's CLOCK_MONOTONIC when sensor-bridge published the IMU sample it comes from).
    let seen = std::cell::RefCell::new(Vec::<u64>::new());
    let newest_ingest = std::cell::Cell::new(0u64);
    let drain = || {
        while let Ok(Some(e)) = estimates.receive() {
            if e.wind_ned_mps.iter().all(|w| w.is_finite()) {
                seen.borrow_mut().push(e.t_ns);
                newest_ingest.set(newest_ingest.get().max(e.ingest_ns));
            }
        }
    };
    // Waits until an estimate arrives from a sample ingested after `since_ns` (host
    // CLOCK_MONOTONIC): what was queued before a kill does not count. The time it took.
    let next_estimate = |since_ns: u64, limit: Duration| -> Option<Duration> {
        let started = Instant::now();
        while started.elapsed() < limit {
            drain();
            if newest_ingest.get() > since_ns {
                return Some(Duration::from_nanos(mono_ns().saturating_sub(since_ns)));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    };
    let mut logger_killed_at_t = 0;
    assert!(
        next_estimate(0, Duration::from_secs(10)).is_some(),
        "no estimate after start"
    );
    // comm names are cut to 15 characters by the kernel.
    let names = [
        ("sensor-bridge", "heliwind-sensor"),
        ("notch-filter", "heliwind-notch-"),
        ("estimator", "heliwind-estima"),
        ("wind-stats", "heliwind-wind-s"),
        ("logger", "heliwind-logger"),
    ];
    for (service, comm) in names {
        let before = children_of(supervisor.pid());
        let pid = *before
            .get(comm)
            .unwrap_or_else(|| panic!("{service} is not running: {before:?}"));
        // Drain what is queued, then kill.
        drain();
        if service == "logger" {
            logger_killed_at_t = seen.borrow().last().copied().unwrap_or(0);
        }
        // SAFETY: kill(2) on a process our own child started.
        unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
        let killed = mono_ns();
        // The others keep running.
        std::thread::sleep(Duration::from_millis(50));
        let during = children_of(supervisor.pid());
        for (other, c) in names {
            if other != service {
                assert!(
                    during.contains_key(c),
                    "{other} died when {service} was killed: {during:?}"
                );
            }
        }
        let took = next_estimate(killed, Duration::from_secs(2))
            .unwrap_or_else(|| panic!("no estimate within 2 s after killing {service}"));
        eprintln!(
            "{service}: estimates again {:.0} ms after the kill",
            took.as_secs_f64() * 1e3
        );
        // The supervisor restarted it.
        let deadline = Instant::now() + Duration::from_secs(3);
        loop {
            let now = children_of(supervisor.pid());
            if now.get(comm).is_some_and(|p| *p != pid) {
                break;
            }
            assert!(
                Instant::now() < deadline,
                "{service} was not restarted: {now:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    // Let the restarted logger write a while before everything stops.
    std::thread::sleep(Duration::from_millis(1500));
    supervisor.signal(libc::SIGTERM);
    let mut supervisor = supervisor;
    assert_eq!(
        supervisor.wait_timeout(Duration::from_secs(10)),
        Ok(Some(0))
    );
    // The log of the killed logger opens and holds everything up to the kill; the restarted
    // logger went on in a new file.
    // Everything up to the kill is there, except what the logger had not flushed yet (its
    // flush interval is 0.5 s; allow one more for the chunk being written).
    let (first, damage) = read_capture_lenient(&log).unwrap();
    assert!(
        damage.is_some(),
        "a SIGKILLed logger cannot have finished its file"
    );
    let logged: std::collections::BTreeSet<u64> = first
        .messages::<WindEstimate>("/estimate/wind")
        .iter()
        .map(|e| e.t_ns)
        .collect();
    let first_logged = *logged.first().expect("the first log holds estimates");
    let expected: Vec<u64> = seen
        .borrow()
        .iter()
        .copied()
        .filter(|t| *t >= first_logged && *t + 1_000_000_000 <= logger_killed_at_t)
        .collect();
    assert!(
        expected.len() > 200,
        "the logger ran for too short a time: {}",
        expected.len()
    );
    let missing: Vec<_> = expected.iter().filter(|t| !logged.contains(t)).collect();
    assert!(
        missing.is_empty(),
        "{} estimates before the kill are not in the log: {:?}",
        missing.len(),
        &missing[..missing.len().min(5)]
    );
    let second = read_capture(&dir.path().join("live-0001.mcap")).unwrap();
    assert!(
        second.on("/estimate/wind").count() > 100,
        "{:?}",
        second.counts()
    );
}
