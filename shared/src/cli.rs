//! What every heliwind binary shares: the common arguments, telemetry set-up and exit codes.
//!
//! Exit status (contract): 0 success, 2 bad usage or bad input (with a message that names the
//! file and the problem), 1 any other failure.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::ipc::DEFAULT_NAMESPACE;

/// Environment variable that sets the namespace when `--namespace` is not given.
pub const NAMESPACE_ENV: &str = "HELIWIND_NAMESPACE";

/// Arguments every service binary takes (flattened into its clap parser).
#[derive(Debug, Clone, clap::Args)]
pub struct ServiceArgs {
    /// Pipeline namespace: services only see services of the same namespace.
    #[arg(long, env = NAMESPACE_ENV, default_value = DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// The service's TOML configuration (built-in defaults when absent).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// An iceoryx2 configuration file (root path, limits); the namespace still sets the prefix.
    #[arg(long, env = "HELIWIND_IOX2_CONFIG")]
    pub iox2_config: Option<PathBuf>,
    /// Log filter, e.g. `info` or `heliwind_estimator=debug` (also `RUST_LOG`).
    #[arg(long, default_value = "info")]
    pub log: String,
}

/// Sets up `tracing` to stderr (filter from `RUST_LOG`, else `default_filter`) and routes
/// iceoryx2's own logging through it, at warning level unless `IOX2_LOG_LEVEL` says otherwise.
/// Colours only when stderr is a terminal and `NO_COLOR` is not set: a log piped to a file or
/// read by CI holds no escape codes.
pub fn init_telemetry(default_filter: &str) {
    // iceoryx2 reads its level once; set it before anything touches iceoryx2.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .or_else(|_| tracing_subscriber::EnvFilter::try_new(default_filter))
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(colour())
        .with_target(false)
        .try_init();
}

/// Whether stderr gets colours: a terminal, and no `NO_COLOR` (any non-empty value).
fn colour() -> bool {
    use std::io::IsTerminal as _;
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

/// An error that is the user's: bad usage or bad input. Exit status 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// Prints `err` with its whole context chain and maps it to the contract's exit status: 2 when
/// the chain holds a [`BadInput`], a configuration error or a capture that cannot be read, 1
/// otherwise (a capture that cannot be written included).
pub fn report(err: &anyhow::Error) -> ExitCode {
    eprintln!("error: {err:#}");
    // A capture that cannot be written (a full disk) is not the user's input: status 1.
    let bad_input = err.chain().any(|cause| {
        cause.is::<BadInput>()
            || cause.is::<crate::config::ConfigError>()
            || cause
                .downcast_ref::<crate::ipc::IpcError>()
                .is_some_and(crate::ipc::IpcError::is_usage)
            || cause
                .downcast_ref::<crate::namespace::HoldError>()
                .is_some_and(|e| matches!(e, crate::namespace::HoldError::Taken { .. }))
            || cause
                .downcast_ref::<crate::capture::CaptureError>()
                .is_some_and(|e| !matches!(e, crate::capture::CaptureError::Write { .. }))
    });
    if bad_input {
        ExitCode::from(2)
    } else {
        ExitCode::from(1)
    }
}

/// Runs a binary's `run` and turns its result into the exit status.
pub fn main_with(run: impl FnOnce() -> anyhow::Result<()>) -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => report(&err),
    }
}

/// Refuses an output that is the same file as one of the command's inputs (`replay X --out X`
/// would destroy the capture): same device and inode, so a symbolic or hard link, `./X` and an
/// absolute path are all caught. `inputs` pairs each input's role (for the message) with its
/// path; an input that does not exist is left to the command to report.
pub fn refuse_output_over_inputs(out: &Path, inputs: &[(&str, &Path)]) -> Result<(), BadInput> {
    for (role, input) in inputs {
        if same_file(out, input) {
            return Err(BadInput(format!(
                "--out {} is the {role} {} itself: writing it would destroy the input; choose another output",
                out.display(),
                input.display()
            )));
        }
    }
    Ok(())
}

/// The folder a file output goes into (`.` for a bare file name).
fn folder_of(out: &Path) -> PathBuf {
    match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Checks, before anything starts, that the file `out` can be written: its folder exists and
/// takes a new file (tried with a probe file that is removed at once, so a read-only mount is
/// caught as well as permissions), and an existing `out` is a file that opens for writing
/// (opened without truncating it).
pub fn check_output_file(out: &Path) -> Result<(), BadInput> {
    let bad = |what: String| BadInput(format!("--out {}: {what}", out.display()));
    if let Ok(meta) = std::fs::metadata(out) {
        if meta.is_dir() {
            return Err(bad("is a folder; a file name is needed".into()));
        }
        std::fs::OpenOptions::new()
            .write(true)
            .open(out)
            .map_err(|e| bad(format!("cannot be written: {e}")))?;
        return Ok(());
    }
    let folder = folder_of(out);
    match std::fs::metadata(&folder) {
        Ok(meta) if meta.is_dir() => {}
        Ok(_) => {
            return Err(bad(format!("{} is not a folder", folder.display())));
        }
        Err(e) => {
            return Err(bad(format!(
                "the folder {} does not exist ({e})",
                folder.display()
            )));
        }
    }
    probe_folder(&folder).map_err(|e| {
        bad(format!(
            "the folder {} is not writable: {e}",
            folder.display()
        ))
    })
}

/// Creates the output folder `out` (and its parents) if needed and checks that it takes files.
pub fn prepare_output_folder(out: &Path) -> Result<(), BadInput> {
    let bad = |what: String| BadInput(format!("--out {}: {what}", out.display()));
    if out.exists() && !out.is_dir() {
        return Err(bad("is a file; the output is a folder".into()));
    }
    std::fs::create_dir_all(out).map_err(|e| bad(format!("cannot create the folder: {e}")))?;
    probe_folder(out).map_err(|e| bad(format!("the folder is not writable: {e}")))
}

/// Creates and removes a uniquely named file in `folder`.
fn probe_folder(folder: &Path) -> std::io::Result<()> {
    let probe = folder.join(format!(".heliwind-write-check-{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)?;
    std::fs::remove_file(&probe)
}

/// Refuses an output folder that would receive a file named like one of the inputs
/// (`report X --out DIR` where X is `DIR/summary.json`): `written` are the names the command
/// writes into `folder`.
pub fn refuse_folder_over_inputs(
    folder: &Path,
    written: &[impl AsRef<str>],
    inputs: &[(&str, &Path)],
) -> Result<(), BadInput> {
    for name in written {
        let name = name.as_ref();
        let target = folder.join(name);
        if let Some((role, input)) = inputs.iter().find(|(_, p)| same_file(&target, p)) {
            return Err(BadInput(format!(
                "--out {}: the command writes {name} there, which is the {role} {} itself; choose another output folder",
                folder.display(),
                input.display()
            )));
        }
    }
    Ok(())
}

/// Whether `a` and `b` are the same existing file (same device and inode; a file that does not
/// exist is no input).
pub fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt as _;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}
