//! `heliwind-sensor-bridge`: validates raw samples and publishes them into the pipeline — from
//! a capture, at real time × rate or as fast as the pipeline absorbs them (`--max`), or live
//! from the autopilot over MAVLink (`--mavlink`).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;
use clap::Parser;
use heliwind_sensor_bridge::live::{self, LiveOptions};
use heliwind_sensor_bridge::replay::{self, Pacing, ReplayOptions};
use heliwind_shared::cli::{BadInput, ServiceArgs};
use heliwind_shared::service::{self, Service};

/// Publishes validated raw samples into the heliwind pipeline.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// The MCAP capture to publish.
    #[arg(long, required_unless_present = "mavlink")]
    capture: Option<PathBuf>,
    /// Live input from the autopilot over MAVLink instead of a capture: `udpin:ADDR:PORT`,
    /// `udpout:HOST:PORT`, `tcp:HOST:PORT` (or `tcpout:`), `tcpin:ADDR:PORT`,
    /// `serial:DEVICE:BAUD`.
    #[arg(long, conflicts_with_all = ["capture", "max", "rate", "follow_clock"])]
    mavlink: Option<String>,
    /// Vehicle-model file: its `[mavlink]` table maps the autopilot's outputs to the controls,
    /// its air density stands in where the autopilot sends no static pressure (`--mavlink`
    /// only; built-in R-50 when absent).
    #[arg(long, requires = "mavlink")]
    vehicle: Option<PathBuf>,
    /// The link is reported silent after this long without a packet, ms (`--mavlink` only).
    #[arg(long, default_value_t = 500)]
    silence_ms: u64,
    /// Each MAVLink sample is held this long (vehicle time, behind the newest IMU sample) so
    /// that samples that arrive out of order go out in time order, ms (0: as they come).
    #[arg(long, default_value_t = 25)]
    reorder_ms: u64,
    /// Publish at R × real time (default 1).
    #[arg(long, conflicts_with = "max")]
    rate: Option<f64>,
    /// Publish as fast as the pipeline absorbs it, paced by acknowledgement: nothing dropped.
    #[arg(long)]
    max: bool,
    /// Consumers to pace on (and to wait for before starting and at the end).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "notch-filter,estimator,wind-stats,logger"
    )]
    pace_on: Vec<String>,
    /// How far (vehicle time) the bridge may run ahead of the slowest consumer in `--max`, ms.
    #[arg(long, default_value_t = 250)]
    window_ms: u64,
    /// A consumer that has not acknowledged anything for this long (host time) while the bridge
    /// waits on it is taken as dead and no longer waited for (the replay then reports data
    /// lost), ms. A live consumer echoes each watermark within milliseconds, whatever the gaps
    /// of its inputs, so this only ever fires on a process that is gone or hung.
    #[arg(long, default_value_t = 10_000)]
    stall_ms: u64,
    /// How long to wait for every consumer to connect, s.
    #[arg(long, default_value_t = 30.0)]
    connect_timeout_s: f64,
    /// Position of the INS velocity reference point relative to the CG, body FRD, m.
    #[arg(long, value_delimiter = ',', num_args = 3, default_value = "0,0,0")]
    ins_offset_m: Vec<f64>,
    /// Live mode under a supervisor: the capture started at this host CLOCK_MONOTONIC instant
    /// (ns); a restarted bridge skips what is already past instead of starting over.
    #[arg(long, requires = "rate")]
    follow_clock: Option<u64>,
    /// Write the run summary (JSON) here instead of stdout.
    #[arg(long)]
    summary: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    service::main(&args.service, || run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    let ins_offset_m: [f64; 3] = args
        .ins_offset_m
        .as_slice()
        .try_into()
        .map_err(|_| BadInput("--ins-offset-m needs three numbers".into()))?;
    let summary = match (&args.capture, &args.mavlink) {
        (Some(capture), _) => {
            let connect_timeout =
                Duration::try_from_secs_f64(args.connect_timeout_s).map_err(|_| {
                    BadInput(format!(
                        "--connect-timeout-s must be a number of seconds ≥ 0, got {}",
                        args.connect_timeout_s
                    ))
                })?;
            let opts = ReplayOptions {
                capture: capture.clone(),
                pacing: match args.max {
                    true => Pacing::Max,
                    false => Pacing::RealTime {
                        rate: args.rate.unwrap_or(1.0),
                        follow_clock: args.follow_clock,
                    },
                },
                pace_on: args.pace_on.clone(),
                window_ns: args.window_ms * 1_000_000,
                stall_ns: args.stall_ms * 1_000_000,
                connect_timeout,
                ins_offset_m,
            };
            let loaded = replay::load(&opts)?;
            let mut service = Service::open("sensor-bridge", &args.service)?;
            replay::publish(loaded, &opts, &mut service)?
        }
        (None, connection) => live::run(
            &LiveOptions {
                connection: connection.clone().unwrap_or_default(),
                vehicle: args.vehicle.clone(),
                silence: Duration::from_millis(args.silence_ms),
                reorder_ns: args.reorder_ms * 1_000_000,
                ins_offset_m,
            },
            &args.service,
        )?,
    };
    match &args.summary {
        Some(path) => std::fs::write(path, summary.to_string())
            .with_context(|| format!("writing {}", path.display()))?,
        None => println!("{summary}"),
    }
    Ok(())
}
