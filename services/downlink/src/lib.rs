//! heliwind downlink: the wind estimate and the wind report as MAVLink messages for a ground
//! station (the mapping alone; `main.rs` owns the link and the timing).
//!
//! | message | from | fields |
//! |---|---|---|
//! | `WIND_COV` (231), at a set rate | the latest `/estimate/wind`, the latest `/wind/report` | `wind_x/y/z` the wind's velocity (where the air moves to) N, E, D, m/s; `horiz_accuracy` = √(σ_N² + σ_E²) and `vert_accuracy` = σ_D of the estimate; `var_horiz` = √(σ_along² + σ_across²) and `var_vert` = σ_vertical of the report's turbulence (NaN before the first report); `wind_alt` NaN (the estimate knows no altitude above sea level); `time_usec` the vehicle clock |
//! | `WIND` (168, ArduPilot), with each report when asked | the report, the latest estimate | `direction` the sustained wind comes from, deg; `speed` its speed, m/s; `speed_z` the estimate's vertical wind, m/s, positive down |
//! | `NAMED_VALUE_FLOAT` (251), with each report | the report | `wind_kt` sustained speed, kt; `wind_dir` direction from, deg; `turb_cls` intensity class 0–3 (none, light, moderate, severe) |
//!
//! These follow the MAVLink definitions of the fields: the wind vector of `WIND_COV` is the
//! velocity of the air mass in NED, its `var_*` fields the variability (1σ) of the wind, its
//! `*_accuracy` fields the 1σ of the estimate.

use std::time::{Duration, Instant};

use heliwind_shared::cli::BadInput;
use heliwind_shared::ipc::HealthCounters;
use heliwind_shared::messages::{WindEstimate, WindReport, health_status};
use mavlink::dialects::ardupilotmega::{
    MavMessage, NAMED_VALUE_FLOAT_DATA, WIND_COV_DATA, WIND_DATA,
};
use mavlink::types::CharArray;
use mavlink::{MavConnection, MavHeader};

/// The link to the ground station and what went over it.
pub struct Downlink {
    link: mavlink::Connection<MavMessage>,
    header: MavHeader,
    /// Messages sent.
    pub sent: u64,
    /// Sends that failed.
    pub failed: u64,
}

impl core::fmt::Debug for Downlink {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Downlink")
            .field("sent", &self.sent)
            .field("failed", &self.failed)
            .finish()
    }
}

impl Downlink {
    /// Opens the link at `address` (the crate's spelling) to send as `system_id`/`component_id`.
    pub fn open(address: &str, system_id: u8, component_id: u8) -> std::io::Result<Self> {
        Ok(Self::new(
            mavlink::connect(address)?,
            system_id,
            component_id,
        ))
    }

    /// Sends from `system_id`/`component_id` over `link`.
    pub fn new(link: mavlink::Connection<MavMessage>, system_id: u8, component_id: u8) -> Self {
        Downlink {
            link,
            header: MavHeader {
                system_id: u32::from(system_id),
                component_id,
                sequence: 0,
            },
            sent: 0,
            failed: 0,
        }
    }

    /// Sends one message: a success is counted published, a failure dropped with the
    /// `DOWNLINK_FAILING` status bit (and one warning when the link starts failing).
    pub fn send(&mut self, message: &MavMessage, counters: &mut HealthCounters) {
        match self.link.send(&self.header, message) {
            // 0 bytes: a udpin link that nobody has talked to yet has nowhere to send.
            Ok(n) if n > 0 => {
                self.sent += 1;
                counters.published += 1;
                counters.status &= !health_status::DOWNLINK_FAILING;
            }
            Ok(_) => {}
            Err(e) => {
                self.failed += 1;
                counters.dropped += 1;
                if counters.status & health_status::DOWNLINK_FAILING == 0 {
                    tracing::warn!("the ground station link is failing: {e}");
                }
                counters.status |= health_status::DOWNLINK_FAILING;
            }
        }
    }
}

