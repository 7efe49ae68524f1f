//! The vehicle file's optional `[mavlink]` table: how this aircraft's autopilot reports what the
//! estimator needs over MAVLink (sensor-bridge `--mavlink`).
//!
//! The controls: the autopilot reports its outputs (PWM, µs) in `SERVO_OUTPUT_RAW` or
//! `ACTUATOR_OUTPUT_STATUS`; each used output is normalised about its trim,
//! `n = (pwm − trim)/(max − trim)` above it and `(pwm − trim)/(trim − min)` below (−1 … 1 over
//! the travel), and a linear inverse of the swashplate and tail mixer gives the control signals
//! in the units of B: `[δped δlat δlon δcol] = M · n + offset` (M is 4 × N).
//!
//! ```toml
//! [mavlink]
//! controls_from = "actuator_output_status"   # or "servo_output_raw"
//! outputs = [1, 2, 3, 4]                     # the N outputs used, 1-based
//! pwm_min = [1000, 1000, 1000, 1000]         # µs, per output
//! pwm_trim = [1500, 1500, 1500, 1500]
//! pwm_max = [2000, 2000, 2000, 2000]
//! mixer_inverse = [[0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 0.5, 0], [0, 0, 0, 0.5]]
//! offset = [0, 0, 0, 0]                      # δ at the trim outputs, units of B
//! airspeed_from = "scaled_pressure"          # or "vfr_hud"
//! ```

use serde::Deserialize;

use crate::config::ConfigError;
use crate::vehicle::CONTROLS;

/// Most outputs a mapping can use (`ACTUATOR_OUTPUT_STATUS` carries 32).
pub const MAX_OUTPUTS: usize = 32;
/// Outputs of `SERVO_OUTPUT_RAW` (servo1 … servo16).
pub const SERVO_OUTPUTS: usize = 16;

/// Which MAVLink message carries the controls.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlsFrom {
    /// `SERVO_OUTPUT_RAW` (36): servo1_raw … servo16_raw, µs.
    ServoOutputRaw,
    /// `ACTUATOR_OUTPUT_STATUS` (375): `actuator[32]`, the output values (µs for PWM outputs).
    ActuatorOutputStatus,
}

/// Which MAVLink message carries the airspeed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AirspeedFrom {
    /// `SCALED_PRESSURE` (29): the Pitot's differential pressure, with the density from its
    /// static pressure and temperature.
    ScaledPressure,
    /// `VFR_HUD` (74): the autopilot's indicated airspeed, made true with the density of the
    /// latest `SCALED_PRESSURE` (or the vehicle file's).
    VfrHud,
}

/// The validated `[mavlink]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct MavlinkMap {
    /// The message that carries the controls.
    pub controls_from: ControlsFrom,
    /// The outputs used, 0-based.
    pub outputs: Vec<usize>,
    /// PWM at the low end of each output's travel, µs.
    pub pwm_min: Vec<f64>,
    /// PWM at each output's trim, µs.
    pub pwm_trim: Vec<f64>,
    /// PWM at the high end of each output's travel, µs.
    pub pwm_max: Vec<f64>,
    /// The inverse mixer, 4 rows of N: δ = M · n + offset.
    pub mixer_inverse: [Vec<f64>; CONTROLS],
    /// δ at the trim outputs, units of B.
    pub offset: [f64; CONTROLS],
    /// The message that carries the airspeed.
    pub airspeed_from: AirspeedFrom,
}

