//! A capture into the pipeline: read and validated ([`load`]), then published ([`publish`]) at
//! real time × rate, or as fast as the pipeline absorbs it (`--max`), paced by the consumers'
//! acknowledgements so that nothing is dropped.

use std::collections::{BTreeMap, VecDeque};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context as _, bail};
use heliwind_shared::capture::{
    CaptureError, CaptureIndex, first_log_time, read_capture, read_capture_bytes_from, read_index,
    stream_capture_where,
};
use heliwind_shared::cli::BadInput;
use heliwind_shared::ipc::{self, Flow, IpcError, Subscriber, Wake, mono_ns};
use heliwind_shared::messages::Progress;
use heliwind_shared::service::Service;
use heliwind_shared::topics;

use crate::pacing::{AckWindow, due_at};
use crate::ports::Ports;
use crate::source::{self, Intake, Merge, Sample, Stream};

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

/// Samples per hand-over from the capture reader thread.
const BATCH: usize = 1024;
/// Hand-overs in flight between the reader and the publisher: with [`BATCH`], what a streamed
/// capture holds in memory besides the merge's skew.
const BATCHES_IN_FLIGHT: usize = 4;

/// Rejected samples by topic and reason.
type Rejected = BTreeMap<(String, &'static str), u64>;

/// What a capture reader thread hands over.
enum Part {
    /// The next samples in time order, and the rejections counted since the last part.
    Samples {
        samples: Vec<Sample>,
        rejected: Rejected,
    },
    /// The capture is read to its end.
    End,
    /// The capture cannot be read on: the samples before were handed over.
    Failed(anyhow::Error),
}

/// The validated samples of a capture in time order, as the publisher takes them: what is in
/// memory, then what a reader thread still hands over.
#[derive(Debug)]
pub struct Feed {
    ready: VecDeque<Sample>,
    incoming: Option<mpsc::Receiver<Part>>,
    rejected: Rejected,
    /// Samples received so far.
    received: u64,
    first_t_ns: Option<u64>,
    last_t_ns: u64,
    last_imu_t_ns: Option<u64>,
}

impl std::fmt::Debug for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Part::Samples { samples, .. } => write!(f, "Samples({})", samples.len()),
            Part::End => write!(f, "End"),
            Part::Failed(e) => write!(f, "Failed({e})"),
        }
    }
}

impl Feed {
    /// A feed of `stream`, then of what `incoming` hands over (`None`: nothing more).
    fn new(stream: Stream, incoming: Option<mpsc::Receiver<Part>>) -> Self {
        let mut feed = Feed {
            ready: VecDeque::new(),
            incoming,
            rejected: Rejected::new(),
            received: 0,
            first_t_ns: None,
            last_t_ns: 0,
            last_imu_t_ns: None,
        };
        feed.take(stream.samples, stream.rejected);
        feed
    }

    fn take(&mut self, samples: Vec<Sample>, rejected: Rejected) {
        for (key, n) in rejected {
            *self.rejected.entry(key).or_insert(0) += n;
        }
        if let (None, Some(first)) = (self.first_t_ns, samples.first()) {
            self.first_t_ns = Some(first.message.t_ns());
        }
        if let Some(last) = samples.last() {
            self.last_t_ns = last.message.t_ns();
        }
        if let Some(imu) = samples
            .iter()
            .rev()
            .find(|s| s.topic == topics::SENSORS_IMU.name())
        {
            self.last_imu_t_ns = Some(imu.message.t_ns());
        }
        self.received += samples.len() as u64;
        self.ready.extend(samples);
    }

    /// The next sample, waiting for the reader when it is behind. `None` at the end of the
    /// capture, or when a stop is requested while it waits ([`Feed::at_end`] tells the two
    /// apart).
    ///
    /// # Errors
    /// The capture could not be read on (the samples before it were all handed out).
    pub fn peek(&mut self) -> anyhow::Result<Option<&Sample>> {
        while self.ready.is_empty() {
            let Some(incoming) = &self.incoming else {
                break;
            };
            match incoming.recv_timeout(Duration::from_millis(20)) {
                Ok(Part::Samples { samples, rejected }) => self.take(samples, rejected),
                Ok(Part::End) => self.incoming = None,
                Ok(Part::Failed(e)) => {
                    self.incoming = None;
                    return Err(e);
                }
                Err(mpsc::RecvTimeoutError::Timeout) if !ipc::signals::stop_requested() => {}
                Err(mpsc::RecvTimeoutError::Timeout) => return Ok(None),
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    self.incoming = None;
                    bail!("the capture reader stopped before the end of the capture");
                }
            }
        }
        Ok(self.ready.front())
    }

    /// Takes the sample [`Feed::peek`] showed.
    pub fn pop(&mut self) -> Option<Sample> {
        self.ready.pop_front()
    }

    /// Whether every sample of the capture has been taken.
    pub fn at_end(&self) -> bool {
        self.ready.is_empty() && self.incoming.is_none()
    }

    /// Rejected samples so far.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.values().sum()
    }

    /// The time of the last sample received, ns: the capture's last once [`Feed::at_end`].
    pub fn last_t_ns(&self) -> u64 {
        self.last_t_ns
    }
}

