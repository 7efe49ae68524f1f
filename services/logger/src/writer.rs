//! The log files: what goes into them, when chunks are closed, when a new file is started and
//! what happens when the disk is full.
//!
//! **Crash safety.** The MCAP writer keeps the open chunk in memory; [`LogWriter::maybe_flush`]
//! closes it every `flush_interval` (default 0.5 s) of host time, and the chunk size is bounded
//! too, so a crash or power loss loses at most the last flush interval. A file cut off that way
//! has no summary; [`crate::recover`] rewrites it complete (`heliwind-logger --recover`).
//! `flush` does not `fsync`: the data is in the page cache, which survives a process crash but
//! not a power cut of the host. `fsync_on_flush` trades I/O for that.
//!
//! **Rotation.** With `rotate_bytes` or `rotate_s` set, the log continues in
//! `<stem>-0001.mcap`, `<stem>-0002.mcap`, … next to the first file; each file is a complete
//! capture with its own schemas and channels.
//!
//! **Full disk.** A write error (ENOSPC or any other) finishes nothing and retries nothing: the
//! writer logs one clear error naming the file, stops writing, and counts every later message as
//! dropped. The rest of the pipeline never notices: the logger keeps draining its subscribers.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use heliwind_shared::capture::{AnyMessage, CaptureError, CaptureWriter, MetadataRecord};
use heliwind_shared::cli::BadInput;

/// When to close chunks and start new files.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogPolicy {
    /// Close the open chunk at least this often, host time, ns.
    pub flush_interval_ns: u64,
    /// Start a new file after this many bytes of messages (0: never).
    pub rotate_bytes: u64,
    /// Start a new file after this much host time, ns (0: never).
    pub rotate_ns: u64,
    /// `fsync` the file after every flush.
    pub fsync_on_flush: bool,
    /// What `log_time` is.
    pub log_time: LogTime,
}

/// What a log's MCAP `log_time` is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum LogTime {
    /// The vehicle clock, `t_ns` (the contract's; a log is then a valid capture).
    #[default]
    Vehicle,
    /// UTC: `t_ns` plus the realtime clock's lead over the vehicle clock at the first message
    /// of each file, which its `heliwind.time` record gives (`origin_ns`). Viewers then show
    /// the flight's date and real duration; `t_ns` in each message stays the vehicle clock.
    Utc,
}

/// The metadata record of a log on the UTC axis.
pub const TIME_RECORD: &str = "heliwind.time";

/// The policy's options on the logger's command line, in its units (s, MiB, min).
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct LogOptions {
    /// Close the open chunk at least this often, s (bounds what a crash loses).
    #[arg(long, default_value_t = 0.5)]
    pub flush_interval_s: f64,
    /// Start a new file after this many MiB (0: never).
    #[arg(long, default_value_t = 0)]
    pub rotate_mib: u64,
    /// Start a new file after this many minutes (0: never).
    #[arg(long, default_value_t = 0.0)]
    pub rotate_min: f64,
    /// fsync after every flush (survives a power cut of the host, costs I/O).
    #[arg(long)]
    pub fsync: bool,
    /// MCAP `log_time`: `vehicle` (= `t_ns`, the contract's) or `utc` (the realtime clock,
    /// for viewers that show dates; each file's `heliwind.time` record gives the offset).
    #[arg(long, value_enum, default_value_t = LogTime::Vehicle)]
    pub log_time: LogTime,
}

impl LogOptions {
    /// The policy: a flush interval must be positive and finite, a rotation time finite and
    /// not negative (0: never).
    pub fn policy(&self) -> Result<LogPolicy, BadInput> {
        let LogOptions {
            flush_interval_s,
            rotate_mib,
            rotate_min,
            fsync,
            log_time,
        } = *self;
        if !(flush_interval_s.is_finite() && flush_interval_s > 0.0) {
            return Err(BadInput(format!(
                "--flush-interval-s must be a positive number of seconds, got {flush_interval_s}"
            )));
        }
        if !(rotate_min.is_finite() && rotate_min >= 0.0) {
            return Err(BadInput(format!(
                "--rotate-min must be 0 (never) or a positive number of minutes, got {rotate_min}"
            )));
        }
        Ok(LogPolicy {
            flush_interval_ns: (flush_interval_s * 1e9) as u64,
            rotate_bytes: rotate_mib.saturating_mul(1024 * 1024),
            rotate_ns: (rotate_min * 60e9) as u64,
            fsync_on_flush: fsync,
            log_time,
        })
    }
}

