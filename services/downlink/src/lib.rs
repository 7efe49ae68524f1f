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
