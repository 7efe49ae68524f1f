//! Configuration of the wind-statistics stage: TOML in, validated config out.
//!
//! ```toml
//! report_rate_hz = 1.0                   # reports per second of message time, (0, 10]
//! primary_window_s = 60.0                # the window published on /wind/report, s
//! extra_windows_s = [10.0, 120.0, 600.0] # further windows (2-min METAR, 10-min WMO means), s
//! max_input_rate_hz = 400.0              # sizes the sample ring (estimates per second)
//! calm_speed_mps = 0.5                   # below this |W0| the wind is calm (≈ 1 kt), m/s
//! clear_on_reinit = false                # drop the windows when the filter re-initialises
//! ```
//!
//! Every key is optional (defaults above); an unknown key, a wrong type or an
//! invalid value is an error ([`ConfigError`] of the shared crate) that names
//! the origin and the key.

use heliwind_shared::config::{ConfigError, load_toml, parse_toml};
use serde::Deserialize;

use crate::moving::ring_capacity;

/// The shipped configuration file: every key with its default (a test checks that it loads to
/// [`WindStatsConfig::default`]); recorded in a log's provenance.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../wind-stats.toml");

/// Longest window accepted, s (one hour).
pub const MAX_WINDOW_S: f64 = 3600.0;
/// Most extra windows accepted.
pub const MAX_EXTRA_WINDOWS: usize = 8;
/// Highest report rate accepted, Hz.
pub const MAX_REPORT_RATE_HZ: f64 = 10.0;
/// Highest input rate accepted, Hz.
pub const MAX_INPUT_RATE_HZ: f64 = 10_000.0;
/// Largest sample ring accepted (64 bytes a sample: 640 MB), samples.
pub const MAX_RING_SAMPLES: usize = 10_000_000;
/// Highest calm speed accepted, m/s.
pub const MAX_CALM_SPEED_MPS: f64 = 10.0;

/// The configuration as written in TOML, before validation.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawWindStatsConfig {
    /// Reports per second of message time, Hz.
    pub report_rate_hz: f64,
    /// The primary window, s.
    pub primary_window_s: f64,
    /// Further windows, s.
    pub extra_windows_s: Vec<f64>,
    /// Highest estimate rate the ring must hold, Hz.
    pub max_input_rate_hz: f64,
    /// Calm below this sustained speed, m/s.
    pub calm_speed_mps: f64,
    /// Drop the windows when the filter re-initialises.
    pub clear_on_reinit: bool,
}

impl Default for RawWindStatsConfig {
    fn default() -> Self {
        Self {
            report_rate_hz: 1.0,
            primary_window_s: 60.0,
            extra_windows_s: vec![10.0, 120.0, 600.0],
            max_input_rate_hz: 400.0,
            calm_speed_mps: 0.5,
            clear_on_reinit: false,
        }
    }
}

/// A validated configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct WindStatsConfig {
    report_rate_hz: f64,
    /// Primary first.
    windows_s: Vec<f64>,
    max_input_rate_hz: f64,
    calm_speed_mps: f64,
    clear_on_reinit: bool,
    ring_capacity: usize,
}

impl Default for WindStatsConfig {
    /// The defaults of [`RawWindStatsConfig`] (a unit test checks that they validate to this).
    fn default() -> Self {
        let windows_s = vec![60.0, 10.0, 120.0, 600.0];
        Self {
            report_rate_hz: 1.0,
            ring_capacity: ring_capacity(600.0, 400.0),
            windows_s,
            max_input_rate_hz: 400.0,
            calm_speed_mps: 0.5,
            clear_on_reinit: false,
        }
    }
}

