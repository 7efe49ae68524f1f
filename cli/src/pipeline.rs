//! The whole service set as separate processes: `replay` and `demo` start the five services in a
//! private namespace, wait until every port is connected (sensor-bridge does that before its
//! first sample), run the capture, wait until the last sample has been processed and logged,
//! stop the services and summarise.
//!
//! `run` is the live service set under a small supervisor that restarts a crashed service with
//! exponential backoff and says why it died.

use std::collections::BTreeMap;
use std::io::BufRead as _;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context as _, bail};
use heliwind_shared::capture::{AnyMessage, CaptureError, MetadataRecord, stream_capture};
use heliwind_shared::cli::BadInput;
use heliwind_shared::ipc::{self, Context};
use heliwind_shared::latency::Latency;
use heliwind_shared::messages::{Health, NotchStatus};
use heliwind_shared::namespace;
use heliwind_shared::topics;

use crate::service_binary;

/// How sensor-bridge paces the capture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pacing {
    /// As fast as the pipeline absorbs it, paced by acknowledgement.
    Max,
    /// At this multiple of real time.
    Rate(f64),
}

/// What to replay, and how.
#[derive(Debug, Clone)]
pub struct ReplayPlan {
    /// The capture.
    pub capture: PathBuf,
    /// Vehicle-model file for notch-filter and estimator (built-in default when absent).
    pub vehicle: Option<PathBuf>,
    /// Pipeline configuration (one TOML with a table per service).
    pub config: Option<PathBuf>,
    /// The log to write.
    pub out: PathBuf,
    /// Pacing.
    pub pacing: Pacing,
    /// Show a progress bar and the live wind report.
    pub progress: bool,
    /// The logger's `--log-time` (`vehicle` or `utc`).
    pub log_time: String,
}

/// CPU time and peak memory of one service process.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Resources {
    /// User + system CPU time, s.
    pub cpu_s: f64,
    /// Peak resident set size (VmHWM), KiB.
    pub peak_rss_kib: u64,
}

/// Reads CPU time and peak RSS of `pid` from /proc (Linux); zeros where unavailable.
fn resources(pid: u32) -> Resources {
    let mut r = Resources::default();
    if let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat"))
        && let Some(close) = stat.rfind(')')
    {
        let fields: Vec<&str> = stat[close + 1..].split_whitespace().collect();
        // utime and stime are fields 14 and 15 of stat(5), i.e. 11 and 12 after the comm.
        let ticks = |i: usize| {
            fields
                .get(i)
                .and_then(|v| v.parse::<f64>().ok())
                .unwrap_or(0.0)
        };
        // SAFETY: sysconf has no preconditions.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
        r.cpu_s = (ticks(11) + ticks(12)) / hz;
    }
    if let Ok(status) = std::fs::read_to_string(format!("/proc/{pid}/status")) {
        r.peak_rss_kib = status
            .lines()
            .find_map(|l| l.strip_prefix("VmHWM:"))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .unwrap_or(0);
    }
    r
}

/// What a replay produced.
#[derive(Debug, Clone)]
pub struct ReplayOutcome {
    /// CPU time and peak RSS of each service, read just before it was stopped, and of the
    /// supervisor (`heliwind`) at the end.
    pub resources: BTreeMap<String, Resources>,
    /// The estimator's publication latency (IMU ingest → estimate published), if it wrote one.
    pub estimator_latency: serde_json::Value,
    /// sensor-bridge's own summary (published and rejected counts, stalls, wall time).
    pub bridge: serde_json::Value,
    /// What the summary needs of the log, read back in one streaming pass.
    pub log: LogDigest,
    /// Host seconds from the first to the last sample.
    pub wall_s: f64,
}

/// The consumers in the order they are started, and stopped in reverse (logger last).
const CONSUMERS: [&str; 4] = topics::CONSUMERS;

/// Children killed (by pid) if the orchestration fails half-way.
struct Services {
    children: Vec<(String, Child)>,
}

impl Services {
    fn start(&mut self, service: &str, args: &[String]) -> anyhow::Result<()> {
        let binary = service_binary(service);
        let mut cmd = Command::new(&binary);
        cmd.args(args).stdin(Stdio::null());
        dies_with_this_process(&mut cmd);
        let child = cmd
            .spawn()
            .with_context(|| format!("starting {}", binary.display()))?;
        self.children.push((service.to_owned(), child));
        Ok(())
    }

    fn get(&mut self, service: &str) -> Option<&mut Child> {
        self.children
            .iter_mut()
            .find(|(s, _)| s == service)
            .map(|(_, c)| c)
    }

    /// Sends SIGTERM and waits up to `timeout`; SIGKILL after that.
    fn stop(&mut self, service: &str, timeout: Duration) -> Option<ExitStatus> {
        let child = self.get(service)?;
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        signal(child, libc::SIGTERM);
        wait_timeout(child, timeout).or_else(|| {
            tracing::warn!(service, "did not stop on SIGTERM: killing it");
            let _ = child.kill();
            child.wait().ok()
        })
    }

