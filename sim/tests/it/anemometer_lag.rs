//! The anemometer 5 m upwind sees the eddies that reach the helicopter distance / mean wind
//! speed later: the cross-correlation of the two peaks at that lag.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use crate::common::{interp, run};
use heliwind_sim::{KNOT_MPS, Sample, Scenario};

fn cross_correlation_peak(a: &[(f64, f64)], b: &[(f64, f64)], t0: f64, t1: f64) -> f64 {
    let dt = 0.01;
    let grid: Vec<f64> = (0..((t1 - t0) / dt) as usize)
        .map(|i| t0 + i as f64 * dt)
        .collect();
    let av: Vec<f64> = grid.iter().map(|t| interp(a, *t).unwrap()).collect();
    let am = av.iter().sum::<f64>() / av.len() as f64;
    let mut best = (f64::NEG_INFINITY, 0.0);
    for lag_i in 0..300 {
        let lag = lag_i as f64 * dt;
        let bv: Vec<f64> = grid.iter().map(|t| interp(b, t + lag).unwrap()).collect();
        let bm = bv.iter().sum::<f64>() / bv.len() as f64;
        let c: f64 = av.iter().zip(&bv).map(|(x, y)| (x - am) * (y - bm)).sum();
        if c > best.0 {
            best = (c, lag);
        }
    }
    best.1
}

#[test]
fn anemometer_leads_the_truth_wind_by_distance_over_mean_wind_speed() {
    let s = Scenario::by_name("paper-closed").unwrap();
    let (samples, summary) = run(&s, 3, 200.0);
    let expected = 5.0 / (10.0 * KNOT_MPS);
    assert!((summary.anemometer_lead_s - expected).abs() < 1e-9);
    for axis in 0..3 {
        let mut anemometer = Vec::new();
        let mut truth = Vec::new();
        for sample in &samples {
            match sample {
                Sample::Anemometer(m) => {
                    anemometer.push((m.t_ns as f64 * 1e-9, m.wind_ned_mps[axis]))
                }
                Sample::TruthWind(m) => truth.push((m.t_ns as f64 * 1e-9, m.wind_ned_mps[axis])),
                _ => {}
            }
        }
        assert_eq!(anemometer.len(), 200 * 32);
        let lag = cross_correlation_peak(&anemometer, &truth, 2.0, 195.0);
        eprintln!(
            "axis {axis}: cross-correlation peak at {lag:.3} s, distance/speed {expected:.3} s"
        );
        assert!(
            (lag - expected).abs() < 0.04,
            "axis {axis}: peak at {lag} s, expected {expected} s"
        );
    }
}
