//! The vehicle-file loader: every rejection of the contract, each with a bad file, and the
//! error names the file, the key and the reason.

use heliwind_shared::vehicle::{DEFAULT_VEHICLE_TOML, Vehicle};

fn good() -> String {
    DEFAULT_VEHICLE_TOML.to_owned()
}

/// Loads `text` from a real file (so the file name appears in the error) and returns the error.
fn rejection(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad-vehicle.toml");
    std::fs::write(&path, text).unwrap();
    let err = Vehicle::load(&path).expect_err("the file must be rejected");
    let msg = err.to_string();
    assert!(
        msg.contains("bad-vehicle.toml"),
        "error does not name the file: {msg}"
    );
    msg
}

fn replace(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "fixture lacks {from}");
    text.replacen(from, to, 1)
}

#[test]
fn the_shipped_default_loads() {
    let v = Vehicle::default_r50().unwrap();
    assert_eq!(v.a[0][0], -0.05046);
    assert_eq!(v.b[2][3], -13.972);
    assert!(v.trim_current.is_none());
}

#[test]
fn a_missing_key_is_rejected() {
    let msg = rejection(&replace(&good(), "current_kg = 50.0\n", ""));
    assert!(
        msg.contains("mass.current_kg") && msg.contains("missing"),
        "{msg}"
    );
}

#[test]
fn a_missing_table_is_rejected() {
    let msg = rejection(&replace(&good(), "[air]\ndensity_kgpm3 = 1.225", ""));
    assert!(msg.contains("air") && msg.contains("missing"), "{msg}");
}

#[test]
fn an_optional_table_needs_all_its_keys() {
    let msg = rejection(&replace(&good(), "blades = 2\n", ""));
    assert!(msg.contains("rotor.blades"), "{msg}");
}

#[test]
fn a_wrong_row_count_is_rejected() {
    let text = replace(
        &good(),
        "  [0, 0, 0, -1, 0, 0, 0, 0, 0, 0, 0, 0, -2.92826],\n]",
        "]",
    );
    let msg = rejection(&text);
    assert!(msg.contains("linear.a") && msg.contains("13 rows"), "{msg}");
}

#[test]
fn a_wrong_column_count_is_rejected() {
    let msg = rejection(&replace(&good(), "[33.07, 0, 0, -3.329]", "[33.07, 0, 0]"));
    assert!(
        msg.contains("linear.b[5]") && msg.contains("4 columns"),
        "{msg}"
    );
}

#[test]
fn a_wrong_vector_length_is_rejected() {
    let msg = rejection(&replace(
        &good(),
        "controls = [0, 0, 0, 0]",
        "controls = [0, 0, 0]",
    ));
    assert!(
        msg.contains("trim.controls") && msg.contains("4 numbers"),
        "{msg}"
    );
}

#[test]
fn a_non_finite_number_is_rejected() {
    let msg = rejection(&replace(&good(), "[-0.05046, 0, 0,", "[nan, 0, 0,"));
    assert!(
        msg.contains("linear.a[0][0]") && msg.contains("finite"),
        "{msg}"
    );
    let msg = rejection(&replace(&good(), "ix = 3.7", "ix = inf"));
    assert!(
        msg.contains("inertia.ix") && msg.contains("finite"),
        "{msg}"
    );
}

#[test]
fn a_non_positive_mass_is_rejected() {
    let msg = rejection(&replace(&good(), "base_kg = 50.0", "base_kg = 0.0"));
    assert!(
        msg.contains("mass.base_kg") && msg.contains("positive"),
        "{msg}"
    );
    let msg = rejection(&replace(&good(), "current_kg = 50.0", "current_kg = -3.0"));
    assert!(
        msg.contains("mass.current_kg") && msg.contains("positive"),
        "{msg}"
    );
}

#[test]
fn a_non_positive_inertia_is_rejected() {
    let msg = rejection(&replace(&good(), "iy = 6.9", "iy = 0"));
    assert!(
        msg.contains("inertia.iy") && msg.contains("positive"),
        "{msg}"
    );
}

#[test]
fn an_inertia_tensor_that_is_not_positive_definite_is_rejected() {
    let msg = rejection(&replace(&good(), "ixz = 0.0", "ixz = 5.0"));
    assert!(
        msg.contains("inertia") && msg.contains("positive definite"),
        "{msg}"
    );
}

#[test]
fn a_negative_delay_is_rejected() {
    let msg = rejection(&replace(
        &good(),
        "delay_s = [0.0, 0.0, 0.0, 0.0]",
        "delay_s = [0.0, -0.01, 0.0, 0.0]",
    ));
    assert!(
        msg.contains("linear.delay_s[1]") && msg.contains("negative"),
        "{msg}"
    );
}

#[test]
fn an_unknown_key_is_rejected() {
    let msg = rejection(&replace(&good(), "ixz = 0.0", "ixz = 0.0\niyz = 0.0"));
    assert!(
        msg.contains("inertia.iyz") && msg.contains("unknown"),
        "{msg}"
    );
    let msg = rejection(&format!("{}\n[extra]\nx = 1\n", good()));
    assert!(msg.contains("extra") && msg.contains("unknown"), "{msg}");
}

#[test]
fn unused_attitude_entries_are_warned_about() {
    let text = replace(
        &good(),
        "[-0.471457, 0.469816, 0, 0, 0, 0, 0, 0, 0,",
        "[-0.471457, 0.469816, 0, 0, 0, 0, 0.5, 0, 0,",
    );
    let v = Vehicle::from_toml_str(&text, "warn.toml").unwrap();
    let w = v.warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(w[0].contains("linear.a[3][6]"), "{w:?}");
}

#[test]
fn a_current_mass_trim_is_read_when_present() {
    let text = format!(
        "{}\n[trim_current]\nstate = [0,0,0, 0,0,0, 0,0,0, 0,0,0,0]\ncontrols = [0, 0, 0, 0.1]\n",
        good()
    );
    let v = Vehicle::from_toml_str(&text, "tc.toml").unwrap();
    assert_eq!(v.trim_current.unwrap().controls[3], 0.1);
}
