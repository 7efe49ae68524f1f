//! `heliwind-estimator`: the time-critical UKF, isolated in its own process.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use heliwind_estimator::config::{EstimatorConfig, WakeMode};
use heliwind_estimator::inbox::Inbox;
use heliwind_estimator::latency::Latency;
use heliwind_estimator::realtime::{self, Realtime};
use heliwind_estimator::stage::Stage;
use heliwind_shared::cli::ServiceArgs;
use heliwind_shared::ipc::mono_ns;
use heliwind_shared::service::{self, Service};
use heliwind_shared::topics;
use heliwind_shared::vehicle::Vehicle;

/// Estimates the 3-D wind from INS/GPS, Pitot and the flight controls.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// Vehicle-model file (built-in R-50 when absent).
    #[arg(long)]
    vehicle: Option<PathBuf>,
    /// Lock memory (mlockall) and pre-fault the stack.
    #[arg(long)]
    lock_memory: bool,
    /// Run with SCHED_FIFO at this priority (1–99).
    #[arg(long)]
    rt_priority: Option<i32>,
    /// Pin the process to this CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// Busy-poll the inputs instead of waiting for events (only on a dedicated core).
    #[arg(long)]
    poll: bool,
    /// At exit, write the latency histogram (IMU ingest → estimate published) as JSON here.
    #[arg(long)]
    latency_report: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    service::main(&args.service, || run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    let vehicle = Vehicle::load_or_default(args.vehicle.as_deref())?;
    for w in vehicle.warnings() {
        tracing::warn!("{w}");
    }
    let config = EstimatorConfig::load_or_default(args.service.config.as_deref())?;
    let mut stage = Stage::new(&vehicle, &config).context("building the filter")?;
    // The config's [realtime] table, overridden by the command line.
    let rt = config.realtime;
    let poll = args.poll || rt.wake == WakeMode::Poll;
    let granted = realtime::apply(&Realtime {
        lock_memory: args.lock_memory || rt.lock_memory,
        fifo_priority: args.rt_priority.or(rt.fifo_priority),
        cpu: args.cpu.or(rt.cpu),
    });
    for w in &granted.warnings {
        tracing::warn!("real-time: {w}");
    }

    let mut service = Service::open("estimator", &args.service)?;
    let ctx = service.ctx();
    // The filter steps on IMU samples, so only the IMU wakes the loop; the other inputs are
    // drained on each wake-up, after the IMU (see `inbox`).
    let imu = ctx.subscriber(config.inputs.imu, !poll)?;
    let ins = ctx.subscriber(topics::SENSORS_INS, false)?;
    let air = ctx.subscriber(topics::SENSORS_AIR, false)?;
    let controls = ctx.subscriber(topics::FCS_CONTROLS, false)?;
    let notch_status = ctx.subscriber(topics::FILTERED_IMU_STATUS, false)?;
    let wind = ctx.publisher(topics::ESTIMATE_WIND)?;
    let state = ctx.publisher(topics::ESTIMATE_STATE)?;
    let mut inbox = Inbox::new();
    let mut latency = Latency::new();

    let pass = |pass: &mut service::Pass<'_>| -> anyhow::Result<()> {
        while let Some(m) = imu.receive()? {
            inbox.imu(m);
        }
        while let Some(m) = controls.receive()? {
            inbox.controls(m);
        }
        while let Some(m) = ins.receive()? {
            inbox.ins(m);
        }
        while let Some(m) = air.receive()? {
            inbox.air(m);
        }
        while let Some(m) = notch_status.receive()? {
            inbox.notch_status(m);
        }
        let mut failed = None;
        inbox.release(&mut stage, pass.horizon(), |sample, out| {
            if let Some(e) = out.estimate {
                failed = wind.publish(e).err().or(failed.take());
            }
            if let Some(s) = out.state {
                failed = state.publish(s).err().or(failed.take());
            }
            if sample.ingest_ns > 0 {
                latency.record(mono_ns().saturating_sub(sample.ingest_ns));
            }
            pass.processed(sample.t_ns, sample.ingest_ns);
        });
        if let Some(err) = failed {
            return Err(err.into());
        }
        let c = stage.counters();
        let counters = pass.counters();
        counters.received = c.received;
        counters.rejected = c.rejected;
        counters.published = wind.published() + state.published();
        counters.dropped = imu.dropped()
            + ins.dropped()
            + air.dropped()
            + controls.dropped()
            + notch_status.dropped()
            + inbox.refused();
        Ok(())
    };
    if poll {
        service.run_polling(pass)?;
    } else {
        let inputs: Vec<_> = imu.listener().into_iter().collect();
        service.run(&inputs, pass)?;
    }
    if let Some(path) = &args.latency_report {
        latency
            .write(path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
