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
use heliwind_downlink::{named_values, wind, wind_cov};
use heliwind_shared::cli::{BadInput, ServiceArgs, init_telemetry, main_with};
use heliwind_shared::ipc::{self, Context, Flow, HealthCounters, HealthReporter, mono_ns};
use heliwind_shared::messages::{WindEstimate, WindReport, health_status};
use heliwind_shared::topics;
use mavlink::dialects::ardupilotmega::{
    HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType,
};
use mavlink::{MavConnection, MavHeader};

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
    init_telemetry(&args.service.log);
    main_with(|| run(args))
}

/// The link and what went over it.
struct Downlink {
    link: mavlink::Connection<MavMessage>,
    header: MavHeader,
    sent: u64,
    failed: u64,
}

impl Downlink {
    fn send(&mut self, message: &MavMessage, counters: &mut HealthCounters) {
        match self.link.send(&self.header, message) {
            // 0 bytes: a udpin link that nobody has talked to yet has nowhere to send.
            Ok(n) if n > 0 => {
                self.sent += 1;
                counters.published += 1;
                counters.status &= !health_status::DOWNLINK_FAILING;
            }
            Ok(_) => {}
            Err(e) => {
                self.failed += 1;
                counters.dropped += 1;
                if counters.status & health_status::DOWNLINK_FAILING == 0 {
                    tracing::warn!("the ground station link is failing: {e}");
                }
                counters.status |= health_status::DOWNLINK_FAILING;
            }
        }
    }
}

fn run(args: Args) -> anyhow::Result<()> {
    ipc::signals::install().context("installing the signal handler")?;
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0 && args.rate_hz <= 200.0) {
        return Err(BadInput(format!(
            "--rate-hz must be in (0, 200], got {}",
            args.rate_hz
        ))
        .into());
    }
    let address = match args.to.strip_prefix("tcp:") {
        Some(rest) => format!("tcpout:{rest}"),
        None => args.to.clone(),
    };
    mavlink::ConnectionAddress::parse_address(&address)
        .map_err(|e| BadInput(format!("--to {}: {e}", args.to)))?;
    let ctx = Context::new(
        "downlink",
        &args.service.namespace,
        args.service.iox2_config.as_deref(),
    )?;
    let estimates = ctx.subscriber(topics::ESTIMATE_WIND, true)?;
    let reports = ctx.subscriber(topics::WIND_REPORT, true)?;
    let mut health = HealthReporter::new(&ctx)?;
    // Opened after the ports: a TCP ground station that is not there yet fails here (exit 1,
    // restarted with backoff by the supervisor) without holding anything up.
    let mut downlink = Downlink {
        link: mavlink::connect::<MavMessage>(&address)
            .with_context(|| format!("opening the ground station link {}", args.to))?,
        header: MavHeader {
            system_id: u32::from(args.system_id),
            component_id: args.component_id,
            sequence: 0,
        },
        sent: 0,
        failed: 0,
    };
    tracing::info!(to = %args.to, rate_hz = args.rate_hz, "sending the wind");

    let period = Duration::from_secs_f64(1.0 / args.rate_hz);
    let listeners: Vec<_> = estimates
        .listener()
        .into_iter()
        .chain(reports.listener())
        .collect();
    let mut counters = HealthCounters::default();
    let mut latest: Option<WindEstimate> = None;
    let mut report: Option<WindReport> = None;
    let mut sent_t_ns = None;
    let mut next_cov = Instant::now();
    let mut next_heartbeat = Instant::now();
    ipc::event_loop(
        &listeners,
        period.min(HealthReporter::tick_period()) / 4,
        |_| -> anyhow::Result<Flow> {
            while let Some(e) = estimates.receive()? {
                counters.received += 1;
                counters.t_ns = e.t_ns;
                latest = Some(e);
            }
            while let Some(r) = reports.receive()? {
                counters.received += 1;
                report = Some(r);
                for value in named_values(&r) {
                    downlink.send(&MavMessage::NAMED_VALUE_FLOAT(value), &mut counters);
                }
                if args.ardupilot_wind {
                    downlink.send(&MavMessage::WIND(wind(&r, latest.as_ref())), &mut counters);
                }
            }
            let now = Instant::now();
            if now >= next_cov {
                next_cov = (next_cov + period).max(now);
                // Each estimate goes out at most once: no estimate, no WIND_COV.
                if let Some(e) = latest.filter(|e| sent_t_ns != Some(e.t_ns)) {
                    downlink.send(
                        &MavMessage::WIND_COV(wind_cov(&e, report.as_ref())),
                        &mut counters,
                    );
                    counters.latency_from(e.ingest_ns);
                    sent_t_ns = Some(e.t_ns);
                }
            }
            if now >= next_heartbeat {
                next_heartbeat = (next_heartbeat + Duration::from_secs(1)).max(now);
                downlink.send(&heartbeat(), &mut counters);
            }
            health.tick(&counters)?;
            Ok(Flow::Continue)
        },
    )?;
    health.publish(&counters, mono_ns())?;
    health.stopping();
    let summary = serde_json::json!({
        "downlink": args.to,
        "received": counters.received,
        "sent": downlink.sent,
        "failed": downlink.failed,
        "max_latency_ms": counters.max_latency_ns as f64 * 1e-6,
    });
    println!("{summary}");
    Ok(())
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}
