use heliwind_wind_stats::WindStatsConfig;

fn rejected(toml: &str) -> (Option<String>, String) {
    let err = WindStatsConfig::from_toml_str(toml, "bad.toml")
        .expect_err("a bad configuration is rejected");
    (err.key().map(str::to_owned), err.to_string())
}

#[test]
fn the_shipped_file_is_the_default_configuration() {
    let shipped = include_str!("../../wind-stats.toml");
    assert_eq!(shipped, heliwind_wind_stats::config::DEFAULT_CONFIG_TOML);
    let c = WindStatsConfig::from_toml_str(shipped, "wind-stats.toml").unwrap();
    assert_eq!(c, WindStatsConfig::default());
    assert_eq!(c.windows_s(), [60.0, 10.0, 120.0, 600.0]);
    assert_eq!(c.report_rate_hz(), 1.0);
    assert_eq!(c.ring_capacity(), 240_001);
}

#[test]
fn an_empty_file_gives_the_defaults() {
    let c = WindStatsConfig::from_toml_str("", "empty.toml").unwrap();
    assert_eq!(c, WindStatsConfig::default());
}

#[test]
fn bad_values_are_rejected_naming_the_key() {
    for (toml, key) in [
        ("report_rate_hz = 0.0", "report_rate_hz"),
        ("report_rate_hz = 10.5", "report_rate_hz"),
        ("report_rate_hz = nan", "report_rate_hz"),
        ("primary_window_s = 0.0", "primary_window_s"),
        ("primary_window_s = -60.0", "primary_window_s"),
        ("primary_window_s = inf", "primary_window_s"),
        ("primary_window_s = 7200.0", "primary_window_s"),
        ("extra_windows_s = [10.0, -5.0]", "extra_windows_s[1]"),
        ("extra_windows_s = [10.0, 60.0]", "extra_windows_s[1]"),
        (
            "extra_windows_s = [1.0,2.0,3.0,4.0,5.0,6.0,7.0,8.0,9.0]",
            "extra_windows_s",
        ),
        ("max_input_rate_hz = 0.0", "max_input_rate_hz"),
        (
            "max_input_rate_hz = 9000.0\nextra_windows_s = [3600.0]",
            "max_input_rate_hz",
        ),
        ("calm_speed_mps = -0.1", "calm_speed_mps"),
        ("report_rate = 1.0", "report_rate"),
        ("report_rate_hz = \"fast\"", "report_rate_hz"),
        ("clear_on_reinit = 1", "clear_on_reinit"),
    ] {
        let (got, message) = rejected(toml);
        assert_eq!(got.as_deref(), Some(key), "{toml}: {message}");
        assert!(
            message.contains(key) && message.contains("bad.toml"),
            "{message}"
        );
    }
}

#[test]
fn a_ten_hertz_rate_and_custom_windows_are_accepted() {
    let c = WindStatsConfig::from_toml_str(
        "report_rate_hz = 10.0\nprimary_window_s = 30.0\nextra_windows_s = [120.0]\nmax_input_rate_hz = 200.0\n",
        "ok.toml",
    )
    .unwrap();
    assert_eq!(c.windows_s(), [30.0, 120.0]);
    assert_eq!(c.ring_capacity(), 24_001);
}
