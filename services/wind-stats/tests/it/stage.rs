use heliwind_shared::messages::{WindEstimate, status};
use heliwind_wind_stats::{WindStatsConfig, WindStatsStage, flags};

use crate::{MS, S, config};

fn estimate(t_ns: u64, status: u32) -> WindEstimate {
    WindEstimate {
        t_ns,
        ingest_ns: t_ns + 777,
        wind_ned_mps: [3.0, -4.0, 0.0],
        euler_rad: [0.0, 0.0, 0.5],
        status,
        ..WindEstimate::default()
    }
}

/// (t_ns of each report round, number of reports in it) for 100 Hz input.
fn rounds(stage: &mut WindStatsStage, from_ns: u64, to_ns: u64) -> Vec<(u64, usize)> {
    let mut out = Vec::new();
    let mut t = from_ns;
    while t < to_ns {
        if let Some(r) = stage.push(&estimate(t, status::CONVERGED | status::INS_FUSED)) {
            out.push((r[0].t_ns, r.len()));
        }
        t += 10 * MS;
    }
    out
}

#[test]
fn reports_come_once_a_second_of_message_time_for_every_window() {
    let mut stage = WindStatsStage::new(&WindStatsConfig::default());
    let got = rounds(&mut stage, 0, 10 * S);
    let times: Vec<u64> = got.iter().map(|r| r.0).collect();
    assert_eq!(times, (0..10).map(|k| k * S).collect::<Vec<_>>());
    assert!(got.iter().all(|r| r.1 == 4));
    let windows: Vec<f64> = stage.reports().iter().map(|r| r.window_s).collect();
    assert_eq!(windows, [60.0, 10.0, 120.0, 600.0]);
    assert_eq!(stage.counters().report_rounds, 10);
}

#[test]
fn reports_carry_the_latest_estimate_header_and_count_rounds() {
    let mut stage = WindStatsStage::new(&WindStatsConfig::default());
    rounds(&mut stage, 123 * MS, 3 * S + 5 * MS);
    let p = stage.primary();
    assert_eq!(p.t_ns, 3 * S + 3 * MS);
    assert_eq!(p.ingest_ns, p.t_ns + 777);
    assert_eq!(p.seq, 3);
    assert!(
        stage
            .reports()
            .iter()
            .all(|r| r.seq == 3 && r.t_ns == p.t_ns)
    );
    // From the south-east (air moving north-west... here to the north and west).
    assert!((p.speed_mps - 5.0).abs() < 1e-12);
    assert!((p.direction_from_deg - (4.0f64).atan2(-3.0).to_degrees()).abs() < 1e-9);
}

#[test]
fn ten_hertz_reports_and_no_catching_up_after_a_gap() {
    let mut stage = WindStatsStage::new(&config("report_rate_hz = 10.0\n"));
    let first = rounds(&mut stage, 0, S);
    assert_eq!(first.len(), 10);
    // A 5 s silence, then estimates again: one round, not fifty.
    let after = rounds(&mut stage, 6 * S + 5 * MS, 6 * S + 95 * MS);
    assert_eq!(after.len(), 1);
    assert_eq!(after[0].0, 6 * S + 5 * MS);
}

#[test]
fn status_bits_decide_what_is_wind() {
    let mut stage = WindStatsStage::new(&WindStatsConfig::default());
    rounds(&mut stage, 0, 70 * S);
    // Not converged, then a re-initialisation step that claims convergence.
    stage.push(&estimate(70 * S, status::INS_FUSED));
    stage.push(&estimate(
        70 * S + 10 * MS,
        status::CONVERGED | status::REINITIALISED,
    ));
    let r = stage.report_now()[0];
    assert_ne!(r.flags & flags::EXCLUDED_NOT_CONVERGED, 0);
    assert_ne!(r.flags & flags::REINITIALISED, 0);
    let c = stage.counters();
    assert_eq!(
        (
            c.stats.excluded_not_converged,
            c.stats.excluded_reinitialised
        ),
        (1, 1)
    );
    assert!((r.fill - (1.0 - 0.02 / 60.0)).abs() < 1e-12);
}

#[test]
fn an_estimate_from_the_past_is_rejected_and_a_clock_restart_drops_history() {
    let mut stage = WindStatsStage::new(&WindStatsConfig::default());
    rounds(&mut stage, 10 * S, 80 * S);
    assert!(stage.push(&estimate(79 * S, status::CONVERGED)).is_none());
    assert_eq!(stage.counters().rejected(), 1);
    assert_eq!(stage.primary().fill, 1.0);
    // A new capture starting near zero: history dropped, a report at once.
    let r = stage.push(&estimate(MS, status::CONVERGED)).map(|r| r[0]);
    let r = r.expect("a report right after a clock restart");
    assert_eq!(stage.counters().restarts(), 1);
    assert_ne!(r.flags & flags::WINDOW_NOT_FULL, 0);
    assert_ne!(r.flags & flags::NO_DATA, 0);
    let again = rounds(&mut stage, 11 * MS, 2 * S);
    assert_eq!(again.iter().map(|r| r.0).collect::<Vec<_>>(), [S + MS]);
}
