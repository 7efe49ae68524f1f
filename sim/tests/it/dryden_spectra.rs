//! MIL-F-8785C Dryden turbulence: intensities and spectral shapes of the exact discretisation,
//! and of the frozen field as a hovering helicopter sees it.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use crate::common::{band_mean, std_dev, welch};
use heliwind_sim::dryden::{DrydenParams, SpatialDryden};
use heliwind_sim::rng::{self, Stream};
use heliwind_sim::wind::WindField;
use heliwind_sim::{KNOT_MPS, Scenario};

const SPEED_MPS: f64 = 10.0 * KNOT_MPS;
const DT_S: f64 = 0.05;

/// A long record of the three components seen at a fixed point, the field blowing past at
/// `SPEED_MPS` (grid step = speed × sample interval).
fn record(params: DrydenParams, n: usize, seed: u64) -> [Vec<f64>; 3] {
    let mut rng = rng::stream(seed, Stream::Turbulence);
    let mut g = SpatialDryden::new(params, SPEED_MPS * DT_S, &mut rng).unwrap();
    let mut out = [
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    ];
    for _ in 0..n {
        let v = g.step(&mut rng);
        for k in 0..3 {
            out[k].push(v[k]);
        }
    }
    out
}

fn paper_params() -> DrydenParams {
    // 4.5 m, W20 = the paper's 10 kt at 4.5 m carried to 20 ft by the log profile.
    let s = Scenario::by_name("paper-closed").unwrap();
    DrydenParams::mil_f_8785c_low_altitude(4.5, s.wind.w20_mps())
}

/// The frequency where the measured spectrum, relative to its DC level, falls through `level`.
fn crossing(psd: &[(f64, f64)], dc: f64, level: f64, lo: f64, hi: f64) -> f64 {
    let n = 60;
    let mut prev: Option<(f64, f64)> = None;
    for i in 0..=n {
        let w = lo * (hi / lo).powf(i as f64 / n as f64);
        let half_width = (0.08 * w).max(2.0 * psd[0].0);
        let r = band_mean(psd, w - half_width, w + half_width, |_, p| p) / dc;
        if let Some((w0, r0)) = prev
            && r0 >= level
            && r < level
        {
            let f = (r0 - level) / (r0 - r);
            return (w0.ln() + f * (w.ln() - w0.ln())).exp();
        }
        prev = Some((w, r));
    }
    panic!("no crossing of {level} in [{lo}, {hi}]");
}

#[test]
fn dryden_standard_deviations_match_mil_f_8785c_over_a_long_run() {
    let p = paper_params();
    let rec = record(p, 1 << 20, 11);
    for axis in 0..3 {
        let s = std_dev(&rec[axis]);
        let want = p.sigma_mps[axis];
        eprintln!("axis {axis}: σ {s:.4} m/s, MIL-F-8785C {want:.4} m/s");
        assert!(
            (s / want - 1.0).abs() < 0.10,
            "axis {axis}: σ = {s:.4} m/s, MIL-F-8785C {want:.4} m/s"
        );
    }
    // The paper's set-up is light turbulence: σw = 0.1·W20 ≈ 0.55 m/s, σu ≈ 1.07 m/s.
    assert!((p.sigma_mps[2] - 0.548).abs() < 0.01, "{p:?}");
    assert!((p.sigma_mps[0] - 1.068).abs() < 0.01, "{p:?}");
}

#[test]
fn dryden_u_spectrum_falls_to_half_its_dc_level_at_v_over_lu() {
    let p = paper_params();
    let rec = record(p, 1 << 20, 12);
    // Lu ≈ 33 m puts the corner at 0.15 rad/s: long segments to resolve it.
    let psd = welch(&rec[0], 32768, DT_S);
    let corner = SPEED_MPS / p.scale_m[0];
    let shape = |w: f64| 1.0 / (1.0 + (w / corner).powi(2));
    let dc = band_mean(&psd, 0.0, 0.25 * corner, |_, p| p)
        / band_mean(&psd, 0.0, 0.25 * corner, |w, _| shape(w));
    let theory_dc = p.psd(0, 0.0, SPEED_MPS);
    assert!(
        (dc / theory_dc - 1.0).abs() < 0.15,
        "DC {dc} vs {theory_dc}"
    );
    let half = crossing(&psd, dc, 0.5, 0.3 * corner, 3.0 * corner);
    eprintln!(
        "u: half power at {half:.4} rad/s, V/Lu = {corner:.4} rad/s, DC {dc:.4} vs {theory_dc:.4}"
    );
    assert!(
        (half / corner - 1.0).abs() < 0.15,
        "half power at {half:.4} rad/s, V/Lu = {corner:.4} rad/s"
    );
    // And the first-order roll-off above the corner.
    for k in [3.0, 10.0, 30.0] {
        let w = k * corner;
        let measured = band_mean(&psd, w / 1.15, w * 1.15, |_, p| p);
        let theory = band_mean(&psd, w / 1.15, w * 1.15, |w, _| p.psd(0, w, SPEED_MPS));
        assert!(
            (measured / theory - 1.0).abs() < 0.2,
            "u at {k}·V/Lu: {measured:.3e} vs {theory:.3e}"
        );
    }
}

