//! Helpers for heliwind's whole-pipeline tests: unique namespaces, child processes that are
//! always cleaned up (by process id) and bounded waits.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use heliwind_shared::capture::{AnyMessage, CaptureWriter, read_capture};

/// A namespace no other test (or test run) uses. Its files are removed when it is dropped:
/// declare it before the processes that use it, so that they are gone by then.
pub fn unique_namespace(tag: &str) -> TestNamespace {
    static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let tag: String = tag
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(8)
        .collect();
    TestNamespace(format!("t{}{}x{}", std::process::id(), tag, n))
}

/// A test's own namespace (see [`unique_namespace`]); reads as its name.
#[derive(Debug)]
pub struct TestNamespace(String);

impl std::ops::Deref for TestNamespace {
    type Target = str;
    fn deref(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for TestNamespace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl Drop for TestNamespace {
    fn drop(&mut self) {
        remove_namespace(&self.0);
    }
}

/// Removes every file of `namespace` (iceoryx2's and the role locks), after the processes that
/// used it are gone; says so on stderr when something still holds it.
pub fn remove_namespace(namespace: &str) {
    match heliwind_shared::namespace::remove_namespace_files(namespace, None) {
        Ok(c) if c.in_use.is_some() => eprintln!(
            "namespace {namespace} still in use, its files are kept: {}",
            c.in_use.unwrap_or_default()
        ),
        Ok(_) => {}
        Err(e) => eprintln!("removing namespace {namespace}: {e}"),
    }
}

/// A child process that is killed (SIGKILL, by its pid) and reaped when dropped.
#[derive(Debug)]
pub struct Proc {
    /// The child.
    pub child: Child,
    /// Lines of its stdout, as they come.
    pub lines: Option<mpsc::Receiver<String>>,
    name: String,
}

impl Proc {
    /// Starts `program` with `args`; stdout is captured line by line, stderr inherited.
    pub fn start<S: AsRef<std::ffi::OsStr>>(program: &Path, args: &[S]) -> std::io::Result<Proc> {
        Proc::start_with(program, args, &[])
    }

    /// Like [`Proc::start`], with extra environment variables.
    pub fn start_with<S: AsRef<std::ffi::OsStr>>(
        program: &Path,
        args: &[S],
        env: &[(&str, &str)],
    ) -> std::io::Result<Proc> {
        let mut cmd = Command::new(program);
        cmd.args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        for (k, v) in env {
            cmd.env(k, v);
        }
        let mut child = cmd.spawn()?;
        let (tx, rx) = mpsc::channel();
        if let Some(out) = child.stdout.take() {
            std::thread::spawn(move || {
                for line in BufReader::new(out).lines().map_while(Result::ok) {
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            });
        }
        Ok(Proc {
            child,
            lines: Some(rx),
            name: program.display().to_string(),
        })
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends `signal` to this process only.
    pub fn signal(&self, signal: i32) {
        // SAFETY: kill(2) on the pid of a child we own and have not reaped yet.
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, signal);
        }
    }

    /// Waits at most `timeout` for the process to exit; its status code (None if killed by a
    /// signal), or `Err` on timeout.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Result<Option<i32>, String> {
        let deadline = Instant::now() + timeout;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => return Ok(status.code()),
                Ok(None) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(10))
                }
                Ok(None) => return Err(format!("{} did not exit within {timeout:?}", self.name)),
                Err(e) => return Err(e.to_string()),
            }
        }
    }

    /// Collects stdout lines until `done(lines)` holds or `timeout` passes.
    pub fn collect_until(
        &mut self,
        timeout: Duration,
        mut done: impl FnMut(&[String]) -> bool,
    ) -> Vec<String> {
        let deadline = Instant::now() + timeout;
        let mut out = Vec::new();
        let Some(rx) = &self.lines else { return out };
        while Instant::now() < deadline && !done(&out) {
            match rx.recv_timeout(Duration::from_millis(20)) {
                Ok(line) => out.push(line),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
        }
        out
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// What a command printed, and how it ended.
#[derive(Debug, Clone)]
pub struct Ran {
    /// The exit status code (`None`: ended by a signal).
    pub code: Option<i32>,
    /// Everything it wrote on stdout.
    pub stdout: String,
    /// Everything it wrote on stderr.
    pub stderr: String,
}

impl Ran {
    /// stdout and stderr, for a failure message.
    pub fn output(&self) -> String {
        format!("{}\n{}", self.stdout, self.stderr)
    }
}

/// Runs `program ARGS` to its end with stdin closed, at most `timeout`: a command still running
/// then is killed (by its pid) and reaped, and the test fails saying so.
pub fn run_bounded<S: AsRef<std::ffi::OsStr>>(
    program: &Path,
    args: &[S],
    timeout: Duration,
) -> Ran {
    let files = (tempfile::tempfile(), tempfile::tempfile());
    let (Ok(mut out), Ok(mut err)) = files else {
        panic!("no temporary files for the output of {}", program.display());
    };
    let (Ok(out_w), Ok(err_w)) = (out.try_clone(), err.try_clone()) else {
        panic!("cannot share the output files of {}", program.display());
    };
    let shown = || {
        let args: Vec<_> = args.iter().map(|a| a.as_ref().to_string_lossy()).collect();
        format!("{} {}", program.display(), args.join(" "))
    };
    let mut child = Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .stdout(out_w)
        .stderr(err_w)
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}", shown()));
    let deadline = Instant::now() + timeout;
    let code = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status.code(),
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(20)),
            Ok(None) => {
                let _ = child.kill();
                let _ = child.wait();
                panic!("{} did not finish within {timeout:?}", shown());
            }
            Err(e) => panic!("{}: {e}", shown()),
        }
    };
    let read = |f: &mut std::fs::File| {
        use std::io::{Read, Seek};
        let mut text = String::new();
        let _ = f.seek(std::io::SeekFrom::Start(0));
        let _ = f.read_to_string(&mut text);
        text
    };
    Ran {
        code,
        stdout: read(&mut out),
        stderr: read(&mut err),
    }
}

