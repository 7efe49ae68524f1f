//! Helpers for heliwind's whole-pipeline tests: unique namespaces, child processes that are
//! always cleaned up (by process id) and bounded waits.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// A namespace no other test (or test run) uses.
pub fn unique_namespace(tag: &str) -> String {
    static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let tag: String = tag
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(8)
        .collect();
    format!("t{}{}x{}", std::process::id(), tag, n)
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
    pub fn start(program: &Path, args: &[&str]) -> std::io::Result<Proc> {
        Proc::start_with(program, args, &[])
    }

    /// Like [`Proc::start`], with extra environment variables.
    pub fn start_with(
        program: &Path,
        args: &[&str],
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

/// The directory of the built binaries of this workspace (next to the test executable).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    let mut dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    if dir.ends_with("deps") {
        dir.pop();
    }
    dir
}

/// A workspace binary by name (`heliwind`, `heliwind-estimator`, …), built first if needed.
///
/// The pipeline tests run the real service binaries, which are other packages' targets: cargo
/// does not build them for this package's tests, so the first call builds them, in the same
/// profile as the tests and with `--tests` in the selection. That is what `scripts/test.sh`
/// builds before the tests: cargo resolves features per invocation, and a plain `--bins` build
/// (no dev-dependencies) would compile most dependencies a second time with other features. So
/// under the test command this is a no-op, and a test never runs a stale service.
pub fn bin(name: &str) -> PathBuf {
    static BUILT: std::sync::OnceLock<()> = std::sync::OnceLock::new();
    BUILT.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.current_dir(project_root()).args([
            "build",
            "--workspace",
            "--bins",
            "--tests",
            "--quiet",
        ]);
        if bin_dir().ends_with("release") {
            cmd.arg("--release");
        }
        let status = cmd
            .status()
            .expect("cannot run cargo to build the service binaries");
        assert!(status.success(), "building the service binaries failed");
    });
    bin_dir().join(name)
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