    fn any_died(&mut self) -> Option<(String, ExitStatus)> {
        for (name, child) in &mut self.children {
            if let Ok(Some(status)) = child.try_wait() {
                return Some((name.clone(), status));
            }
        }
        None
    }
}

impl Drop for Services {
    fn drop(&mut self) {
        for (_, child) in &mut self.children {
            if let Ok(None) = child.try_wait() {
                let _ = child.kill();
            }
            let _ = child.wait();
        }
    }
}

/// Makes the child get SIGTERM when this process ends, however it ends (SIGKILL included), so
/// that no service outlives its supervisor; a child whose parent is already gone by the time
/// it runs does not start.
fn dies_with_this_process(cmd: &mut Command) {
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: between fork and exec the closure makes only async-signal-safe calls (prctl,
    // getppid) and allocates nothing.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::getppid() != parent {
                return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
            }
            Ok(())
        });
    }
}

/// A replay's private namespace: every file of it is removed when the replay ends, whether it
/// succeeded or failed (declared before the services, so that it is dropped after them).
struct PrivateNamespace(String);

impl Drop for PrivateNamespace {
    fn drop(&mut self) {
        match namespace::remove_namespace_files(&self.0, None) {
            Ok(c) if c.in_use.is_some() => tracing::warn!(
                namespace = %self.0,
                in_use = c.in_use.as_deref().unwrap_or_default(),
                "the replay's namespace is still in use: its files are kept"
            ),
            Ok(_) => {}
            Err(e) => tracing::warn!(namespace = %self.0, "removing the replay's files: {e}"),
        }
    }
}

fn signal(child: &Child, signal: i32) {
    // SAFETY: kill(2) on the pid of a child we own and have not reaped.
    unsafe {
        libc::kill(child.id() as libc::pid_t, signal);
    }
}

