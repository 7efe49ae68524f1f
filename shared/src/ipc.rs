//! The only code in heliwind that calls iceoryx2 builders.
//!
//! A service opens a [`Context`] (one iceoryx2 node in the pipeline's namespace), then its ports
//! from the topic table ([`crate::topics`]): every process builds every service with the same
//! settings, because iceoryx2 stores the creator's settings for good and checks openers against
//! them. Each topic is a publish-subscribe service plus an event service of the same name; a
//! [`Publisher`] notifies after every send, and a [`Subscriber`] that asked for wake-ups owns a
//! listener that [`event_loop`] attaches to a WaitSet — no service polls or sleeps a fixed cycle to
//! find data.
//!
//! # Signals
//!
//! iceoryx2's own signal handling is switched off (`SignalHandlingMode::Disabled` on the node
//! and on every WaitSet) and [`signals::install`] installs a SIGTERM/SIGINT handler at start-up
//! that only sets a flag. Two reasons: iceoryx2 installs its handler lazily at the first wait, so
//! a SIGTERM during start-up would kill the process with 143 instead of a clean exit 0; and it
//! also captures SIGABRT, which would stop systemd's watchdog (`WatchdogSignal=SIGABRT`) from
//! killing a hung service. The handler is installed without `SA_RESTART`, so a blocked epoll wait
//! returns at once and the loop sees the flag: SIGTERM stops a service within milliseconds.
//! Until the service says it has started ([`signals::started`], when its loop begins) a signal
//! ends the process at once with status 0: nothing is published yet, and the start-up may be
//! blocked inside iceoryx2 where no flag is looked at.
//!
//! # Namespaces
//!
//! Every pipeline runs in a namespace (default `heliwind`): it becomes the iceoryx2 `global.prefix`
//! of every file and shared-memory segment, so tests and several pipelines on one machine never
//! see each other.
//!
//! # Crashes and restarts
//!
//! A process that died leaves its node, ports and shared memory behind. [`Context::new`] removes
//! the stale resources of every dead node of its namespace before it opens anything (iceoryx2 also
//! does this on node creation and service open), and a port creation that fails because a dead
//! port still holds its slot is retried once after an explicit cleanup. Subscribers need no
//! action: their connections are updated in `receive`, so a restarted publisher is picked up.

use core::cell::Cell;
use core::time::Duration;
use std::path::Path;

use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeBuilder, NodeState};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{
    CallbackProgression, FileName, FilePath, NodeName, PortFactory, SemanticString, ServiceName,
    SignalHandlingMode, WaitSetBuilder, ipc,
};

use crate::messages::{Health, Message};
use crate::topics::Topic;

type PubSubFactory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;
type EventFactory = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// The listener that wakes an [`event_loop`] for a topic.
pub type WakeListener = Listener<ipc::Service>;

/// The default namespace of a pipeline.
pub const DEFAULT_NAMESPACE: &str = "heliwind";

