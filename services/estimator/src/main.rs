//! `heliwind-estimator`: the time-critical UKF, isolated in its own process.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use heliwind_estimator::config::{EstimatorConfig, WakeMode};
use heliwind_estimator::inbox::Inbox;
use heliwind_estimator::ports::Ports;
use heliwind_estimator::realtime::{self, Realtime};
use heliwind_estimator::stage::Stage;
use heliwind_shared::cli::ServiceArgs;
use heliwind_shared::latency::Latency;
use heliwind_shared::service::{self, Pass, Service};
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
    let config = EstimatorConfig::load_or_default(args.service.config.as_deref())?;
    let mut stage = Stage::new(&vehicle, &config).context("building the filter")?;
    // The config's [realtime] table, overridden by the command line.
    let rt = config.realtime;
    let poll = args.poll || rt.wake == WakeMode::Poll;
    realtime::apply(&Realtime {
        lock_memory: args.lock_memory || rt.lock_memory,
        fifo_priority: args.rt_priority.or(rt.fifo_priority),
        cpu: args.cpu.or(rt.cpu),
    });

    let mut service = Service::open("estimator", &args.service)?;
    let ports = Ports::open(service.ctx(), config.inputs.imu, poll)?;
    let (mut inbox, mut latency) = (Inbox::new(), Latency::new());
    let mut pass = |p: &mut Pass<'_>| ports.pass(&mut inbox, &mut stage, &mut latency, p);
    if poll {
        service.run_polling(|p| Ok(pass(p)?))?;
    } else {
        service.run(ports.wakers(), |p| Ok(pass(p)?))?;
    }
    if let Some(path) = &args.latency_report {
        latency
            .write(path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
