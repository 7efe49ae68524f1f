//! `heliwind-logger`: subscribes every topic of the pipeline and writes the MCAP log.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use heliwind_logger::recover::recover_into;
use heliwind_logger::taps::{Taps, drain_into};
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
    let metadata = args.metadata.as_deref().map(read_metadata).transpose()?;
    let mut service = Service::open("logger", &args.service)?;
    let taps = Taps::open(service.ctx())?;
    let mut log = LogWriter::open(&args.out, args.overwrite, policy, mono_ns())?
        .with_metadata(metadata.unwrap_or_default())?;
    tracing::info!(file = %log.current_path().display(), "logging");

    let mut received = 0;
    service.run(taps.listeners().into_iter().map(Some), |pass| {
        let drained = drain_into(&taps, &mut log)?;
        received += drained.messages;
        if let Some(e) = drained.last_estimate {
            pass.processed(e.t_ns, e.ingest_ns);
        }
        log.maybe_flush(mono_ns());
        let counters = pass.counters();
        counters.received = received;
        counters.published = log.counters().written;
        counters.dropped = taps.dropped() + log.counters().dropped;
        Ok(())
    })?;
    // Stopping: take what is still queued, then close the file properly.
    drain_into(&taps, &mut log)?;
    let file = log.current_path().display().to_string();
    log.finish().with_context(|| format!("finishing {file}"))?;
    Ok(())
}
