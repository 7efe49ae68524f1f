//! Invalid configurations are rejected at load (or at build, for what needs the
//! vehicle), each with a message that names the offending key.

use heliwind_notch_filter::{NotchConfig, NotchFilter};
use heliwind_shared::vehicle::{Rotor, Vehicle};

const BASE: &str = "nominal_rate_hz = 200.0\n";

/// Loads `text` and expects a rejection naming `key`.
fn rejected(text: &str, key: &str) -> String {
    let err =
        NotchConfig::from_toml_str(text, "bad.toml").expect_err(&format!("accepted:\n{text}"));
    let message = err.to_string();
    eprintln!("{message}");
    assert_eq!(err.key(), Some(key), "{message}");
    assert!(message.contains("bad.toml"), "no file name: {message}");
    assert!(message.contains(key), "no key: {message}");
    message
}

#[test]
fn centre_at_or_above_nyquist_is_rejected() {
    let m = rejected(
        &format!("{BASE}[[notch]]\ncentre_hz = 100.0\nq = 4.0\n"),
        "notch[0].centre_hz",
    );
    assert!(m.contains("Nyquist"), "{m}");
    rejected(
        &format!(
            "{BASE}[[notch]]\ncentre_hz = 10.0\nq = 4.0\n[[notch]]\ncentre_hz = 150.0\nq = 4.0\n"
        ),
        "notch[1].centre_hz",
    );
    rejected(
        &format!("{BASE}[lowpass]\ncutoff_hz = 100.0\n"),
        "lowpass.cutoff_hz",
    );
    // The bandwidth must fit below Nyquist too.
    rejected(
        &format!("{BASE}[[notch]]\ncentre_hz = 90.0\nq = 0.5\n"),
        "notch[0].q",
    );
}

#[test]
fn non_positive_width_is_rejected() {
    for q in ["0.0", "-2.0"] {
        rejected(
            &format!("{BASE}[[notch]]\ncentre_hz = 14.0\nq = {q}\n"),
            "notch[0].q",
        );
    }
    rejected(
        &format!("{BASE}[[notch]]\ncentre_hz = 14.0\nbandwidth_hz = 0.0\n"),
        "notch[0].bandwidth_hz",
    );
    rejected(
        &format!("{BASE}source = \"vehicle\"\n[vehicle]\nharmonics = [1]\nq = -1.0\n"),
        "vehicle.q",
    );
}

#[test]
fn non_finite_value_is_rejected() {
    rejected(
        &format!("{BASE}[[notch]]\ncentre_hz = nan\nq = 4.0\n"),
        "notch[0].centre_hz",
    );
    rejected(
        &format!("{BASE}[[notch]]\ncentre_hz = 14.0\nq = inf\n"),
        "notch[0].q",
    );
    rejected(
        &format!("{BASE}[[notch]]\ncentre_hz = 14.0\nq = 4.0\ndepth_db = -inf\n"),
        "notch[0].depth_db",
    );
    rejected(
        "nominal_rate_hz = inf\n[[notch]]\ncentre_hz = 14.0\nq = 4.0\n",
        "nominal_rate_hz",
    );
    rejected(
        &format!("{BASE}rate_tolerance = nan\n[[notch]]\ncentre_hz = 14.0\nq = 4.0\n"),
        "rate_tolerance",
    );
}

#[test]
fn unknown_key_is_rejected() {
    rejected(
        &format!("{BASE}speed = 1.0\n[[notch]]\ncentre_hz = 14.0\nq = 4.0\n"),
        "speed",
    );
    rejected(
        &format!("{BASE}[[notch]]\ncentre_hz = 14.0\nQ = 4.0\n"),
        "notch[0].Q",
    );
    rejected(
        &format!("{BASE}[lowpass]\ncutoff_hz = 40.0\norder = 4\n"),
        "lowpass.order",
    );
    rejected(
        &format!("{BASE}source = \"vehicle\"\n[vehicle]\nharmonics = [1]\nq = 4.0\ntail = true\n"),
        "vehicle.tail",
    );
}

