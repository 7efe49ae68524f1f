use heliwind_report::spectral::BandLimit;
use heliwind_report::{ReferenceChoice, analyse};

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

/// An estimate that follows the reference below 10 rad/s and is unrelated to it above (the
/// same spectrum, an independent signal): the coherence, not the ratio, ends the band, at
/// 10 rad/s.
#[test]
fn an_estimate_unrelated_to_the_reference_above_ten_radps_is_tracked_to_ten_radps() {
    let truth = turbulent_wind(600.0, 22, wind_from(8.0, 250.0), [1.0, 1.0, 1.0], 20.0);
    let other = turbulent_wind(600.0, 23, wind_from(8.0, 250.0), [1.0, 1.0, 1.0], 20.0);
    let est = spectral_splice(&truth, &other, 10.0);
    let s = analyse(&capture(&est, Some(&truth), 0.7), ReferenceChoice::Auto).unwrap();
    for a in s.spectra.axes.iter().filter(|a| a.frame == "ned") {
        let bw = a.bandwidth_radps.unwrap();
        assert!((bw - 10.0).abs() < 0.5, "{a:?}");
        assert_eq!(a.limited_by, Some(BandLimit::Coherence), "{a:?}");
        let at5 = a.response.iter().find(|p| p.radps == 5.0).unwrap();
        assert!(at5.coherence > 0.95 && at5.ratio_db.abs() < 0.5, "{at5:?}");
        let at20 = a.response.iter().find(|p| p.radps == 20.0).unwrap();
        assert!(
            at20.coherence < 0.2 && at20.ratio_db.abs() < 1.5,
            "{at20:?}"
        );
    }
}
