//! Processes and shared memory (issue 11, section 3): the services die with their supervisor,
//! a namespace holds one pipeline (and one of each service), no file heliwind makes is
//! writable by others, a replay leaves nothing behind, `heliwind clean` removes what a killed
//! pipeline left, and a service that refuses its input at start-up (exit 2) is not restarted.

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use heliwind_shared::ipc::Context;
use heliwind_shared::topics;
use heliwind_tests::{
    Proc, bin, children_of, project_root, run_args, run_bounded, unique_namespace,
};

fn data(name: &str) -> PathBuf {
    project_root().join("tests/data").join(name)
}

/// Where iceoryx2 keeps the files of a namespace besides `/dev/shm` (its default root).
const IOX_ROOT: &str = "/tmp/iceoryx2";

/// The files of namespace `ns` (its prefix `ns_`, then an iceoryx2 or lock name).
fn files_of(ns: &str) -> Vec<PathBuf> {
    let prefix = format!("{ns}_");
    let mut out = Vec::new();
    for dir in ["/dev/shm", IOX_ROOT, &format!("{IOX_ROOT}/services")] {
        let Ok(entries) = std::fs::read_dir(dir) else {
            continue;
        };
        out.extend(
            entries
                .flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
                .map(|e| e.path()),
        );
    }
    out
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| {
            s.rfind(')')
                .map(|i| s[i + 1..].split_whitespace().next() != Some("Z"))
        })
        .unwrap_or(false)
}

