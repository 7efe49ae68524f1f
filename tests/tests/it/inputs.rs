//! Inputs and outputs of the commands (issue 11, section 4): an output that is an input of the
//! same command, an output folder that is missing or read-only, implausible vehicle files, bad
//! pipeline configurations and files that are not MCAP. Every rejection is exit status 2 with a
//! message naming what is wrong, and happens before any service starts.

use std::path::{Path, PathBuf};
use std::time::Duration;

use heliwind_shared::vehicle::Vehicle;
use heliwind_tests::{bin, project_root, run_bounded};

fn data(name: &str) -> PathBuf {
    project_root().join("tests/data").join(name)
}

/// Runs `program ARGS`, bounded; returns (status code, stderr).
fn run(program: &str, args: &[&Path]) -> (Option<i32>, String) {
    let ran = run_bounded(&bin(program), args, Duration::from_secs(120));
    (ran.code, ran.stderr)
}

/// `program ARGS` must exit 2 with a message holding every one of `needles`.
fn refused(program: &str, args: &[&Path], needles: &[&str]) -> String {
    let (status, stderr) = run(program, args);
    assert_eq!(status, Some(2), "{program} {args:?}: {stderr}");
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{program} {args:?}: the message must name `{needle}`: {stderr}"
        );
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

fn p(s: &str) -> &Path {
    Path::new(s)
}

/// A copy of the committed capture in `dir`.
/// `heliwind sim ARGS…`, which must succeed within a minute; its stdout.
fn simulated(args: &[&Path]) -> String {
    let args: Vec<&Path> = std::iter::once(p("sim"))
        .chain(args.iter().copied())
        .collect();
    let ran = run_bounded(&bin("heliwind"), &args, Duration::from_secs(60));
    assert_eq!(ran.code, Some(0), "{}", ran.output());
    ran.stdout
}

fn capture_copy(dir: &Path, name: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::copy(data("paper-closed-30s.mcap"), &path).unwrap();
    path
}

#[test]
fn an_output_that_is_an_input_of_the_same_command_is_refused_and_the_input_survives() {
    let dir = tempfile::tempdir().unwrap();
    let capture = capture_copy(dir.path(), "flight.mcap");
    let before = std::fs::read(&capture).unwrap();
    let vehicle = dir.path().join("vehicle.toml");
    std::fs::copy(data("r50-60kg.toml"), &vehicle).unwrap();
    let vehicle_before = std::fs::read(&vehicle).unwrap();
    let link = dir.path().join("link.mcap");
    std::os::unix::fs::symlink(&capture, &link).unwrap();
    let hard = dir.path().join("hard.mcap");
    std::fs::hard_link(&capture, &hard).unwrap();
    let relative = dir.path().join(".").join("flight.mcap");

    let replay = |out: &Path| {
        refused(
            "heliwind",
            &[p("replay"), &capture, p("--max"), p("--out"), out],
            &["is the capture", "flight.mcap"],
        )
    };
    replay(&capture);
    replay(&link);
    replay(&hard);
    replay(&relative);
    refused(
        "heliwind",
        &[
            p("replay"),
            &capture,
            p("--vehicle"),
            &vehicle,
            p("--out"),
            &vehicle,
        ],
        &["is the vehicle file", "vehicle.toml"],
    );
    refused(
        "heliwind",
        &[
            p("sim"),
            p("calm"),
            p("--vehicle"),
            &vehicle,
            p("--out"),
            &vehicle,
        ],
        &["is the vehicle file"],
    );
    refused(
        "heliwind",
        &[p("report"), &capture, p("--out"), &capture],
        &["is the log", "flight.mcap"],
    );
    refused(
        "heliwind",
        &[p("vibe"), &capture, p("--out"), &capture],
        &["is the capture", "flight.mcap"],
    );
    for (out, role) in [
        (&vehicle, "is the vehicle file"),
        (&capture, "is the capture"),
    ] {
        for command in ["calibrate", "identify"] {
            refused(
                "heliwind",
                &[
                    p(command),
                    &capture,
                    p("--vehicle"),
                    &vehicle,
                    p("--out"),
                    out,
                ],
                &[role],
            );
        }
    }
    // A folder output that would write one of its files over the input.
    let named_like_output = capture_copy(dir.path(), "vibe.json");
    refused(
        "heliwind",
        &[p("vibe"), &named_like_output, p("--out"), dir.path()],
        &["writes vibe.json", "is the capture"],
    );
    refused(
        "heliwind-logger",
        &[p("--recover"), &capture, p("--out"), &link],
        &["is the file to recover", "flight.mcap"],
    );
    assert_eq!(
        std::fs::read(&capture).unwrap(),
        before,
        "the capture was changed"
    );
    assert_eq!(
        std::fs::read(&vehicle).unwrap(),
        vehicle_before,
        "the vehicle file was changed"
    );
}

