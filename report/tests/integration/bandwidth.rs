use heliwind_report::{ReferenceChoice, analyse};
use heliwind_report::spectral::BandLimit;

use crate::common::*;

/// The bandwidth of a first-order lag is its corner: the magnitude ratio −10·log10(1 + (ω/ωc)²)
/// reaches −3 dB at 0.998·ωc while the coherence stays 1. The reference is broadband: white
/// noise through a first-order low-pass at 20 rad/s, σ 1 m/s per axis, so it has power well
/// above 2 rad/s.
#[test]
fn an_estimate_lagging_at_two_radps_has_a_two_radps_bandwidth_on_every_axis() {
    let truth = turbulent_wind(600.0, 21, wind_from(8.0, 250.0), [1.0, 1.0, 1.0], 20.0);
    let est = first_order_lag(&truth, 2.0);
    let s = analyse(&capture(&est, Some(&truth), 0.7), ReferenceChoice::Auto).unwrap();
    assert!(s.spectra.evaluated, "{:?}", s.spectra.note);
    assert!(s.spectra.segments >= 8);
    assert_eq!(s.spectra.axes.len(), 6);
    for a in &s.spectra.axes {
        let bw = a.bandwidth_radps.unwrap();
        assert!((bw - 2.0).abs() < 0.1, "{} {}: {bw}", a.frame, a.axis);
        assert_eq!(a.limited_by, Some(BandLimit::RatioLow), "{a:?}");
        let at2 = a.response.iter().find(|p| p.radps == 2.0).unwrap();
        assert!(at2.coherence > 0.95, "{at2:?}");
        // The lag's phase at its corner is −45°.
        assert!((at2.phase_deg + 45.0).abs() < 3.0, "{at2:?}");
    }
}

/// An estimate that is the reference plus independent white noise: the band ends where the noise
/// PSD reaches the reference's, where coherence falls to 0.5 and the ratio rises to +3 dB
/// together. Reference: σ 1 m/s through a first-order low-pass at 5 rad/s, one-sided PSD
/// 20/(ω² + 25) (m/s)²/Hz; noise: white, σ 4 m/s at 200 Hz, 16/100 (m/s)²/Hz. They are equal at
/// ω = 10 rad/s.
#[test]
fn an_estimate_with_white_noise_is_tracked_until_the_noise_reaches_the_wind() {
    let truth = turbulent_wind(600.0, 22, wind_from(8.0, 250.0), [1.0, 1.0, 1.0], 5.0);
    let noise = turbulent_wind(600.0, 23, [0.0; 3], [4.0, 4.0, 4.0], 1.0e4);
    let est: Vec<[f64; 3]> = truth
        .iter()
        .zip(&noise)
        .map(|(a, n)| [a[0] + n[0], a[1] + n[1], a[2] + n[2]])
        .collect();
    let s = analyse(&capture(&est, Some(&truth), 0.7), ReferenceChoice::Auto).unwrap();
    for a in s.spectra.axes.iter().filter(|a| a.frame == "ned") {
        let bw = a.bandwidth_radps.unwrap();
        assert!((bw - 10.0).abs() < 1.5, "{a:?}");
        assert!(
            matches!(a.limited_by, Some(BandLimit::RatioHigh | BandLimit::Coherence)),
            "{a:?}"
        );
    }
}