/// The capture, ready to publish.
#[derive(Debug)]
pub struct Loaded {
    feed: Feed,
    /// The capture's first message time (its summary's statistics), under a supervisor's clock.
    origin_ns: Option<u64>,
    /// Messages a restarted bridge skipped undecoded: already past.
    skipped: u64,
}

/// Opens the capture for publishing. A capture with summary statistics (the contract's) is
/// streamed: a reader thread decodes it one chunk at a time, validates in file order and puts
/// the samples back into time order ([`source::Merge`]), a few thousand samples ahead of the
/// publisher, so memory does not grow with the flight. Problems found before the first sample
/// (a missing raw topic, by the summary; a first chunk that does not decode) refuse the capture
/// before the bridge joins anything; one found later fails the replay after what came before.
/// A capture without statistics is read whole first, as is one replayed under a supervisor's
/// clock (`follow_clock`: `heliwind run`), which after a restart (`HELIWIND_RESTARTS` > 0)
/// skips undecoded the messages more than [`RESUME_MARGIN_NS`] before the flight's current
/// time, decodes the next [`RESUME_AHEAD_NS`] at once and the rest in a background thread
/// while those play: a restart costs the time to reach the present, not to decode the flight
/// again. The capture's time origin is then its first message (from the MCAP summary), at the
/// first start as after a restart, so that both keep one schedule. A capture whose `log_time`
/// is not its `t_ns` (the contract says it is) is read whole.
///
/// # Errors
/// A capture that cannot be read, or holds no valid sample (and none was skipped as past).
pub fn load(opts: &ReplayOptions) -> anyhow::Result<Loaded> {
    let path = opts.capture.as_path();
    let file = path.display().to_string();
    let mut loaded = match opts.pacing {
        Pacing::RealTime {
            follow_clock: Some(_),
            ..
        } => load_from(opts, path, &file)?,
        _ => match read_index(path)? {
            Some(index) => streamed(opts, index, &file)?,
            None => load_from(opts, path, &file)?,
        },
    };
    let empty = loaded.feed.peek()?.is_none();
    // A restart after the end of the capture has nothing left to publish: that is no error.
    if empty && loaded.skipped == 0 {
        bail!(BadInput(format!("{file}: no valid samples to publish")));
    }
    Ok(loaded)
}

/// The capture streamed by a reader thread (see [`load`]).
fn streamed(opts: &ReplayOptions, index: CaptureIndex, file: &str) -> anyhow::Result<Loaded> {
    for topic in topics::RAW_INPUTS {
        if index.counts.get(topic).copied().unwrap_or(0) == 0 {
            return Err(CaptureError::MissingTopic {
                file: file.to_owned(),
                topic: topic.to_owned(),
            }
            .into());
        }
    }
    let (tx, rx) = mpsc::sync_channel(BATCHES_IN_FLIGHT);
    let path = opts.capture.clone();
    let file = file.to_owned();
    let offset = opts.ins_offset_m;
    std::thread::Builder::new()
        .name("capture-reader".into())
        .spawn(move || {
            let end = match read_merged(&path, &file, offset, &index, &tx) {
                Ok(()) => Part::End,
                Err(e) => Part::Failed(e),
            };
            let _ = tx.send(end);
        })
        .context("starting the capture reader thread")?;
    Ok(Loaded {
        feed: Feed::new(Stream::default(), Some(rx)),
        origin_ns: None,
        skipped: 0,
    })
}

