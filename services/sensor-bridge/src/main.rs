//! `heliwind-sensor-bridge`: validates raw samples and publishes them into the pipeline — from
//! a capture, at real time × rate or as fast as the pipeline absorbs them (`--max`), or live
//! from the autopilot over MAVLink (`--mavlink`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context as _, bail};
use clap::Parser;
use heliwind_sensor_bridge::pacing::{AckWindow, due_at};
use heliwind_sensor_bridge::source::{self, Sample, Stream};
use heliwind_sensor_bridge::validate::Validator;
use heliwind_shared::capture::{
    AnyMessage, CaptureError, first_log_time, read_capture, read_capture_bytes_from,
};
use heliwind_shared::cli::{BadInput, ServiceArgs, init_telemetry, main_with};
use heliwind_shared::ipc::{
    self, Context, Flow, HealthCounters, HealthReporter, IpcError, Publisher, Subscriber, Wake,
    mono_ns,
};
use heliwind_shared::messages::*;
use heliwind_shared::topics;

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

/// Vehicle time between two watermarks in real-time pacing, ns.
const WATERMARK_EVERY_NS: u64 = 20_000_000;

/// Real-time pacing: the rate, and the supervisor's clock to follow after a restart.
#[derive(Debug, Clone, Copy)]
struct RealTime {
    rate: f64,
    follow_clock: Option<u64>,
    /// The capture time the clock's start stands for (its first message), when known.
    origin_ns: Option<u64>,
}

/// A restarted bridge decodes the capture from this long before the flight's current time, ns
/// (per-topic history for the validator, a gyro sample for the first INS's lever arm).
const RESUME_MARGIN_NS: u64 = 1_000_000_000;
/// ... and first up to this far ahead of it, ns; the rest is decoded while that plays.
const RESUME_AHEAD_NS: u64 = 2_000_000_000;

/// The rest of a capture, decoded in the background after a restart.
type Rest = mpsc::Receiver<Result<Stream, CaptureError>>;

/// The capture as a validated stream.
struct Loaded {
    stream: Stream,
    /// The capture's first message time (its summary's statistics), under a supervisor's clock.
    origin_ns: Option<u64>,
    /// Messages a restarted bridge skipped undecoded: already past.
    skipped: u64,
    /// After a restart: the part of the capture after `stream`, still being decoded.
    rest: Option<Rest>,
}

/// Reads and validates the capture. Under a supervisor's clock after a restart
/// (`--follow-clock`, `HELIWIND_RESTARTS` > 0) the messages more than [`RESUME_MARGIN_NS`]
/// before the flight's current time are skipped undecoded, the next [`RESUME_AHEAD_NS`] are
/// decoded at once and the rest in a background thread while those play: a restart costs the
/// time to reach the present, not to decode the flight again. The capture's time origin is its
/// first message then (from the MCAP summary), at the first start as after a restart, so that
/// both keep one schedule. A capture without statistics, or whose `log_time` is not its `t_ns`
/// (the contract says it is), is read whole.
fn load(args: &Args, path: &Path, file: &str) -> anyhow::Result<Loaded> {
    let bytes = std::fs::read(path).map_err(|error| CaptureError::Io {
        file: file.to_owned(),
        error,
    })?;
    let offset = ins_offset(args)?;
    let origin_ns = args.follow_clock.and_then(|_| first_log_time(&bytes));
    let restarted = std::env::var(ipc::RESTARTS_ENV).is_ok_and(|r| r != "0");
    let whole = || -> anyhow::Result<Loaded> {
        let capture = read_capture(path)?;
        let stream = source::from_capture(&capture, file, offset, &mut Validator::default())?;
        Ok(Loaded {
            stream,
            origin_ns,
            skipped: 0,
            rest: None,
        })
    };
    let (Some(epoch), Some(origin), true) = (args.follow_clock, origin_ns, restarted) else {
        return whole();
    };
    let elapsed = mono_ns().saturating_sub(epoch) as f64 * args.rate.unwrap_or(1.0);
    let from = (origin + elapsed as u64).saturating_sub(RESUME_MARGIN_NS);
    let until = from + RESUME_MARGIN_NS + RESUME_AHEAD_NS;
    let (capture, problem, skipped) = read_capture_bytes_from(&bytes, file, from..until)?;
    if let Some(problem) = problem {
        return Err(problem.into());
    }
    if capture
        .records
        .iter()
        .any(|r| r.log_time != r.message.t_ns())
    {
        tracing::warn!("{file}: log_time is not t_ns; reading the whole capture");
        return whole();
    }
    let mut validator = Validator::default();
    let mut gyro = [0.0; 3];
    let stream = source::from_capture_part(&capture, offset, &mut validator, &mut gyro);
    let (tx, rx) = mpsc::sync_channel(1);
    let file = file.to_owned();
    std::thread::Builder::new()
        .name("capture-rest".into())
        .spawn(move || {
            let rest = read_capture_bytes_from(&bytes, &file, until..u64::MAX).and_then(
                |(capture, problem, _)| match problem {
                    Some(problem) => Err(problem),
                    None => Ok(source::from_capture_part(
                        &capture,
                        offset,
                        &mut validator,
                        &mut gyro,
                    )),
                },
            );
            let _ = tx.send(rest);
        })
        .context("starting the capture reader thread")?;
    Ok(Loaded {
        stream,
        origin_ns,
        skipped,
        rest: Some(rx),
    })
}

