//! The optional `[realtime]` table of the estimator config.

use heliwind_estimator::config::{DEFAULT_CONFIG_TOML, EstimatorConfig, WakeMode};

fn without_realtime() -> String {
    let i = DEFAULT_CONFIG_TOML.find("[realtime]").unwrap();
    DEFAULT_CONFIG_TOML[..i].to_owned()
}

#[test]
fn the_shipped_config_asks_for_nothing_privileged_and_waits_for_events() {
    let c = EstimatorConfig::builtin().unwrap();
    assert!(!c.realtime.lock_memory);
    assert_eq!(c.realtime.fifo_priority, None);
    assert_eq!(c.realtime.cpu, None);
    assert_eq!(c.realtime.wake, WakeMode::Event);
}

#[test]
fn the_table_is_optional_and_read_when_present() {
    let c = EstimatorConfig::from_toml_str(&without_realtime(), "no-rt.toml").unwrap();
    assert_eq!(c.realtime, Default::default());
    let text = format!(
        "{}\n[realtime]\nlock_memory = true\nfifo_priority = 80\ncpu = 1\nwake = \"poll\"\n",
        without_realtime()
    );
    let c = EstimatorConfig::from_toml_str(&text, "rt.toml").unwrap();
    assert!(c.realtime.lock_memory);
    assert_eq!(
        (c.realtime.fifo_priority, c.realtime.cpu, c.realtime.wake),
        (Some(80), Some(1), WakeMode::Poll)
    );
}

#[test]
fn a_bad_priority_or_key_is_rejected_naming_it() {
    let text = format!("{}\n[realtime]\nfifo_priority = 120\n", without_realtime());
    let err = EstimatorConfig::from_toml_str(&text, "rt.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("realtime.fifo_priority"), "{err}");
    let text = format!("{}\n[realtime]\nnice = 5\n", without_realtime());
    let err = EstimatorConfig::from_toml_str(&text, "rt.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("realtime.nice"), "{err}");
}