/// An IPC operation that failed.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// The namespace is not usable as a file-name prefix.
    #[error("namespace `{0}`: use 1–32 letters, digits, `-` or `_`")]
    BadNamespace(String),
    /// The iceoryx2 configuration file could not be used.
    #[error("iceoryx2 config `{file}`: {reason}")]
    Config {
        /// The file.
        file: String,
        /// Why.
        reason: String,
    },
    /// Creating the node, a service or a port failed.
    #[error("{what} `{name}`: {reason}")]
    Open {
        /// What was being opened (node, service, publisher, …).
        what: &'static str,
        /// Its name.
        name: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Sending or receiving failed.
    #[error("topic `{topic}`: {reason}")]
    Transfer {
        /// The topic.
        topic: &'static str,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The wait set failed.
    #[error("event loop: {0}")]
    Wait(String),
    /// The service's role in the namespace is held by another process, or cannot be held.
    #[error(transparent)]
    Hold(Box<crate::namespace::HoldError>),
}

impl IpcError {
    /// Whether this is the user's to fix (exit status 2): a bad namespace, or a role another
    /// process of the namespace already holds.
    pub fn is_usage(&self) -> bool {
        match self {
            IpcError::BadNamespace(_) => true,
            IpcError::Hold(h) => matches!(**h, crate::namespace::HoldError::Taken { .. }),
            _ => false,
        }
    }
}

fn open_err(what: &'static str, name: &str, e: impl core::fmt::Debug) -> IpcError {
    IpcError::Open {
        what,
        name: name.to_owned(),
        reason: format!("{e:?}"),
    }
}

/// Process-wide SIGTERM/SIGINT handling (see the module docs).
pub mod signals {
    use core::sync::atomic::{AtomicBool, Ordering};

    static STOP: AtomicBool = AtomicBool::new(false);
    static STARTED: AtomicBool = AtomicBool::new(false);

    extern "C" fn on_signal(_signal: libc::c_int) {
        // Only async-signal-safe work here: atomics, and _exit.
        if !STARTED.load(Ordering::SeqCst) {
            // Still starting: nothing published, nothing to finish, and the start-up may be
            // blocked where no flag is looked at (an iceoryx2 open that waits on a segment a
            // killed process left half-created). Stop now, cleanly.
            // SAFETY: _exit is async-signal-safe and takes no pointers.
            unsafe { libc::_exit(0) };
        }
        STOP.store(true, Ordering::SeqCst);
    }

    /// Installs the handler for SIGTERM and SIGINT. Call first thing in `main`. Until
    /// [`started`] is called a signal ends the process at once with status 0; after it, it
    /// sets the flag the event loop stops on.
    pub fn install() -> std::io::Result<()> {
        for signal in [libc::SIGTERM, libc::SIGINT] {
            // SAFETY: `sigaction` is called with a zeroed, then fully initialised struct whose
            // handler is an `extern "C"` function doing only async-signal-safe work (atomics,
            // _exit). No SA_RESTART, so blocking waits return with EINTR.
            let rc = unsafe {
                let mut action: libc::sigaction = core::mem::zeroed();
                action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
                action.sa_flags = 0;
                libc::sigemptyset(&mut action.sa_mask);
                libc::sigaction(signal, &action, core::ptr::null_mut())
            };
            if rc != 0 {
                return Err(std::io::Error::last_os_error());
            }
        }
        Ok(())
    }

    /// The service is up (its ports are open): from now on a signal asks the loop to stop, so
    /// that the service finishes what it holds (a log file, the last health sample).
    pub fn started() {
        STARTED.store(true, Ordering::SeqCst);
    }

    /// Whether SIGTERM or SIGINT has arrived (or [`request_stop`] was called).
    pub fn stop_requested() -> bool {
        STOP.load(Ordering::SeqCst)
    }

    /// Asks the event loop to stop, as a signal would.
    pub fn request_stop() {
        STOP.store(true, Ordering::SeqCst);
    }
}

/// The host's realtime clock (UTC), ns since the Unix epoch: for a log on the UTC axis and the
/// live view's `log_time`; 0 before 1970.
pub fn realtime_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Host `CLOCK_MONOTONIC` in nanoseconds: the clock of `ingest_ns`, shared by every process.
pub fn mono_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// Checks a namespace and turns it into the iceoryx2 prefix.
pub fn namespace_prefix(namespace: &str) -> Result<String, IpcError> {
    let ok = !namespace.is_empty()
        && namespace.len() <= 32
        && namespace
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if !ok {
        return Err(IpcError::BadNamespace(namespace.to_owned()));
    }
    Ok(format!("{namespace}_"))
}

/// The iceoryx2 configuration of a namespace: the file given (if any), or the defaults, with
/// the namespace as prefix.
pub fn namespace_config(namespace: &str, iox2_config: Option<&Path>) -> Result<Config, IpcError> {
    let mut config = match iox2_config {
        Some(path) => {
            let file = path.display().to_string();
            let fp = FilePath::new(file.as_bytes()).map_err(|e| IpcError::Config {
                file: file.clone(),
                reason: format!("{e:?}"),
            })?;
            Config::from_file(&fp).map_err(|e| IpcError::Config {
                file,
                reason: format!("{e:?}"),
            })?
        }
        None => Config::default(),
    };
    let prefix = namespace_prefix(namespace)?;
    config.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|_| IpcError::BadNamespace(namespace.to_owned()))?;
    Ok(config)
}