/// Waits for the rest of the capture (a stop request ends the wait with nothing).
fn wait_for_rest(rest: Rest) -> anyhow::Result<Option<Stream>> {
    loop {
        match rest.recv_timeout(Duration::from_millis(20)) {
            Ok(stream) => return Ok(Some(stream?)),
            Err(mpsc::RecvTimeoutError::Timeout) if !ipc::signals::stop_requested() => {}
            Err(mpsc::RecvTimeoutError::Timeout) => return Ok(None),
            Err(mpsc::RecvTimeoutError::Disconnected) => bail!("the capture reader stopped"),
        }
    }
}

struct Ports {
    imu: Publisher<Imu>,
    ins: Publisher<Ins>,
    air: Publisher<Air>,
    controls: Publisher<Controls>,
    rotor: Publisher<RotorSpeed>,
    anemometer: Publisher<Anemometer>,
    truth_wind: Publisher<TruthWind>,
    truth_state: Publisher<TruthState>,
    watermark: Watermark,
}

/// `/pipeline/watermark`: how far the bridge has published everything (see
/// `heliwind_shared::pacing`); published only when it moves.
struct Watermark {
    port: Publisher<Progress>,
    last: Option<u64>,
}

impl Watermark {
    /// Says that every sample up to `t_ns` is published (a live source: what has arrived).
    fn announce_at(&mut self, t_ns: u64) -> Result<(), IpcError> {
        if self.last.is_some_and(|l| t_ns <= l) {
            return Ok(());
        }
        self.port.publish(Progress {
            t_ns,
            ..Default::default()
        })?;
        self.last = Some(t_ns);
        Ok(())
    }

    /// Says that every sample before `next` (the stream's next unpublished sample, `None` at
    /// the end) is published; `last_t` is the stream's last sample time.
    fn announce(&mut self, next: Option<&Sample>, last_t: u64) -> Result<(), IpcError> {
        let t = match next.map(|s| s.message.t_ns()) {
            None => last_t,
            // Nothing is published before a first sample at time 0: nothing to say yet.
            Some(0) => return Ok(()),
            Some(t) => t - 1,
        };
        if self.last.is_some_and(|l| t <= l) {
            return Ok(());
        }
        self.port.publish(Progress {
            t_ns: t,
            ..Default::default()
        })?;
        self.last = Some(t);
        Ok(())
    }
}

impl Ports {
    fn open(ctx: &Context) -> Result<Self, IpcError> {
        Ok(Ports {
            imu: ctx.publisher(topics::SENSORS_IMU)?,
            ins: ctx.publisher(topics::SENSORS_INS)?,
            air: ctx.publisher(topics::SENSORS_AIR)?,
            controls: ctx.publisher(topics::FCS_CONTROLS)?,
            rotor: ctx.publisher(topics::SENSORS_ROTOR)?,
            anemometer: ctx.publisher(topics::REFERENCE_ANEMOMETER)?,
            truth_wind: ctx.publisher(topics::TRUTH_WIND)?,
            truth_state: ctx.publisher(topics::TRUTH_STATE)?,
            watermark: Watermark {
                port: ctx.publisher(topics::PIPELINE_WATERMARK)?,
                last: None,
            },
        })
    }