impl MavlinkMap {
    /// The controls `[δped δlat δlon δcol]` from the outputs' values (`values[k]` is output k,
    /// 0-based); `None` when an output the map uses is beyond `values`.
    pub fn controls(&self, values: &[f64]) -> Option<[f64; CONTROLS]> {
        let mut out = self.offset;
        for (j, &k) in self.outputs.iter().enumerate() {
            let pwm = *values.get(k)?;
            let trim = self.pwm_trim[j];
            let n = if pwm >= trim {
                (pwm - trim) / (self.pwm_max[j] - trim)
            } else {
                (pwm - trim) / (trim - self.pwm_min[j])
            };
            for (row, o) in self.mixer_inverse.iter().zip(out.iter_mut()) {
                *o += row[j] * n;
            }
        }
        Some(out)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMavlink {
    controls_from: String,
    outputs: Vec<i64>,
    pwm_min: Vec<f64>,
    pwm_trim: Vec<f64>,
    pwm_max: Vec<f64>,
    mixer_inverse: Vec<Vec<f64>>,
    offset: Vec<f64>,
    airspeed_from: String,
}

impl RawMavlink {
    pub(super) fn validate(self, file: &str) -> Result<MavlinkMap, ConfigError> {
        let controls_from = match self.controls_from.as_str() {
            "servo_output_raw" => ControlsFrom::ServoOutputRaw,
            "actuator_output_status" => ControlsFrom::ActuatorOutputStatus,
            other => {
                return Err(ConfigError::invalid(
                    file,
                    "mavlink.controls_from",
                    format!(
                        "must be \"servo_output_raw\" or \"actuator_output_status\" (got \"{other}\")"
                    ),
                ));
            }
        };
        let airspeed_from = match self.airspeed_from.as_str() {
            "scaled_pressure" => AirspeedFrom::ScaledPressure,
            "vfr_hud" => AirspeedFrom::VfrHud,
            other => {
                return Err(ConfigError::invalid(
                    file,
                    "mavlink.airspeed_from",
                    format!("must be \"scaled_pressure\" or \"vfr_hud\" (got \"{other}\")"),
                ));
            }
        };
        let available = match controls_from {
            ControlsFrom::ServoOutputRaw => SERVO_OUTPUTS,
            ControlsFrom::ActuatorOutputStatus => MAX_OUTPUTS,
        };
        let n = self.outputs.len();
        if n == 0 || n > available {
            return Err(ConfigError::invalid(
                file,
                "mavlink.outputs",
                format!("needs 1 to {available} outputs, got {n}"),
            ));
        }
        let mut outputs = Vec::with_capacity(n);
        for (i, &o) in self.outputs.iter().enumerate() {
            if !(1..=available as i64).contains(&o) {
                return Err(ConfigError::invalid(
                    file,
                    format!("mavlink.outputs[{i}]"),
                    format!("outputs are numbered 1 to {available} (got {o})"),
                ));
            }
            let k = (o - 1) as usize;
            if outputs.contains(&k) {
                return Err(ConfigError::invalid(
                    file,
                    format!("mavlink.outputs[{i}]"),
                    format!("output {o} is listed twice"),
                ));
            }
            outputs.push(k);
        }
        for (key, v) in [
            ("mavlink.pwm_min", &self.pwm_min),
            ("mavlink.pwm_trim", &self.pwm_trim),
            ("mavlink.pwm_max", &self.pwm_max),
        ] {
            per_output(file, key, v, n)?;
        }
        for j in 0..n {
            let (lo, trim, hi) = (self.pwm_min[j], self.pwm_trim[j], self.pwm_max[j]);
            if !(lo < trim && trim < hi) {
                return Err(ConfigError::invalid(
                    file,
                    format!("mavlink.pwm_trim[{j}]"),
                    format!("needs pwm_min < pwm_trim < pwm_max (got {lo}, {trim}, {hi})"),
                ));
            }
        }
        let rows = self.mixer_inverse.len();
        let mixer_inverse = <[Vec<f64>; CONTROLS]>::try_from(self.mixer_inverse).map_err(|_| {
            ConfigError::invalid(
                file,
                "mavlink.mixer_inverse",
                format!("needs {CONTROLS} rows ([δped δlat δlon δcol]), got {rows}"),
            )
        })?;
        for (i, row) in mixer_inverse.iter().enumerate() {
            per_output(file, &format!("mavlink.mixer_inverse[{i}]"), row, n)?;
        }
        let offset = super::fixed::<CONTROLS>(file, "mavlink.offset", &self.offset)?;
        Ok(MavlinkMap {
            controls_from,
            outputs,
            pwm_min: self.pwm_min,
            pwm_trim: self.pwm_trim,
            pwm_max: self.pwm_max,
            mixer_inverse,
            offset,
            airspeed_from,
        })
    }
}

/// One finite number per output.
fn per_output(file: &str, key: &str, values: &[f64], n: usize) -> Result<(), ConfigError> {
    if values.len() != n {
        return Err(ConfigError::invalid(
            file,
            key,
            format!("needs one number per output ({n}), got {}", values.len()),
        ));
    }
    crate::config::require_finite(file, key, values)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(controls_from: &str) -> RawMavlink {
        RawMavlink {
            controls_from: controls_from.into(),
            outputs: vec![1, 2],
            pwm_min: vec![1000.0, 1100.0],
            pwm_trim: vec![1500.0, 1500.0],
            pwm_max: vec![2000.0, 1700.0],
            mixer_inverse: vec![
                vec![1.0, 0.0],
                vec![0.0, 2.0],
                vec![0.0, 0.0],
                vec![1.0, 1.0],
            ],
            offset: vec![0.0, 0.0, 0.0, 0.1],
            airspeed_from: "scaled_pressure".into(),
        }
    }

    #[test]
    fn outputs_are_normalised_about_their_trim_and_mixed() {
        let map = raw("servo_output_raw").validate("v.toml").expect("valid");
        // Output 1 at 1750 µs: +0.5; output 2 at 1300 µs: −0.5 (its lower travel is 400 µs).
        let c = map.controls(&[1750.0, 1300.0, 0.0]).expect("in range");
        let expected = [0.5, -1.0, 0.0, 0.1];
        assert!(
            c.iter().zip(expected).all(|(a, b)| (a - b).abs() < 1e-12),
            "{c:?}"
        );
        assert_eq!(map.controls(&[1750.0]), None);
    }

    #[test]
    fn a_bad_table_names_its_key() {
        let mut r = raw("sbus");
        let e = r.validate("v.toml").expect_err("bad name").to_string();
        assert!(e.contains("mavlink.controls_from"), "{e}");
        r = raw("servo_output_raw");
        r.outputs = vec![1, 17];
        let e = r.validate("v.toml").expect_err("17").to_string();
        assert!(e.contains("mavlink.outputs[1]"), "{e}");
        r = raw("actuator_output_status");
        r.pwm_trim = vec![1500.0, 1800.0];
        let e = r.validate("v.toml").expect_err("trim").to_string();
        assert!(e.contains("mavlink.pwm_trim[1]"), "{e}");
        r = raw("actuator_output_status");
        r.mixer_inverse.pop();
        let e = r.validate("v.toml").expect_err("rows").to_string();
        assert!(e.contains("mavlink.mixer_inverse"), "{e}");
    }
}
