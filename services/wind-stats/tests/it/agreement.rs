use heliwind_wind_stats::WindStatistics;
use heliwind_wind_stats::flags;
use heliwind_wind_stats::wind::{INTENSITY_BOUNDARIES_MPS, Quality, WindObservation, WindSummary};
use std::f64::consts::PI;

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

use crate::naive::{Reference, reference};
use crate::{MS, config};

const TOL: f64 = 1e-9;

#[derive(Clone, Copy, Debug)]
struct Step {
    dt_ns: u64,
    quality: Quality,
    broken: bool,
    noise: [f64; 3],
    euler_rad: [f64; 3],
}

fn step() -> impl Strategy<Value = Step> {
    let dt = prop_oneof![
        8 => MS..20 * MS,
        2 => 20 * MS..100 * MS,
        1 => Just(100 * MS),
        1 => Just(100 * MS + 1),
        1 => 100 * MS + 1..3_000 * MS,
        1 => Just(0u64),
    ];
    let quality = prop_oneof![
        12 => Just(Quality::Converged),
        1 => Just(Quality::NotConverged),
        1 => Just(Quality::Reinitialised),
    ];
    (
        dt,
        quality,
        prop::bool::weighted(0.03),
        prop::array::uniform3(-1.0..1.0f64),
        (-0.6..0.6f64, -0.6..0.6f64, -PI..PI),
    )
        .prop_map(|(dt_ns, quality, broken, noise, (r, p, y))| Step {
            dt_ns,
            quality,
            broken,
            noise,
            euler_rad: [r, p, y],
        })
}

fn close(a: f64, b: f64, what: &str) -> Result<(), TestCaseError> {
    prop_assert!(
        (a - b).abs() <= TOL * b.abs().max(1.0),
        "{what}: running {a} vs naive {b}"
    );
    Ok(())
}

fn check(s: &WindSummary, r: &Reference, calm_speed: f64) -> Result<(), TestCaseError> {
    prop_assert!(
        (s.fill - r.fill).abs() <= 1e-12,
        "fill {} vs {}",
        s.fill,
        r.fill
    );
    let calm_ambiguous = (r.speed_mps - calm_speed).abs() <= TOL;
    let mask = if calm_ambiguous { !flags::CALM } else { !0 };
    prop_assert_eq!(s.flags & mask, r.flags & mask, "flags");
    if r.flags & flags::NO_DATA != 0 {
        prop_assert_eq!(s.speed_mps, 0.0);
        return Ok(());
    }
    close(s.sustained_ned_mps[0], r.sustained[0], "W0 north")?;
    close(s.sustained_ned_mps[1], r.sustained[1], "W0 east")?;
    close(s.speed_mps, r.speed_mps, "speed m/s")?;
    close(s.speed_kt, r.speed_kt, "speed kt")?;
    if r.speed_mps > 1e-6 {
        let d = (s.direction_from_deg - r.direction_from_deg).rem_euclid(360.0);
        let d = d.min(360.0 - d);
        prop_assert!(
            d <= TOL * (1.0 / r.speed_mps).max(1.0),
            "direction {d} deg apart"
        );
    }
    // σ is compared as a variance: the square root is ill-conditioned near 0.
    for k in 0..3 {
        close(
            s.turbulence_std_body_mps[k].powi(2),
            r.var_body[k],
            "body variance",
        )?;
        if !calm_ambiguous {
            close(
                s.turbulence_std_wind_mps[k].powi(2),
                r.var_wind[k],
                "wind-axis variance",
            )?;
        }
    }
    let vertical = r.var_wind[2].sqrt();
    if INTENSITY_BOUNDARIES_MPS
        .iter()
        .all(|b| (vertical - b).abs() > 1e-6)
    {
        prop_assert_eq!(s.intensity, r.intensity);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Every report of two windows, after every estimate of an irregular
    /// stream with gaps, duplicate times, excluded, re-initialising and
    /// broken estimates, equals the naive recomputation to 1e-9.
    #[test]
    fn running_statistics_equal_a_naive_recomputation_at_every_output(
        steps in prop::collection::vec(step(), 1..300),
        spans_ms in (20u64..2_500, 20u64..2_500),
        base in (-12.0..12.0f64, -12.0..12.0f64, -2.0..2.0f64),
        amplitude in prop_oneof![Just(0.0), 0.0..0.2f64, 0.0..6.0f64],
        calm_speed in 0.05..2.0f64,
        clear_on_reinit in any::<bool>(),
    ) {
        let (a, b) = spans_ms;
        let b = if b == a { a + 1 } else { b };
        let windows = [a as f64 * 1e-3, b as f64 * 1e-3];
        let mut stats = WindStatistics::new(&config(&format!(
            "primary_window_s = {:?}\nextra_windows_s = [{:?}]\nmax_input_rate_hz = 2000.0\n\
             calm_speed_mps = {calm_speed:?}\nclear_on_reinit = {clear_on_reinit}\n",
            windows[0], windows[1]
        )));
        let mut seen: Vec<WindObservation> = Vec::new();
        let mut t = 5_000 * MS;
        for st in &steps {
            t += st.dt_ns;
            let mut wind = [
                base.0 + amplitude * st.noise[0],
                base.1 + amplitude * st.noise[1],
                base.2 + amplitude * st.noise[2],
            ];
            if st.broken {
                wind[1] = f64::NAN;
            }
            let obs = WindObservation { t_ns: t, wind_ned_mps: wind, euler_rad: st.euler_rad, quality: st.quality };
            stats.observe(&obs);
            seen.push(obs);
            for (i, w) in windows.iter().enumerate() {
                let r = reference(&seen, *w, calm_speed, clear_on_reinit);
                check(&stats.summary(i), &r, calm_speed)?;
            }
        }
    }
}