/// Starts `heliwind run` on the committed capture in `ns`, and waits (bounded) until its five
/// services run and estimates flow (so every service holds its role); returns it with their
/// pids.
fn start_run(ns: &str, log: &Path) -> (Proc, Vec<u32>) {
    let args = run_args(
        ns,
        &data("paper-closed-30s.mcap"),
        &data("r50-60kg.toml"),
        log,
    );
    let run = Proc::start(&bin("heliwind"), &args).unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let children = children_of(run.pid());
        if children.len() == 5 {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "five services within 30 s: {children:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let watcher = Context::new("test-watcher", ns, None).unwrap();
    let estimates = watcher.subscriber(topics::ESTIMATE_WIND, false).unwrap();
    while estimates.receive().unwrap().is_none() {
        assert!(Instant::now() < deadline, "no estimate within 30 s");
        std::thread::sleep(Duration::from_millis(5));
    }
    let pids = children_of(run.pid()).into_values().collect();
    (run, pids)
}

/// Waits (bounded by `limit`) until no pid of `pids` is alive.
fn all_gone(pids: &[u32], limit: Duration) -> bool {
    let deadline = Instant::now() + limit;
    while Instant::now() < deadline {
        if pids.iter().all(|p| !alive(*p)) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

#[test]
fn one_pipeline_per_namespace_owner_only_files_and_the_services_die_with_a_killed_supervisor() {
    let dir = tempfile::tempdir().unwrap();
    let ns = unique_namespace("life");
    let (mut run, pids) = start_run(&ns, &dir.path().join("live.mcap"));

    // A second pipeline, or a second sensor-bridge, in the same namespace is refused.
    let second = run_bounded(
        &bin("heliwind"),
        &[
            "run",
            "--namespace",
            &ns,
            "--capture",
            data("paper-closed-30s.mcap").to_str().unwrap(),
            "--out",
            dir.path().join("second.mcap").to_str().unwrap(),
        ],
        Duration::from_secs(30),
    );
    assert_eq!(second.code, Some(2), "{}", second.output());
    assert!(
        second.stderr.contains(&format!(
            "namespace `{ns}` already has a pipeline (pid {})",
            run.pid()
        )),
        "{}",
        second.stderr
    );
    let bridge = run_bounded(
        &bin("heliwind-sensor-bridge"),
        &[
            "--namespace",
            &ns,
            "--capture",
            data("paper-closed-30s.mcap").to_str().unwrap(),
            "--rate",
            "1",
        ],
        Duration::from_secs(30),
    );
    assert_eq!(bridge.code, Some(2), "{}", bridge.output());
    assert!(
        bridge.stderr.contains("already has a sensor-bridge"),
        "{}",
        bridge.stderr
    );
    assert!(pids.iter().all(|p| alive(*p)), "the first set runs on");

    // Nothing of the namespace is writable by group or others.
    let files = files_of(&ns);
    assert!(files.len() > 20, "the namespace's files: {files:?}");
    for f in &files {
        let mode = std::fs::symlink_metadata(f).unwrap().mode() & 0o777;
        assert_eq!(mode & 0o022, 0, "{} has mode {mode:o}", f.display());
    }

    // SIGKILL of the supervisor: the five go with it, and the logger closes its file.
    let killed = Instant::now();
    run.signal(libc::SIGKILL);
    run.wait_timeout(Duration::from_secs(10)).ok();
    assert!(
        all_gone(&pids, Duration::from_secs(10)),
        "services outlived their supervisor: {:?}",
        pids.iter().filter(|p| alive(**p)).collect::<Vec<_>>()
    );
    eprintln!(
        "the five services were gone {:.0} ms after the supervisor's SIGKILL",
        killed.elapsed().as_secs_f64() * 1e3
    );
    let log = heliwind_shared::capture::read_capture(&dir.path().join("live.mcap"));
    assert!(log.is_ok(), "the log is complete: {:?}", log.err());

    // What the killed set left is removed by `heliwind clean`.
    let clean = run_bounded(
        &bin("heliwind"),
        &["clean", "--namespace", &ns],
        Duration::from_secs(30),
    );
    assert_eq!(clean.code, Some(0), "{}", clean.output());
    assert!(
        clean.stdout.contains(&format!("{ns}: removed")),
        "{}",
        clean.stdout
    );
    assert_eq!(files_of(&ns), Vec::<PathBuf>::new(), "{}", clean.stdout);
}

#[test]
fn a_killed_replay_takes_its_services_with_it_and_a_finished_one_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let replay_args = |log: &Path, pacing: &str| {
        let mut a = vec![
            "replay".to_owned(),
            data("paper-closed-30s.mcap").display().to_string(),
            "--out".into(),
            log.display().to_string(),
        ];
        a.push(pacing.into());
        a
    };
    // At real time the replay lasts 30 s: long enough to kill it in the middle.
    let args = replay_args(&dir.path().join("killed.mcap"), "--rate=1");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut replay = Proc::start(&bin("heliwind"), &args).unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let pids = loop {
        let children = children_of(replay.pid());
        if children.len() == 5 {
            break children.into_values().collect::<Vec<_>>();
        }
        assert!(Instant::now() < deadline, "five services: {children:?}");
        std::thread::sleep(Duration::from_millis(20));
    };
    let ns = format!("hwr{}", replay.pid());
    replay.signal(libc::SIGKILL);
    replay.wait_timeout(Duration::from_secs(10)).ok();
    assert!(
        all_gone(&pids, Duration::from_secs(10)),
        "services outlived the replay"
    );
    let clean = run_bounded(
        &bin("heliwind"),
        &["clean", "--namespace", &ns],
        Duration::from_secs(30),
    );
    assert_eq!(clean.code, Some(0), "{}", clean.output());
    assert_eq!(files_of(&ns), Vec::<PathBuf>::new());

    // A replay that ends, well or badly, removes its namespace's files itself.
    let args = replay_args(&dir.path().join("log.mcap"), "--max");
    let mut done = Proc::start(
        &bin("heliwind"),
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
    )
    .unwrap();
    let ns = format!("hwr{}", done.pid());
    assert_eq!(done.wait_timeout(Duration::from_secs(180)), Ok(Some(0)));
    assert_eq!(files_of(&ns), Vec::<PathBuf>::new());
}

#[test]
fn a_service_that_refuses_its_input_at_start_up_is_not_restarted() {
    let dir = tempfile::tempdir().unwrap();
    let ns = unique_namespace("exit2");
    // sensor-bridge reads the capture: a file that is not MCAP is exit 2.
    let not_mcap = dir.path().join("notes.mcap");
    std::fs::write(&not_mcap, "not a capture\n").unwrap();
    let run = run_bounded(
        &bin("heliwind"),
        &[
            "run",
            "--namespace",
            &ns,
            "--capture",
            not_mcap.to_str().unwrap(),
            "--out",
            dir.path().join("live.mcap").to_str().unwrap(),
        ],
        Duration::from_secs(60),
    );
    assert_eq!(run.code, Some(2), "{}", run.output());
    assert!(
        run.stderr
            .contains("sensor-bridge refused its input or configuration (exit 2)")
            && run.stderr.contains("notes.mcap"),
        "{}",
        run.stderr
    );
    assert!(
        !run.stderr.contains("restarting it"),
        "retried:\n{}",
        run.stderr
    );
    // Logs into a file (not a terminal) carry no colour codes.
    assert!(run.stderr.contains("INFO"), "{}", run.stderr);
    assert!(
        !run.stderr.contains('\u{1b}'),
        "escape codes:\n{}",
        run.stderr
    );
    let clean = run_bounded(
        &bin("heliwind"),
        &["clean", "--namespace", &ns],
        Duration::from_secs(30),
    );
    assert_eq!(clean.code, Some(0), "{}", clean.output());
}

/// Leaves in `ns` what a service killed while creating a service's segment leaves: a dead node
/// and an empty, write-only `.dynamic` segment, modified `age` ago.
fn leave_a_half_created_segment(ns: &str, age: Duration) -> PathBuf {
    let mut first = Proc::start(
        &bin("heliwind-wind-stats"),
        &["--namespace", ns, "--log", "warn"],
    )
    .unwrap();
    // Up once it publishes health, which it does only when every port is open: killed
    // earlier, it could leave a half-created segment of its own, too young to be removed, on
    // which the next start would wait for good.
    let watcher = Context::new("test-watcher", ns, None).unwrap();
    let health = watcher
        .subscriber(topics::HEALTH_WIND_STATS, false)
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while health.receive().unwrap().is_none() {
        assert!(Instant::now() < deadline, "wind-stats did not come up");
        std::thread::sleep(Duration::from_millis(20));
    }
    drop((health, watcher));
    first.signal(libc::SIGKILL);
    first.wait_timeout(Duration::from_secs(10)).unwrap();
    let segment = files_of(ns)
        .into_iter()
        .find(|p| p.extension().is_some_and(|e| e == "dynamic"))
        .expect("a service segment of the killed process");
    let file = std::fs::OpenOptions::new()
        .write(true)
        .open(&segment)
        .unwrap();
    file.set_len(0).unwrap();
    file.set_modified(std::time::SystemTime::now() - age)
        .unwrap();
    drop(file);
    std::fs::set_permissions(
        &segment,
        std::os::unix::fs::PermissionsExt::from_mode(0o200),
    )
    .unwrap();
    segment
}

#[test]
fn a_segment_half_created_by_a_killed_process_neither_hangs_a_start_nor_outlives_a_sigterm() {
    // iceoryx2 0.10 waits without a timeout for such a segment to be sized. An old one is
    // removed before the node is created: the next start comes up.
    let ns = unique_namespace("orphan");
    let segment = leave_a_half_created_segment(&ns, Duration::from_secs(5));
    let mut second = Proc::start(
        &bin("heliwind-wind-stats"),
        &["--namespace", &ns, "--log", "warn"],
    )
    .unwrap();
    // The service alone removes the orphan: the test's own node (whose context would remove
    // it too, and whose iceoryx2 node would clean the dead node beside the service's) is made
    // only once it is gone.
    let deadline = Instant::now() + Duration::from_secs(20);
    while segment.exists() {
        if let Ok(Some(status)) = second.child.try_wait() {
            panic!("wind-stats ended ({status}) before it removed the orphaned segment");
        }
        assert!(
            Instant::now() < deadline,
            "the orphaned segment is still there 20 s after the start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let watcher = Context::new("test-watcher", &ns, None).unwrap();
    let health = watcher
        .subscriber(topics::HEALTH_WIND_STATS, false)
        .unwrap();
    while health.receive().unwrap().is_none() {
        if let Ok(Some(status)) = second.child.try_wait() {
            panic!("wind-stats ended ({status}) started beside a half-created segment");
        }
        assert!(
            Instant::now() < deadline,
            "no health from a service started beside a half-created segment"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    second.signal(libc::SIGTERM);
    assert_eq!(second.wait_timeout(Duration::from_secs(10)), Ok(Some(0)));
    drop((health, watcher));

    // A fresh one (its creator may still be at work) is left alone, and the start waits on it:
    // a SIGTERM still ends that start at once, with status 0.
    let ns = unique_namespace("orphan");
    let segment = leave_a_half_created_segment(&ns, Duration::ZERO);
    // However the test ends, the segment is aged before the namespace's files are removed
    // (iceoryx2's cleanup would wait on a young one for good): dropped before `ns`.
    let _aged = AgeOnDrop(segment);
    let mut stuck = Proc::start(
        &bin("heliwind-wind-stats"),
        &["--namespace", &ns, "--log", "warn"],
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        stuck.wait_timeout(Duration::ZERO).is_err(),
        "it should still be starting"
    );
    stuck.signal(libc::SIGTERM);
    assert_eq!(stuck.wait_timeout(Duration::from_secs(5)), Ok(Some(0)));
}

#[test]
fn heliwind_clean_right_after_a_kill_waits_for_the_young_half_created_segment_and_removes_it() {
    // As when a run has just ended with a service killed while it created a segment: the
    // segment is younger than ORPHAN_AGE. iceoryx2's cleanup would wait on it for good; clean
    // waits until it is old enough (at most ORPHAN_AGE) and removes it, then everything else.
    let ns = unique_namespace("young");
    let segment = leave_a_half_created_segment(&ns, Duration::ZERO);
    let _aged = AgeOnDrop(segment.clone());
    let clean = run_bounded(
        &bin("heliwind"),
        &["clean", "--namespace", &ns],
        Duration::from_secs(20),
    );
    assert_eq!(clean.code, Some(0), "{}", clean.output());
    assert!(!segment.exists(), "the half-created segment is still there");
    assert_eq!(files_of(&ns), Vec::<PathBuf>::new(), "{}", clean.output());
}

/// Ages a half-created segment when dropped, so that the namespace's removal takes it.
struct AgeOnDrop(PathBuf);

impl Drop for AgeOnDrop {
    fn drop(&mut self) {
        if let Ok(file) = std::fs::OpenOptions::new().write(true).open(&self.0) {
            let _ = file.set_modified(std::time::SystemTime::now() - Duration::from_secs(5));
        }
    }
}