    /// Stamps `ingest_ns` and publishes.
    fn publish(&self, sample: &Sample) -> Result<(), IpcError> {
        let now = mono_ns();
        fn stamped<T: Message>(mut m: T, now: u64) -> T {
            m.set_ingest_ns(now);
            m
        }
        match sample.message {
            AnyMessage::Imu(m) => self.imu.publish(stamped(m, now)).map(drop),
            AnyMessage::Ins(m) => self.ins.publish(stamped(m, now)).map(drop),
            AnyMessage::Air(m) => self.air.publish(stamped(m, now)).map(drop),
            AnyMessage::Controls(m) => self.controls.publish(stamped(m, now)).map(drop),
            AnyMessage::RotorSpeed(m) => self.rotor.publish(stamped(m, now)).map(drop),
            AnyMessage::Anemometer(m) => self.anemometer.publish(stamped(m, now)).map(drop),
            AnyMessage::TruthWind(m) => self.truth_wind.publish(stamped(m, now)).map(drop),
            AnyMessage::TruthState(m) => self.truth_state.publish(stamped(m, now)).map(drop),
            _ => Ok(()),
        }
    }

    /// Subscribers per raw topic: (topic, connected subscribers).
    fn subscribers(&self) -> [(&'static str, usize); 4] {
        [
            (self.imu.topic().name(), self.imu.subscribers()),
            (self.ins.topic().name(), self.ins.subscribers()),
            (self.air.topic().name(), self.air.subscribers()),
            (self.controls.topic().name(), self.controls.subscribers()),
        ]
    }
}

mod live;

fn main() -> ExitCode {
    let args = Args::parse();
    init_telemetry(&args.service.log);
    main_with(|| run(args))
}

fn run(args: Args) -> anyhow::Result<()> {
    ipc::signals::install().context("installing the signal handler")?;
    let pace_on: Vec<String> = args
        .pace_on
        .iter()
        .filter(|s| !s.is_empty())
        .cloned()
        .collect();
    let Some(capture_path) = args.capture.clone() else {
        return live::run(&args);
    };
    let file = capture_path.display().to_string();
    let Loaded {
        mut stream,
        origin_ns,
        skipped,
        mut rest,
    } = load(&args, &capture_path, &file)?;
    if stream.samples.is_empty()
        && let Some(r) = rest.take()
        && let Some(more) = wait_for_rest(r)?
    {
        stream.append(more);
    }
    // A restart after the end of the capture has nothing left to publish: that is no error.
    if stream.samples.is_empty() && skipped == 0 {
        bail!(BadInput(format!("{file}: no valid samples to publish")));
    }

    let ctx = Context::new(
        "sensor-bridge",
        &args.service.namespace,
        args.service.iox2_config.as_deref(),
    )?;
    let mut ports = Ports::open(&ctx)?;
    let mut progress: Vec<Subscriber<Progress>> = Vec::new();
    for name in &pace_on {
        let topic = topics::progress_topic(name)
            .ok_or_else(|| BadInput(format!("--pace-on: `{name}` is not a consumer service")))?;
        progress.push(ctx.subscriber(topic, true)?);
    }
    let mut health = HealthReporter::new(&ctx)?;
    wait_for_consumers(&args, &pace_on, &ports, &progress)?;

    let started = Instant::now();
    let mut window = AckWindow::new(
        &pace_on.iter().map(String::as_str).collect::<Vec<_>>(),
        args.window_ms * 1_000_000,
        args.stall_ms * 1_000_000,
        mono_ns(),
    );
    let mut counters = HealthCounters {
        rejected: stream.rejected_total() + skipped,
        ..HealthCounters::default()
    };
    let published = if args.max {
        if let Some(r) = rest.take()
            && let Some(more) = wait_for_rest(r)?
        {
            stream.append(more);
        }
        publish_paced(
            &stream,
            &mut ports,
            &progress,
            &mut window,
            &mut health,
            &mut counters,
        )?
    } else {
        let rate = args.rate.unwrap_or(1.0);
        publish_timed(
            &mut stream,
            rest,
            &mut ports,
            &progress,
            &mut window,
            &mut health,
            &mut counters,
            RealTime {
                rate,
                follow_clock: args.follow_clock,
                origin_ns,
            },
        )?
    };
    health.publish(&counters, mono_ns())?;
    health.stopping();
    let summary = serde_json::json!({
        "capture": file,
        "published": published,
        "published_total": published.values().sum::<u64>(),
        "rejected": stream.rejected.iter().map(|((t, r), n)| (format!("{t}:{r}"), *n)).collect::<BTreeMap<_, _>>(),
        "rejected_total": stream.rejected_total(),
        "late_skipped": counters.rejected - stream.rejected_total(),
        "resume_skipped": skipped,
        "stalls": window.stalls(),
        "stalled": window.stalled(),
        "complete": published.values().sum::<u64>() == stream.samples.len() as u64 && window.stalls() == 0,
        "last_imu_t_ns": stream.last_imu_t_ns,
        "wall_s": started.elapsed().as_secs_f64(),
        "vehicle_s": stream.samples.last().map_or(0, |s| s.message.t_ns()).saturating_sub(stream.samples.first().map_or(0, |s| s.message.t_ns())) as f64 * 1e-9,
    });
    match &args.summary {
        Some(path) => std::fs::write(path, summary.to_string())
            .with_context(|| format!("writing {}", path.display()))?,
        None => println!("{summary}"),
    }
    Ok(())
}

/// `--ins-offset-m`.
fn ins_offset(args: &Args) -> Result<[f64; 3], BadInput> {
    args.ins_offset_m
        .as_slice()
        .try_into()
        .map_err(|_| BadInput("--ins-offset-m needs three numbers".into()))
}

/// Waits until every raw topic has the subscribers the paced consumers open, and every paced
/// consumer's acknowledgement publisher exists: then no first sample can be missed.
fn wait_for_consumers(
    args: &Args,
    pace_on: &[String],
    ports: &Ports,
    progress: &[Subscriber<Progress>],
) -> anyhow::Result<()> {
    let deadline = Instant::now() + Duration::from_secs_f64(args.connect_timeout_s);
    loop {
        let mut missing = Vec::new();
        for (topic, subscribers) in ports.subscribers() {
            let spec = topics::spec(topic).map(|s| s.subscribers).unwrap_or(&[]);
            let needed = spec
                .iter()
                .filter(|s| pace_on.iter().any(|p| p == *s))
                .count();
            if subscribers < needed {
                missing.push(format!("{topic} has {subscribers} of {needed} subscribers"));
            }
        }
        for (name, p) in pace_on.iter().zip(progress) {
            if p.publishers() == 0 {
                missing.push(format!("{name} is not up"));
            }
        }
        if missing.is_empty() {
            return Ok(());
        }
        if ipc::signals::stop_requested() {
            bail!("stopped while waiting for consumers");
        }
        if Instant::now() > deadline {
            bail!(
                "consumers did not connect within {} s: {}",
                args.connect_timeout_s,
                missing.join("; ")
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn drain_progress(
    progress: &[Subscriber<Progress>],
    window: &mut AckWindow,
) -> Result<(), IpcError> {
    for (i, sub) in progress.iter().enumerate() {
        while let Some(p) = sub.receive()? {
            window.heard(i, p.t_ns, mono_ns());
        }
    }
    Ok(())
}

fn count(published: &mut BTreeMap<String, u64>, sample: &Sample) {
    *published.entry(sample.topic.to_owned()).or_insert(0) += 1;
}

fn publish_paced(
    stream: &Stream,
    ports: &mut Ports,
    progress: &[Subscriber<Progress>],
    window: &mut AckWindow,
    health: &mut HealthReporter,
    counters: &mut HealthCounters,
) -> anyhow::Result<BTreeMap<String, u64>> {
    let first_t = stream.samples[0].message.t_ns();
    let last_t = stream.last_t_ns();
    let mut next = 0usize;
    let mut published = BTreeMap::new();
    let listeners: Vec<_> = progress.iter().filter_map(|p| p.listener()).collect();
    if listeners.is_empty() {
        // Nobody to pace on: publish everything at once.
        for s in &stream.samples {
            ports.publish(s)?;
            count(&mut published, s);
        }
        ports.watermark.announce(None, last_t)?;
        return Ok(published);
    }
    // Before the first sample: the consumers may acknowledge the time before it.
    ports.watermark.announce(stream.samples.first(), last_t)?;
    ipc::event_loop(
        &listeners,
        Duration::from_millis(20),
        |wake| -> anyhow::Result<Flow> {
            drain_progress(progress, window)?;
            while let Some(sample) = stream.samples.get(next) {
                if !window.may_publish(sample.message.t_ns(), first_t, mono_ns()) {
                    break;
                }
                ports.publish(sample)?;
                count(&mut published, sample);
                counters.t_ns = sample.message.t_ns();
                next += 1;
            }
            ports.watermark.announce(stream.samples.get(next), last_t)?;
            counters.published = next as u64;
            if wake == Wake::Tick {
                health.tick(counters)?;
            }
            if next == stream.samples.len() && window.all_reached(last_t, mono_ns()) {
                return Ok(Flow::Stop);
            }
            Ok(Flow::Continue)
        },
    )?;
    if next < stream.samples.len() {
        tracing::warn!(
            published = next,
            total = stream.samples.len(),
            "stopped before the end of the capture"
        );
    }
    Ok(published)
}

/// Publishes `stream` at real time × rate, then `rest` (the part of the capture still being
/// decoded after a restart) when it comes.
#[allow(clippy::too_many_arguments)]
fn publish_timed(
    stream: &mut Stream,
    mut rest: Option<Rest>,
    ports: &mut Ports,
    progress: &[Subscriber<Progress>],
    window: &mut AckWindow,
    health: &mut HealthReporter,
    counters: &mut HealthCounters,
    timing: RealTime,
) -> anyhow::Result<BTreeMap<String, u64>> {
    let RealTime {
        rate,
        follow_clock,
        origin_ns,
    } = timing;
    if !(rate.is_finite() && rate > 0.0) {
        bail!(BadInput(format!(
            "--rate must be a positive number, got {rate}"
        )));
    }
    let mut published = BTreeMap::new();
    let Some(first) = stream.samples.first() else {
        return Ok(published);
    };
    let first_t = origin_ns.unwrap_or(first.message.t_ns());
    let start = follow_clock.unwrap_or_else(mono_ns);
    let mut last_t = stream.last_t_ns();
    let mut skipped = 0u64;
    let mut k = 0;
    loop {
        if k == stream.samples.len()
            && let Some(r) = rest.take()
            && let Some(more) = wait_for_rest(r)?
        {
            stream.append(more);
            last_t = stream.last_t_ns();
        }
        let Some(&sample) = stream.samples.get(k) else {
            break;
        };
        k += 1;
        let sample = &sample;
        let due = due_at(sample.message.t_ns(), first_t, start, rate);
        // Following a supervisor's clock after a restart: what is already past is skipped.
        if follow_clock.is_some() && mono_ns() > due.saturating_add(200_000_000) {
            skipped += 1;
            // Counted in health beside the rejected samples, and in the summary.
            counters.rejected += 1;
            continue;
        }
        loop {
            if ipc::signals::stop_requested() {
                return Ok(published);
            }
            let now = mono_ns();
            if now >= due {
                break;
            }
            // The bridge is the source: it sleeps until a sample is due, at most a tick at a time.
            std::thread::sleep(Duration::from_nanos((due - now).min(100_000_000)));
            health.tick(counters)?;
        }
        ports.publish(sample)?;
        count(&mut published, sample);
        counters.t_ns = sample.message.t_ns();
        counters.published += 1;
        // In real time the consumers are driven by the samples themselves; the watermark, at
        // most every 20 ms of flight, carries them across holes in their inputs.
        let next = stream.samples.get(k);
        let quiet = ports
            .watermark
            .last
            .is_none_or(|w| sample.message.t_ns() >= w.saturating_add(WATERMARK_EVERY_NS));
        if quiet || next.is_none() {
            ports.watermark.announce(next, last_t)?;
        }
    }
    if skipped > 0 {
        tracing::warn!(
            skipped,
            "skipped the samples more than 200 ms late (a restart follows the flight's clock)"
        );
    }
    // Let the consumers finish what they have.
    let deadline = Instant::now() + Duration::from_secs(10);
    while !progress.is_empty() && Instant::now() < deadline && !ipc::signals::stop_requested() {
        drain_progress(progress, window)?;
        if window.all_reached(last_t, mono_ns()) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(published)
}
