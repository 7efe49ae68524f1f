use heliwind_report::{AnalysisError, Capture, ReferenceChoice, analyse};

use crate::common::*;

#[test]
fn a_log_shorter_than_the_window_is_reported_as_not_evaluated_instead_of_failing() {
    let truth = turbulent_wind(40.0, 41, wind_from(10.0, 90.0), [0.5; 3], 1.0);
    let s = analyse(&capture(&truth, Some(&truth), 0.0), ReferenceChoice::Auto).unwrap();
    let p = s.primary().unwrap();
    assert!(!p.evaluated);
    assert!(
        p.note
            .as_deref()
            .unwrap()
            .contains("shorter than the 60 s window"),
        "{p:?}"
    );
    let ten = s.sustained.iter().find(|w| w.window_s == 10.0).unwrap();
    assert!(ten.evaluated);
    // Truth at 50 Hz and estimate at 200 Hz sample the same rough signal differently.
    assert!(ten.speed_error_kt.unwrap().rms < 0.01);
    assert!(!s.turbulence.evaluated);
    assert!(s.turbulence.note.is_some());
    assert!(
        s.notes.iter().any(|n| n.contains("60 s average")),
        "{:?}",
        s.notes
    );
    let h = s.headline();
    assert!((2..=4).contains(&h.len()), "{h:?}");
    assert!(h[0].contains("not evaluated"), "{h:?}");
}

#[test]
fn a_very_short_log_still_gets_a_summary() {
    let truth = turbulent_wind(2.0, 42, wind_from(10.0, 90.0), [0.5; 3], 1.0);
    let s = analyse(&capture(&truth, Some(&truth), 0.0), ReferenceChoice::Auto).unwrap();
    assert!(s.sustained.iter().all(|w| !w.evaluated));
    assert!(!s.spectra.evaluated);
    assert!(s.spectra.note.as_deref().unwrap().contains("not evaluated"));
}

#[test]
fn gaps_and_non_finite_samples_are_skipped_and_counted() {
    let truth = turbulent_wind(400.0, 43, wind_from(10.0, 300.0), [0.5; 3], 1.0);
    let mut c = capture(&truth, Some(&truth), 0.0);
    // A 20 s hole in the estimate and 50 NaN estimates.
    let hole = (100.0 * BASE_HZ) as u64 * BASE_NS..(120.0 * BASE_HZ) as u64 * BASE_NS;
    c.records
        .retain(|r| !(r.topic == "/estimate/wind" && hole.contains(&r.log_time)));
    let mut spoiled = 0;
    for r in c.records.iter_mut().filter(|r| r.topic == "/estimate/wind") {
        if let heliwind_shared::capture::AnyMessage::WindEstimate(e) = &mut r.message
            && e.seq % 1000 == 7
            && spoiled < 50
        {
            e.wind_ned_mps[1] = f64::NAN;
            spoiled += 1;
        }
    }
    let s = analyse(&c, ReferenceChoice::Auto).unwrap();
    assert_eq!(s.log.estimate.non_finite_skipped, spoiled);
    assert_eq!(s.log.estimate.gaps, 1);
    assert!((s.log.estimate.longest_gap_s - 20.005).abs() < 0.01);
    assert!(s.notes.iter().any(|n| n.contains("gap")), "{:?}", s.notes);
    let p = s.primary().unwrap();
    assert!(p.evaluated);
    // A perfect estimate with a hole is still perfect where it exists (the averages differ a
    // little where the hole removes part of the estimate's window but not the truth's).
    assert!(p.speed_error_kt.unwrap().rms < 0.2, "{p:?}");
    assert!(s.spectra.evaluated);
    assert!(s.spectra.axes.iter().all(|a| a.bandwidth_radps.is_some()));
}

#[test]
fn a_log_without_an_estimate_is_an_error_naming_the_topic() {
    let e = analyse(&Capture::default(), ReferenceChoice::Auto).unwrap_err();
    assert!(matches!(e, AnalysisError::NoEstimate { .. }));
    assert!(e.to_string().contains("/estimate/wind"));
}

#[test]
fn the_same_log_gives_the_same_summary_twice() {
    let truth = turbulent_wind(150.0, 44, wind_from(10.0, 45.0), [0.5; 3], 1.0);
    let est: Vec<[f64; 3]> = truth.iter().map(|w| rotate_horizontal(*w, 3.0)).collect();
    let c = capture(&est, Some(&truth), 1.0);
    let first = analyse(&c, ReferenceChoice::Auto).unwrap();
    // Two empty summaries would be "the same": this one has an evaluated primary window.
    assert!(first.primary().unwrap().evaluated);
    let a = serde_json::to_string(&first).unwrap();
    let b = serde_json::to_string(&analyse(&c, ReferenceChoice::Auto).unwrap()).unwrap();
    assert_eq!(a, b);
}

#[test]
fn a_six_minute_log_is_analysed() {
    // How fast is a benchmark's question (`cargo bench -p heliwind-report`), not a test's.
    let truth = turbulent_wind(360.0, 45, wind_from(10.0, 45.0), [0.8, 0.8, 0.4], 1.0);
    let c = capture(&truth, Some(&truth), 1.0);
    let s = analyse(&c, ReferenceChoice::Auto).unwrap();
    assert!(s.primary().unwrap().evaluated);
}

#[test]
fn estimates_and_references_outside_the_physical_range_are_skipped_counted_and_never_nan() {
    let truth = turbulent_wind(400.0, 44, wind_from(10.0, 200.0), [0.5; 3], 1.0);
    let mut c = capture(&truth, Some(&truth), 0.0);
    // A diverged filter for a moment, and a reference sensor spike: values whose squares
    // overflow, and one merely far beyond any flyable wind.
    let mut spoiled = 0;
    let mut spiked = 0;
    for (i, r) in c.records.iter_mut().enumerate() {
        match &mut r.message {
            heliwind_shared::capture::AnyMessage::WindEstimate(e) if e.seq % 997 == 3 => {
                e.wind_ned_mps[0] = if spoiled % 2 == 0 { 1e300 } else { -500.0 };
                e.wind_ned_std_mps[2] = -1.0;
                spoiled += 1;
            }
            heliwind_shared::capture::AnyMessage::TruthWind(t) if i % 1001 == 0 => {
                t.wind_ned_mps[1] = 1e200;
                spiked += 1;
            }
            _ => {}
        }
    }
    assert!(spoiled > 10 && spiked > 5);
    let s = analyse(&c, ReferenceChoice::Auto).unwrap();
    assert_eq!(s.log.estimate.out_of_range_skipped, spoiled);
    let reference = s.reference.as_ref().unwrap();
    assert_eq!(reference.series.out_of_range_skipped, spiked);
    assert!(
        s.notes.iter().any(|n| n.contains("beyond ±80 m/s")),
        "{:?}",
        s.notes
    );
    let p = s.primary().unwrap();
    assert!(p.evaluated);
    let speed = p.speed_error_kt.unwrap();
    assert!(speed.rms.is_finite() && speed.rms < 0.2, "{p:?}");
    let i = s.instantaneous.as_ref().unwrap();
    for v in i.ned_rms_error_mps.iter().chain(&i.ned_mean_error_mps) {
        assert!(v.is_finite(), "{i:?}");
    }
}