#[test]
fn dryden_v_and_w_spectra_follow_the_second_order_forms() {
    let p = paper_params();
    let rec = record(p, 1 << 20, 13);
    for axis in [1, 2] {
        // Lv ≈ 33 m (corner 0.15 rad/s) needs longer segments than Lw = 4.5 m.
        let seg = if p.scale_m[axis] > 10.0 { 32768 } else { 8192 };
        let psd = welch(&rec[axis], seg, DT_S);
        let corner = SPEED_MPS / p.scale_m[axis];
        let shape = |w: f64| {
            let x2 = (w / corner).powi(2);
            (1.0 + 3.0 * x2) / ((1.0 + x2) * (1.0 + x2))
        };
        let dc = band_mean(&psd, 0.0, 0.2 * corner, |_, p| p)
            / band_mean(&psd, 0.0, 0.2 * corner, |w, _| shape(w));
        // The MIL-F-8785C v/w form is back at its DC level at ω = V/L (after a 12.5 % peak at
        // V/(√3 L)) and falls to half of it at ω = √(2+√5)·V/L ≈ 2.058·V/L.
        let at_corner = band_mean(&psd, corner / 1.1, corner * 1.1, |_, p| p) / dc;
        assert!(
            (at_corner - 1.0).abs() < 0.15,
            "axis {axis}: Φ(V/L)/Φ(0) = {at_corner}"
        );
        let half = crossing(&psd, dc, 0.5, 1.2 * corner, 5.0 * corner);
        let expected = (2.0 + 5f64.sqrt()).sqrt() * corner;
        eprintln!(
            "axis {axis}: Φ(V/L)/Φ(0) = {at_corner:.3}, half power {half:.3} vs {expected:.3} rad/s"
        );
        assert!(
            (half / expected - 1.0).abs() < 0.15,
            "axis {axis}: half power at {half:.3} rad/s, form says {expected:.3}"
        );
        for k in [0.5, 4.0, 15.0] {
            let w = k * corner;
            let measured = band_mean(&psd, w / 1.15, w * 1.15, |_, p| p);
            let theory = band_mean(&psd, w / 1.15, w * 1.15, |w, _| p.psd(axis, w, SPEED_MPS));
            assert!(
                (measured / theory - 1.0).abs() < 0.2,
                "axis {axis} at {k}·V/L: {measured:.3e} vs {theory:.3e}"
            );
        }
    }
}

#[test]
fn the_frozen_field_at_the_hover_point_has_the_mil_f_8785c_intensities() {
    let s = Scenario::by_name("paper-closed").unwrap();
    let hover = [0.0, 0.0, -4.5];
    let mut field = WindField::new(&s.wind, hover, 5.0, 21).unwrap();
    let p = field.dryden().unwrap();
    let n = 40_000;
    let dt = 0.1;
    let mut along = Vec::with_capacity(n);
    let mut across = Vec::with_capacity(n);
    let mut down = Vec::with_capacity(n);
    // The wind comes from 135°: it blows to the north-west.
    let to = (135f64 + 180.0).to_radians();
    let (dn, de) = (to.cos(), to.sin());
    for i in 0..n {
        let t = i as f64 * dt;
        field.prepare(t);
        let w = field.turbulence(t, &hover);
        along.push(w[0] * dn + w[1] * de);
        across.push(-w[0] * de + w[1] * dn);
        down.push(w[2]);
    }
    for (name, x, want) in [
        ("along", &along, p.sigma_mps[0]),
        ("across", &across, p.sigma_mps[1]),
        ("vertical", &down, p.sigma_mps[2]),
    ] {
        let sd = std_dev(x);
        assert!(
            (sd / want - 1.0).abs() < 0.10,
            "{name}: σ {sd:.3} vs {want:.3}"
        );
    }
}

#[test]
fn different_seeds_give_different_turbulence_and_the_same_seed_the_same() {
    let p = paper_params();
    let a = record(p, 1000, 1);
    let b = record(p, 1000, 1);
    let c = record(p, 1000, 2);
    assert_eq!(a, b);
    let diff: f64 = a[2]
        .iter()
        .zip(&c[2])
        .map(|(x, y)| (x - y).abs())
        .sum::<f64>()
        / 1000.0;
    assert!(diff > 0.1, "mean |Δw| {diff}");
}
