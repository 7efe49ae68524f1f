//! `heliwind-wind-stats`: `/estimate/wind` → `/wind/report` (sustained wind and turbulence).

use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use heliwind_shared::cli::{ServiceArgs, init_telemetry, main_with};
use heliwind_shared::ipc::{self, Context, Flow, HealthCounters, HealthReporter, Wake};
use heliwind_shared::pacing::Acknowledger;
use heliwind_shared::topics;
use heliwind_wind_stats::config::WindStatsConfig;
use heliwind_wind_stats::stage::WindStatsStage;

/// Sustained wind, meteorological direction and turbulence intensity from the estimate.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    init_telemetry(&args.service.log);
    main_with(|| run(args))
}

fn run(args: Args) -> anyhow::Result<()> {
    ipc::signals::install().context("installing the signal handler")?;
    let config = match &args.service.config {
        Some(path) => WindStatsConfig::load(path)?,
        None => WindStatsConfig::default(),
    };
    let mut stage = WindStatsStage::new(&config);

    let ctx = Context::new(
        "wind-stats",
        &args.service.namespace,
        args.service.iox2_config.as_deref(),
    )?;
    let estimates = ctx.subscriber(topics::ESTIMATE_WIND, true)?;
    let primary = ctx.publisher(topics::WIND_REPORT)?;
    let windows = ctx.publisher(topics::WIND_REPORT_WINDOWS)?;
    let ack = Acknowledger::open(&ctx)?;
    let mut health = HealthReporter::new(&ctx)?;
    let listeners: Vec<_> = estimates
        .listener()
        .into_iter()
        .chain(ack.listeners())
        .collect();
    let mut counters = HealthCounters::default();

    ipc::event_loop(
        &listeners,
        HealthReporter::tick_period(),
        |wake| -> anyhow::Result<Flow> {
            let horizon = ack.horizon()?;
            let mut last = None;
            while let Some(estimate) = estimates.receive()? {
                if let Some(round) = stage.push(&estimate) {
                    for (i, report) in round.iter().enumerate() {
                        if i == 0 {
                            primary.publish(*report)?;
                        }
                        windows.publish(*report)?;
                    }
                }
                counters.latency_from(estimate.ingest_ns);
                last = Some(estimate);
            }
            if let Some(e) = last {
                counters.t_ns = e.t_ns;
            }
            ack.acknowledge(
                horizon,
                last.map(|e| (e.t_ns, e.ingest_ns)),
                estimates.received(),
            )?;
            let c = stage.counters();
            counters.received = estimates.received();
            counters.published = primary.published() + windows.published();
            counters.dropped = estimates.dropped() + c.dropped();
            counters.rejected = c.rejected();
            if wake == Wake::Tick {
                health.tick(&counters)?;
            }
            Ok(Flow::Continue)
        },
    )?;
    // A last health sample, so that the log holds the final counters.
    health.publish(&counters, ipc::mono_ns())?;
    health.stopping();
    Ok(())
}
