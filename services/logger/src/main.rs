//! `heliwind-logger`: subscribes every topic of the pipeline and writes the MCAP log.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use heliwind_logger::recover::recover;
use heliwind_logger::writer::{LogPolicy, LogWriter};
use heliwind_shared::capture::{AnyMessage, MetadataRecord};
use heliwind_shared::cli::{
    BadInput, ServiceArgs, check_output_file, init_telemetry, main_with, refuse_output_over_inputs,
};
use heliwind_shared::ipc::{
    self, Context, Flow, HealthCounters, HealthReporter, IpcError, Subscriber, Wake, mono_ns,
};
use heliwind_shared::messages::Message;
use heliwind_shared::pacing::Acknowledger;
use heliwind_shared::topics;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc as iox;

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

/// A subscriber of any type, as the logger sees it.
trait Tap {
    fn drain(&self, log: &mut LogWriter) -> Result<u64, IpcError>;
    fn listener(&self) -> Option<&Listener<iox::Service>>;
    fn dropped(&self) -> u64;
}

impl<T: Message + Into<AnyMessage>> Tap for Subscriber<T> {
    fn drain(&self, log: &mut LogWriter) -> Result<u64, IpcError> {
        let mut n = 0;
        while let Some(msg) = self.receive()? {
            log.log(self.topic().name(), &msg.into(), mono_ns());
            n += 1;
        }
        Ok(n)
    }
    fn listener(&self) -> Option<&Listener<iox::Service>> {
        Subscriber::listener(self)
    }
    fn dropped(&self) -> u64 {
        Subscriber::dropped(self)
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    init_telemetry(&args.service.log);
    main_with(|| run(args))
}

fn run(args: Args) -> anyhow::Result<()> {
    if let Some(broken) = &args.recover {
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
        return Ok(());
    }
    ipc::signals::install().context("installing the signal handler")?;
    let ctx = Context::new(
        "logger",
        &args.service.namespace,
        args.service.iox2_config.as_deref(),
    )?;
    // The estimate is drained first: every raw sample it derives from was published before it,
    // so after a pass that logged estimate k, the raw inputs up to k are logged too.
    let estimate = ctx.subscriber(topics::ESTIMATE_WIND, true)?;
    let mut taps: Vec<Box<dyn Tap>> = Vec::new();
    macro_rules! tap { ($($t:expr),* $(,)?) => { $( taps.push(Box::new(ctx.subscriber($t, true)?)); )* }; }
    tap!(
        topics::SENSORS_IMU,
        topics::SENSORS_INS,
        topics::SENSORS_AIR,
        topics::FCS_CONTROLS,
        topics::SENSORS_ROTOR,
        topics::REFERENCE_ANEMOMETER,
        topics::TRUTH_WIND,
        topics::TRUTH_STATE,
        topics::FILTERED_IMU,
        topics::FILTERED_IMU_STATUS,
        topics::ESTIMATE_STATE,
        topics::WIND_REPORT,
        topics::WIND_REPORT_WINDOWS,
        topics::HEALTH_SENSOR_BRIDGE,
        topics::HEALTH_NOTCH_FILTER,
        topics::HEALTH_ESTIMATOR,
        topics::HEALTH_WIND_STATS,
        topics::HEALTH_LOGGER,
        topics::HEALTH_DOWNLINK,
    );
    let ack = Acknowledger::open(&ctx)?;
    let mut health = HealthReporter::new(&ctx)?;
    let policy = LogPolicy {
        flush_interval_ns: (args.flush_interval_s.max(0.01) * 1e9) as u64,
        rotate_bytes: args.rotate_mib * 1024 * 1024,
        rotate_ns: (args.rotate_min.max(0.0) * 60e9) as u64,
        fsync_on_flush: args.fsync,
    };
    let metadata = match &args.metadata {
        Some(path) => read_metadata(path)?,
        None => Vec::new(),
    };
    let mut log = if args.overwrite {
        LogWriter::create(&args.out, policy, mono_ns())?
    } else {
        LogWriter::create_new(&args.out, policy, mono_ns())?
    }
    .with_metadata(metadata)?;
    tracing::info!(file = %log.current_path().display(), "logging");

    let mut listeners: Vec<&Listener<iox::Service>> =
        taps.iter().filter_map(|t| t.listener()).collect();
    listeners.extend(estimate.listener());
    listeners.extend(ack.listeners());
    let mut counters = HealthCounters::default();
    let mut processed = 0u64;
    ipc::event_loop(
        &listeners,
        HealthReporter::tick_period(),
        |wake| -> anyhow::Result<Flow> {
            let horizon = ack.horizon()?;
            let mut last_estimate = None;
            while let Some(e) = estimate.receive()? {
                log.log(estimate.topic().name(), &e.into(), mono_ns());
                counters.latency_from(e.ingest_ns);
                last_estimate = Some(e);
                processed += 1;
            }
            for tap in &taps {
                processed += tap.drain(&mut log)?;
            }
            if let Some(e) = last_estimate {
                counters.t_ns = e.t_ns;
            }
            ack.acknowledge(
                horizon,
                last_estimate.map(|e| (e.t_ns, e.ingest_ns)),
                processed,
            )?;
            counters.received = processed;
            counters.published = log.counters().written;
            counters.dropped = taps.iter().map(|t| t.dropped()).sum::<u64>()
                + estimate.dropped()
                + log.counters().dropped;
            log.maybe_flush(mono_ns());
            if wake == Wake::Tick {
                health.tick(&counters)?;
            }
            Ok(Flow::Continue)
        },
    )?;
    // Stopping: take what is still queued, then close the file properly.
    while let Some(e) = estimate.receive()? {
        log.log(estimate.topic().name(), &e.into(), mono_ns());
    }
    for tap in &taps {
        tap.drain(&mut log)?;
    }
    health.publish(&counters, mono_ns())?;
    health.stopping();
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

/// `--metadata FILE`: a JSON object of records, each an object of string entries.
fn read_metadata(path: &std::path::Path) -> anyhow::Result<Vec<MetadataRecord>> {
    let file = path.display();
    let text =
        std::fs::read_to_string(path).map_err(|e| BadInput(format!("--metadata {file}: {e}")))?;
    let records: BTreeMap<String, BTreeMap<String, String>> =
        serde_json::from_str(&text).map_err(|e| {
            BadInput(format!(
                "--metadata {file}: {e} (a JSON object of records, each an object of strings)"
            ))
        })?;
    Ok(records.into_iter().collect())
}
