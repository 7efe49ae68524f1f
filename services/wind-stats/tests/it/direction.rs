use heliwind_shared::frames::direction_from_deg;
use heliwind_shared::messages::{WindEstimate, WindReport, status};
use heliwind_wind_stats::{WindStatsConfig, WindStatsStage, flags};

use crate::{MS, S};

/// The primary (60 s) report after 70 s of estimates at 100 Hz whose wind
/// is `wind(i)` for estimate `i`.
fn report_of(wind: impl Fn(u64) -> [f64; 3]) -> WindReport {
    let mut stage = WindStatsStage::new(&WindStatsConfig::default());
    for i in 0..=7_000u64 {
        stage.push(&WindEstimate {
            t_ns: S + i * 10 * MS,
            wind_ned_mps: wind(i),
            status: status::CONVERGED,
            ..WindEstimate::default()
        });
    }
    stage.report_now()[0]
}

/// The wind vector (air moving *to*) of a wind of `speed` blowing *from* `from_deg`.
fn from(from_deg: f64, speed: f64) -> [f64; 3] {
    let r = from_deg.to_radians();
    [-speed * r.cos(), -speed * r.sin(), 0.0]
}

fn angle_apart(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

#[test]
fn winds_from_359_and_1_degrees_average_to_from_north_not_south() {
    let r = report_of(|i| {
        if i % 2 == 0 {
            from(359.0, 5.0)
        } else {
            from(1.0, 5.0)
        }
    });
    assert!(
        angle_apart(r.direction_from_deg, 0.0) < 1e-9,
        "{}",
        r.direction_from_deg
    );
    assert!((0.0..360.0).contains(&r.direction_from_deg));
    // The vector mean: a little less than 5 m/s, not the 5 m/s of an angle mean.
    assert!(
        (r.speed_mps - 5.0 * 1f64.to_radians().cos()).abs() < 1e-9,
        "{}",
        r.speed_mps
    );
    assert_eq!(r.flags & flags::CALM, 0);
}

#[test]
fn air_moving_to_the_north_is_a_wind_from_the_south() {
    let r = report_of(|_| [5.0, 0.0, 0.0]);
    assert!(
        (r.direction_from_deg - 180.0).abs() < 1e-9,
        "{}",
        r.direction_from_deg
    );
    assert_eq!(r.sustained_ned_mps, [5.0, 0.0]);
}

#[test]
fn air_moving_to_the_west_is_a_wind_from_the_east() {
    let r = report_of(|_| [0.0, -5.0, 0.0]);
    assert!(
        (r.direction_from_deg - 90.0).abs() < 1e-9,
        "{}",
        r.direction_from_deg
    );
}

#[test]
fn compass_points_follow_the_meteorological_convention() {
    for (wind, expected) in [
        ([-5.0, 0.0], 0.0),
        ([-5.0, -5.0], 45.0),
        ([0.0, -5.0], 90.0),
        ([5.0, 0.0], 180.0),
        ([0.0, 5.0], 270.0),
        ([-5.0, 5.0], 315.0),
    ] {
        let d = direction_from_deg(wind[0], wind[1]);
        assert!((d - expected).abs() < 1e-12, "{wind:?}: {d}");
    }
    // Just west of north stays below 360 and does not wrap to a negative angle.
    let d = direction_from_deg(-5.0, 1e-17);
    assert!((0.0..360.0).contains(&d), "{d}");
}

#[test]
fn speed_is_reported_in_knots_of_1852_metres_per_hour() {
    let r = report_of(|_| from(200.0, 10.0));
    assert!((r.speed_mps - 10.0).abs() < 1e-12);
    assert!(
        (r.speed_kt - 10.0 * 3600.0 / 1852.0).abs() < 1e-12,
        "{}",
        r.speed_kt
    );
    assert!((r.direction_from_deg - 200.0).abs() < 1e-9);
}

#[test]
fn sustained_wind_has_no_vertical_part_and_ignores_updraft() {
    let r = report_of(|i| {
        let mut w = from(30.0, 4.0);
        w[2] = if i % 2 == 0 { -3.0 } else { 1.0 };
        w
    });
    assert!((r.speed_mps - 4.0).abs() < 1e-12);
    assert!((r.direction_from_deg - 30.0).abs() < 1e-9);
    // Vertical σ of a ±2 m/s square wave about -1 m/s.
    assert!((r.turbulence_std_wind_mps[2] - 2.0).abs() < 1e-9);
}

#[test]
fn near_zero_wind_is_calm_and_uses_north_east_axes() {
    // 0.2 m/s mean with a strong north-south fluctuation: the wind axes are
    // north/east, so the fluctuation shows as "along".
    let r = report_of(|i| {
        let s = if i % 2 == 0 { 1.0 } else { -1.0 };
        [s, -0.2, 0.0]
    });
    assert_ne!(r.flags & flags::CALM, 0);
    assert!(
        (r.turbulence_std_wind_mps[0] - 1.0).abs() < 1e-9,
        "{:?}",
        r.turbulence_std_wind_mps
    );
    assert!(r.turbulence_std_wind_mps[1].abs() < 1e-6);
    // The direction is still the formula's (from the east for air moving west).
    assert!(
        (r.direction_from_deg - 90.0).abs() < 1e-3,
        "{}",
        r.direction_from_deg
    );
}

#[test]
fn wind_axes_are_along_and_to_the_right_of_the_sustained_wind() {
    // Sustained wind from the west (air moving east); a fluctuation along
    // north–south is across the wind, one along east–west is along it.
    let across_only = report_of(|i| {
        let s = if i % 2 == 0 { 0.5 } else { -0.5 };
        [s, 6.0, 0.0]
    });
    assert!((across_only.direction_from_deg - 270.0).abs() < 1e-9);
    let [along, across, vertical] = across_only.turbulence_std_wind_mps;
    assert!(along.abs() < 1e-6 && (across - 0.5).abs() < 1e-9 && vertical == 0.0);
    let along_only = report_of(|i| {
        let s = if i % 2 == 0 { 0.5 } else { -0.5 };
        [0.0, 6.0 + s, 0.0]
    });
    let [along, across, _] = along_only.turbulence_std_wind_mps;
    assert!((along - 0.5).abs() < 1e-9 && across.abs() < 1e-6);
}
