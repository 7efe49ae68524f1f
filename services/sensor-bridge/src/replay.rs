//! A capture into the pipeline: read and validated ([`load`]), then published ([`publish`]) at
//! real time × rate, or as fast as the pipeline absorbs it (`--max`), paced by the consumers'
//! acknowledgements so that nothing is dropped.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context as _, bail};
use heliwind_shared::capture::{
    CaptureError, first_log_time, read_capture, read_capture_bytes_from,
};
use heliwind_shared::cli::BadInput;
use heliwind_shared::ipc::{self, Flow, IpcError, Subscriber, Wake, mono_ns};
use heliwind_shared::messages::Progress;
use heliwind_shared::service::Service;
use heliwind_shared::topics;

use crate::pacing::{AckWindow, due_at};
use crate::ports::Ports;
use crate::source::{self, Sample, Stream};
use crate::validate::Validator;

/// How the samples go out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pacing {
    /// As fast as the slowest consumer acknowledges, never more than the window ahead of it.
    Max,
    /// At `rate` × real time; under a supervisor, following the clock the capture started at
    /// (host `CLOCK_MONOTONIC`, ns), so that a restarted bridge skips what is already past.
    RealTime {
        /// × real time.
        rate: f64,
        /// The supervisor's start instant.
        follow_clock: Option<u64>,
    },
}

/// What a replay needs to know.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The MCAP capture.
    pub capture: PathBuf,
    /// How the samples go out.
    pub pacing: Pacing,
    /// The consumers to pace on, and to wait for before starting and at the end.
    pub pace_on: Vec<String>,
    /// How far (vehicle time) the bridge may run ahead of the slowest consumer in `Max`, ns.
    pub window_ns: u64,
    /// A consumer silent this long (host time) while the bridge waits on it is taken as dead, ns.
    pub stall_ns: u64,
    /// How long to wait for every consumer to connect.
    pub connect_timeout: Duration,
    /// Position of the INS velocity reference point relative to the CG, body FRD, m.
    pub ins_offset_m: [f64; 3],
}

/// A restarted bridge decodes the capture from this long before the flight's current time, ns
/// (per-topic history for the validator, a gyro sample for the first INS's lever arm).
pub const RESUME_MARGIN_NS: u64 = 1_000_000_000;
/// ... and first up to this far ahead of it, ns; the rest is decoded while that plays.
pub const RESUME_AHEAD_NS: u64 = 2_000_000_000;

/// The rest of a capture, decoded in the background after a restart.
type Rest = mpsc::Receiver<Result<Stream, CaptureError>>;

/// The capture as a validated stream.
#[derive(Debug)]
pub struct Loaded {
    stream: Stream,
    /// The capture's first message time (its summary's statistics), under a supervisor's clock.
    origin_ns: Option<u64>,
    /// Messages a restarted bridge skipped undecoded: already past.
    skipped: u64,
    /// After a restart: the part of the capture after `stream`, still being decoded.
    rest: Option<Rest>,
}

/// Reads and validates the capture. Under a supervisor's clock after a restart
/// (`follow_clock`, `HELIWIND_RESTARTS` > 0) the messages more than [`RESUME_MARGIN_NS`]
/// before the flight's current time are skipped undecoded, the next [`RESUME_AHEAD_NS`] are
/// decoded at once and the rest in a background thread while those play: a restart costs the
/// time to reach the present, not to decode the flight again. The capture's time origin is its
/// first message then (from the MCAP summary), at the first start as after a restart, so that
/// both keep one schedule. A capture without statistics, or whose `log_time` is not its `t_ns`
/// (the contract says it is), is read whole.
///
/// # Errors
/// A capture that cannot be read, or holds no valid sample (and none was skipped as past).
pub fn load(opts: &ReplayOptions) -> anyhow::Result<Loaded> {
    let path = opts.capture.as_path();
    let file = path.display().to_string();
    let mut loaded = load_from(opts, path, &file)?;
    if loaded.stream.samples.is_empty()
        && let Some(r) = loaded.rest.take()
        && let Some(more) = wait_for_rest(r)?
    {
        loaded.stream.append(more);
    }
    // A restart after the end of the capture has nothing left to publish: that is no error.
    if loaded.stream.samples.is_empty() && loaded.skipped == 0 {
        bail!(BadInput(format!("{file}: no valid samples to publish")));
    }
    Ok(loaded)
}