#[test]
fn an_output_into_a_missing_or_read_only_folder_is_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let capture = capture_copy(dir.path(), "flight.mcap");
    let missing = dir.path().join("no-such-folder/log.mcap");
    refused(
        "heliwind",
        &[p("replay"), &capture, p("--max"), p("--out"), &missing],
        &["no-such-folder", "does not exist"],
    );
    refused(
        "heliwind",
        &[p("sim"), p("calm"), p("--out"), &missing],
        &["no-such-folder", "does not exist"],
    );
    refused(
        "heliwind-logger",
        &[p("--recover"), &capture, p("--out"), &missing],
        &["no-such-folder", "does not exist"],
    );
    // procfs takes no new files, for root too: a folder that cannot be written.
    for args in [
        vec![
            p("replay"),
            &capture,
            p("--max"),
            p("--out"),
            p("/proc/heliwind-log.mcap"),
        ],
        vec![
            p("sim"),
            p("calm"),
            p("--out"),
            p("/proc/heliwind-capture.mcap"),
        ],
        vec![
            p("report"),
            &capture,
            p("--out"),
            p("/proc/heliwind-report"),
        ],
        vec![p("vibe"), &capture, p("--out"), p("/proc/heliwind-vibe")],
        vec![p("demo"), p("--out"), p("/proc/heliwind-demo")],
    ] {
        refused("heliwind", &args, &["--out /proc/heliwind-"]);
    }
    // Permissions, where they bind (not for root).
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        use std::os::unix::fs::PermissionsExt as _;
        let ro = dir.path().join("read-only");
        std::fs::create_dir(&ro).unwrap();
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
        refused(
            "heliwind",
            &[
                p("replay"),
                &capture,
                p("--max"),
                p("--out"),
                &ro.join("log.mcap"),
            ],
            &["read-only", "not writable"],
        );
    }
    assert!(!dir.path().join("no-such-folder").exists());
}

#[test]
fn a_file_that_is_not_mcap_is_refused_by_recover_and_replay() {
    let dir = tempfile::tempdir().unwrap();
    let not_mcap = dir.path().join("vehicle-not-a-log.mcap");
    std::fs::copy(data("r50-60kg.toml"), &not_mcap).unwrap();
    let out = dir.path().join("fixed.mcap");
    refused(
        "heliwind-logger",
        &[p("--recover"), &not_mcap, p("--out"), &out],
        &["vehicle-not-a-log.mcap", "not an MCAP file"],
    );
    assert!(
        !out.exists(),
        "nothing is written for a file that is not MCAP"
    );
    refused(
        "heliwind",
        &[p("replay"), &not_mcap, p("--max"), p("--out"), &out],
        &["vehicle-not-a-log.mcap", "not an MCAP file"],
    );
}

