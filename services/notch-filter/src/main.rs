//! `heliwind-notch-filter`: `/sensors/imu` → `/filtered/imu`, rotor lines removed.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use heliwind_notch_filter::{NotchConfig, NotchStage};
use heliwind_shared::cli::{ServiceArgs, init_telemetry, main_with};
use heliwind_shared::ipc::{self, Context, Flow, HealthCounters, HealthReporter, Wake};
use heliwind_shared::messages::{Imu, NotchStatus, RotorSpeed, notch_status};
use heliwind_shared::pacing::Acknowledger;
use heliwind_shared::topics;
use heliwind_shared::vehicle::Vehicle;

/// Removes rotor vibration from the IMU samples.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// Vehicle-model file (its `[rotor]` sets the notches with `source = "vehicle"`; without
    /// one the tracker finds the lines).
    #[arg(long)]
    vehicle: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    init_telemetry(&args.service.log);
    main_with(|| run(args))
}

fn run(args: Args) -> anyhow::Result<()> {
    ipc::signals::install().context("installing the signal handler")?;
    let config = match &args.service.config {
        Some(path) => NotchConfig::load(path)?,
        None => NotchConfig::shipped_default()?,
    };
    let vehicle = Vehicle::load_or_default(args.vehicle.as_deref())?;
    let mut stage = NotchStage::new(&config, &vehicle)?;

    let ctx = Context::new(
        "notch-filter",
        &args.service.namespace,
        args.service.iox2_config.as_deref(),
    )?;
    let raw = ctx.subscriber(topics::SENSORS_IMU, true)?;
    let rotor = ctx.subscriber(topics::SENSORS_ROTOR, true)?;
    let filtered = ctx.publisher(topics::FILTERED_IMU)?;
    let status = ctx.publisher(topics::FILTERED_IMU_STATUS)?;
    let mut last_flags = None;
    let ack = Acknowledger::open(&ctx)?;
    let mut health = HealthReporter::new(&ctx)?;
    let listeners: Vec<_> = [raw.listener(), rotor.listener()]
        .into_iter()
        .flatten()
        .chain(ack.listeners())
        .collect();
    let mut counters = HealthCounters::default();

    // The IMU is drained first, then the rotor speed: every rotor sample sensor-bridge published
    // before the newest IMU sample is then in hand, and the two are applied in time order — the
    // filtered output does not depend on how the event loop batched them (replay determinism).
    let mut imu_batch: VecDeque<Imu> = VecDeque::with_capacity(4096);
    let mut rotor_queue: VecDeque<RotorSpeed> = VecDeque::with_capacity(256);
    ipc::event_loop(
        &listeners,
        HealthReporter::tick_period(),
        |wake| -> anyhow::Result<Flow> {
            let horizon = ack.horizon()?;
            while let Some(imu) = raw.receive()? {
                imu_batch.push_back(imu);
            }
            while let Some(r) = rotor.receive()? {
                if rotor_queue.len() < rotor_queue.capacity() {
                    rotor_queue.push_back(r);
                }
            }
            let mut last = None;
            while let Some(imu) = imu_batch.pop_front() {
                while rotor_queue.front().is_some_and(|r| r.t_ns <= imu.t_ns) {
                    if let Some(r) = rotor_queue.pop_front() {
                        stage.on_rotor(&r);
                    }
                }
                let out = stage.process(&imu);
                // The status goes first: the estimator has it when this sample arrives.
                if let Some(s) = stage.take_status(&imu) {
                    if last_flags != Some(s.flags) {
                        log_status(&s);
                        last_flags = Some(s.flags);
                    }
                    status.publish(s)?;
                }
                filtered.publish(out)?;
                counters.latency_from(imu.ingest_ns);
                last = Some(imu);
            }
            if let Some(imu) = last {
                counters.t_ns = imu.t_ns;
            }
            ack.acknowledge(
                horizon,
                last.map(|imu| (imu.t_ns, imu.ingest_ns)),
                raw.received(),
            )?;
            let c = stage.counters();
            counters.received = raw.received() + rotor.received();
            counters.published = filtered.published() + status.published();
            counters.dropped = raw.dropped() + rotor.dropped();
            counters.rejected = c.nan_resets + c.timestamp_faults + c.rotor_rejected;
            counters.status = stage.health_status();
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

/// One log line per change of the vibration status (never per sample).
fn log_status(s: &NotchStatus) {
    let lines = s.line_hz.get(..s.lines as usize).unwrap_or_default();
    let used = s.notch_hz.iter().take_while(|f| **f > 0.0).count();
    let notches = s.notch_hz.get(..used).unwrap_or_default();
    if s.flags & notch_status::SEARCHING != 0 {
        tracing::info!(
            "no rotor speed known: searching the IMU spectrum for the vibration lines; \
             estimates are marked (status bit 64) until one is found"
        );
    } else if s.flags & notch_status::NONE_FOUND != 0 {
        tracing::warn!("no vibration line above the tracker's margin: nothing to notch");
    } else {
        tracing::info!("vibration lines {lines:.2?} Hz; notches at {notches:.2?} Hz");
    }
    if s.flags & notch_status::MISMATCH != 0 {
        tracing::warn!(
            "cross-check: a measured vibration line ({lines:.2?} Hz) is far from every notch \
             ({notches:.2?} Hz); check the vehicle's [rotor] table or the notch config"
        );
    }
}