fn load_from(opts: &ReplayOptions, path: &Path, file: &str) -> anyhow::Result<Loaded> {
    let bytes = std::fs::read(path).map_err(|error| CaptureError::Io {
        file: file.to_owned(),
        error,
    })?;
    let offset = opts.ins_offset_m;
    let (rate, follow_clock) = match opts.pacing {
        Pacing::RealTime { rate, follow_clock } => (rate, follow_clock),
        Pacing::Max => (1.0, None),
    };
    let origin_ns = follow_clock.and_then(|_| first_log_time(&bytes));
    let restarted = std::env::var(ipc::RESTARTS_ENV).is_ok_and(|r| r != "0");
    let whole = || -> anyhow::Result<Loaded> {
        let capture = read_capture(path)?;
        let stream = source::from_capture(&capture, file, offset, &mut Validator::default())?;
        // The first message's `t_ns`: its `log_time` where the file keeps the contract (so a
        // restart, which reads the summary's, keeps the same schedule), else its own.
        let first_t_ns = capture.records.iter().map(|r| r.message.t_ns()).min();
        let on_vehicle_clock = capture
            .records
            .iter()
            .all(|r| r.log_time == r.message.t_ns());
        Ok(Loaded {
            stream,
            origin_ns: follow_clock.and(if on_vehicle_clock {
                origin_ns
            } else {
                first_t_ns
            }),
            skipped: 0,
            rest: None,
        })
    };
    let (Some(epoch), Some(origin), true) = (follow_clock, origin_ns, restarted) else {
        return whole();
    };
    let elapsed = mono_ns().saturating_sub(epoch) as f64 * rate;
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

/// Publishes the loaded capture into the pipeline of `service` and returns the run summary
/// (JSON): what was published and rejected per topic, whether it is complete.
///
/// # Errors
/// A `--pace-on` name that is no consumer, consumers that do not connect in time, an IPC error.
pub fn publish(
    loaded: Loaded,
    opts: &ReplayOptions,
    service: &mut Service,
) -> anyhow::Result<serde_json::Value> {
    let Loaded {
        mut stream,
        origin_ns,
        skipped,
        mut rest,
    } = loaded;
    let pace_on: Vec<&str> = opts
        .pace_on
        .iter()
        .map(String::as_str)
        .filter(|s| !s.is_empty())
        .collect();
    let mut ports = Ports::open(service.ctx())?;
    let mut progress: Vec<Subscriber<Progress>> = Vec::new();
    for name in &pace_on {
        let topic = topics::progress_topic(name)
            .ok_or_else(|| BadInput(format!("--pace-on: `{name}` is not a consumer service")))?;
        progress.push(service.ctx().subscriber(topic, true)?);
    }
    // Up: a signal from now on stops the replay where it is, with its summary.
    ipc::signals::started();
    wait_for_consumers(opts.connect_timeout, &pace_on, &ports, &progress)?;

    let started = Instant::now();
    let mut window = AckWindow::new(&pace_on, opts.window_ns, opts.stall_ns, mono_ns());
    service.counters().rejected = stream.rejected_total() + skipped;
    let published = match opts.pacing {
        Pacing::Max => {
            if let Some(r) = rest.take()
                && let Some(more) = wait_for_rest(r)?
            {
                stream.append(more);
            }
            publish_paced(&stream, &mut ports, &progress, &mut window, service)?
        }
        Pacing::RealTime { rate, follow_clock } => {
            let timing = RealTime {
                rate,
                follow_clock,
                origin_ns,
            };
            let mut to = Destination {
                ports: &mut ports,
                progress: &progress,
                window: &mut window,
                service,
            };
            publish_timed(&mut stream, rest, &mut to, timing)?
        }
    };
    service.finish()?;
    let rejected = service.counters().rejected;
    let total = published.values().sum::<u64>();
    let first_t = stream.samples.first().map_or(0, |s| s.message.t_ns());
    let last_t = stream.samples.last().map_or(0, |s| s.message.t_ns());
    let (cpu_s, peak_rss_kib) = heliwind_shared::service::own_usage();
    Ok(serde_json::json!({
        "capture": opts.capture.display().to_string(),
        "published": published,
        "published_total": total,
        "rejected": stream.rejected.iter().map(|((t, r), n)| (format!("{t}:{r}"), *n)).collect::<BTreeMap<_, _>>(),
        "rejected_total": stream.rejected_total(),
        "late_skipped": rejected - stream.rejected_total(),
        "resume_skipped": skipped,
        "stalls": window.stalls(),
        "stalled": window.stalled(),
        "complete": total == stream.samples.len() as u64 && window.stalls() == 0,
        "last_imu_t_ns": stream.last_imu_t_ns,
        "wall_s": started.elapsed().as_secs_f64(),
        "vehicle_s": last_t.saturating_sub(first_t) as f64 * 1e-9,
        "cpu_s": cpu_s,
        "peak_rss_kib": peak_rss_kib,
    }))
}

/// Real-time pacing: the rate, and the supervisor's clock to follow after a restart.
#[derive(Debug, Clone, Copy)]
struct RealTime {
    rate: f64,
    follow_clock: Option<u64>,
    /// The capture time the clock's start stands for (its first message), when known.
    origin_ns: Option<u64>,
}

/// Where a timed replay's samples go, and who acknowledges them.
struct Destination<'a> {
    ports: &'a mut Ports,
    progress: &'a [Subscriber<Progress>],
    window: &'a mut AckWindow,
    service: &'a mut Service,
}

