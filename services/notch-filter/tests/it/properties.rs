//! Properties of every section the designer accepts: unit gain at DC and Nyquist
//! (notch), stable poles, a notch never amplifies, its centre gain is its depth.

use heliwind_notch_filter::Coefficients;
use proptest::prelude::*;

use crate::common::h_from_coefficients;

/// Poles strictly inside the unit circle (the stability triangle of a biquad).
fn stable(c: &Coefficients) -> bool {
    c.a2.abs() < 1.0 && c.a1.abs() < 1.0 + c.a2
}

proptest! {
    #[test]
    fn notch_is_stable_with_unit_dc_and_nyquist_gain(
        fs in 20.0f64..4000.0,
        centre_frac in 0.001f64..0.499,
        bw_frac in 0.0005f64..0.4999,
        depth_db in prop::option::of(-120.0f64..-0.1),
        probe_frac in 0.0f64..0.5,
    ) {
        let centre = centre_frac * fs;
        let bw = bw_frac * fs;
        let g = depth_db.map_or(0.0, |db| 10f64.powf(db / 20.0));
        let c = Coefficients::notch(fs, centre, bw, g).unwrap();
        prop_assert!(stable(&c), "{c:?}");
        let dc = h_from_coefficients(&c, 0.0, fs);
        let nyq = h_from_coefficients(&c, fs / 2.0, fs);
        prop_assert!((dc.abs() - 1.0).abs() < 1e-9, "DC {dc:?}");
        prop_assert!((nyq.abs() - 1.0).abs() < 1e-9, "Nyquist {nyq:?}");
        let at_centre = h_from_coefficients(&c, centre, fs).abs();
        prop_assert!((at_centre - g).abs() < 1e-9, "centre {at_centre} vs {g}");
        let probe = h_from_coefficients(&c, probe_frac * fs, fs).abs();
        prop_assert!(probe <= 1.0 + 1e-12, "|H| = {probe} at {} Hz", probe_frac * fs);
        // The DC steady state is a fixed point of the section.
        let s = c.steady_state(3.0);
        prop_assert!((c.b0 * 3.0 + s.s1 - 3.0).abs() < 1e-9);
    }

    #[test]
    fn lowpass_is_stable_with_unit_dc_gain_and_minus_3_db_at_cutoff(
        fs in 20.0f64..4000.0,
        cut_frac in 0.001f64..0.499,
    ) {
        let fc = cut_frac * fs;
        let c = Coefficients::lowpass_butterworth(fs, fc).unwrap();
        prop_assert!(stable(&c), "{c:?}");
        prop_assert!((h_from_coefficients(&c, 0.0, fs).abs() - 1.0).abs() < 1e-9);
        prop_assert!(h_from_coefficients(&c, fs / 2.0, fs).abs() < 1e-9);
        let at_cut = h_from_coefficients(&c, fc, fs).abs();
        prop_assert!((at_cut - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9, "{at_cut}");
    }

    #[test]
    fn designer_rejects_what_it_cannot_represent(
        fs in 20.0f64..4000.0,
        over in 0.5f64..3.0,
    ) {
        prop_assert!(Coefficients::notch(fs, over * fs, 1.0, 0.0).is_err());
        prop_assert!(Coefficients::notch(fs, 0.1 * fs, over * fs, 0.0).is_err());
        prop_assert!(Coefficients::lowpass_butterworth(fs, over * fs).is_err());
        prop_assert!(Coefficients::notch(fs, 0.1 * fs, 0.01 * fs, 1.0).is_err());
        prop_assert!(Coefficients::notch(f64::NAN, 1.0, 0.1, 0.0).is_err());
    }
}
