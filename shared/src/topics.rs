//! The topic table: every topic of the contract (and heliwind's extensions) in one place, with
//! its payload type, nominal rate, publisher, subscribers and the iceoryx2 settings it uses.
//!
//! iceoryx2 fixes a service's settings when the first process creates it, and an opener only
//! states minimum requirements (some, like safe overflow, must match exactly). So every process
//! opens every topic through [`crate::ipc`] with the settings of this table, never its own.
//!
//! # Quality of service
//!
//! - **Safe overflow is on for every topic** (a full subscriber queue drops its *oldest* sample).
//!   A lossless service would block the publisher behind a subscriber that died with a full
//!   queue (iceoryx2 #314): sensor-bridge must never stall because the logger was SIGKILLed.
//! - **Nothing is lost silently.** Every payload carries `seq`; [`crate::ipc::Subscriber`]
//!   counts gaps and reports them in `/health/<service>` (`dropped`), and the estimator flags a
//!   step whose inputs had a gap (status bit 8).
//! - **Buffers are sized so that it does not happen**: each subscriber queue holds at least
//!   five seconds of its topic at the nominal rate, far beyond the event wake-up latency
//!   (tens of µs); in `--max` replays sensor-bridge paces itself by acknowledgement
//!   (`/pipeline/progress/*`) and never lets any consumer fall more than a bounded window of
//!   vehicle time behind, well inside these queues.
//! - **History 0**: a late subscriber starts with the next sample; a restarted estimator
//!   re-initialises from live data rather than from a stale backlog.
//! - **Two publishers per topic** are allowed, so that a restarted service can open its port
//!   while the dead one's port is still being cleaned up.
//! - **Wake-up**: every topic has an event service of the same name; the publisher notifies
//!   after each send, and consumers that need per-sample wake-up wait on it in a WaitSet.

use core::marker::PhantomData;

use crate::messages::{
    Air, Anemometer, Controls, EstimatorState, Health, Imu, Ins, Message, NotchStatus, Progress,
    RotorSpeed, TruthState, TruthWind, WindEstimate, WindReport,
};

/// The services of the pipeline, by their short name (`heliwind-<name>` is the binary); the
/// last two run only when asked: `downlink` when the wind goes out to a ground station
/// (`run --downlink`), `foxglove` for the live view (`run --live`).
pub const SERVICES: [&str; 7] = [
    "sensor-bridge",
    "notch-filter",
    "estimator",
    "wind-stats",
    "logger",
    "downlink",
    "foxglove",
];

/// The order a pipeline starts its services in: every consumer before what it consumes from
/// (so that no first sample finds it missing), the logger first, the source after the
/// consumers, the downlink and the live view last. They stop in the reverse order of the
/// consumers, the logger last, so that every last health sample is logged.
pub const START_ORDER: [&str; 7] = [
    "logger",
    "wind-stats",
    "estimator",
    "notch-filter",
    "sensor-bridge",
    "downlink",
    "foxglove",
];

/// The services that acknowledge what they processed (a replay paces on them), in start order.
pub const CONSUMERS: [&str; 4] = ["logger", "wind-stats", "estimator", "notch-filter"];

/// iceoryx2 settings of a topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Queue length of each subscriber (and the service maximum), samples.
    pub subscriber_buffer: usize,
    /// Samples kept for late subscribers.
    pub history: usize,
    /// Publishers allowed at once.
    pub max_publishers: usize,
    /// Subscribers allowed at once.
    pub max_subscribers: usize,
}

const fn qos(subscriber_buffer: usize) -> Qos {
    Qos {
        subscriber_buffer,
        history: 0,
        max_publishers: 2,
        max_subscribers: 8,
    }
}

/// One row of the topic table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TopicSpec {
    /// Topic name: the iceoryx2 service name (inside the namespace) and the MCAP channel topic.
    pub name: &'static str,
    /// Schema name of the payload (`heliwind.Imu`, …).
    pub schema: &'static str,
    /// Nominal (typical) rate, Hz.
    pub rate_hz: f64,
    /// The service that publishes it.
    pub publisher: &'static str,
    /// The services that subscribe to it.
    pub subscribers: &'static [&'static str],
    /// iceoryx2 settings.
    pub qos: Qos,
}

/// A topic with its payload type: what [`crate::ipc`] opens.
#[derive(Debug)]
pub struct Topic<T> {
    /// The table row.
    pub spec: &'static TopicSpec,
    _payload: PhantomData<fn() -> T>,
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Topic<T> {}

impl<T: Message> Topic<T> {
    const fn new(spec: &'static TopicSpec) -> Self {
        Topic {
            spec,
            _payload: PhantomData,
        }
    }

    /// The topic name.
    pub const fn name(&self) -> &'static str {
        self.spec.name
    }
}

