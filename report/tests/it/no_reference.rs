use heliwind_report::markdown;
use heliwind_report::{AnalysisError, ReferenceChoice, analyse};

use crate::common::*;

#[test]
fn a_log_without_a_reference_reports_the_estimate_alone_and_says_so() {
    let wind = turbulent_wind(200.0, 31, wind_from(15.0, 200.0), [0.5, 0.5, 0.3], 1.0);
    let s = analyse(&capture(&wind, None, 0.0), ReferenceChoice::Auto).unwrap();
    assert!(s.reference.is_none());
    let json: serde_json::Value = serde_json::to_value(&s).unwrap();
    assert!(json.get("reference").unwrap().is_null(), "{json}");
    assert!(
        s.reference_note.contains("no reference"),
        "{}",
        s.reference_note
    );
    let md = markdown::render(&s);
    assert!(md.contains("No reference"), "{md}");
    assert!(md.contains("estimate alone"), "{md}");
    // The estimate's own numbers are still there.
    let p = s.primary().unwrap();
    assert!(p.evaluated);
    assert!(p.speed_error_kt.is_none() && p.direction_error_deg.is_none());
    let w = p.estimate_final.unwrap();
    assert!((w.speed_kt - 15.0).abs() < 0.5, "{w:?}");
    assert!((w.direction_from_deg - 200.0).abs() < 3.0, "{w:?}");
    assert!(s.spectra.evaluated);
    assert!(s.spectra.axes.iter().all(|a| a.bandwidth_radps.is_none()));
    assert!(s.turbulence.evaluated);
    assert!(
        s.turbulence
            .axes
            .iter()
            .all(|a| a.reference_mean_sigma_mps.is_none())
    );
    assert!(s.instantaneous.is_none());
    let h = s.headline();
    assert!((2..=4).contains(&h.len()), "{h:?}");
    assert!(h.iter().any(|l| l.contains("no reference")), "{h:?}");
}

#[test]
fn an_explicitly_chosen_reference_that_is_absent_is_an_error() {
    let wind = turbulent_wind(30.0, 32, wind_from(5.0, 10.0), [0.1; 3], 1.0);
    let c = capture(&wind, None, 0.0);
    let e = analyse(&c, ReferenceChoice::Anemometer).unwrap_err();
    assert!(matches!(e, AnalysisError::MissingReference { .. }), "{e}");
    assert!(e.to_string().contains("/reference/anemometer"));
    let e = analyse(&c, ReferenceChoice::Truth).unwrap_err();
    assert!(e.to_string().contains("/truth/wind"));
}

#[test]
fn reference_choices_parse_from_the_command_line_words() {
    assert_eq!(
        "truth".parse::<ReferenceChoice>(),
        Ok(ReferenceChoice::Truth)
    );
    assert_eq!(
        "anemometer".parse::<ReferenceChoice>(),
        Ok(ReferenceChoice::Anemometer)
    );
    assert_eq!("auto".parse::<ReferenceChoice>(), Ok(ReferenceChoice::Auto));
    assert!(
        "gps"
            .parse::<ReferenceChoice>()
            .unwrap_err()
            .contains("truth")
    );
}