impl WindStatsConfig {
    /// Parses and validates TOML text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        Self::validate(parse_toml(text, origin)?, origin)
    }

    /// Reads, parses and validates a TOML file.
    pub fn load(path: &std::path::Path) -> Result<Self, ConfigError> {
        Self::validate(load_toml(path)?, &path.display().to_string())
    }

    /// The file's configuration, or the defaults without one.
    pub fn load_or_default(path: Option<&std::path::Path>) -> Result<Self, ConfigError> {
        path.map_or_else(|| Ok(Self::default()), Self::load)
    }

    /// Validates a raw configuration; `origin` names it in errors.
    pub fn validate(raw: RawWindStatsConfig, origin: &str) -> Result<Self, ConfigError> {
        let invalid = |key: &str, reason: String| ConfigError::invalid(origin, key, reason);
        let in_range = |key: &str, v: f64, lo_open: f64, hi: f64, unit: &str| {
            if v.is_finite() && v > lo_open && v <= hi {
                Ok(v)
            } else {
                Err(invalid(
                    key,
                    format!("must be in ({lo_open}, {hi}] {unit}, got {v}"),
                ))
            }
        };
        let report_rate_hz = in_range(
            "report_rate_hz",
            raw.report_rate_hz,
            0.0,
            MAX_REPORT_RATE_HZ,
            "Hz",
        )?;
        let primary = in_range(
            "primary_window_s",
            raw.primary_window_s,
            0.0,
            MAX_WINDOW_S,
            "s",
        )?;
        if raw.extra_windows_s.len() > MAX_EXTRA_WINDOWS {
            return Err(invalid(
                "extra_windows_s",
                format!(
                    "has {} entries, at most {MAX_EXTRA_WINDOWS} allowed",
                    raw.extra_windows_s.len()
                ),
            ));
        }
        let mut windows_s = vec![primary];
        for (i, &w) in raw.extra_windows_s.iter().enumerate() {
            let key = format!("extra_windows_s[{i}]");
            let w = in_range(&key, w, 0.0, MAX_WINDOW_S, "s")?;
            if windows_s.contains(&w) {
                return Err(invalid(
                    &key,
                    format!("repeats the window {w} s (primary or an earlier extra)"),
                ));
            }
            windows_s.push(w);
        }
        let max_input_rate_hz = in_range(
            "max_input_rate_hz",
            raw.max_input_rate_hz,
            0.0,
            MAX_INPUT_RATE_HZ,
            "Hz",
        )?;
        let longest = windows_s.iter().copied().fold(0.0, f64::max);
        let ring_capacity = ring_capacity(longest, max_input_rate_hz);
        if ring_capacity > MAX_RING_SAMPLES {
            return Err(invalid(
                "max_input_rate_hz",
                format!(
                    "with the longest window of {longest} s needs a ring of {ring_capacity} \
                     samples, more than {MAX_RING_SAMPLES}"
                ),
            ));
        }
        let calm_speed_mps = raw.calm_speed_mps;
        if !(calm_speed_mps.is_finite() && (0.0..=MAX_CALM_SPEED_MPS).contains(&calm_speed_mps)) {
            return Err(invalid(
                "calm_speed_mps",
                format!("must be in [0, {MAX_CALM_SPEED_MPS}] m/s, got {calm_speed_mps}"),
            ));
        }
        Ok(Self {
            report_rate_hz,
            windows_s,
            max_input_rate_hz,
            calm_speed_mps,
            clear_on_reinit: raw.clear_on_reinit,
            ring_capacity,
        })
    }

    /// Reports per second of message time, Hz.
    pub fn report_rate_hz(&self) -> f64 {
        self.report_rate_hz
    }

    /// All windows, s, the primary first.
    pub fn windows_s(&self) -> &[f64] {
        &self.windows_s
    }

    /// The primary window, s.
    pub fn primary_window_s(&self) -> f64 {
        self.windows_s.first().copied().unwrap_or(0.0)
    }

    /// The highest estimate rate the ring holds without dropping, Hz.
    pub fn max_input_rate_hz(&self) -> f64 {
        self.max_input_rate_hz
    }

    /// Calm below this sustained speed, m/s.
    pub fn calm_speed_mps(&self) -> f64 {
        self.calm_speed_mps
    }

    /// Whether a re-initialisation drops the windows.
    pub fn clear_on_reinit(&self) -> bool {
        self.clear_on_reinit
    }

    /// Samples the ring holds: the longest window at the maximum input rate.
    pub fn ring_capacity(&self) -> usize {
        self.ring_capacity
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_to_the_default_config() {
        let v = WindStatsConfig::validate(RawWindStatsConfig::default(), "defaults").unwrap();
        assert_eq!(v, WindStatsConfig::default());
    }
}