/// `--metadata FILE`: a JSON object of records, each an object of string entries
/// (`{"heliwind.version": {"version": "\"0.1.0\""}}`).
pub fn read_metadata(path: &Path) -> Result<Vec<MetadataRecord>, BadInput> {
    let file = path.display();
    let text =
        std::fs::read_to_string(path).map_err(|e| BadInput(format!("--metadata {file}: {e}")))?;
    let records: BTreeMap<String, BTreeMap<String, String>> =
        serde_json::from_str(&text).map_err(|e| {
            BadInput(format!(
                "--metadata {file}: {e} (a JSON object of records, each an object of strings)"
            ))
        })?;
    Ok(records.into_iter().collect())
}

impl Default for LogPolicy {
    fn default() -> Self {
        LogPolicy {
            flush_interval_ns: 500_000_000,
            rotate_bytes: 0,
            rotate_ns: 0,
            fsync_on_flush: false,
            log_time: LogTime::Vehicle,
        }
    }
}

/// Counters of the log.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LogCounters {
    /// Messages written.
    pub written: u64,
    /// Messages not written because logging had stopped on an error.
    pub dropped: u64,
    /// Files started.
    pub files: u64,
}

/// The log: one file at a time, rotated by policy.
pub struct LogWriter {
    base: PathBuf,
    policy: LogPolicy,
    current: Option<CaptureWriter<BufWriter<File>>>,
    current_path: PathBuf,
    opened_ns: u64,
    last_flush_ns: u64,
    bytes: u64,
    stopped: Option<String>,
    counters: LogCounters,
    /// Metadata records every file of the log starts with.
    metadata: Vec<MetadataRecord>,
    /// `--log-time utc`: the realtime clock minus `t_ns`, fixed at the current file's first
    /// message.
    utc_offset_ns: Option<u64>,
}

impl core::fmt::Debug for LogWriter {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LogWriter")
            .field("current", &self.current_path)
            .field("counters", &self.counters)
            .field("stopped", &self.stopped)
            .finish()
    }
}

impl LogWriter {
    /// [`LogWriter::create`] with `overwrite`, else [`LogWriter::create_new`].
    pub fn open(
        base: &Path,
        overwrite: bool,
        policy: LogPolicy,
        now_ns: u64,
    ) -> Result<Self, CaptureError> {
        match overwrite {
            true => Self::create(base, policy, now_ns),
            false => Self::create_new(base, policy, now_ns),
        }
    }

    /// Creates the first file at `base`; `now_ns` is host time.
    pub fn create(base: &Path, policy: LogPolicy, now_ns: u64) -> Result<Self, CaptureError> {
        let current = CaptureWriter::create(base)?;
        Ok(LogWriter {
            base: base.to_path_buf(),
            policy,
            current: Some(current),
            current_path: base.to_path_buf(),
            opened_ns: now_ns,
            last_flush_ns: now_ns,
            bytes: 0,
            stopped: None,
            counters: LogCounters {
                files: 1,
                ..LogCounters::default()
            },
            metadata: Vec::new(),
            utc_offset_ns: None,
        })
    }

    /// Writes metadata records (name, entries) into the current file, and into every file a
    /// rotation starts.
    pub fn with_metadata(mut self, metadata: Vec<MetadataRecord>) -> Result<Self, CaptureError> {
        if let Some(writer) = self.current.as_mut() {
            for (name, entries) in &metadata {
                writer.metadata(name, entries.clone())?;
            }
        }
        self.metadata = metadata;
        Ok(self)
    }

    /// Like [`LogWriter::create`], but never overwrites: when `base` exists (a logger that was
    /// restarted), the log continues in the first free numbered file next to it.
    pub fn create_new(base: &Path, policy: LogPolicy, now_ns: u64) -> Result<Self, CaptureError> {
        let mut index = 0;
        let mut path = base.to_path_buf();
        while path.exists() {
            index += 1;
            path = rotated_path(base, index);
        }
        let mut w = LogWriter::create(&path, policy, now_ns)?;
        w.base = base.to_path_buf();
        w.counters.files = index + 1;
        Ok(w)
    }

