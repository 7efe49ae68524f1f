//! `heliwind-logger`: subscribes every topic of the pipeline and writes the MCAP log.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use heliwind_logger::recover::recover_into;
use heliwind_logger::taps::{Wake, drain_into};
use heliwind_logger::writer::{LogOptions, LogWriter, read_metadata};
use heliwind_shared::cli::ServiceArgs;
use heliwind_shared::ipc::mono_ns;
use heliwind_shared::service::{self, Service};

/// Logs every topic of the heliwind pipeline into MCAP.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// The log file (rotated files continue as `<stem>-0001.mcap`, …).
    #[arg(long, default_value = "heliwind-log.mcap")]
    out: PathBuf,
    #[command(flatten)]
    policy: LogOptions,
    /// Overwrite `--out` if it exists (replays); by default a restarted logger continues in the
    /// next free numbered file and never destroys the previous log.
    #[arg(long)]
    overwrite: bool,
    /// MCAP metadata records every log file starts with: a JSON object of records, each an
    /// object of string entries (`{"heliwind.version": {"version": "\"0.1.0\""}}`).
    #[arg(long, value_name = "FILE")]
    metadata: Option<PathBuf>,
    /// Drain the queues on a timer of this many ms instead of waking on every sample: the
    /// logger then wakes once per interval and no publisher signals it (a log needs no
    /// millisecond latency). Each topic's queue holds seconds of samples (the topic table's
    /// buffers), so nothing is lost. 0 wakes on every sample, as a `--max` replay needs: its
    /// bridge waits for the logger's acknowledgements.
    #[arg(long, default_value_t = 20.0, value_name = "MS")]
    coalesce_ms: f64,
    /// Instead of logging: rewrite the damaged log FILE completely into `--out`, and exit.
    #[arg(long, value_name = "FILE")]
    recover: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    service::main(&args.service, || match &args.recover {
        Some(broken) => {
            // A recovery is not stopped half-way by a signal: it finishes its file.
            heliwind_shared::ipc::signals::started();
            recover_into(broken, &args.out).map(|said| println!("{said}"))
        }
        None => run(&args),
    })
}

fn run(args: &Args) -> anyhow::Result<()> {
    let policy = args.policy.policy()?;
    let wake = Wake::from_coalesce_ms(args.coalesce_ms)?;
    let metadata = args.metadata.as_deref().map(read_metadata).transpose()?;
    let mut service = Service::open("logger", &args.service)?;
    let taps = wake.open(service.ctx())?;
    let mut log = LogWriter::open(&args.out, args.overwrite, policy, mono_ns())?
        .with_metadata(metadata.unwrap_or_default())?;
    tracing::info!(file = %log.current_path().display(), "logging");
    wake.run(&mut service, &taps, &mut log)?;
    // Stopping: take what is still queued, then close the file properly.
    drain_into(&taps, &mut log)?;
    let file = log.current_path().display().to_string();
    log.finish().with_context(|| format!("finishing {file}"))?;
    Ok(())
}