/// `heliwind replay CAPTURE --vehicle VEHICLE --max --out LOG`'s arguments.
pub fn replay_max_args(capture: &Path, vehicle: &Path, log: &Path) -> Vec<std::ffi::OsString> {
    let mut args: Vec<std::ffi::OsString> = vec!["replay".into(), capture.into()];
    args.extend(["--vehicle".into(), vehicle.into(), "--max".into()]);
    args.extend(["--out".into(), log.into()]);
    args
}

/// `heliwind run --namespace NS --capture CAPTURE --vehicle VEHICLE --out LOG`'s arguments.
pub fn run_args(ns: &str, capture: &Path, vehicle: &Path, log: &Path) -> Vec<std::ffi::OsString> {
    let mut args: Vec<std::ffi::OsString> = vec!["run".into(), "--namespace".into(), ns.into()];
    args.extend(["--capture".into(), capture.into()]);
    args.extend([
        "--vehicle".into(),
        vehicle.into(),
        "--out".into(),
        log.into(),
    ]);
    args
}

/// Rewrites the capture `source` into `out` through `edit`, called with each record's topic,
/// message and index on its topic; it may change the message or drop it (`None`).
pub fn edited_capture(
    source: &Path,
    out: &Path,
    mut edit: impl FnMut(&str, AnyMessage, usize) -> Option<AnyMessage>,
) -> PathBuf {
    let shown = |e: &dyn std::fmt::Display| {
        format!("editing {} into {}: {e}", source.display(), out.display())
    };
    let capture = read_capture(source).unwrap_or_else(|e| panic!("{}", shown(&e)));
    let mut w = CaptureWriter::create(out).unwrap_or_else(|e| panic!("{}", shown(&e)));
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    for r in &capture.records {
        let i = index.entry(r.topic.clone()).or_insert(0);
        if let Some(m) = edit(&r.topic, r.message, *i) {
            m.write_to(&mut w, &r.topic, r.publish_time)
                .unwrap_or_else(|e| panic!("{}", shown(&e)));
        }
        *i += 1;
    }
    w.finish().unwrap_or_else(|e| panic!("{}", shown(&e)));
    out.to_path_buf()
}

/// The pids of the live direct children of `parent`, by their kernel name (`comm`, cut to 15
/// characters: `heliwind-estima`).
pub fn children_of(parent: u32) -> BTreeMap<String, u32> {
    let mut out = BTreeMap::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in entries.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // comm is in parentheses; ppid is the second field after it.
        let Some(close) = stat.rfind(')') else {
            continue;
        };
        let comm = stat[stat.find('(').map_or(0, |i| i + 1)..close].to_owned();
        let ppid = stat[close + 1..]
            .split_whitespace()
            .nth(1)
            .and_then(|p| p.parse::<u32>().ok());
        let state = stat[close + 1..].split_whitespace().next().unwrap_or("");
        if ppid == Some(parent) && state != "Z" {
            out.insert(comm, pid);
        }
    }
    out
}

/// The directory of the built binaries of this workspace (next to the test executable).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    let mut dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    if dir.ends_with("deps") {
        dir.pop();
    }
    dir
}

/// A workspace binary by name (`heliwind`, `heliwind-estimator`, …), built and up to date.
///
/// The pipeline tests run the real service binaries, which are other packages' targets: cargo
/// does not build them for this package's tests. The test command (`scripts/test.sh`) builds
/// them first; a test never builds anything itself. So that a test never runs a stale service
/// either (`cargo nextest run` straight after an edit), this panics, naming the command, when
/// the binary is missing or older than a file it is built from ([`newest_build_input`]).
pub fn bin(name: &str) -> PathBuf {
    let path = bin_dir().join(name);
    let build =
        "build them first: scripts/test.sh does, or `cargo build --workspace --bins --tests`";
    let built = std::fs::metadata(&path)
        .and_then(|m| m.modified())
        .unwrap_or_else(|e| panic!("{}: {e}; {build}", path.display()));
    if let Some((newest, source)) = newest_build_input(&project_root(), name) {
        assert!(
            built >= newest,
            "{} is older than {}: {build}",
            path.display(),
            source.display()
        );
    }
    path
}