    /// Writes one message received at host time `now_ns`.
    pub fn log(&mut self, topic: &str, message: &AnyMessage, now_ns: u64) {
        if self.stopped.is_some() {
            self.counters.dropped += 1;
            return;
        }
        if self.rotation_due(now_ns) {
            self.rotate(now_ns);
        }
        if self.policy.log_time == LogTime::Utc && self.utc_offset_ns.is_none() {
            self.start_utc_axis(message.t_ns());
        }
        let Some(writer) = self.current.as_mut() else {
            self.counters.dropped += 1;
            return;
        };
        match message.write_to(writer, topic, now_ns) {
            Ok(()) => {
                self.counters.written += 1;
                // A message costs about its JSON size; close enough for rotation.
                self.bytes += 256;
            }
            Err(e) => self.stop(e),
        }
    }

    /// Closes the open chunk if the flush interval has passed.
    pub fn maybe_flush(&mut self, now_ns: u64) {
        if now_ns.saturating_sub(self.last_flush_ns) >= self.policy.flush_interval_ns {
            self.flush(now_ns);
        }
    }

    /// Closes the open chunk now.
    pub fn flush(&mut self, now_ns: u64) {
        self.last_flush_ns = now_ns;
        if self.stopped.is_some() {
            return;
        }
        if let Some(writer) = self.current.as_mut() {
            if let Err(e) = writer.flush() {
                self.stop(e);
                return;
            }
            if self.policy.fsync_on_flush
                && let Ok(file) = File::options().append(true).open(&self.current_path)
            {
                let _ = file.sync_data();
            }
        }
    }

    /// Writes summary and footer of the current file.
    pub fn finish(mut self) -> Result<LogCounters, CaptureError> {
        if let Some(writer) = self.current.take()
            && self.stopped.is_none()
        {
            writer.finish()?;
        }
        let c = self.counters;
        tracing::info!(
            written = c.written,
            dropped = c.dropped,
            files = c.files,
            "log closed"
        );
        Ok(c)
    }

    /// Counters so far.
    pub fn counters(&self) -> LogCounters {
        self.counters
    }

    /// Why logging stopped, if it did.
    pub fn stopped(&self) -> Option<&str> {
        self.stopped.as_deref()
    }

    /// The file being written.
    pub fn current_path(&self) -> &Path {
        &self.current_path
    }

    /// Fixes the current file's UTC offset at its first message (vehicle time `t_ns`) and
    /// records it.
    fn start_utc_axis(&mut self, t_ns: u64) {
        let offset = heliwind_shared::ipc::realtime_ns().saturating_sub(t_ns);
        self.utc_offset_ns = Some(offset);
        let Some(writer) = self.current.as_mut() else {
            return;
        };
        writer.set_log_time_offset(offset);
        let entries = [
            ("log_time".to_owned(), "\"utc\"".to_owned()),
            ("origin_ns".to_owned(), offset.to_string()),
        ];
        if let Err(e) = writer.metadata(TIME_RECORD, entries.into_iter().collect()) {
            self.stop(e);
        }
    }

    fn rotation_due(&self, now_ns: u64) -> bool {
        (self.policy.rotate_bytes > 0 && self.bytes >= self.policy.rotate_bytes)
            || (self.policy.rotate_ns > 0
                && now_ns.saturating_sub(self.opened_ns) >= self.policy.rotate_ns)
    }

    fn rotate(&mut self, now_ns: u64) {
        if let Some(old) = self.current.take()
            && let Err(e) = old.finish()
        {
            self.stop(e);
            return;
        }
        let next = rotated_path(&self.base, self.counters.files);
        let opened = CaptureWriter::create(&next).and_then(|mut w| {
            for (name, entries) in &self.metadata {
                w.metadata(name, entries.clone())?;
            }
            Ok(w)
        });
        match opened {
            Ok(w) => {
                tracing::info!(file = %next.display(), "log rotated");
                self.current = Some(w);
                self.current_path = next;
                self.opened_ns = now_ns;
                self.bytes = 0;
                self.counters.files += 1;
                // The new file gets its own offset and record, at its first message.
                self.utc_offset_ns = None;
            }
            Err(e) => self.stop(e),
        }
    }

    fn stop(&mut self, e: CaptureError) {
        let reason = e.to_string();
        tracing::error!(
            file = %self.current_path.display(),
            "logging stopped: {reason} (the pipeline keeps running; later messages are dropped)"
        );
        // Do not try to finish a file we cannot write: leave it to recovery.
        if let Some(writer) = self.current.take() {
            std::mem::forget(writer);
        }
        self.stopped = Some(reason);
    }
}

