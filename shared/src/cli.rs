//! What every heliwind binary shares: the common arguments, telemetry set-up and exit codes.
//!
//! Exit status (contract): 0 success, 2 bad usage or bad input (with a message that names the
//! file and the problem), 1 any other failure.

use std::path::PathBuf;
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
pub fn init_telemetry(default_filter: &str) {
    // iceoryx2 reads its level once; set it before anything touches iceoryx2.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Warn);
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .or_else(|_| tracing_subscriber::EnvFilter::try_new(default_filter))
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}

/// An error that is the user's: bad usage or bad input. Exit status 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// Prints `err` with its whole context chain and maps it to the contract's exit status: 2 when
/// the chain holds a [`BadInput`], a configuration or capture error, 1 otherwise.
pub fn report(err: &anyhow::Error) -> ExitCode {
    eprintln!("error: {err:#}");
    let bad_input = err.chain().any(|cause| {
        cause.is::<BadInput>()
            || cause.is::<crate::config::ConfigError>()
            || cause.is::<crate::capture::CaptureError>()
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