/// The reader thread of a streamed capture: one pass in file order through the [`source::Intake`]
/// and the [`source::Merge`], handing over [`BATCH`] samples at a time; it ends early when the
/// publisher is gone.
fn read_merged(
    path: &Path,
    file: &str,
    ins_offset_m: [f64; 3],
    index: &CaptureIndex,
    tx: &mpsc::SyncSender<Part>,
) -> anyhow::Result<()> {
    let mut merge = Merge::new(Some(&index.counts));
    let mut intake = Intake::new(ins_offset_m);
    let mut batch = Vec::with_capacity(BATCH);
    let mut mismatch = None;
    let hand_over = |batch: &mut Vec<Sample>, intake: &mut Intake| {
        let samples = std::mem::replace(batch, Vec::with_capacity(BATCH));
        let rejected = std::mem::take(&mut intake.rejected);
        tx.send(Part::Samples { samples, rejected }).is_ok()
    };
    stream_capture_where(
        path,
        &mut |topic, _| source::rank(topic).is_some(),
        |record| {
            let Some(rank) = source::rank(&record.topic) else {
                return ControlFlow::Continue(());
            };
            if let Err(e) = merge.met(rank) {
                mismatch = Some(e);
                return ControlFlow::Break(());
            }
            if let Some(sample) = intake.take(rank, record.message) {
                merge.push(rank, sample);
            }
            loop {
                match merge.pop(false) {
                    Ok(Some(sample)) => batch.push(sample),
                    Ok(None) => return ControlFlow::Continue(()),
                    Err(e) => {
                        mismatch = Some(e);
                        return ControlFlow::Break(());
                    }
                }
                if batch.len() == BATCH && !hand_over(&mut batch, &mut intake) {
                    return ControlFlow::Break(());
                }
            }
        },
    )?;
    if let Some(e) = mismatch {
        bail!(BadInput(format!("{file}: {e}")));
    }
    while let Some(sample) = merge
        .pop(true)
        .map_err(|e| BadInput(format!("{file}: {e}")))?
    {
        batch.push(sample);
    }
    hand_over(&mut batch, &mut intake);
    Ok(())
}

