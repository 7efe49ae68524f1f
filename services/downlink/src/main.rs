//! `heliwind-downlink`: the wind to a ground station over MAVLink — `WIND_COV` at a set rate,
//! `NAMED_VALUE_FLOAT`s (and, when asked, ArduPilot's `WIND`) with each wind report, and its own
//! HEARTBEAT once a second (see the library for the fields).
//!
//! It only subscribes: a ground station that is gone, slow or unreachable costs this process a
//! failed send (counted, status bit `DOWNLINK_FAILING`), never the pipeline a sample — its
//! queues overflow safely, the estimator never waits for it.

use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context as _;
use clap::Parser;
use heliwind_downlink::{Downlink, Schedule};
use heliwind_shared::cli::ServiceArgs;
use heliwind_shared::mavlink::connection_address;
use heliwind_shared::service::{self, Service};
use heliwind_shared::topics;

/// Sends the wind estimate and report to a ground station over MAVLink.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// Where to send: `udpout:HOST:PORT`, `udpin:ADDR:PORT` (answers whoever sent last),
    /// `udpbcast:ADDR:PORT`, `tcp:HOST:PORT` (or `tcpout:`), `tcpin:ADDR:PORT`,
    /// `serial:DEVICE:BAUD`.
    #[arg(long)]
    to: String,
    /// `WIND_COV` messages per second.
    #[arg(long, default_value_t = 5.0)]
    rate_hz: f64,
    /// Also send ArduPilot's `WIND` (168) with each report.
    #[arg(long)]
    ardupilot_wind: bool,
    /// MAVLink system id of this component (normally the vehicle's).
    #[arg(long, default_value_t = 1)]
    system_id: u8,
    /// MAVLink component id (191: MAV_COMP_ID_ONBOARD_COMPUTER).
    #[arg(long, default_value_t = 191)]
    component_id: u8,
}

fn main() -> ExitCode {
    let args = Args::parse();
    service::main(&args.service, || run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    let period = Schedule::period_of(args.rate_hz)?;
    let address = connection_address("--to", &args.to)?;
    let mut service = Service::open("downlink", &args.service)?;
    let estimates = service.ctx().subscriber(topics::ESTIMATE_WIND, true)?;
    let reports = service.ctx().subscriber(topics::WIND_REPORT, true)?;
    // Opened after the ports: a TCP ground station that is not there yet fails here (exit 1,
    // restarted with backoff by the supervisor) without holding anything up.
    let downlink = Downlink::open(&address, args.system_id, args.component_id)
        .with_context(|| format!("opening the ground station link {}", args.to))?;
    tracing::info!(to = %args.to, rate_hz = args.rate_hz, "sending the wind");

    service.tick_at_least_every(period / 4);
    let mut schedule = Schedule::new(downlink, period, args.ardupilot_wind, Instant::now());
    service.run([estimates.listener(), reports.listener()], |pass| {
        let counters = pass.counters();
        while let Some(e) = estimates.receive()? {
            schedule.estimate(e, counters);
        }
        while let Some(r) = reports.receive()? {
            schedule.report(r, counters);
        }
        schedule.due(Instant::now(), counters);
        Ok(())
    })?;
    println!("{}", schedule.summary(&args.to, service.counters()));
    Ok(())
}