/// Waits until every raw topic has the subscribers the paced consumers open, and every paced
/// consumer's acknowledgement publisher exists: then no first sample can be missed.
fn wait_for_consumers(
    timeout: Duration,
    pace_on: &[&str],
    ports: &Ports,
    progress: &[Subscriber<Progress>],
) -> anyhow::Result<()> {
    let deadline = Instant::now() + timeout;
    loop {
        let mut missing = Vec::new();
        for (topic, subscribers) in ports.subscribers() {
            let spec = topics::spec(topic).map(|s| s.subscribers).unwrap_or(&[]);
            let needed = spec.iter().filter(|s| pace_on.contains(s)).count();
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
                timeout.as_secs_f64(),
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
    service: &mut Service,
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
                service.counters().t_ns = sample.message.t_ns();
                next += 1;
            }
            ports.watermark.announce(stream.samples.get(next), last_t)?;
            service.counters().published = next as u64;
            if wake == Wake::Tick {
                service.tick()?;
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
fn publish_timed(
    stream: &mut Stream,
    mut rest: Option<Rest>,
    to: &mut Destination<'_>,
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
            to.service.counters().rejected += 1;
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
            to.service.tick()?;
        }
        to.ports.publish(sample)?;
        count(&mut published, sample);
        let counters = to.service.counters();
        counters.t_ns = sample.message.t_ns();
        counters.published += 1;
        // In real time the consumers are driven by the samples themselves; the watermark, at
        // most every 20 ms of flight, carries them across holes in their inputs.
        let next = stream.samples.get(k);
        if to.ports.watermark.due(sample.message.t_ns()) || next.is_none() {
            to.ports.watermark.announce(next, last_t)?;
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
    while !to.progress.is_empty() && Instant::now() < deadline && !ipc::signals::stop_requested() {
        drain_progress(to.progress, to.window)?;
        if to.window.all_reached(last_t, mono_ns()) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(published)
}
