//! The service runtime: what every heliwind service does around its stage.
//!
//! A service main parses its arguments, builds its stage, opens a [`Service`], opens its ports
//! on [`Service::ctx`] and hands a *pass* to [`Service::run`]. The runtime owns the rest:
//!
//! - the SIGTERM/SIGINT handler and the exit status ([`main`]): a signal during start-up ends
//!   the process at once (status 0), one after the loop has started stops the loop;
//! - the pipeline membership (its [`Context`]), `/health/<service>` at 1 Hz with the systemd
//!   watchdog, and a last health sample and `STOPPING=1` when it ends;
//! - for a consumer, its acknowledgement ([`crate::pacing`]): the upstream watermarks are read
//!   before each pass (so every sample they cover is in hand when the pass drains its inputs),
//!   and after the pass the later of that horizon and the latest input the pass processed
//!   ([`Pass::processed`]) is acknowledged.
//!
//! A pass drains its inputs, runs the stage, publishes, and sets the counters it owns
//! (received, published, dropped, rejected, status) in [`Pass::counters`]; the runtime sets
//! the vehicle time and the latency from what was processed.

use core::time::Duration;
use std::process::ExitCode;

use crate::cli::{ServiceArgs, init_telemetry, main_with};
use crate::ipc::{
    self, Context, Flow, HealthCounters, HealthReporter, IpcError, Wake, WakeListener,
};
use crate::pacing::Acknowledger;

/// CPU time (user + system, s) and peak resident set size (KiB) of this process so far, from
/// `getrusage(RUSAGE_SELF)`: what a service that ends on its own reports in its summary, since
/// its supervisor cannot read `/proc` after the exit.
pub fn own_usage() -> (f64, u64) {
    // SAFETY: getrusage writes only into the zeroed struct it is given.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: RUSAGE_SELF with a valid pointer.
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) } != 0 {
        return (0.0, 0);
    }
    let seconds = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    (
        seconds(usage.ru_utime) + seconds(usage.ru_stime),
        u64::try_from(usage.ru_maxrss).unwrap_or(0),
    )
}

/// A service binary's `main`: telemetry, the signal handler, then `run`, its error mapped to
/// the contract's exit status.
pub fn main(args: &ServiceArgs, run: impl FnOnce() -> anyhow::Result<()>) -> ExitCode {
    init_telemetry(&args.log);
    main_with(|| {
        // First, so that a SIGTERM while the stage is built still ends in a clean exit.
        ipc::signals::install()
            .map_err(|e| anyhow::anyhow!("installing the signal handler: {e}"))?;
        run()
    })
}

/// One running service: its pipeline membership, health, and (a consumer) acknowledgement.
#[derive(Debug)]
pub struct Service {
    ctx: Context,
    health: HealthReporter,
    /// A consumer's acknowledgement: opened when its loop starts (see [`Service::open`]).
    ack: Option<Acknowledger>,
    consumer: bool,
    counters: HealthCounters,
    tick: Duration,
}

impl Service {
    /// Joins the pipeline of `args.namespace` as `name` (one of [`crate::topics::SERVICES`]):
    /// opens the context and the health topic. A consumer's acknowledgement is opened when its
    /// loop starts, after every port the service opened: its publisher is what sensor-bridge
    /// waits for before it publishes, so a consumer that is up has all its subscribers (one
    /// opened later would miss the first samples of its topic).
    pub fn open(name: &str, args: &ServiceArgs) -> Result<Self, IpcError> {
        let ctx = Context::new(name, &args.namespace, args.iox2_config.as_deref())?;
        let health = HealthReporter::new(&ctx)?;
        Ok(Service {
            ctx,
            health,
            ack: None,
            consumer: crate::topics::progress_topic(name).is_some(),
            counters: HealthCounters::default(),
            tick: HealthReporter::tick_period(),
        })
    }

    /// The context to open the service's ports on.
    pub fn ctx(&self) -> &Context {
        &self.ctx
    }

    /// Wakes the loop at least this often (a service with its own timers); never less often
    /// than health and the watchdog need.
    pub fn tick_at_least_every(&mut self, period: Duration) {
        self.tick = self.tick.min(period);
    }

    /// The health counters (a service that drives its own loop sets them here).
    pub fn counters(&mut self) -> &mut HealthCounters {
        &mut self.counters
    }

    /// For a service that drives its own loop: pings the watchdog and publishes health when a
    /// second has passed.
    pub fn tick(&mut self) -> Result<(), IpcError> {
        self.health.tick(&self.counters)
    }

    /// Publishes health now (a change a supervisor should see at once).
    pub fn publish_health(&self) -> Result<(), IpcError> {
        self.health.publish(&self.counters, ipc::mono_ns())
    }