/// What goes out when: `WIND_COV` at the set rate from the latest estimate (each estimate at
/// most once), `NAMED_VALUE_FLOAT`s and (when asked) `WIND` with each report, a HEARTBEAT
/// once a second.
#[derive(Debug)]
pub struct Schedule {
    link: Downlink,
    period: Duration,
    ardupilot_wind: bool,
    latest: Option<WindEstimate>,
    report: Option<WindReport>,
    sent_t_ns: Option<u64>,
    next_cov: Instant,
    next_heartbeat: Instant,
}

impl Schedule {
    /// The `WIND_COV` period of a rate (`--rate-hz`), which must be in (0, 200] Hz.
    pub fn period_of(rate_hz: f64) -> Result<Duration, BadInput> {
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 200.0) {
            return Err(BadInput(format!(
                "--rate-hz must be in (0, 200], got {rate_hz}"
            )));
        }
        Ok(Duration::from_secs_f64(1.0 / rate_hz))
    }

    /// `WIND_COV` every `period` over `link`, ArduPilot's `WIND` too with `ardupilot_wind`.
    pub fn new(link: Downlink, period: Duration, ardupilot_wind: bool, now: Instant) -> Self {
        Schedule {
            link,
            period,
            ardupilot_wind,
            latest: None,
            report: None,
            sent_t_ns: None,
            next_cov: now,
            next_heartbeat: now,
        }
    }

    /// The link (its counts).
    pub fn link(&self) -> &Downlink {
        &self.link
    }

    /// The run summary (JSON) for the link `to`.
    pub fn summary(&self, to: &str, counters: &HealthCounters) -> serde_json::Value {
        serde_json::json!({
            "downlink": to,
            "received": counters.received,
            "sent": self.link.sent,
            "failed": self.link.failed,
            "max_latency_ms": counters.max_latency_ns as f64 * 1e-6,
        })
    }

    /// A new estimate: the latest one is what the next `WIND_COV` carries.
    pub fn estimate(&mut self, e: WindEstimate, counters: &mut HealthCounters) {
        counters.received += 1;
        counters.t_ns = e.t_ns;
        self.latest = Some(e);
    }

    /// A new report: sent at once as `NAMED_VALUE_FLOAT`s (and `WIND`).
    pub fn report(&mut self, r: WindReport, counters: &mut HealthCounters) {
        counters.received += 1;
        self.report = Some(r);
        for value in named_values(&r) {
            self.link
                .send(&MavMessage::NAMED_VALUE_FLOAT(value), counters);
        }
        if self.ardupilot_wind {
            let w = wind(&r, self.latest.as_ref());
            self.link.send(&MavMessage::WIND(w), counters);
        }
    }

    /// Sends what is due at `now`: the `WIND_COV` of an estimate not sent yet, the HEARTBEAT.
    pub fn due(&mut self, now: Instant, counters: &mut HealthCounters) {
        if now >= self.next_cov {
            self.next_cov = (self.next_cov + self.period).max(now);
            // Each estimate goes out at most once: no estimate, no WIND_COV.
            if let Some(e) = self.latest.filter(|e| self.sent_t_ns != Some(e.t_ns)) {
                let cov = wind_cov(&e, self.report.as_ref());
                self.link.send(&MavMessage::WIND_COV(cov), counters);
                counters.latency_from(e.ingest_ns);
                self.sent_t_ns = Some(e.t_ns);
            }
        }
        if now >= self.next_heartbeat {
            self.next_heartbeat = (self.next_heartbeat + Duration::from_secs(1)).max(now);
            self.link
                .send(&heliwind_shared::mavlink::heartbeat(), counters);
        }
    }
}