fn wait_timeout(child: &mut Child, timeout: Duration) -> Option<ExitStatus> {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if let Ok(Some(status)) = child.try_wait() {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

/// The tables of a pipeline configuration, each as the text of its service's own
/// configuration file, in the file's order.
///
/// Each table is validated here, with the service's own loader, before any file is written or
/// any service started: an error names the user's file and the full key (`estimator.ukf.alpha`),
/// never the per-service copy in the working directory.
fn service_tables(config: &Path) -> anyhow::Result<Vec<(String, String)>> {
    let file = config.display().to_string();
    let text = heliwind_shared::config::read_text(config)?;
    let table = heliwind_shared::config::parse_document(&text, &file)?;
    let mut out = Vec::new();
    for (key, value) in table {
        let toml::Value::Table(t) = value else {
            bail!(BadInput(format!("{file}: key `{key}`: must be a table")));
        };
        let service_text = toml::to_string(&t).context("encoding a service config")?;
        let checked = match key.as_str() {
            "notch-filter" => {
                heliwind_notch_filter::NotchConfig::from_toml_str(&service_text, &file).map(drop)
            }
            "estimator" => {
                heliwind_estimator::config::EstimatorConfig::from_toml_str(&service_text, &file)
                    .map(drop)
            }
            "wind-stats" => {
                heliwind_wind_stats::WindStatsConfig::from_toml_str(&service_text, &file).map(drop)
            }
            _ => bail!(BadInput(format!(
                "{file}: key `{key}`: unknown table (expected notch-filter, estimator, wind-stats)"
            ))),
        };
        checked.map_err(|e| e.within_table(&file, &key))?;
        out.push((key, service_text));
    }
    Ok(out)
}

/// Splits a pipeline configuration into one file per service (in `dir`); returns the
/// `--config` argument of each service that has a table.
fn split_config(config: &Path, dir: &Path) -> anyhow::Result<BTreeMap<String, PathBuf>> {
    let mut out = BTreeMap::new();
    for (key, service_text) in service_tables(config)? {
        let path = dir.join(format!("{key}.toml"));
        std::fs::write(&path, service_text)
            .with_context(|| format!("writing {}", path.display()))?;
        out.insert(key, path);
    }
    Ok(out)
}

/// The notch filter's and the estimator's configurations as a replay with the pipeline
/// configuration `config` gives them to the services: each service's table, or its built-in
/// default where there is none (or no file).
pub fn stage_configs(
    config: Option<&Path>,
) -> anyhow::Result<(
    heliwind_notch_filter::NotchConfig,
    heliwind_estimator::config::EstimatorConfig,
)> {
    let tables = match config {
        Some(path) => service_tables(path)?,
        None => Vec::new(),
    };
    let table = |name: &str| tables.iter().find(|(k, _)| k == name).map(|(_, t)| t);
    let origin = config.map(|p| p.display().to_string()).unwrap_or_default();
    let notch = match table("notch-filter") {
        Some(t) => heliwind_notch_filter::NotchConfig::from_toml_str(t, &origin)?,
        None => heliwind_notch_filter::NotchConfig::shipped_default()?,
    };
    let estimator = match table("estimator") {
        Some(t) => heliwind_estimator::config::EstimatorConfig::from_toml_str(t, &origin)?,
        None => heliwind_estimator::config::EstimatorConfig::builtin()?,
    };
    Ok((notch, estimator))
}

/// Runs the whole pipeline on a capture.
pub fn replay(plan: &ReplayPlan) -> anyhow::Result<ReplayOutcome> {
    ipc::signals::install().context("installing the signal handler")?;
    // A supervisor handles a signal at any time: it stops its children.
    ipc::signals::started();
    // Read the capture here too (one streaming pass, one chunk in memory at a time): a bad
    // capture is a usage error (exit 2) before anything starts. On the vehicle clock: a log
    // written with `--log-time utc` replays as well.
    let (mut first_t, mut last_t) = (u64::MAX, 0);
    let streamed = stream_capture(&plan.capture, &|_| true, |r| {
        first_t = first_t.min(r.message.t_ns());
        last_t = last_t.max(r.message.t_ns());
    })?;
    let present = &streamed.counts;
    if let Some(topic) = topics::RAW_INPUTS
        .iter()
        .find(|t| !present.contains_key(**t))
    {
        return Err(CaptureError::MissingTopic {
            file: plan.capture.display().to_string(),
            topic: (*topic).to_owned(),
        }
        .into());
    }
    let first_t = if first_t == u64::MAX { 0 } else { first_t };
    let capture_metadata = streamed.metadata;

    let namespace = format!("hwr{}", std::process::id());
    let _files = PrivateNamespace(namespace.clone());
    let _held = namespace::hold(&namespace, "pipeline", None)?;
    let work = tempfile::tempdir().context("creating a working directory")?;
    let configs = match &plan.config {
        Some(c) => split_config(c, work.path())?,
        None => BTreeMap::new(),
    };
    let summary_path = work.path().join("bridge-summary.json");
    let latency_path = work.path().join("estimator-latency.json");
    let metadata_path = write_provenance(
        work.path(),
        Some((&plan.capture, &capture_metadata)),
        plan.vehicle.as_deref(),
        plan.config.as_deref(),
        &configs,
    )?;
    let common = |service: &str| -> Vec<String> {
        let mut a = vec![
            "--namespace".into(),
            namespace.clone(),
            "--log".into(),
            "warn".into(),
        ];
        if let Some(c) = configs.get(service) {
            a.extend(["--config".into(), c.display().to_string()]);
        }
        if let (Some(v), true) = (
            &plan.vehicle,
            ["notch-filter", "estimator"].contains(&service),
        ) {
            a.extend(["--vehicle".into(), v.display().to_string()]);
        }
        a
    };
    let mut services = Services {
        children: Vec::new(),
    };
    for service in CONSUMERS {
        let mut args = common(service);
        if service == "logger" {
            args.extend([
                "--out".into(),
                plan.out.display().to_string(),
                "--overwrite".into(),
                "--metadata".into(),
                metadata_path.display().to_string(),
                "--log-time".into(),
                plan.log_time.clone(),
            ]);
            // As fast as the pipeline absorbs: the bridge waits on the logger's acknowledgements.
            if plan.pacing == Pacing::Max {
                args.extend(["--coalesce-ms".into(), "0".into()]);
            }
        }
        if service == "estimator" {
            args.extend([
                "--latency-report".into(),
                latency_path.display().to_string(),
            ]);
        }
        services.start(service, &args)?;
    }
    let mut bridge_args = common("sensor-bridge");
    bridge_args.extend([
        "--capture".into(),
        plan.capture.display().to_string(),
        "--summary".into(),
        summary_path.display().to_string(),
    ]);
    match plan.pacing {
        Pacing::Max => bridge_args.push("--max".into()),
        Pacing::Rate(r) => bridge_args.extend(["--rate".into(), r.to_string()]),
    }
    services.start("sensor-bridge", &bridge_args)?;

    let started = Instant::now();
    let monitor = Context::new("replay-monitor", &namespace, None)?;
    let progress = monitor.subscriber(topics::PROGRESS_LOGGER, false)?;
    let report = monitor.subscriber(topics::WIND_REPORT, false)?;
    let bar = plan.progress.then(|| {
        let bar = indicatif::ProgressBar::new(((last_t - first_t) / 1_000_000_000).max(1));
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} s  {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar
    });
    let bridge_status = loop {
        if ipc::signals::stop_requested() {
            bail!("interrupted");
        }
        if let Some(child) = services.get("sensor-bridge")
            && let Ok(Some(status)) = child.try_wait()
        {
            break status;
        }
        if let Some((name, status)) = services.any_died() {
            // The bridge may have finished between the two looks: that is its end, not a death.
            if name == "sensor-bridge" {
                break status;
            }
            bail!("{name} exited early ({status}) during the replay");
        }
        let mut reached = None;
        while let Ok(Some(p)) = progress.receive() {
            reached = Some(p.t_ns);
        }
        let mut wind = None;
        while let Ok(Some(r)) = report.receive() {
            wind = Some(r);
        }
        if let Some(bar) = &bar {
            if let Some(t) = reached {
                bar.set_position(t.saturating_sub(first_t) / 1_000_000_000);
            }
            if let Some(r) = wind {
                bar.set_message(format!(
                    "wind {:.1} kt from {:03.0}°, σw {:.2} m/s",
                    r.speed_kt, r.direction_from_deg, r.turbulence_std_wind_mps[2]
                ));
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let wall_s = started.elapsed().as_secs_f64();
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    if !bridge_status.success() {
        // sensor-bridge already said why (bad capture: status 2).
        for service in CONSUMERS.iter().rev() {
            services.stop(service, Duration::from_secs(2));
        }
        if bridge_status.code() == Some(2) {
            bail!(BadInput(format!(
                "sensor-bridge rejected {}",
                plan.capture.display()
            )));
        }
        bail!("sensor-bridge failed ({bridge_status})");
    }
    // Everything is processed and logged (sensor-bridge waited for the acknowledgements):
    // stop the processing services, then the logger, so that their last health is logged.
    let mut used = BTreeMap::new();
    for service in CONSUMERS.iter().rev() {
        if let Some(child) = services.get(service) {
            used.insert((*service).to_owned(), resources(child.id()));
        }
        match services.stop(service, Duration::from_secs(5)) {
            Some(status) if status.success() => {}
            Some(status) => tracing::warn!(service, %status, "exited with a failure"),
            None => tracing::warn!(service, "could not be stopped"),
        }
    }
    let bridge: serde_json::Value = std::fs::read_to_string(&summary_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null);
    let log = LogDigest::read(&plan.out)
        .with_context(|| format!("reading back the log {}", plan.out.display()))?;
    // The supervisor itself, after its last read of the log.
    used.insert("heliwind".to_owned(), resources(std::process::id()));
    // sensor-bridge ended on its own: its summary says what it used.
    if let (Some(cpu_s), Some(peak_rss_kib)) =
        (bridge["cpu_s"].as_f64(), bridge["peak_rss_kib"].as_u64())
    {
        used.insert(
            "sensor-bridge".to_owned(),
            Resources {
                cpu_s,
                peak_rss_kib,
            },
        );
    }
    let estimator_latency = std::fs::read_to_string(&latency_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null);
    Ok(ReplayOutcome {
        resources: used,
        estimator_latency,
        bridge,
        log,
        wall_s,
    })
}

/// What the replay summary takes from a log, gathered in one streaming pass so that memory
/// does not grow with the flight (the latency quantiles from a histogram of 10 µs bins).
#[derive(Debug, Clone, Default)]
pub struct LogDigest {
    /// Messages per topic.
    pub counts: BTreeMap<String, usize>,
    /// Each health topic's last message.
    pub last_health: BTreeMap<String, Health>,
    /// The notch filter's status messages (1 Hz).
    pub notch: Vec<NotchStatus>,
    /// IMU ingest → arrival at the logger of every estimate that carries its ingest time.
    pub estimate_latency: Latency,
}

impl LogDigest {
    /// Reads `path` (a log) once.
    pub fn read(path: &Path) -> Result<Self, CaptureError> {
        let mut digest = LogDigest::default();
        // Only these are decoded; every other topic is only counted.
        let wanted = |topic: &str| {
            topic.starts_with(topics::HEALTH_PREFIX)
                || topic == topics::FILTERED_IMU_STATUS.name()
                || topic == topics::ESTIMATE_WIND.name()
        };
        let streamed = stream_capture(path, &wanted, |r| match r.message {
            AnyMessage::Health(h) => {
                digest.last_health.insert(r.topic, h);
            }
            AnyMessage::NotchStatus(n) => digest.notch.push(n),
            AnyMessage::WindEstimate(e) if e.ingest_ns > 0 => {
                digest
                    .estimate_latency
                    .record(r.publish_time.saturating_sub(e.ingest_ns));
            }
            _ => {}
        })?;
        digest.counts = streamed.counts;
        Ok(digest)
    }
}

impl ReplayOutcome {
    /// What the replay lost (see [`losses`]); empty: nothing was lost.
    pub fn losses(&self) -> Vec<String> {
        losses(&self.bridge, &self.log.counts, &self.log.last_health)
    }
}

/// What a replay lost, one line each, from sensor-bridge's summary, the log's messages per
/// topic and each service's last health: samples the bridge did not publish or a consumer it
/// gave up on, inputs the log does not hold as often as they were published, IMU samples the
/// notch filter did not pass on, and any service's `dropped`.
pub fn losses(
    bridge: &serde_json::Value,
    logged: &BTreeMap<String, usize>,
    last_health: &BTreeMap<String, Health>,
) -> Vec<String> {
    let mut lost = Vec::new();
    if bridge["complete"].as_bool() != Some(true) {
        lost.push(format!(
            "sensor-bridge did not complete the capture (published {} samples, gave up on {})",
            bridge["published_total"], bridge["stalled"]
        ));
    }
    let logged = |topic: &str| logged.get(topic).copied().unwrap_or(0) as u64;
    let published = bridge["published"].as_object();
    for (topic, n) in published.into_iter().flatten() {
        let n = n.as_u64().unwrap_or(0);
        if logged(topic) != n {
            lost.push(format!(
                "{topic}: {n} published, {} in the log",
                logged(topic)
            ));
        }
    }
    let imu = published
        .and_then(|p| p.get(topics::SENSORS_IMU.name()))
        .and_then(|n| n.as_u64())
        .unwrap_or(0);
    let filtered = logged(topics::FILTERED_IMU.name());
    if filtered != imu {
        lost.push(format!(
            "{}: {filtered} in the log for {imu} IMU samples published",
            topics::FILTERED_IMU.name()
        ));
    }
    for (topic, h) in last_health {
        if h.dropped > 0 {
            lost.push(format!("{topic}: dropped {}", h.dropped));
        }
    }
    lost
}

/// The error of a replay that lost data: after the summary, so that the counts are on screen.
pub fn require_nothing_lost(outcome: &ReplayOutcome) -> anyhow::Result<()> {
    let lost = outcome.losses();
    if lost.is_empty() {
        return Ok(());
    }
    for line in &lost {
        eprintln!("DATA LOST: {line}");
    }
    bail!("the replay lost data ({} findings above)", lost.len())
}

/// The replay summary for machines (`replay --json`): what [`print_summary`] prints, and what
/// was lost (empty: nothing).
pub fn summary_json(plan: &ReplayPlan, outcome: &ReplayOutcome) -> serde_json::Value {
    let mut health = serde_json::Map::new();
    for (topic, h) in &outcome.log.last_health {
        {
            health.insert(
                topic.trim_start_matches(topics::HEALTH_PREFIX).to_owned(),
                serde_json::json!({
                    "received": h.received,
                    "published": h.published,
                    "dropped": h.dropped,
                    "rejected": h.rejected,
                    "max_latency_ms": h.max_latency_ns as f64 * 1e-6,
                    "status": h.status,
                }),
            );
        }
    }
    let resources: BTreeMap<_, _> = outcome
        .resources
        .iter()
        .map(|(service, r)| {
            (
                service.clone(),
                serde_json::json!({ "cpu_s": r.cpu_s, "peak_rss_kib": r.peak_rss_kib }),
            )
        })
        .collect();
    serde_json::json!({
        "schema": "heliwind.replay-summary.v1",
        "capture": plan.capture.display().to_string(),
        "log": plan.out.display().to_string(),
        "vehicle_s": outcome.bridge["vehicle_s"],
        "wall_s": outcome.wall_s,
        "messages": outcome.log.counts,
        "bridge": outcome.bridge,
        "health": health,
        "estimator_latency": outcome.estimator_latency,
        "resources": resources,
        "lost": outcome.losses(),
    })
}

/// Prints the replay summary: messages per topic, drops, rejections, latency.
pub fn print_summary(plan: &ReplayPlan, outcome: &ReplayOutcome) {
    let log = &outcome.log;
    let counts = &log.counts;
    let vehicle_s = outcome.bridge["vehicle_s"].as_f64().unwrap_or(0.0);
    println!(
        "heliwind replay: {} → {}",
        plan.capture.display(),
        plan.out.display()
    );
    println!(
        "  {:.1} s of flight in {:.1} s ({:.1}× real time)",
        vehicle_s,
        outcome.wall_s,
        vehicle_s / outcome.wall_s.max(1e-9)
    );
    println!("  messages per topic in the log:");
    for (topic, n) in counts {
        println!("    {topic:<28} {n:>8}");
    }
    let rejected = &outcome.bridge["rejected"];
    println!(
        "  rejected by sensor-bridge: {}{}",
        outcome.bridge["rejected_total"],
        if rejected.as_object().is_some_and(|o| !o.is_empty()) {
            format!(" {rejected}")
        } else {
            String::new()
        }
    );
    println!("  per service (last health): received / dropped / rejected / max latency");
    for (topic, h) in &log.last_health {
        println!(
            "    {:<24} {:>8} / {:>4} / {:>4} / {:>8.3} ms",
            topic.trim_start_matches(topics::HEALTH_PREFIX),
            h.received,
            h.dropped,
            h.rejected,
            h.max_latency_ns as f64 * 1e-6
        );
    }
    print_vibration(&log.notch);
    let l = &outcome.estimator_latency;
    if l.is_object() {
        println!(
            "  latency IMU ingest → estimate published: p50 {:.2} ms, p99 {:.2} ms, max {:.3} ms ({} steps)",
            l["p50_ms"].as_f64().unwrap_or(0.0),
            l["p99_ms"].as_f64().unwrap_or(0.0),
            l["max_ms"].as_f64().unwrap_or(0.0),
            l["samples"]
        );
    }
    println!("  per service: CPU time (share of one core over the run), peak RSS");
    for (service, r) in &outcome.resources {
        println!(
            "    {service:<14} {:>7.2} s ({:>5.1} %)  {:>7.1} MiB",
            r.cpu_s,
            100.0 * r.cpu_s / outcome.wall_s.max(1e-9),
            r.peak_rss_kib as f64 / 1024.0
        );
    }
    let latency = &log.estimate_latency;
    if latency.samples() > 0 {
        println!(
            "  latency IMU ingest → estimate at the logger: p50 {:.2} ms, p99 {:.2} ms, max {:.3} ms",
            latency.quantile_ms(0.5),
            latency.quantile_ms(0.99),
            latency.quantile_ms(1.0)
        );
    }
}

/// The provenance metadata records every log starts with (MCAP metadata, each entry's value a
/// JSON document): the version and commit, the command line, the capture (and its own metadata
/// records), the vehicle file, and each service's configuration as given with its built-in
/// defaults. Written to `dir/metadata.json` for the logger's `--metadata`.
pub fn write_provenance(
    dir: &Path,
    capture: Option<(&Path, &[MetadataRecord])>,
    vehicle: Option<&Path>,
    config: Option<&Path>,
    configs: &BTreeMap<String, PathBuf>,
) -> anyhow::Result<PathBuf> {
    let json = |v: serde_json::Value| v.to_string();
    let mut records: BTreeMap<&str, BTreeMap<String, String>> = BTreeMap::new();
    records.insert(
        "heliwind.version",
        BTreeMap::from([
            ("version".into(), json(env!("CARGO_PKG_VERSION").into())),
            ("git".into(), json(env!("HELIWIND_GIT").into())),
        ]),
    );
    records.insert(
        "heliwind.command",
        BTreeMap::from([(
            "argv".into(),
            json(std::env::args().collect::<Vec<_>>().into()),
        )]),
    );
    if let Some((path, metadata)) = capture {
        let mut entries =
            BTreeMap::from([("path".into(), json(path.display().to_string().into()))]);
        for (name, record) in metadata {
            entries.insert(format!("metadata.{name}"), json(serde_json::json!(record)));
        }
        records.insert("heliwind.capture", entries);
    }
    let vehicle_toml = match vehicle {
        Some(v) => {
            std::fs::read_to_string(v).with_context(|| format!("reading {}", v.display()))?
        }
        None => heliwind_shared::vehicle::DEFAULT_VEHICLE_TOML.to_owned(),
    };
    records.insert(
        "heliwind.vehicle",
        BTreeMap::from([
            (
                "path".into(),
                json(
                    vehicle
                        .map_or_else(
                            || heliwind_shared::vehicle::DEFAULT_VEHICLE_ORIGIN.to_owned(),
                            |v| v.display().to_string(),
                        )
                        .into(),
                ),
            ),
            ("toml".into(), json(vehicle_toml.into())),
        ]),
    );
    let mut config_entries = BTreeMap::from([(
        "path".into(),
        json(config.map(|c| c.display().to_string()).into()),
    )]);
    for (service, path) in configs {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        config_entries.insert(format!("{service}.given"), json(text.into()));
    }
    config_entries.insert(
        "estimator.defaults".into(),
        json(heliwind_estimator::config::DEFAULT_CONFIG_TOML.into()),
    );
    config_entries.insert(
        "notch-filter.defaults".into(),
        json(heliwind_notch_filter::config::DEFAULT_CONFIG_TOML.into()),
    );
    config_entries.insert(
        "wind-stats.defaults".into(),
        json(heliwind_wind_stats::config::DEFAULT_CONFIG_TOML.into()),
    );
    records.insert("heliwind.config", config_entries);
    let path = dir.join("metadata.json");
    std::fs::write(&path, serde_json::to_string(&records)?)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

/// What `heliwind run` supervises.
#[derive(Debug, Clone)]
pub struct LivePlan {
    /// Pipeline configuration (a table per service).
    pub config: Option<PathBuf>,
    /// Namespace of the live pipeline.
    pub namespace: String,
    /// sensor-bridge's source: a capture played at real time (no looping). Without one, no
    /// sensor-bridge is started: the raw topics come from a publisher of the integrator's own
    /// in the same namespace.
    pub capture: Option<PathBuf>,
    /// sensor-bridge's source instead of a capture: the autopilot's MAVLink link.
    pub mavlink: Option<String>,
    /// The ground station's MAVLink link (starts heliwind-downlink).
    pub downlink: Option<String>,
    /// heliwind-downlink also sends ArduPilot's `WIND`.
    pub ardupilot_wind: bool,
    /// The live view's port (starts heliwind-foxglove).
    pub live: Option<u16>,
    /// The log.
    pub out: PathBuf,
    /// Vehicle-model file.
    pub vehicle: Option<PathBuf>,
    /// The logger's `--log-time` (`vehicle` or `utc`).
    pub log_time: String,
}

/// `heliwind run`: the live service set under a supervisor that restarts a service that died,
/// with backoff (at once, then 0.1 s doubling to 10 s; reset after a minute of good running),
/// and says why.
/// sensor-bridge follows the supervisor's clock, so a restarted bridge continues where the
/// flight is now instead of starting the capture again.
pub fn supervise(plan: &LivePlan) -> anyhow::Result<()> {
    ipc::signals::install().context("installing the signal handler")?;
    // A supervisor handles a signal at any time: it stops its children.
    ipc::signals::started();
    // One pipeline per namespace: a second `run` would start a second set beside this one.
    let _held = namespace::hold(&plan.namespace, "pipeline", None)?;
    let work = tempfile::tempdir().context("creating a working directory")?;
    let configs = match &plan.config {
        Some(c) => split_config(c, work.path())?,
        None => BTreeMap::new(),
    };
    let metadata_path = write_provenance(
        work.path(),
        plan.capture.as_deref().map(|c| (c, &[][..])),
        plan.vehicle.as_deref(),
        plan.config.as_deref(),
        &configs,
    )?;
    let epoch = ipc::mono_ns().to_string();
    struct Supervised {
        name: &'static str,
        args: Vec<String>,
        child: Option<Child>,
        restarts: u32,
        next_start: Instant,
        started_at: Instant,
        /// Finished on purpose (sensor-bridge at the end of its capture): not restarted.
        done: bool,
        /// The last `error:` line the running child wrote on stderr.
        error: Arc<Mutex<Option<String>>>,
    }
    let args_of = |name: &'static str| -> Vec<String> {
        let mut a = vec!["--namespace".to_string(), plan.namespace.clone()];
        if let Some(c) = configs.get(name) {
            a.extend(["--config".into(), c.display().to_string()]);
        }
        if let (Some(v), true) = (&plan.vehicle, ["notch-filter", "estimator"].contains(&name)) {
            a.extend(["--vehicle".into(), v.display().to_string()]);
        }
        match name {
            "logger" => a.extend([
                "--out".into(),
                plan.out.display().to_string(),
                "--metadata".into(),
                metadata_path.display().to_string(),
                "--log-time".into(),
                plan.log_time.clone(),
            ]),
            "sensor-bridge" if plan.mavlink.is_some() => {
                a.extend(["--mavlink".into(), plan.mavlink.clone().unwrap_or_default()]);
                if let Some(v) = &plan.vehicle {
                    a.extend(["--vehicle".into(), v.display().to_string()]);
                }
            }
            "downlink" => {
                a.extend(["--to".into(), plan.downlink.clone().unwrap_or_default()]);
                if plan.ardupilot_wind {
                    a.push("--ardupilot-wind".into());
                }
            }
            "foxglove" => a.extend(["--port".into(), plan.live.unwrap_or_default().to_string()]),
            "sensor-bridge" => a.extend([
                "--capture".into(),
                plan.capture
                    .as_deref()
                    .map(|c| c.display().to_string())
                    .unwrap_or_default(),
                "--rate".into(),
                "1".into(),
                "--follow-clock".into(),
                epoch.clone(),
                "--pace-on".into(),
                String::new(),
            ]),
            _ => {}
        }
        a
    };
    let mut set: Vec<Supervised> = topics::START_ORDER
        .into_iter()
        .filter(|name| match *name {
            "sensor-bridge" => plan.capture.is_some() || plan.mavlink.is_some(),
            "downlink" => plan.downlink.is_some(),
            "foxglove" => plan.live.is_some(),
            _ => true,
        })
        .map(|name| Supervised {
            name,
            args: args_of(name),
            child: None,
            restarts: 0,
            next_start: Instant::now(),
            started_at: Instant::now(),
            done: false,
            error: Arc::new(Mutex::new(None)),
        })
        .collect();
    let mut refused = None;
    if plan.capture.is_none() && plan.mavlink.is_none() {
        tracing::info!(
            "no --capture: the raw topics are expected from another publisher in the namespace"
        );
    }
    tracing::info!(namespace = %plan.namespace, "supervising the live service set (Ctrl-C stops)");
    while !ipc::signals::stop_requested() {
        for s in &mut set {
            if let Some(child) = &mut s.child
                && let Ok(Some(status)) = child.try_wait()
            {
                if s.name == "sensor-bridge" && plan.capture.is_some() && status.success() {
                    tracing::info!("sensor-bridge reached the end of its capture");
                    s.child = None;
                    s.done = true;
                    continue;
                }
                // Exit 2 is bad input or configuration: the same again on every restart.
                if status.code() == Some(2) {
                    let message = s
                        .error
                        .lock()
                        .ok()
                        .and_then(|e| e.clone())
                        .unwrap_or_else(|| "no message".into());
                    refused = Some(format!(
                        "{} refused its input or configuration (exit 2): {message}; not restarted, the service set is stopped",
                        s.name
                    ));
                    s.child = None;
                    s.done = true;
                    break;
                }
                if s.started_at.elapsed() > Duration::from_secs(60) {
                    s.restarts = 0;
                }
                // The first restart after a minute of good running is at once; the next ones
                // wait 0.1 s, doubling to 10 s.
                let backoff = match s.restarts {
                    0 => Duration::ZERO,
                    n => Duration::from_millis(100 * (1u64 << (n - 1).min(7)))
                        .min(Duration::from_secs(10)),
                };
                tracing::warn!(service = s.name, %status, ?backoff, "service died; restarting it");
                s.restarts += 1;
                s.child = None;
                s.next_start = Instant::now() + backoff;
            }
            if s.child.is_none() && !s.done && Instant::now() >= s.next_start {
                let mut cmd = Command::new(service_binary(s.name));
                cmd.args(&s.args)
                    .stdin(Stdio::null())
                    .stderr(Stdio::piped());
                cmd.env(ipc::RESTARTS_ENV, s.restarts.to_string());
                dies_with_this_process(&mut cmd);
                match cmd.spawn() {
                    Ok(mut child) => {
                        tracing::info!(service = s.name, pid = child.id(), "started");
                        if let Ok(mut last) = s.error.lock() {
                            *last = None;
                        }
                        if let Some(err) = child.stderr.take() {
                            forward_stderr(err, Arc::clone(&s.error));
                        }
                        s.child = Some(child);
                        s.started_at = Instant::now();
                    }
                    Err(e) => {
                        tracing::error!(service = s.name, "cannot start: {e}");
                        s.next_start = Instant::now() + Duration::from_secs(5);
                    }
                }
            }
        }
        if refused.is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // Stop in reverse order of the data flow: the source first, the logger last.
    for s in set.iter_mut().rev() {
        if let Some(child) = &mut s.child {
            signal(child, libc::SIGTERM);
            if wait_timeout(child, Duration::from_secs(3)).is_none() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
    match refused {
        Some(why) => Err(BadInput(why).into()),
        None => Ok(()),
    }
}

/// Copies a child's stderr to ours line by line, keeping its last `error:` line in `last`.
fn forward_stderr(stderr: std::process::ChildStderr, last: Arc<Mutex<Option<String>>>) {
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            eprintln!("{line}");
            if let Some(message) = line.strip_prefix("error: ")
                && let Ok(mut last) = last.lock()
            {
                *last = Some(message.to_owned());
            }
        }
    });
}

/// One line on where the notch filter's lines came from (`/filtered/imu/status`).
fn print_vibration(statuses: &[NotchStatus]) {
    use heliwind_shared::messages::notch_status;
    let (Some(first), Some(last)) = (statuses.first(), statuses.last()) else {
        return;
    };
    let hz = |v: &[f64]| {
        v.iter()
            .filter(|f| **f > 0.0)
            .map(|f| format!("{f:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let lines = hz(last.line_hz.get(..last.lines as usize).unwrap_or_default());
    let notches = hz(&last.notch_hz);
    if last.flags & notch_status::TRACKER_LINES != 0 {
        let located = statuses
            .iter()
            .find(|s| s.flags & (notch_status::SEARCHING | notch_status::NONE_FOUND) == 0);
        match located {
            Some(s) => println!(
                "  vibration (no [rotor]): lines found after {:.2} s; at the end lines [{lines}] Hz, notches [{notches}] Hz",
                s.t_ns.saturating_sub(first.t_ns) as f64 * 1e-9
            ),
            None if last.flags & notch_status::NONE_FOUND != 0 => {
                println!(
                    "  vibration (no [rotor]): no line above the tracker's margin, nothing notched"
                )
            }
            None => println!(
                "  vibration (no [rotor]): still searching at the end; estimates carry status bit 64"
            ),
        }
    } else {
        println!(
            "  vibration: notches [{notches}] Hz from the configuration; lines measured [{lines}] Hz"
        );
    }
    if let Some(s) = statuses
        .iter()
        .find(|s| s.flags & notch_status::MISMATCH != 0)
    {
        println!(
            "  WARNING cross-check: at {:.1} s a measured vibration line [{}] Hz lay far from every notch [{}] Hz; check the vehicle's [rotor]",
            s.t_ns.saturating_sub(first.t_ns) as f64 * 1e-9,
            hz(s.line_hz.get(..s.lines as usize).unwrap_or_default()),
            hz(&s.notch_hz)
        );
    }
}