#[test]
fn inconsistent_or_empty_config_is_rejected() {
    rejected(BASE, "notch");
    rejected(
        &format!("{BASE}[[notch]]\ncentre_hz = 14.0\n"),
        "notch[0].q",
    );
    rejected(
        &format!("{BASE}[[notch]]\ncentre_hz = 14.0\nq = 4.0\nbandwidth_hz = 3.0\n"),
        "notch[0].bandwidth_hz",
    );
    rejected(
        &format!("{BASE}[[notch]]\ncentre_hz = 14.0\nq = 4.0\ndepth_db = 0.0\n"),
        "notch[0].depth_db",
    );
    rejected(&format!("{BASE}source = \"vehicle\"\n"), "vehicle");
    rejected(
        &format!("{BASE}[vehicle]\nharmonics = [1]\nq = 4.0\n"),
        "source",
    );
    let v = format!("{BASE}source = \"vehicle\"\n[vehicle]\nq = 4.0\n");
    rejected(&format!("{v}harmonics = [0]\n"), "vehicle.harmonics");
    rejected(&format!("{v}harmonics = [1, 1]\n"), "vehicle.harmonics");
    rejected(&format!("{v}harmonics = []\n"), "vehicle.harmonics");
    rejected(
        &format!("{v}harmonics = [1]\n[vehicle.follow]\nrange = 1.0\nmax_slew_rpm_per_s = 1.0\n"),
        "vehicle.follow.range",
    );
    rejected(
        &format!("{BASE}rate_window = 2\n[lowpass]\ncutoff_hz = 40.0\n"),
        "rate_window",
    );
    rejected(
        &format!("{BASE}rate_tolerance = 0.5\n[lowpass]\ncutoff_hz = 40.0\n"),
        "rate_tolerance",
    );
    rejected("[lowpass]\ncutoff_hz = 40.0\n", "nominal_rate_hz");
}

/// Builds the filter for a config that needs the vehicle and expects a rejection naming `key`.
fn rejected_at_build(text: &str, rotor: Option<&Rotor>, key: &str) {
    let config = NotchConfig::from_toml_str(text, "bad.toml").unwrap();
    let err = NotchFilter::new(&config, rotor).expect_err(&format!("built:\n{text}"));
    let message = err.to_string();
    eprintln!("{message}");
    assert_eq!(err.key(), Some(key), "{message}");
    assert!(
        message.contains(key) && message.contains("bad.toml"),
        "{message}"
    );
}

#[test]
fn vehicle_lines_that_do_not_fit_are_rejected_when_building() {
    let rotor = Vehicle::default_r50().unwrap().rotor.unwrap();
    let v = format!("{BASE}source = \"vehicle\"\n[vehicle]\nq = 4.0\nharmonics = [1]\n");
    // No [rotor] in the vehicle file and the tracker off: nothing could place the notches.
    rejected_at_build(&format!("{v}[tracker]\nenabled = false\n"), None, "source");
    // With the tracker (the default) the same config builds: it finds the lines itself.
    let config = NotchConfig::from_toml_str(&v, "ok.toml").unwrap();
    let filter = NotchFilter::new(&config, None).unwrap();
    assert!(filter.searching());
    // The tail 2/rev of the R-50 is at 155.8 Hz, above Nyquist at 200 Hz.
    rejected_at_build(
        &format!("{v}tail_harmonics = [2]\n"),
        Some(&rotor),
        "vehicle.tail_harmonics",
    );
    // 8/rev = 113 Hz.
    rejected_at_build(
        &format!("{BASE}source = \"vehicle\"\n[vehicle]\nq = 4.0\nharmonics = [1, 8]\n"),
        Some(&rotor),
        "vehicle.harmonics",
    );
    // Following up to +30 % would take the tail 1/rev (77.9 Hz) to 101 Hz.
    rejected_at_build(
        &format!(
            "{v}tail_harmonics = [1]\n[vehicle.follow]\nrange = 0.3\nmax_slew_rpm_per_s = 100.0\n"
        ),
        Some(&rotor),
        "vehicle.follow.range",
    );
}

#[test]
fn invalid_tracker_keys_are_rejected_naming_the_key() {
    let v = format!("{BASE}source = \"vehicle\"\n[vehicle]\nq = 4.0\nharmonics = [1]\n[tracker]\n");
    for (line, key) in [
        ("min_hz = 0.0", "tracker.min_hz"),
        ("min_hz = 95.0", "tracker.min_hz"),
        ("max_rate_fraction = 0.5", "tracker.max_rate_fraction"),
        ("count = 0", "tracker.count"),
        ("count = 9", "tracker.count"),
        ("q = -1.0", "tracker.q"),
        ("margin_db = 0.0", "tracker.margin_db"),
        ("tonality_db = -3.0", "tracker.tonality_db"),
        ("fft_size = 100", "tracker.fft_size"),
        ("fft_size = 32", "tracker.fft_size"),
        ("hop = 3", "tracker.hop"),
        ("confirm = 0", "tracker.confirm"),
        ("release_s = 0.0", "tracker.release_s"),
        ("search_s = -1.0", "tracker.search_s"),
        (
            "cross_check_tolerance = 0.5",
            "tracker.cross_check_tolerance",
        ),
        ("depth_db = 3.0", "tracker.depth_db"),
    ] {
        rejected(&format!("{v}{line}\n"), key);
    }
    rejected(&format!("{v}bogus = 1\n"), "tracker.bogus");
    rejected(
        &format!("{BASE}source = \"tracker\"\n[tracker]\nenabled = false\n"),
        "tracker.enabled",
    );
}
