//! Pushing estimates and producing reports allocate nothing once the stage is
//! built: a counting global allocator around the system allocator, counting
//! on the test's own thread only.

use heliwind_shared::messages::{WindEstimate, status};
use heliwind_testkit::allocations;
use heliwind_wind_stats::{WindStatsConfig, WindStatsStage};

#[global_allocator]
static ALLOCATOR: heliwind_testkit::Counting = heliwind_testkit::Counting;

#[test]
fn estimates_and_reports_do_not_allocate_after_construction() {
    // A small ring (10 Hz for the longest window) so that the run below also
    // fills it, overflows it and wraps it; reports at 10 Hz.
    let config = WindStatsConfig::from_toml_str(
        "report_rate_hz = 10.0\nmax_input_rate_hz = 10.0\nextra_windows_s = [10.0, 120.0]\n",
        "no_alloc.toml",
    )
    .expect("valid configuration");
    let mut stage = WindStatsStage::new(&config);
    let before = allocations();
    let mut reports = 0;
    for i in 0..60_000u64 {
        let status = match i % 997 {
            0 => status::REINITIALISED,
            1..=20 => 0,
            _ => status::CONVERGED,
        };
        let t = i as f64 * 0.005;
        let estimate = WindEstimate {
            t_ns: i * 5_000_000 + if i % 5000 == 0 { 400_000_000 } else { 0 },
            wind_ned_mps: [
                3.0 + t.sin(),
                -2.0,
                if i % 3001 == 0 { f64::NAN } else { 0.1 },
            ],
            euler_rad: [0.0, 0.0, t * 0.01],
            status,
            ..WindEstimate::default()
        };
        if let Some(round) = stage.push(&estimate) {
            reports += round.len();
        }
    }
    reports += stage.report_now().len();
    assert_eq!(
        allocations() - before,
        0,
        "allocations in the per-sample path"
    );
    assert!(reports > 3 * 2_000, "{reports}");
    let c = stage.counters();
    assert!(c.dropped() > 0 && c.rejected() > 0 && c.stats.excluded_reinitialised > 0);
}
