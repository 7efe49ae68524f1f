//! `heliwind-estimator`: the time-critical UKF, isolated in its own process.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use heliwind_estimator::config::{EstimatorConfig, WakeMode};
use heliwind_estimator::inbox::Inbox;
use heliwind_estimator::realtime::{self, Realtime};
use heliwind_estimator::stage::Stage;
use heliwind_shared::cli::{ServiceArgs, init_telemetry, main_with};
use heliwind_shared::ipc::{self, Context, Flow, HealthCounters, HealthReporter, Wake, mono_ns};
use heliwind_shared::pacing::Acknowledger;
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

/// Publication latencies in 10 µs bins up to 100 ms (the last bin holds the rest).
struct Latency {
    bins: Vec<u64>,
    max_ns: u64,
}

impl Latency {
    const BIN_NS: u64 = 10_000;
    fn record(&mut self, ns: u64) {
        let i = ((ns / Self::BIN_NS) as usize).min(self.bins.len() - 1);
        self.bins[i] += 1;
        self.max_ns = self.max_ns.max(ns);
    }
    fn quantile_ms(&self, q: f64) -> f64 {
        let total: u64 = self.bins.iter().sum();
        let target = (q * total as f64).ceil() as u64;
        let mut seen = 0;
        for (i, n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= target.max(1) {
                return (i as u64 + 1) as f64 * Self::BIN_NS as f64 * 1e-6;
            }
        }
        self.max_ns as f64 * 1e-6
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    init_telemetry(&args.service.log);
    main_with(|| run(args))
}

fn run(args: Args) -> anyhow::Result<()> {
    ipc::signals::install().context("installing the signal handler")?;
    let vehicle = Vehicle::load_or_default(args.vehicle.as_deref())?;
    for w in vehicle.warnings() {
        tracing::warn!("{w}");
    }
    let config = EstimatorConfig::load_or_default(args.service.config.as_deref())?;
    let mut stage = Stage::new(&vehicle, &config).context("building the filter")?;
    let imu_topic = config.inputs.imu;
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

    let ctx = Context::new(
        "estimator",
        &args.service.namespace,
        args.service.iox2_config.as_deref(),
    )?;
    let imu = ctx.subscriber(imu_topic, !poll)?;
    let ins = ctx.subscriber(topics::SENSORS_INS, false)?;
    let air = ctx.subscriber(topics::SENSORS_AIR, false)?;
    let controls = ctx.subscriber(topics::FCS_CONTROLS, false)?;
    let notch_status = ctx.subscriber(topics::FILTERED_IMU_STATUS, false)?;
    let wind = ctx.publisher(topics::ESTIMATE_WIND)?;
    let state = ctx.publisher(topics::ESTIMATE_STATE)?;
    let ack = Acknowledger::open(&ctx)?;
    let mut health = HealthReporter::new(&ctx)?;
    let mut inbox = Inbox::new();
    let mut counters = HealthCounters::default();
    let mut latency = Latency {
        bins: vec![0; 10_000],
        max_ns: 0,
    };

    // The filter steps on IMU samples, so only the IMU wakes the loop; the other inputs are
    // drained on each wake-up, after the IMU (see `inbox`).
    let mut on_wake = |wake: Wake| -> anyhow::Result<Flow> {
        // The watermarks first: every sample they cover is then in the queues drained below.
        let horizon = ack.horizon()?;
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
        let mut last = None;
        inbox.release(&mut stage, horizon, |sample, out| {
            if let Some(e) = out.estimate
                && let Err(err) = wind.publish(e)
            {
                failed = Some(err);
            }
            if let Some(s) = out.state
                && let Err(err) = state.publish(s)
            {
                failed = Some(err);
            }
            if sample.ingest_ns > 0 {
                latency.record(mono_ns().saturating_sub(sample.ingest_ns));
            }
            last = Some(*sample);
        });
        if let Some(err) = failed {
            return Err(err.into());
        }
        if let Some(s) = last {
            counters.t_ns = s.t_ns;
            counters.latency_from(s.ingest_ns);
        }
        ack.acknowledge(
            horizon,
            last.map(|s| (s.t_ns, s.ingest_ns)),
            stage.counters().received,
        )?;
        let c = stage.counters();
        counters.received = c.received;
        counters.rejected = c.rejected;
        counters.published = wind.published() + state.published();
        counters.dropped = imu.dropped()
            + ins.dropped()
            + air.dropped()
            + controls.dropped()
            + notch_status.dropped()
            + inbox.refused();
        if wake == Wake::Tick {
            health.tick(&counters)?;
        }
        Ok(Flow::Continue)
    };
    if poll {
        // A dedicated core: spin on the inputs, tick health every 250 ms.
        let mut next_tick = mono_ns();
        while !ipc::signals::stop_requested() {
            let tick = mono_ns() >= next_tick;
            if tick {
                next_tick = mono_ns() + 250_000_000;
            }
            on_wake(if tick { Wake::Tick } else { Wake::Data })?;
            core::hint::spin_loop();
        }
    } else {
        let listeners: Vec<_> = imu.listener().into_iter().chain(ack.listeners()).collect();
        ipc::event_loop(&listeners, HealthReporter::tick_period(), on_wake)?;
    }
    // A last health sample, so that the log holds the final counters.
    health.publish(&counters, ipc::mono_ns())?;
    health.stopping();
    if let Some(path) = &args.latency_report {
        let report = serde_json::json!({
            "samples": latency.bins.iter().sum::<u64>(),
            "p50_ms": latency.quantile_ms(0.5),
            "p99_ms": latency.quantile_ms(0.99),
            "max_ms": latency.max_ns as f64 * 1e-6,
        });
        std::fs::write(path, report.to_string())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
