//! The configuration `heliwind vibe` recommends is written by the notch filter's own config
//! module: the text loads back to exactly the notches asked for, and a notch the filter cannot
//! make is refused when it is written, not when a deployed filter starts.

use heliwind_notch_filter::NotchConfig;
use heliwind_notch_filter::config::Width;

#[test]
fn the_recommended_toml_loads_back_to_the_notches_asked_for() {
    let asked = [(14.167, 4.0), (28.333, 4.0), (77.917, 6.5)];
    let text = NotchConfig::recommended_toml(200.0, &asked).unwrap();
    let config = NotchConfig::from_toml_str(&text, "notch.toml").unwrap();
    assert_eq!(config.nominal_rate_hz(), 200.0);
    let got: Vec<(f64, f64)> = config
        .notches()
        .iter()
        .map(|n| match n.width {
            Width::Q(q) => (n.centre_hz, q),
            Width::BandwidthHz(b) => panic!("a bandwidth ({b} Hz) where a Q was written"),
        })
        .collect();
    assert_eq!(got, asked);
    assert!(
        config.vehicle().is_none(),
        "fixed notches only: source = \"config\""
    );
}

#[test]
fn a_notch_the_filter_cannot_make_is_refused_when_written() {
    let e = NotchConfig::recommended_toml(200.0, &[(120.0, 4.0)]).unwrap_err();
    assert!(e.to_string().contains("centre_hz"), "{e}");
    assert!(NotchConfig::recommended_toml(200.0, &[(20.0, -1.0)]).is_err());
}