/// Removes the resources that dead processes left in the namespace of `config`; returns how
/// many dead nodes were cleaned.
pub fn remove_stale_resources(config: &Config) -> usize {
    let mut removed = 0;
    let _ = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            removed += 1;
        }
        CallbackProgression::Continue
    });
    removed
}

/// One process's membership of a pipeline: its iceoryx2 node.
pub struct Context {
    node: Node<ipc::Service>,
    service: String,
    _held: Option<crate::namespace::Held>,
}

impl core::fmt::Debug for Context {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Context")
            .field("service", &self.service)
            .finish()
    }
}

impl Context {
    /// Joins the pipeline of `namespace` as `service`, after removing what dead processes left.
    /// One of the five services holds its role in the namespace for the life of the context
    /// (a second one is refused: [`crate::namespace`]); the namespace's management segment is
    /// made owner-only.
    pub fn new(
        service: &str,
        namespace: &str,
        iox2_config: Option<&Path>,
    ) -> Result<Self, IpcError> {
        let config = namespace_config(namespace, iox2_config)?;
        let held = if crate::topics::SERVICES.contains(&service) {
            Some(
                crate::namespace::hold(namespace, service, iox2_config)
                    .map_err(|e| IpcError::Hold(Box::new(e)))?,
            )
        } else {
            None
        };
        crate::namespace::remove_orphaned_segments(namespace)?;
        let cleaned = remove_stale_resources(&config);
        if cleaned > 0 {
            tracing::info!(cleaned, "removed the resources of dead processes");
        }
        let node_name = NodeName::new(service).map_err(|e| open_err("node", service, e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| open_err("node", service, e))?;
        crate::namespace::restrict_management_segment(namespace, iox2_config)?;
        Ok(Context {
            node,
            service: service.to_owned(),
            _held: held,
        })
    }

    /// The service name this context was opened for.
    pub fn service(&self) -> &str {
        &self.service
    }

    fn services<T: Message>(
        &self,
        topic: Topic<T>,
    ) -> Result<(PubSubFactory<T>, EventFactory), IpcError> {
        let name = topic.name();
        let service_name: ServiceName =
            name.try_into().map_err(|e| open_err("service", name, e))?;
        let q = topic.spec.qos;
        let pubsub = self
            .node
            .service_builder(&service_name)
            .publish_subscribe::<T>()
            // Never block a publisher on a consumer that may have died (see topics.rs).
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(q.subscriber_buffer)
            .history_size(q.history)
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .open_or_create()
            .map_err(|e| open_err("service", name, e))?;
        let event = self
            .node
            .service_builder(&service_name)
            .event()
            .open_or_create()
            .map_err(|e| open_err("event service", name, e))?;
        Ok((pubsub, event))
    }

    /// Creates a port; if that fails, a dead process may still hold its slot: cleans up the dead
    /// nodes and tries once more.
    fn with_cleanup_retry<P, E: core::fmt::Debug>(
        &self,
        what: &'static str,
        name: &str,
        create: impl Fn() -> Result<P, E>,
    ) -> Result<P, IpcError> {
        create().or_else(|_| {
            let _ = self
                .node
                .blocking_cleanup_dead_nodes(Duration::from_millis(50));
            create().map_err(|e| open_err(what, name, e))
        })
    }

    /// Opens a publisher (and its notifier) on `topic`.
    pub fn publisher<T: Message>(&self, topic: Topic<T>) -> Result<Publisher<T>, IpcError> {
        let (pubsub, event) = self.services(topic)?;
        let port = self.with_cleanup_retry("publisher", topic.name(), || {
            pubsub.publisher_builder().create()
        })?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| open_err("notifier", topic.name(), e))?;
        Ok(Publisher {
            port,
            factory: pubsub,
            notifier,
            topic,
            seq: Cell::new(0),
        })
    }