/// `WIND_COV` from the latest estimate and report.
pub fn wind_cov(estimate: &WindEstimate, report: Option<&WindReport>) -> WIND_COV_DATA {
    let [n, e, d] = estimate.wind_ned_mps;
    let [sn, se, sd] = estimate.wind_ned_std_mps;
    let (var_horiz, var_vert) = report.map_or((f32::NAN, f32::NAN), |r| {
        let [along, across, vertical] = r.turbulence_std_wind_mps;
        (along.hypot(across) as f32, vertical as f32)
    });
    WIND_COV_DATA {
        time_usec: estimate.t_ns / 1_000,
        wind_x: n as f32,
        wind_y: e as f32,
        wind_z: d as f32,
        var_horiz,
        var_vert,
        wind_alt: f32::NAN,
        horiz_accuracy: sn.hypot(se) as f32,
        vert_accuracy: sd as f32,
    }
}

/// ArduPilot's `WIND` from a report and the latest estimate's vertical wind.
pub fn wind(report: &WindReport, estimate: Option<&WindEstimate>) -> WIND_DATA {
    WIND_DATA {
        direction: report.direction_from_deg as f32,
        speed: report.speed_mps as f32,
        speed_z: estimate.map_or(f32::NAN, |e| e.wind_ned_mps[2] as f32),
    }
}

/// The names of the `NAMED_VALUE_FLOAT`s, in the order [`named_values`] gives them.
pub const NAMED_VALUES: [&str; 3] = ["wind_kt", "wind_dir", "turb_cls"];

/// `NAMED_VALUE_FLOAT`s of a report: sustained speed (kt), direction from (deg), intensity class.
pub fn named_values(report: &WindReport) -> [NAMED_VALUE_FLOAT_DATA; 3] {
    let time_boot_ms = (report.t_ns / 1_000_000) as u32;
    let values = [
        report.speed_kt as f32,
        report.direction_from_deg as f32,
        report.intensity as f32,
    ];
    std::array::from_fn(|i| NAMED_VALUE_FLOAT_DATA {
        time_boot_ms,
        value: values[i],
        name: CharArray::from(NAMED_VALUES[i]),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn estimate() -> WindEstimate {
        WindEstimate {
            t_ns: 12_345_678_901,
            wind_ned_mps: [-3.0, 4.0, 0.5],
            wind_ned_std_mps: [0.3, 0.4, 0.2],
            ..WindEstimate::default()
        }
    }

    fn report() -> WindReport {
        WindReport {
            t_ns: 12_000_000_000,
            speed_mps: 5.0,
            speed_kt: 5.0 * 3600.0 / 1852.0,
            direction_from_deg: 306.87,
            turbulence_std_wind_mps: [0.6, 0.8, 0.25],
            intensity: 1,
            ..WindReport::default()
        }
    }

    #[test]
    fn wind_cov_carries_the_wind_vector_its_accuracy_and_the_turbulence() {
        let m = wind_cov(&estimate(), Some(&report()));
        assert_eq!(m.time_usec, 12_345_678);
        assert_eq!([m.wind_x, m.wind_y, m.wind_z], [-3.0, 4.0, 0.5]);
        assert!((m.horiz_accuracy - 0.5).abs() < 1e-6);
        assert!((m.vert_accuracy - 0.2).abs() < 1e-6);
        assert!((m.var_horiz - 1.0).abs() < 1e-6);
        assert!((m.var_vert - 0.25).abs() < 1e-6);
        assert!(m.wind_alt.is_nan());
        let early = wind_cov(&estimate(), None);
        assert!(early.var_horiz.is_nan() && early.var_vert.is_nan());
    }

    #[test]
    fn the_report_goes_out_as_wind_and_named_values() {
        let w = wind(&report(), Some(&estimate()));
        assert_eq!([w.direction, w.speed, w.speed_z], [306.87, 5.0, 0.5]);
        let [kt, dir, class] = named_values(&report());
        assert_eq!(kt.name.to_str().ok(), Some("wind_kt"));
        assert!((kt.value - 9.719_222).abs() < 1e-4);
        assert_eq!(dir.name.to_str().ok(), Some("wind_dir"));
        assert_eq!(class.name.to_str().ok(), Some("turb_cls"));
        assert_eq!(class.value, 1.0);
        assert_eq!(kt.time_boot_ms, 12_000);
    }
}