macro_rules! topics {
    ($( $(#[$doc:meta])* $konst:ident : $ty:ty = $name:literal, $rate:literal Hz, $publisher:literal -> [$($sub:literal),*], buffer $buf:literal; )*) => {
        mod specs {
            use super::*;
            $( pub(super) static $konst: TopicSpec = TopicSpec {
                name: $name,
                schema: <$ty as Message>::SCHEMA_NAME,
                rate_hz: $rate,
                publisher: $publisher,
                subscribers: &[$($sub),*],
                qos: qos($buf),
            }; )*
        }
        $( $(#[$doc])* pub const $konst: Topic<$ty> = Topic::new(&specs::$konst); )*
        /// Every topic of the table, in contract order.
        pub static ALL: &[&TopicSpec] = &[$(&specs::$konst),*];
    };
}

topics! {
    /// Raw IMU samples.
    SENSORS_IMU: Imu = "/sensors/imu", 200.0 Hz, "sensor-bridge" -> ["notch-filter", "logger", "foxglove"], buffer 2048;
    /// Raw INS/GPS solutions.
    SENSORS_INS: Ins = "/sensors/ins", 50.0 Hz, "sensor-bridge" -> ["estimator", "logger", "foxglove"], buffer 512;
    /// Raw Pitot air data.
    SENSORS_AIR: Air = "/sensors/air", 50.0 Hz, "sensor-bridge" -> ["estimator", "logger", "foxglove"], buffer 512;
    /// Control signals of the flight control system.
    FCS_CONTROLS: Controls = "/fcs/controls", 100.0 Hz, "sensor-bridge" -> ["estimator", "logger", "foxglove"], buffer 1024;
    /// Measured main-rotor speed (extension).
    SENSORS_ROTOR: RotorSpeed = "/sensors/rotor", 10.0 Hz, "sensor-bridge" -> ["notch-filter", "logger", "foxglove"], buffer 128;
    /// Ground anemometer reference.
    REFERENCE_ANEMOMETER: Anemometer = "/reference/anemometer", 32.0 Hz, "sensor-bridge" -> ["logger", "foxglove"], buffer 512;
    /// Simulator truth wind.
    TRUTH_WIND: TruthWind = "/truth/wind", 50.0 Hz, "sensor-bridge" -> ["logger", "foxglove"], buffer 512;
    /// Simulator truth state.
    TRUTH_STATE: TruthState = "/truth/state", 50.0 Hz, "sensor-bridge" -> ["logger", "foxglove"], buffer 512;
    /// IMU samples with the rotor vibration removed.
    FILTERED_IMU: Imu = "/filtered/imu", 200.0 Hz, "notch-filter" -> ["estimator", "logger", "foxglove"], buffer 2048;
    /// What the notch filter knows of the vibration lines: searching or located (extension).
    FILTERED_IMU_STATUS: NotchStatus = "/filtered/imu/status", 1.0 Hz, "notch-filter" -> ["estimator", "logger", "foxglove"], buffer 64;
    /// The wind estimate, once per filter step.
    ESTIMATE_WIND: WindEstimate = "/estimate/wind", 200.0 Hz, "estimator" -> ["wind-stats", "logger", "downlink", "foxglove"], buffer 2048;
    /// The estimator's full state.
    ESTIMATE_STATE: EstimatorState = "/estimate/state", 200.0 Hz, "estimator" -> ["logger", "foxglove"], buffer 2048;
    /// Sustained wind and turbulence over the primary window.
    WIND_REPORT: WindReport = "/wind/report", 1.0 Hz, "wind-stats" -> ["logger", "downlink", "foxglove"], buffer 64;
    /// Reports of every configured window (extension).
    WIND_REPORT_WINDOWS: WindReport = "/wind/report/windows", 4.0 Hz, "wind-stats" -> ["logger", "foxglove"], buffer 256;
    /// Health of sensor-bridge.
    HEALTH_SENSOR_BRIDGE: Health = "/health/sensor-bridge", 1.0 Hz, "sensor-bridge" -> ["logger", "foxglove"], buffer 64;
    /// Health of notch-filter.
    HEALTH_NOTCH_FILTER: Health = "/health/notch-filter", 1.0 Hz, "notch-filter" -> ["logger", "foxglove"], buffer 64;
    /// Health of the estimator.
    HEALTH_ESTIMATOR: Health = "/health/estimator", 1.0 Hz, "estimator" -> ["logger", "foxglove"], buffer 64;
    /// Health of wind-stats.
    HEALTH_WIND_STATS: Health = "/health/wind-stats", 1.0 Hz, "wind-stats" -> ["logger", "foxglove"], buffer 64;
    /// Health of the logger.
    HEALTH_LOGGER: Health = "/health/logger", 1.0 Hz, "logger" -> ["logger", "foxglove"], buffer 64;
    /// heliwind-downlink's health.
    HEALTH_DOWNLINK: Health = "/health/downlink", 1.0 Hz, "downlink" -> ["logger", "foxglove"], buffer 64;
    /// heliwind-foxglove's health (extension).
    HEALTH_FOXGLOVE: Health = "/health/foxglove", 1.0 Hz, "foxglove" -> ["logger", "foxglove"], buffer 64;
    /// How far sensor-bridge has published everything: the time just before its next sample
    /// (extension; see [`crate::pacing`]).
    PIPELINE_WATERMARK: Progress = "/pipeline/watermark", 200.0 Hz, "sensor-bridge" -> ["notch-filter", "estimator", "logger"], buffer 2048;
    /// Replay acknowledgement of notch-filter (extension).
    PROGRESS_NOTCH_FILTER: Progress = "/pipeline/progress/notch-filter", 200.0 Hz, "notch-filter" -> ["sensor-bridge", "estimator", "logger"], buffer 2048;
    /// Replay acknowledgement of the estimator (extension).
    PROGRESS_ESTIMATOR: Progress = "/pipeline/progress/estimator", 200.0 Hz, "estimator" -> ["sensor-bridge", "wind-stats", "logger"], buffer 2048;
    /// Replay acknowledgement of wind-stats (extension).
    PROGRESS_WIND_STATS: Progress = "/pipeline/progress/wind-stats", 200.0 Hz, "wind-stats" -> ["sensor-bridge", "logger"], buffer 2048;
    /// Replay acknowledgement of the logger (extension).
    PROGRESS_LOGGER: Progress = "/pipeline/progress/logger", 200.0 Hz, "logger" -> ["sensor-bridge"], buffer 2048;
}

/// The raw input topics every capture holds.
pub const RAW_INPUTS: [&str; 4] = [
    "/sensors/imu",
    "/sensors/ins",
    "/sensors/air",
    "/fcs/controls",
];

/// What every health topic starts with (`/health/<service>`).
pub const HEALTH_PREFIX: &str = "/health/";

/// The health topic of a service.
pub fn health_topic(service: &str) -> Option<Topic<Health>> {
    match service {
        "sensor-bridge" => Some(HEALTH_SENSOR_BRIDGE),
        "notch-filter" => Some(HEALTH_NOTCH_FILTER),
        "estimator" => Some(HEALTH_ESTIMATOR),
        "wind-stats" => Some(HEALTH_WIND_STATS),
        "logger" => Some(HEALTH_LOGGER),
        "downlink" => Some(HEALTH_DOWNLINK),
        "foxglove" => Some(HEALTH_FOXGLOVE),
        _ => None,
    }
}

/// The progress (acknowledgement) topic of a service.
pub fn progress_topic(service: &str) -> Option<Topic<Progress>> {
    match service {
        "notch-filter" => Some(PROGRESS_NOTCH_FILTER),
        "estimator" => Some(PROGRESS_ESTIMATOR),
        "wind-stats" => Some(PROGRESS_WIND_STATS),
        "logger" => Some(PROGRESS_LOGGER),
        _ => None,
    }
}

/// The table row of a topic name.
pub fn spec(name: &str) -> Option<&'static TopicSpec> {
    ALL.iter().copied().find(|s| s.name == name)
}

/// The schema a topic name carries: the table's, or `heliwind.Health` for any `/health/*`.
pub fn schema_of(name: &str) -> Option<&'static str> {
    spec(name).map(|s| s.schema).or_else(|| {
        name.starts_with(HEALTH_PREFIX)
            .then_some(<Health as Message>::SCHEMA_NAME)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names_are_unique() {
        for (i, a) in ALL.iter().enumerate() {
            for b in &ALL[i + 1..] {
                assert_ne!(a.name, b.name);
            }
        }
    }

    #[test]
    fn every_service_has_a_health_topic() {
        let mut started = START_ORDER;
        started.sort_unstable();
        let mut services = SERVICES;
        services.sort_unstable();
        assert_eq!(started, services);
        assert!(CONSUMERS.iter().all(|c| progress_topic(c).is_some()));
        assert_eq!(START_ORDER[..4], CONSUMERS);
        for s in SERVICES {
            assert_eq!(health_topic(s).unwrap().name(), format!("/health/{s}"));
            assert!(spec(&format!("/health/{s}")).is_some());
        }
    }

    #[test]
    fn buffers_hold_five_seconds_at_the_nominal_rate() {
        for s in ALL {
            assert!(
                s.qos.subscriber_buffer as f64 >= 5.0 * s.rate_hz,
                "{}",
                s.name
            );
        }
    }
}