    /// Opens a subscriber on `topic`; with `wake`, also a listener so that the event loop wakes
    /// on every sample.
    pub fn subscriber<T: Message>(
        &self,
        topic: Topic<T>,
        wake: bool,
    ) -> Result<Subscriber<T>, IpcError> {
        let (pubsub, event) = self.services(topic)?;
        let port = self.with_cleanup_retry("subscriber", topic.name(), || {
            pubsub.subscriber_builder().create()
        })?;
        let listener = if wake {
            Some(
                event
                    .listener_builder()
                    .create()
                    .map_err(|e| open_err("listener", topic.name(), e))?,
            )
        } else {
            None
        };
        Ok(Subscriber {
            port,
            factory: pubsub,
            listener,
            topic,
            last_seq: Cell::new(None),
            received: Cell::new(0),
            dropped: Cell::new(0),
            restarts: Cell::new(0),
        })
    }
}

/// A publisher on one topic: numbers every sample (`seq`), sends it, then notifies.
pub struct Publisher<T: Message> {
    port: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    factory: PubSubFactory<T>,
    notifier: Notifier<ipc::Service>,
    topic: Topic<T>,
    seq: Cell<u64>,
}

impl<T: Message> core::fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Publisher")
            .field("topic", &self.topic.name())
            .field("seq", &self.seq.get())
            .finish()
    }
}

impl<T: Message> Publisher<T> {
    /// Publishes `msg` with the next `seq` of this publisher; returns that `seq`.
    pub fn publish(&self, mut msg: T) -> Result<u64, IpcError> {
        let seq = self.seq.get();
        msg.set_seq(seq);
        let transfer = |e: &dyn core::fmt::Debug| IpcError::Transfer {
            topic: self.topic.name(),
            reason: format!("{e:?}"),
        };
        let sample = self.port.loan_uninit().map_err(|e| transfer(&e))?;
        sample.write_payload(msg).send().map_err(|e| transfer(&e))?;
        self.seq.set(seq.wrapping_add(1));
        self.notifier.notify().map_err(|e| transfer(&e))?;
        Ok(seq)
    }

    /// Delivers pending connection changes (e.g. to a just-started subscriber).
    pub fn update_connections(&self) -> Result<(), IpcError> {
        self.port
            .update_connections()
            .map_err(|e| IpcError::Transfer {
                topic: self.topic.name(),
                reason: format!("{e:?}"),
            })
    }

    /// Number of subscribers of the topic (alive, or dead and not yet cleaned up).
    pub fn subscribers(&self) -> usize {
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// Samples published so far.
    pub fn published(&self) -> u64 {
        self.seq.get()
    }

    /// The topic.
    pub fn topic(&self) -> Topic<T> {
        self.topic
    }
}

/// A subscriber on one topic: copies samples out and counts gaps in `seq`.
pub struct Subscriber<T: Message> {
    port: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    factory: PubSubFactory<T>,
    listener: Option<Listener<ipc::Service>>,
    topic: Topic<T>,
    last_seq: Cell<Option<u64>>,
    received: Cell<u64>,
    dropped: Cell<u64>,
    restarts: Cell<u64>,
}

impl<T: Message> core::fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Subscriber")
            .field("topic", &self.topic.name())
            .field("received", &self.received.get())
            .field("dropped", &self.dropped.get())
            .finish()
    }
}

