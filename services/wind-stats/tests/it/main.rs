//! Integration tests of heliwind-wind-stats, one binary.

/// Naive reference recomputation from the definitions.
mod naive;

/// Running statistics against the naive recomputation (property test).
mod agreement;
/// Configuration parsing and validation.
mod configuration;
/// Fill, gaps, excluded and re-initialised estimates, ring overflow.
mod coverage;
/// Meteorological direction and speed conventions.
mod direction;
/// Ten hours at 200 Hz: no drift of the running sums.
mod drift;
/// The stage: report rate by message time, headers, counters, clock resets.
mod stage;
/// Turbulence σ of known synthetic turbulence in body and wind axes.
mod turbulence;

use heliwind_wind_stats::wind::{Quality, WindObservation};
use heliwind_wind_stats::{WindStatistics, WindStatsConfig};

/// A validated configuration from TOML lines.
pub fn config(toml: &str) -> WindStatsConfig {
    WindStatsConfig::from_toml_str(toml, "test.toml").expect("a valid test configuration")
}

/// Statistics over the given windows (primary first) with a generous ring.
pub fn statistics(windows_s: &[f64], max_rate_hz: f64) -> WindStatistics {
    let extra: Vec<String> = windows_s[1..].iter().map(|w| format!("{w:?}")).collect();
    WindStatistics::new(&config(&format!(
        "primary_window_s = {:?}\nextra_windows_s = [{}]\nmax_input_rate_hz = {max_rate_hz:?}\n",
        windows_s[0],
        extra.join(", ")
    )))
}

/// A converged observation.
pub fn wind_at(t_ns: u64, wind_ned_mps: [f64; 3], euler_rad: [f64; 3]) -> WindObservation {
    WindObservation {
        t_ns,
        wind_ned_mps,
        euler_rad,
        quality: Quality::Converged,
    }
}

/// Milliseconds to nanoseconds.
pub const MS: u64 = 1_000_000;
/// Seconds to nanoseconds.
pub const S: u64 = 1_000_000_000;