    /// Runs `pass` until SIGTERM/SIGINT or [`Pass::stop`]: once per wake-up by data on
    /// `inputs` (the subscribers' listeners; `None` for one that does not wake) or an upstream
    /// watermark, and once per tick; then sends the last health sample.
    pub fn run<'a>(
        &mut self,
        inputs: impl IntoIterator<Item = Option<&'a WakeListener>>,
        mut pass: impl FnMut(&mut Pass<'_>) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        self.join()?;
        ipc::signals::started();
        let ack = self.ack.as_ref();
        let mut listeners: Vec<&WakeListener> = inputs.into_iter().flatten().collect();
        listeners.extend(ack.into_iter().flat_map(Acknowledger::listeners));
        let (health, counters) = (&mut self.health, &mut self.counters);
        ipc::event_loop(&listeners, self.tick, |wake| {
            one_pass(wake, ack, health, counters, &mut pass)
        })?;
        Ok(self.finish()?)
    }

    /// As [`Service::run`], but woken by nothing but a timer: a pass every `period` (the
    /// inputs, opened without listeners, and the upstream watermarks are read at each pass).
    /// For a service that needs no sub-period latency: its publishers then signal no one, and
    /// it wakes `1/period` times a second instead of once per sample.
    pub fn run_every(
        &mut self,
        period: Duration,
        mut pass: impl FnMut(&mut Pass<'_>) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        self.join()?;
        ipc::signals::started();
        self.tick_at_least_every(period);
        let ack = self.ack.as_ref();
        let (health, counters) = (&mut self.health, &mut self.counters);
        ipc::event_loop(&[], self.tick, |wake| {
            one_pass(wake, ack, health, counters, &mut pass)
        })?;
        Ok(self.finish()?)
    }

    /// As [`Service::run`], but spinning on the inputs instead of waiting for events (a
    /// dedicated core): a pass as often as it returns, a tick every 250 ms.
    pub fn run_polling(
        &mut self,
        mut pass: impl FnMut(&mut Pass<'_>) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        self.join()?;
        ipc::signals::started();
        let mut next_tick = ipc::mono_ns();
        while !ipc::signals::stop_requested() {
            let now = ipc::mono_ns();
            let wake = if now >= next_tick {
                next_tick = now + 250_000_000;
                Wake::Tick
            } else {
                Wake::Data
            };
            let flow = one_pass(
                wake,
                self.ack.as_ref(),
                &mut self.health,
                &mut self.counters,
                &mut pass,
            )?;
            if flow == Flow::Stop {
                break;
            }
            core::hint::spin_loop();
        }
        Ok(self.finish()?)
    }

    /// Opens a consumer's acknowledgement (once): the service is then up for sensor-bridge.
    fn join(&mut self) -> Result<(), IpcError> {
        if self.consumer && self.ack.is_none() {
            self.ack = Some(Acknowledger::open(&self.ctx)?);
        }
        Ok(())
    }

    /// The last health sample (so that a log holds the final counters) and `STOPPING=1`.
    pub fn finish(&mut self) -> Result<(), IpcError> {
        self.publish_health()?;
        self.health.stopping();
        Ok(())
    }
}

/// Horizon, pass, acknowledgement, health.
fn one_pass(
    wake: Wake,
    ack: Option<&Acknowledger>,
    health: &mut HealthReporter,
    counters: &mut HealthCounters,
    pass: &mut impl FnMut(&mut Pass<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<Flow> {
    // The watermarks first: every sample they cover is then in the queues the pass drains.
    let horizon = match ack {
        Some(a) => a.horizon()?,
        None => None,
    };
    let mut p = Pass {
        wake,
        horizon,
        last: None,
        stop: false,
        counters,
    };
    pass(&mut p)?;
    let Pass { last, stop, .. } = p;
    if let Some((t_ns, _)) = last {
        counters.t_ns = t_ns;
    }
    if let Some(a) = ack {
        a.acknowledge(horizon, last, counters.received)?;
    }
    if wake == Wake::Tick {
        health.tick(counters)?;
    }
    Ok(if stop { Flow::Stop } else { Flow::Continue })
}

/// One wake-up of a service: what woke it, how far its upstreams have published, and what it
/// processed.
#[derive(Debug)]
pub struct Pass<'a> {
    wake: Wake,
    horizon: Option<u64>,
    last: Option<(u64, u64)>,
    stop: bool,
    counters: &'a mut HealthCounters,
}

impl Pass<'_> {
    /// Why the loop woke.
    pub fn wake(&self) -> Wake {
        self.wake
    }

    /// The vehicle time up to which every upstream has published everything (a consumer, once
    /// every upstream has said so at least once).
    pub fn horizon(&self) -> Option<u64> {
        self.horizon
    }

    /// Records an input processed (its vehicle time and ingest time): the latest one is
    /// acknowledged and becomes health's time; each one's latency is measured.
    pub fn processed(&mut self, t_ns: u64, ingest_ns: u64) {
        self.counters.latency_from(ingest_ns);
        self.last = Some((t_ns, ingest_ns));
    }

    /// The counters the service owns: received, published, dropped, rejected, status.
    pub fn counters(&mut self) -> &mut HealthCounters {
        self.counters
    }

    /// Ends the loop after this pass.
    pub fn stop(&mut self) {
        self.stop = true;
    }
}