impl<T: Message> Subscriber<T> {
    /// The next sample, if any.
    pub fn receive(&self) -> Result<Option<T>, IpcError> {
        let sample = self.port.receive().map_err(|e| IpcError::Transfer {
            topic: self.topic.name(),
            reason: format!("{e:?}"),
        })?;
        let Some(sample) = sample else {
            return Ok(None);
        };
        let msg = *sample.payload();
        drop(sample);
        self.received.set(self.received.get() + 1);
        let seq = msg.seq();
        match self.last_seq.get() {
            Some(last) if seq > last.wrapping_add(1) => {
                self.dropped.set(self.dropped.get() + (seq - last - 1));
            }
            // A publisher that restarted counts from 0 again: a restart, not a loss.
            Some(last) if seq <= last => self.restarts.set(self.restarts.get() + 1),
            _ => {}
        }
        self.last_seq.set(Some(seq));
        Ok(Some(msg))
    }

    /// The listener that wakes the event loop for this topic, if one was asked for.
    pub fn listener(&self) -> Option<&Listener<ipc::Service>> {
        self.listener.as_ref()
    }

    /// Samples received so far.
    pub fn received(&self) -> u64 {
        self.received.get()
    }

    /// Samples lost before they were received (gaps in `seq`).
    pub fn dropped(&self) -> u64 {
        self.dropped.get()
    }

    /// Times the publisher was seen to restart (its `seq` went back).
    pub fn publisher_restarts(&self) -> u64 {
        self.restarts.get()
    }

    /// Number of publishers of the topic (alive, or dead and not yet cleaned up).
    pub fn publishers(&self) -> usize {
        let _ = self.port.update_connections();
        self.factory.dynamic_config().number_of_publishers()
    }

    /// The topic.
    pub fn topic(&self) -> Topic<T> {
        self.topic
    }
}

/// Why the event loop called back.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// Data may have arrived on a subscriber: drain them all.
    Data,
    /// The periodic tick (health, watchdog, polling of subscribers without listeners).
    Tick,
}

/// Whether the event loop should go on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep going.
    Continue,
    /// Return from [`event_loop`].
    Stop,
}

/// Runs until SIGTERM/SIGINT (or `on_wake` says [`Flow::Stop`]): waits on the listeners and a
/// periodic tick, drains the listeners, then calls `on_wake` once for data and once per tick.
pub fn event_loop<E>(
    listeners: &[&Listener<ipc::Service>],
    tick: Duration,
    mut on_wake: impl FnMut(Wake) -> Result<Flow, E>,
) -> Result<(), E>
where
    E: From<IpcError>,
{
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| IpcError::Wait(format!("{e:?}")))?;
    let mut guards = Vec::with_capacity(listeners.len());
    for listener in listeners {
        guards.push(
            waitset
                .attach_notification(*listener)
                .map_err(|e| IpcError::Wait(format!("{e:?}")))?,
        );
    }
    let tick_guard = waitset
        .attach_interval(tick)
        .map_err(|e| IpcError::Wait(format!("{e:?}")))?;
    // Which listeners woke the loop: only theirs are consumed (a syscall each), not every one.
    let mut fired = vec![false; listeners.len()];
    while !signals::stop_requested() {
        let mut data = false;
        let mut ticked = false;
        let result = waitset.wait_and_process_once(|id| {
            if id.has_event_from(&tick_guard) {
                ticked = true;
            } else {
                data = true;
                for (f, guard) in fired.iter_mut().zip(&guards) {
                    *f |= id.has_event_from(guard);
                }
            }
            CallbackProgression::Continue
        });
        if let Err(e) = result {
            return Err(IpcError::Wait(format!("{e:?}")).into());
        }
        // Consume the notifications, or the WaitSet would report them again at once. One that
        // arrives after the wait stays pending and wakes the next wait, which is what it is for.
        for (f, listener) in fired.iter_mut().zip(listeners) {
            if std::mem::take(f) {
                let _ = listener.try_wait(|_| {});
            }
        }
        if data && on_wake(Wake::Data)? == Flow::Stop {
            break;
        }
        if ticked && on_wake(Wake::Tick)? == Flow::Stop {
            break;
        }
    }
    Ok(())
}