/// The capture read whole first (see [`load`]).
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
        let stream = source::from_capture(&capture, file, offset)?;
        // The first message's `t_ns`: its `log_time` where the file keeps the contract (so a
        // restart, which reads the summary's, keeps the same schedule), else its own.
        let first_t_ns = capture.records.iter().map(|r| r.message.t_ns()).min();
        let on_vehicle_clock = capture
            .records
            .iter()
            .all(|r| r.log_time == r.message.t_ns());
        Ok(Loaded {
            feed: Feed::new(stream, None),
            origin_ns: follow_clock.and(if on_vehicle_clock {
                origin_ns
            } else {
                first_t_ns
            }),
            skipped: 0,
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
    let mut intake = Intake::new(offset);
    let stream = source::from_capture_part(&capture, &mut intake);
    let (tx, rx) = mpsc::sync_channel(1);
    let file = file.to_owned();
    std::thread::Builder::new()
        .name("capture-rest".into())
        .spawn(move || {
            let part = match read_capture_bytes_from(&bytes, &file, until..u64::MAX) {
                Ok((_, Some(problem), _)) => Part::Failed(problem.into()),
                Err(e) => Part::Failed(e.into()),
                Ok((capture, None, _)) => {
                    let rest = source::from_capture_part(&capture, &mut intake);
                    Part::Samples {
                        samples: rest.samples,
                        rejected: rest.rejected,
                    }
                }
            };
            let failed = matches!(part, Part::Failed(_));
            if tx.send(part).is_ok() && !failed {
                let _ = tx.send(Part::End);
            }
        })
        .context("starting the capture reader thread")?;
    Ok(Loaded {
        feed: Feed::new(stream, Some(rx)),
        origin_ns,
        skipped,
    })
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
        mut feed,
        origin_ns,
        skipped,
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
    let mut to = Destination {
        ports: &mut ports,
        progress: &progress,
        window: &mut window,
        service,
        skipped,
        late: 0,
    };
    let published = match opts.pacing {
        Pacing::Max => publish_paced(&mut feed, &mut to)?,
        Pacing::RealTime { rate, follow_clock } => {
            let timing = RealTime {
                rate,
                follow_clock,
                origin_ns,
            };
            publish_timed(&mut feed, &mut to, timing)?
        }
    };
    let late = to.late;
    service.finish()?;
    let total = published.values().sum::<u64>();
    let first_t = feed.first_t_ns.unwrap_or(0);
    let last_t = feed.last_t_ns();
    let (cpu_s, peak_rss_kib) = heliwind_shared::service::own_usage();
    Ok(serde_json::json!({
        "capture": opts.capture.display().to_string(),
        "published": published,
        "published_total": total,
        "rejected": feed.rejected.iter().map(|((t, r), n)| (format!("{t}:{r}"), *n)).collect::<BTreeMap<_, _>>(),
        "rejected_total": feed.rejected_total(),
        "late_skipped": late + skipped,
        "resume_skipped": skipped,
        "stalls": window.stalls(),
        "stalled": window.stalled(),
        "complete": feed.at_end() && total == feed.received && window.stalls() == 0,
        "last_imu_t_ns": feed.last_imu_t_ns,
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

/// Where a replay's samples go, who acknowledges them, and what was not published.
struct Destination<'a> {
    ports: &'a mut Ports,
    progress: &'a [Subscriber<Progress>],
    window: &'a mut AckWindow,
    service: &'a mut Service,
    /// Messages a restarted bridge skipped undecoded.
    skipped: u64,
    /// Samples skipped because they were due more than 200 ms ago (a restart).
    late: u64,
}

impl Destination<'_> {
    /// Publishes `sample` and counts it.
    fn publish(
        &mut self,
        sample: &Sample,
        published: &mut BTreeMap<String, u64>,
    ) -> anyhow::Result<()> {
        self.ports.publish(sample)?;
        *published.entry(sample.topic.to_owned()).or_insert(0) += 1;
        let counters = self.service.counters();
        counters.t_ns = sample.message.t_ns();
        counters.published += 1;
        Ok(())
    }

    /// Health's `rejected`: what validation refused and what was skipped, so far.
    fn count_rejected(&mut self, feed: &Feed) {
        self.service.counters().rejected = feed.rejected_total() + self.skipped + self.late;
    }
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

fn publish_paced(
    feed: &mut Feed,
    to: &mut Destination<'_>,
) -> anyhow::Result<BTreeMap<String, u64>> {
    let mut published = BTreeMap::new();
    let Some(first_t) = feed.peek()?.map(|s| s.message.t_ns()) else {
        return Ok(published);
    };
    let listeners: Vec<_> = to.progress.iter().filter_map(|p| p.listener()).collect();
    if listeners.is_empty() {
        // Nobody to pace on: publish everything at once.
        while feed.peek()?.is_some() {
            let Some(sample) = feed.pop() else { break };
            to.publish(&sample, &mut published)?;
        }
        to.count_rejected(feed);
        to.ports.watermark.announce(None, feed.last_t_ns())?;
        return Ok(published);
    }
    // Before the first sample: the consumers may acknowledge the time before it.
    let next = feed.peek()?.copied();
    to.ports
        .watermark
        .announce(next.as_ref(), feed.last_t_ns())?;
    ipc::event_loop(
        &listeners,
        Duration::from_millis(20),
        |wake| -> anyhow::Result<Flow> {
            drain_progress(to.progress, to.window)?;
            while let Some(sample) = feed.peek()? {
                if !to
                    .window
                    .may_publish(sample.message.t_ns(), first_t, mono_ns())
                {
                    break;
                }
                let sample = *sample;
                feed.pop();
                to.publish(&sample, &mut published)?;
            }
            let next = feed.peek()?.copied();
            to.ports
                .watermark
                .announce(next.as_ref(), feed.last_t_ns())?;
            to.count_rejected(feed);
            if wake == Wake::Tick {
                to.service.tick()?;
            }
            if feed.at_end() && to.window.all_reached(feed.last_t_ns(), mono_ns()) {
                return Ok(Flow::Stop);
            }
            Ok(Flow::Continue)
        },
    )?;
    if !feed.at_end() {
        tracing::warn!(
            published = published.values().sum::<u64>(),
            "stopped before the end of the capture"
        );
    }
    Ok(published)
}

/// Publishes the feed at real time × rate.
fn publish_timed(
    feed: &mut Feed,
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
    let Some(first) = feed.peek()? else {
        return Ok(published);
    };
    let first_t = origin_ns.unwrap_or(first.message.t_ns());
    let start = follow_clock.unwrap_or_else(mono_ns);
    while feed.peek()?.is_some() {
        let Some(sample) = feed.pop() else { break };
        let due = due_at(sample.message.t_ns(), first_t, start, rate);
        // Following a supervisor's clock after a restart: what is already past is skipped.
        if follow_clock.is_some() && mono_ns() > due.saturating_add(200_000_000) {
            to.late += 1;
            // Counted in health beside the rejected samples, and in the summary.
            to.count_rejected(feed);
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
        to.publish(&sample, &mut published)?;
        to.count_rejected(feed);
        // In real time the consumers are driven by the samples themselves; the watermark, at
        // most every 20 ms of flight, carries them across holes in their inputs.
        let due_watermark = to.ports.watermark.due(sample.message.t_ns());
        let next = feed.peek()?.copied();
        if due_watermark || next.is_none() {
            to.ports
                .watermark
                .announce(next.as_ref(), feed.last_t_ns())?;
        }
    }
    if to.late > 0 {
        tracing::warn!(
            skipped = to.late,
            "skipped the samples more than 200 ms late (a restart follows the flight's clock)"
        );
    }
    // Let the consumers finish what they have.
    let last_t = feed.last_t_ns();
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
