//! `heliwind-downlink`: the wind to a ground station over MAVLink — `WIND_COV` at a set rate,
//! `NAMED_VALUE_FLOAT`s (and, when asked, ArduPilot's `WIND`) with each wind report, and its own
//! HEARTBEAT once a second (see the library for the fields).
//!
//! It only subscribes: a ground station that is gone, slow or unreachable costs this process a
//! failed send (counted, status bit `DOWNLINK_FAILING`), never the pipeline a sample — its
//! queues overflow safely, the estimator never waits for it.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use clap::Parser;
use heliwind_downlink::{Downlink, named_values, wind, wind_cov};
use heliwind_shared::cli::{BadInput, ServiceArgs};
use heliwind_shared::mavlink::{connection_address, heartbeat};
use heliwind_shared::messages::{WindEstimate, WindReport};
use heliwind_shared::service::{self, Service};
use heliwind_shared::topics;
use mavlink::dialects::ardupilotmega::MavMessage;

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
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0 && args.rate_hz <= 200.0) {
        let rate = args.rate_hz;
        return Err(BadInput(format!("--rate-hz must be in (0, 200], got {rate}")).into());
    }
    let address = connection_address("--to", &args.to)?;
    let mut service = Service::open("downlink", &args.service)?;
    let estimates = service.ctx().subscriber(topics::ESTIMATE_WIND, true)?;
    let reports = service.ctx().subscriber(topics::WIND_REPORT, true)?;
    // Opened after the ports: a TCP ground station that is not there yet fails here (exit 1,
    // restarted with backoff by the supervisor) without holding anything up.
    let link = mavlink::connect::<MavMessage>(&address)
        .with_context(|| format!("opening the ground station link {}", args.to))?;
    let mut downlink = Downlink::new(link, args.system_id, args.component_id);
    tracing::info!(to = %args.to, rate_hz = args.rate_hz, "sending the wind");

    let period = Duration::from_secs_f64(1.0 / args.rate_hz);
    service.tick_at_least_every(period / 4);
    let inputs: Vec<_> = [estimates.listener(), reports.listener()]
        .into_iter()
        .flatten()
        .collect();
    let mut latest: Option<WindEstimate> = None;
    let mut report: Option<WindReport> = None;
    let mut sent_t_ns = None;
    let (mut next_cov, mut next_heartbeat) = (Instant::now(), Instant::now());
    service.run(&inputs, |pass| {
        let counters = pass.counters();
        while let Some(e) = estimates.receive()? {
            counters.received += 1;
            counters.t_ns = e.t_ns;
            latest = Some(e);
        }
        while let Some(r) = reports.receive()? {
            counters.received += 1;
            report = Some(r);
            for value in named_values(&r) {
                downlink.send(&MavMessage::NAMED_VALUE_FLOAT(value), counters);
            }
            if args.ardupilot_wind {
                downlink.send(&MavMessage::WIND(wind(&r, latest.as_ref())), counters);
            }
        }
        let now = Instant::now();
        if now >= next_cov {
            next_cov = (next_cov + period).max(now);
            // Each estimate goes out at most once: no estimate, no WIND_COV.
            if let Some(e) = latest.filter(|e| sent_t_ns != Some(e.t_ns)) {
                let cov = wind_cov(&e, report.as_ref());
                downlink.send(&MavMessage::WIND_COV(cov), counters);
                counters.latency_from(e.ingest_ns);
                sent_t_ns = Some(e.t_ns);
            }
        }
        if now >= next_heartbeat {
            next_heartbeat = (next_heartbeat + Duration::from_secs(1)).max(now);
            downlink.send(&heartbeat(), counters);
        }
        Ok(())
    })?;
    let c = *service.counters();
    let summary = serde_json::json!({
        "downlink": args.to,
        "received": c.received,
        "sent": downlink.sent,
        "failed": downlink.failed,
        "max_latency_ms": c.max_latency_ns as f64 * 1e-6,
    });
    println!("{summary}");
    Ok(())
}