/// Counters of one service, published on `/health/<service>` (the contract's `heliwind.Health`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct HealthCounters {
    /// Vehicle time of the latest processed input, ns.
    pub t_ns: u64,
    /// Samples received.
    pub received: u64,
    /// Samples published (outputs, not health).
    pub published: u64,
    /// Input samples lost before they arrived.
    pub dropped: u64,
    /// Input samples rejected as bad.
    pub rejected: u64,
    /// Latency of the latest sample, ns.
    pub last_latency_ns: u64,
    /// Largest latency, ns.
    pub max_latency_ns: u64,
    /// Condition bits ([`crate::messages::health_status`]).
    pub status: u32,
}

impl HealthCounters {
    /// Records the latency of a sample that was ingested at `ingest_ns`.
    pub fn latency_from(&mut self, ingest_ns: u64) {
        if ingest_ns == 0 {
            return;
        }
        let latency = mono_ns().saturating_sub(ingest_ns);
        self.last_latency_ns = latency;
        self.max_latency_ns = self.max_latency_ns.max(latency);
    }
}

/// Publishes `/health/<service>` at 1 Hz and pings the systemd watchdog.
#[derive(Debug)]
pub struct HealthReporter {
    publisher: Publisher<Health>,
    restarts: u64,
    last_publish_ns: u64,
    watchdog: bool,
}

/// The environment variable a supervisor sets to tell a service how often it was restarted.
pub const RESTARTS_ENV: &str = "HELIWIND_RESTARTS";

impl HealthReporter {
    /// Opens the health topic of the context's service and tells systemd the service is ready.
    pub fn new(ctx: &Context) -> Result<Self, IpcError> {
        let topic = crate::topics::health_topic(ctx.service()).ok_or_else(|| IpcError::Open {
            what: "health topic",
            name: ctx.service().to_owned(),
            reason: "not a heliwind service".into(),
        })?;
        let publisher = ctx.publisher(topic)?;
        let restarts = std::env::var(RESTARTS_ENV)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0);
        let mut usec = 0;
        let watchdog = sd_notify::watchdog_enabled(false, &mut usec);
        let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Ready]);
        Ok(HealthReporter {
            publisher,
            restarts,
            last_publish_ns: 0,
            watchdog,
        })
    }

    /// The tick period a service loop should use so that health stays at 1 Hz and the systemd
    /// watchdog (if any) is pinged at least twice per `WatchdogSec`.
    pub fn tick_period() -> Duration {
        let mut usec = 0;
        let second = Duration::from_millis(250);
        if sd_notify::watchdog_enabled(false, &mut usec) && usec > 0 {
            second.min(Duration::from_micros(usec / 2))
        } else {
            second
        }
    }

    /// Called on every tick of a loop that made progress: pings the watchdog, and publishes
    /// health when a second has passed.
    pub fn tick(&mut self, counters: &HealthCounters) -> Result<(), IpcError> {
        if self.watchdog {
            let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Watchdog]);
        }
        let now = mono_ns();
        if now.saturating_sub(self.last_publish_ns) < 1_000_000_000 {
            return Ok(());
        }
        self.last_publish_ns = now;
        self.publish(counters, now)
    }

    /// Publishes health now (e.g. once more before a clean exit).
    pub fn publish(&self, counters: &HealthCounters, now_ns: u64) -> Result<(), IpcError> {
        self.publisher.publish(Health {
            seq: 0,
            t_ns: counters.t_ns,
            ingest_ns: now_ns,
            received: counters.received,
            published: counters.published,
            dropped: counters.dropped,
            rejected: counters.rejected,
            restarts: self.restarts,
            last_latency_ns: counters.last_latency_ns,
            max_latency_ns: counters.max_latency_ns,
            status: counters.status,
        })?;
        Ok(())
    }

    /// Tells systemd the service is stopping.
    pub fn stopping(&self) {
        let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Stopping]);
    }
}