/// The name of the `index`-th rotated file after `base` (`log.mcap` → `log-0001.mcap`).
pub fn rotated_path(base: &Path, index: u64) -> PathBuf {
    let stem = base.file_stem().and_then(|s| s.to_str()).unwrap_or("log");
    let ext = base.extension().and_then(|s| s.to_str()).unwrap_or("mcap");
    base.with_file_name(format!("{stem}-{index:04}.{ext}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use heliwind_shared::capture::read_capture;
    use heliwind_shared::messages::Imu;

    fn imu(t: u64) -> AnyMessage {
        AnyMessage::Imu(Imu {
            t_ns: t,
            ..Default::default()
        })
    }

    #[test]
    fn a_log_holds_every_message_with_publish_time_when_received() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.mcap");
        let mut w = LogWriter::create(&path, LogPolicy::default(), 0).unwrap();
        for i in 0..50 {
            w.log("/sensors/imu", &imu(i * 10), 1_000 + i);
        }
        let counters = w.finish().unwrap();
        assert_eq!(counters.written, 50);
        let cap = read_capture(&path).unwrap();
        assert_eq!(cap.records.len(), 50);
        assert_eq!(cap.records[7].log_time, 70);
        assert_eq!(cap.records[7].publish_time, 1_007);
    }

    #[test]
    fn a_utc_log_puts_log_time_on_the_realtime_clock_and_records_the_offset_in_every_file() {
        let realtime = || {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.mcap");
        let policy = LogPolicy {
            rotate_ns: 1_000,
            log_time: LogTime::Utc,
            ..LogPolicy::default()
        };
        let before = realtime();
        let mut w = LogWriter::create(&path, policy, 0).unwrap();
        for i in 0..20 {
            w.log("/sensors/imu", &imu(i + 5_000), i * 100);
        }
        w.finish().unwrap();
        let after = realtime();
        for file in [path.clone(), rotated_path(&path, 1)] {
            let cap = read_capture(&file).unwrap();
            let (_, time) = cap.metadata.iter().find(|(n, _)| n == TIME_RECORD).unwrap();
            assert_eq!(time["log_time"], "\"utc\"");
            let origin: u64 = time["origin_ns"].parse().unwrap();
            let first_t = cap.records[0].message.t_ns();
            assert!((before..=after).contains(&(origin + first_t)), "{file:?}");
            assert!(!cap.records.is_empty());
            for r in &cap.records {
                assert_eq!(r.log_time, r.message.t_ns() + origin);
            }
        }
    }

    #[test]
    fn rotation_by_time_starts_numbered_files_that_are_complete() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.mcap");
        let policy = LogPolicy {
            rotate_ns: 1_000,
            ..LogPolicy::default()
        };
        let mut w = LogWriter::create(&path, policy, 0).unwrap();
        for i in 0..30 {
            w.log("/sensors/imu", &imu(i), i * 100);
        }
        let counters = w.finish().unwrap();
        assert_eq!(counters.files, 3);
        let total: usize = [path.clone(), rotated_path(&path, 1), rotated_path(&path, 2)]
            .iter()
            .map(|p| read_capture(p).unwrap().records.len())
            .sum();
        assert_eq!(total, 30);
    }

    #[test]
    fn a_restarted_logger_never_overwrites_the_previous_log() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("log.mcap");
        let mut first = LogWriter::create_new(&path, LogPolicy::default(), 0).unwrap();
        first.log("/sensors/imu", &imu(1), 1);
        first.finish().unwrap();
        let second = LogWriter::create_new(&path, LogPolicy::default(), 0).unwrap();
        assert_eq!(second.current_path(), rotated_path(&path, 1));
        second.finish().unwrap();
        assert_eq!(read_capture(&path).unwrap().records.len(), 1);
    }

    #[test]
    fn a_full_disk_stops_logging_saying_no_space_left_with_the_path() {
        // /dev/full accepts the open and fails every write with ENOSPC: a full disk.
        let full = Path::new("/dev/full");
        assert!(full.exists(), "the test needs /dev/full (Linux)");
        let mut w = LogWriter::create(full, LogPolicy::default(), 0).unwrap();
        for i in 0..20_000 {
            w.log("/sensors/imu", &imu(i), i);
            w.maybe_flush(i * 1_000_000);
        }
        let reason = w.stopped().expect("a full disk must stop logging");
        assert!(
            reason.starts_with("/dev/full: cannot write: No space left on device"),
            "{reason}"
        );
        assert!(w.counters().dropped > 0);
    }
}
