//! `heliwind-logger`: subscribes every topic of the pipeline and writes the MCAP log.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use heliwind_logger::recover::recover;
use heliwind_logger::taps::Taps;
use heliwind_logger::writer::{LogPolicy, LogWriter, read_metadata};
use heliwind_shared::cli::{ServiceArgs, check_output_file, refuse_output_over_inputs};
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
    /// Close the open chunk at least this often, s (bounds what a crash loses).
    #[arg(long, default_value_t = 0.5)]
    flush_interval_s: f64,
    /// Start a new file after this many MiB (0: never).
    #[arg(long, default_value_t = 0)]
    rotate_mib: u64,
    /// Start a new file after this many minutes (0: never).
    #[arg(long, default_value_t = 0.0)]
    rotate_min: f64,
    /// Overwrite `--out` if it exists (replays); by default a restarted logger continues in the
    /// next free numbered file and never destroys the previous log.
    #[arg(long)]
    overwrite: bool,
    /// fsync after every flush (survives a power cut of the host, costs I/O).
    #[arg(long)]
    fsync: bool,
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
        Some(broken) => recover_log(broken, &args),
        None => run(&args),
    })
}

fn run(args: &Args) -> anyhow::Result<()> {
    let policy = LogPolicy::from_options(
        args.flush_interval_s,
        args.rotate_mib,
        args.rotate_min,
        args.fsync,
    )?;
    let metadata = args.metadata.as_deref().map(read_metadata).transpose()?;
    let mut service = Service::open("logger", &args.service)?;
    let taps = Taps::open(service.ctx())?;
    let mut log = if args.overwrite {
        LogWriter::create(&args.out, policy, mono_ns())?
    } else {
        LogWriter::create_new(&args.out, policy, mono_ns())?
    }
    .with_metadata(metadata.unwrap_or_default())?;
    tracing::info!(file = %log.current_path().display(), "logging");

    let mut received = 0;
    service.run(&taps.listeners(), |pass| {
        let drained = taps.drain(&mut log)?;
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
    taps.drain(&mut log)?;
    let file = log.current_path().display().to_string();
    let written = log.finish().with_context(|| format!("finishing {file}"))?;
    tracing::info!(
        written = written.written,
        dropped = written.dropped,
        files = written.files,
        "log closed"
    );
    Ok(())
}

/// `--recover FILE`: rewrites a log whose end is missing into `--out`.
fn recover_log(broken: &std::path::Path, args: &Args) -> anyhow::Result<()> {
    refuse_output_over_inputs(&args.out, &[("file to recover", broken)])?;
    check_output_file(&args.out)?;
    let r = recover(broken, &args.out)?;
    println!(
        "recovered {} messages into {}",
        r.messages,
        args.out.display()
    );
    if let Some(damage) = r.damage {
        println!("the input ended early: {damage}");
    }
    Ok(())
}