#[test]
fn an_implausible_vehicle_file_is_refused_naming_the_key_and_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(data("r50-60kg.toml")).unwrap();
    let out = dir.path().join("capture.mcap");
    for (from, to, needles) in [
        // Once a 4 TB allocation that aborted the simulator.
        (
            "delay_s = [0.0, 0.0, 0.0, 0.0]",
            "delay_s = [0.0, 0.0, 1e9, 0.0]",
            ["linear.delay_s[2]", "the limit is 1 s"],
        ),
        (
            "offset_m = [0.0, 0.0, 0.0]",
            "offset_m = [0.0, 0.0, 50.0]",
            ["imu.offset_m", "the limit is 5 m"],
        ),
    ] {
        assert!(good.contains(from), "{from}");
        let vehicle = dir.path().join("implausible.toml");
        std::fs::write(&vehicle, good.replacen(from, to, 1)).unwrap();
        let mut wanted = vec!["implausible.toml"];
        wanted.extend(needles);
        refused(
            "heliwind",
            &[
                p("sim"),
                p("calm"),
                p("--vehicle"),
                &vehicle,
                p("--out"),
                &out,
            ],
            &wanted,
        );
        let capture = data("paper-closed-30s.mcap");
        refused(
            "heliwind",
            &[
                p("replay"),
                &capture,
                p("--vehicle"),
                &vehicle,
                p("--max"),
                p("--out"),
                &out,
            ],
            &wanted,
        );
    }
    let huge = dir.path().join("huge.toml");
    std::fs::write(&huge, format!("{good}\n{}", "# padding\n".repeat(120_000))).unwrap();
    refused(
        "heliwind",
        &[p("sim"), p("calm"), p("--vehicle"), &huge, p("--out"), &out],
        &["huge.toml", "at most 1048576 bytes"],
    );
    assert!(!out.exists());
}

#[test]
fn a_bad_pipeline_configuration_is_refused_naming_the_users_file() {
    let dir = tempfile::tempdir().unwrap();
    let capture = data("paper-closed-30s.mcap");
    let out = dir.path().join("log.mcap");
    let config = dir.path().join("my-pipeline.toml");
    let replay = |needles: &[&str]| {
        refused(
            "heliwind",
            &[
                p("replay"),
                &capture,
                p("--config"),
                &config,
                p("--max"),
                p("--out"),
                &out,
            ],
            needles,
        )
    };
    // A syntax error: line and column in the user's file.
    std::fs::write(&config, "[wind-stats]\n\n[estimator]\nukf = = 3\n").unwrap();
    replay(&["my-pipeline.toml:4:7", "TOML syntax error"]);
    // A value a service refuses: the user's file and the full key, never the service's copy.
    std::fs::write(&config, "[wind-stats]\nno_such_key = 1\n").unwrap();
    let stderr = replay(&["my-pipeline.toml: key `wind-stats.no_such_key`"]);
    assert!(
        !stderr.contains("wind-stats.toml"),
        "names a temporary copy: {stderr}"
    );
    // calibrate reads the same file the same way.
    std::fs::write(&config, "[estimator.ukf]\nalpha = 1.0\n").unwrap();
    let calibrated = dir.path().join("calibrated.toml");
    refused(
        "heliwind",
        &[
            p("calibrate"),
            &capture,
            p("--vehicle"),
            &data("r50-60kg.toml"),
            p("--config"),
            &config,
            p("--out"),
            &calibrated,
        ],
        &["my-pipeline.toml: key `estimator.ukf.sigma_points`"],
    );
    assert!(!calibrated.exists());
    // A missing file: exit 2, the OS error said once.
    let missing = dir.path().join("absent.toml");
    let stderr = refused(
        "heliwind",
        &[
            p("replay"),
            &capture,
            p("--config"),
            &missing,
            p("--max"),
            p("--out"),
            &out,
        ],
        &["absent.toml", "No such file or directory"],
    );
    assert_eq!(
        stderr.matches("No such file or directory").count(),
        1,
        "{stderr}"
    );
    assert!(!out.exists());
}

#[test]
fn heliwind_sim_says_what_the_vehicle_file_as_flown_must_hold() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("harsh.mcap");
    let stdout = simulated(&[p("harsh"), p("--minutes"), p("0.1"), p("--out"), &out]);
    for needle in [
        "vehicle file as flown",
        "[mass] current_kg = 60.0 (the file: 50.0)",
        "[imu] offset_m = [-0.1, 0.05, 0.25]",
        "[linear] delay_s = [0.02, 0.02, 0.02, 0.02]",
    ] {
        assert!(stdout.contains(needle), "`{needle}` in {stdout}");
    }
    // The flight of the vehicle file itself needs nothing more.
    let vehicle = dir.path().join("as-flown.toml");
    let text = std::fs::read_to_string(data("r50-60kg.toml")).unwrap();
    std::fs::write(&vehicle, text).unwrap();
    let stdout = simulated(&[
        p("model-consistent"),
        p("--minutes"),
        p("0.1"),
        p("--vehicle"),
        &vehicle,
        p("--out"),
        &out,
    ]);
    assert!(!stdout.contains("as flown"), "{stdout}");
}

