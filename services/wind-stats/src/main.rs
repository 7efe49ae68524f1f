//! `heliwind-wind-stats`: `/estimate/wind` → `/wind/report` (sustained wind and turbulence).

use std::process::ExitCode;

use clap::Parser;
use heliwind_shared::cli::ServiceArgs;
use heliwind_shared::service::{self, Service};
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
    service::main(&args.service, || run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    let config = WindStatsConfig::load_or_default(args.service.config.as_deref())?;
    let mut stage = WindStatsStage::new(&config);

    let mut service = Service::open("wind-stats", &args.service)?;
    let estimates = service.ctx().subscriber(topics::ESTIMATE_WIND, true)?;
    let primary = service.ctx().publisher(topics::WIND_REPORT)?;
    let windows = service.ctx().publisher(topics::WIND_REPORT_WINDOWS)?;
    service.run([estimates.listener()], |pass| {
        while let Some(estimate) = estimates.receive()? {
            if let Some(round) = stage.push(&estimate) {
                // The first window is the primary report; every window goes on the other topic.
                if let Some(first) = round.first() {
                    primary.publish(*first)?;
                }
                for report in round {
                    windows.publish(*report)?;
                }
            }
            pass.processed(estimate.t_ns, estimate.ingest_ns);
        }
        let c = stage.counters();
        let counters = pass.counters();
        counters.received = estimates.received();
        counters.published = primary.published() + windows.published();
        counters.dropped = estimates.dropped() + c.dropped();
        counters.rejected = c.rejected();
        Ok(())
    })
}