/// The most recently modified file the binary `name` is built from, and its time: the `src/`
/// of its crate and of the heliwind crates it depends on, and the files they compile in. Only
/// files whose change makes cargo rebuild the binary count (a manifest edit that touches no
/// binary would otherwise leave it "stale" for good).
pub fn newest_build_input(root: &Path, name: &str) -> Option<(std::time::SystemTime, PathBuf)> {
    fn walk(path: &Path, newest: &mut Option<(std::time::SystemTime, PathBuf)>) {
        if path.is_dir() {
            for e in std::fs::read_dir(path).into_iter().flatten().flatten() {
                walk(&e.path(), newest);
            }
        } else if let Ok(t) = std::fs::metadata(path).and_then(|m| m.modified())
            && newest.as_ref().is_none_or(|(n, _)| t > *n)
        {
            *newest = Some((t, path.to_path_buf()));
        }
    }
    let service = |s: &str| format!("services/{s}/src");
    let own: Vec<String> = match name {
        "heliwind" => [
            "sim/src",
            "report/src",
            "assets/fonts",
            "cli/src",
            "cli/build.rs",
            "services/estimator/estimator.toml",
            "services/notch-filter/notch.toml",
            "services/wind-stats/wind-stats.toml",
        ]
        .iter()
        .map(|s| (*s).to_owned())
        .chain(["estimator", "notch-filter", "wind-stats"].map(service))
        .collect(),
        "heliwind-estimator" => vec![
            service("estimator"),
            "services/estimator/estimator.toml".into(),
        ],
        "heliwind-notch-filter" => vec![
            service("notch-filter"),
            "services/notch-filter/notch.toml".into(),
        ],
        "heliwind-wind-stats" => vec![
            service("wind-stats"),
            "services/wind-stats/wind-stats.toml".into(),
        ],
        "ipc_probe" => vec!["tests/src".into()],
        other => other
            .strip_prefix("heliwind-")
            .map(service)
            .into_iter()
            .collect(),
    };
    // Every binary builds on shared, and shared compiles in the default vehicle.
    let mut newest = None;
    for input in ["shared/src", "vehicles/r50-hover.toml"]
        .into_iter()
        .chain(own.iter().map(String::as_str))
    {
        walk(&root.join(input), &mut newest);
    }
    newest
}

/// The Python interpreter of the project's own test environment, made on first use.
///
/// The environment lives in `target/pyenv`, is made with `python3 -m venv` and holds exactly
/// `tests/requirements.txt`; it is remade when that file changes. Concurrent test processes
/// (nextest runs each test in its own) serialise on a lock file, so it is made once. Nothing is
/// installed outside `target/`. Panics with what is missing when it cannot be made: a test
/// that needs Python never passes by skipping.
pub fn python() -> PathBuf {
    match python_env() {
        Ok(python) => python,
        Err(e) => panic!("the tests' Python environment cannot be made: {e:#}"),
    }
}

fn python_env() -> anyhow::Result<PathBuf> {
    use anyhow::Context;
    let requirements_path = project_root().join("tests/requirements.txt");
    let requirements = std::fs::read_to_string(&requirements_path)
        .with_context(|| format!("reading {}", requirements_path.display()))?;
    let target = bin_dir()
        .parent()
        .map(Path::to_path_buf)
        .context("the test executable is not inside a cargo target directory")?;
    let env = target.join("pyenv");
    let python = env.join("bin/python");
    let stamp = env.join("requirements.txt");

    let lock_path = target.join("pyenv.lock");
    let lock = std::fs::File::create(&lock_path)
        .with_context(|| format!("creating {}", lock_path.display()))?;
    // SAFETY: flock(2) on a file descriptor this function owns; released when `lock` closes.
    if unsafe { libc::flock(std::os::fd::AsRawFd::as_raw_fd(&lock), libc::LOCK_EX) } != 0 {
        return Err(std::io::Error::last_os_error())
            .with_context(|| format!("locking {}", lock_path.display()));
    }
    if python.exists() && std::fs::read_to_string(&stamp).ok().as_ref() == Some(&requirements) {
        return Ok(python);
    }
    if env.exists() {
        std::fs::remove_dir_all(&env).with_context(|| format!("removing {}", env.display()))?;
    }
    run(Command::new("python3").args(["-m", "venv"]).arg(&env))
        .context("python3 with its venv module is needed (Debian: python3-venv)")?;
    run(Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "-r",
        ])
        .arg(&requirements_path))
    .with_context(|| format!("installing {}", requirements_path.display()))?;
    std::fs::write(&stamp, &requirements)
        .with_context(|| format!("writing {}", stamp.display()))?;
    Ok(python)
}

fn run(cmd: &mut Command) -> anyhow::Result<()> {
    let out = cmd.output().map_err(|e| anyhow::anyhow!("{cmd:?}: {e}"))?;
    anyhow::ensure!(
        out.status.success(),
        "{cmd:?} failed ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr).trim()
    );
    Ok(())
}

/// The project root.
pub fn project_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}