#[test]
fn heliwind_sim_writes_the_vehicle_file_as_flown_and_the_same_airframe_flies_again() {
    let dir = tempfile::tempdir().unwrap();
    let sim = |seed: &str, out: &Path, flown: &Path| {
        simulated(&[
            p("harsh"),
            p("--minutes"),
            p("0.05"),
            p("--seed"),
            p(seed),
            p("--airframe-seed"),
            p("7"),
            p("--out"),
            out,
            p("--vehicle-out"),
            flown,
        ])
    };
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let (fa, fb) = (dir.path().join("a.toml"), dir.path().join("b.toml"));
    sim("1", &a, &fa);
    sim("2", &b, &fb);
    let flown = Vehicle::load(&fa).unwrap();
    assert_eq!(flown.mass.current_kg, 60.0);
    assert_eq!(flown.imu_offset_m, [-0.1, 0.05, 0.25]);
    assert_eq!(flown.delay_s, [0.02; 4]);
    let base = Vehicle::default_r50().unwrap();
    assert_eq!(
        (flown.a, flown.b),
        (base.a, base.b),
        "the model is the file's"
    );
    assert_eq!(std::fs::read(&fa).unwrap(), std::fs::read(&fb).unwrap());
    // The same helicopter through other noise: the airframe in the capture's parameters,
    // other samples (sim's tests hold that the airframe seed fixes the derivative errors).
    let read = |path: &Path| heliwind_shared::capture::read_capture(path).unwrap();
    let (ca, cb) = (read(&a), read(&b));
    let parameters = ca
        .metadata
        .iter()
        .find(|(name, _)| name == "heliwind.sim")
        .and_then(|(_, m)| m.get("parameters"))
        .unwrap();
    assert!(parameters.contains(r#""airframe_seed":7"#), "{parameters}");
    let imu = |c: &heliwind_shared::capture::Capture| {
        c.on("/sensors/imu")
            .take(5)
            .map(|r| format!("{:?}", r.message))
            .collect::<Vec<_>>()
    };
    assert_eq!(imu(&ca).len(), 5);
    assert_ne!(imu(&ca), imu(&cb));
    // The capture's own output name is refused as the vehicle file's.
    refused(
        "heliwind",
        &[
            p("sim"),
            p("harsh"),
            p("--minutes"),
            p("0.05"),
            p("--out"),
            &a,
            p("--vehicle-out"),
            &a,
        ],
        &["--vehicle-out", "a.mcap"],
    );
}

#[test]
fn heliwind_calibrate_refuses_a_flight_whose_heading_does_not_turn() {
    let dir = tempfile::tempdir().unwrap();
    let capture = dir.path().join("hover.mcap");
    simulated(&[
        p("paper-closed"),
        p("--minutes"),
        p("2.5"),
        p("--out"),
        &capture,
    ]);
    let out = dir.path().join("calibrated.toml");
    refused(
        "heliwind",
        &[
            p("calibrate"),
            &capture,
            p("--vehicle"),
            &data("r50-60kg.toml"),
            p("--out"),
            &out,
        ],
        &["hover.mcap", "heading covers", "turn through at least 270°"],
    );
    assert!(!out.exists(), "nothing written");
}

#[test]
fn output_into_a_closed_pipe_ends_the_command_by_sigpipe_not_a_panic() {
    use std::os::unix::process::ExitStatusExt as _;
    let dir = tempfile::tempdir().unwrap();
    let stderr = std::fs::File::create(dir.path().join("stderr")).unwrap();
    let mut child = std::process::Command::new(bin("heliwind"))
        .args(["sim", "calm", "--seed", "1", "--minutes", "0.05", "--out"])
        .arg(dir.path().join("calm.mcap"))
        .stdout(std::process::Stdio::piped())
        .stderr(stderr)
        .spawn()
        .unwrap();
    // The reader goes away before the command prints its summary line (`… | true`).
    drop(child.stdout.take());
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "heliwind sim did not end"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let said = std::fs::read_to_string(dir.path().join("stderr")).unwrap();
    assert!(!said.contains("panicked"), "{said}");
    assert_eq!(status.signal(), Some(libc::SIGPIPE), "{status:?}: {said}");
}
