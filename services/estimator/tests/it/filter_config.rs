//! The filter's configuration file: the shipped defaults, strict loading, errors that name the
//! key.

use std::path::Path;

use heliwind_estimator::config::{DEFAULT_CONFIG_TOML, EstimatorConfig, Gate, Group};
use heliwind_estimator::filter::WindFilter;
use heliwind_estimator::model::{MassForm, idx, zidx};
use heliwind_estimator::ukf::{MeasurementSigmas, SigmaSet, chi2_quantile};
use heliwind_shared::vehicle::Vehicle;

fn with(old: &str, new: &str) -> String {
    assert!(DEFAULT_CONFIG_TOML.contains(old), "{old}");
    DEFAULT_CONFIG_TOML.replacen(old, new, 1)
}

fn key_of(text: &str) -> String {
    let err = EstimatorConfig::from_toml_str(text, "test.toml").unwrap_err();
    assert!(err.to_string().starts_with("test.toml: key `"), "{err}");
    err.key().unwrap().to_owned()
}

#[test]
fn the_shipped_file_is_the_builtin_default() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("estimator.toml");
    let from_file = EstimatorConfig::load(&path).unwrap();
    assert_eq!(from_file, EstimatorConfig::builtin().unwrap());
    assert_eq!(EstimatorConfig::load_or_default(None).unwrap(), from_file);
}

#[test]
fn the_alternative_configurations_load_and_build_their_filter() {
    use heliwind_estimator::config::StateModel;
    use heliwind_estimator::filter::AnyFilter;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    for (file, model, states) in [
        ("honest.toml", StateModel::Paper, 16),
        ("accel-bias.toml", StateModel::AccelBias, 19),
    ] {
        let c = EstimatorConfig::load(&dir.join(file)).unwrap();
        assert_eq!(c.filter.state_model, model, "{file}");
        let f = AnyFilter::new(&Vehicle::default_r50().unwrap(), &c.filter).unwrap();
        assert_eq!(f.states(), states, "{file}");
    }
    assert_eq!(
        EstimatorConfig::builtin().unwrap().filter.state_model,
        StateModel::Paper,
        "the paper's 16 states are the default"
    );
}

#[test]
fn the_accel_bias_model_needs_its_calibration_table() {
    let text = with(
        "mass_form = \"physical\"",
        "mass_form = \"physical\"\nmodel = \"accel-bias\"",
    );
    assert_eq!(key_of(&text), "calibration");
}

#[test]
fn the_defaults_are_the_papers_method() {
    let c = EstimatorConfig::builtin().unwrap();
    assert_eq!(c.inputs.imu.name(), "/filtered/imu");
    assert_eq!(c.inputs.ins.name(), "/sensors/ins");
    assert_eq!(c.inputs.air.name(), "/sensors/air");
    assert_eq!(c.inputs.controls.name(), "/fcs/controls");
    let f = &c.filter;
    assert_eq!(f.sigma_set, SigmaSet::Julier { kappa: 1.0 });
    assert_eq!(f.measurement_sigmas, MeasurementSigmas::Propagated);
    assert_eq!(f.mass_form, MassForm::Physical);
    assert_eq!((c.output.estimate_every, c.output.state_every), (1, 1));
    // Attitude is written roll, pitch, yaw; Z has Θ before Φ.
    assert_eq!(f.measurement_std[zidx::PHI], 0.005);
    assert_eq!(f.measurement_std[zidx::THETA], 0.005);
    assert_eq!(f.measurement_std[zidx::PSI], 0.01);
    // P_w(0) lands on the wind states.
    assert_eq!(f.initial_std[idx::WIND], 5.0);
    assert_eq!(f.initial_std[idx::WIND + 2], 2.0);
    // A probability gate becomes the χ² quantile of the group's dof.
    assert_eq!(
        f.gates[Group::Attitude as usize],
        Gate::Threshold(chi2_quantile(3, 0.9999).unwrap())
    );
    assert_eq!(
        f.gates[Group::Pitot as usize],
        Gate::Threshold(chi2_quantile(1, 0.9999).unwrap())
    );
}

#[test]
fn the_imu_topic_can_be_the_raw_one() {
    let c = EstimatorConfig::from_toml_str(
        &with(
            r#"imu_topic = "/filtered/imu""#,
            r#"imu_topic = "/sensors/imu""#,
        ),
        "t",
    )
    .unwrap();
    assert_eq!(c.inputs.imu.name(), "/sensors/imu");
}

#[test]
fn options_parse() {
    let c = EstimatorConfig::from_toml_str(
        &with(
            r#"sigma_points = "julier""#,
            "sigma_points = \"scaled\"\nalpha = 0.5\nbeta = 2.0",
        )
        .replacen(r#"mass_form = "physical""#, r#"mass_form = "paper""#, 1)
        .replacen(
            r#"measurement_sigmas = "propagated""#,
            r#"measurement_sigmas = "redrawn""#,
            1,
        )
        .replacen(
            "velocity = { probability = 0.9999 }",
            "velocity = { threshold = 30.0 }",
            1,
        )
        .replacen("accel = { probability = 0.999999 }", "accel = {}", 1),
        "t",
    )
    .unwrap();
    let f = &c.filter;
    assert_eq!(
        f.sigma_set,
        SigmaSet::MerweScaled {
            alpha: 0.5,
            beta: 2.0,
            kappa: 1.0
        }
    );
    assert_eq!(f.mass_form, MassForm::Paper);
    assert_eq!(f.measurement_sigmas, MeasurementSigmas::Redrawn);
    assert_eq!(f.gates[Group::Velocity as usize], Gate::Threshold(30.0));
    assert_eq!(f.gates[Group::Accel as usize], Gate::Off);
    // And a filter builds from it.
    let filter = WindFilter::new(&Vehicle::default_r50().unwrap(), f).unwrap();
    assert_eq!(filter.mass_form(), MassForm::Paper);
}

#[test]
fn an_unknown_key_is_rejected_with_its_name() {
    assert_eq!(
        key_of(&with(
            "hysteresis_mps = 0.3",
            "hysteresis_mps = 0.3\nhysterisis = 1"
        )),
        "pitot.hysterisis"
    );
    assert_eq!(
        key_of(&format!("{DEFAULT_CONFIG_TOML}\n[extra]\na = 1\n")),
        "extra"
    );
}

#[test]
fn a_missing_key_is_named() {
    assert_eq!(key_of(&with("max_dt_s = 0.5\n", "")), "stage.max_dt_s");
}

#[test]
fn bad_values_are_rejected_with_their_key() {
    let cases = [
        (
            "gyro_std_radps = [0.01, 0.01, 0.01]",
            "gyro_std_radps = [0.01, -0.01, 0.01]",
            "measurement_noise.gyro_std_radps[1]",
        ),
        (
            "gyro_std_radps = [0.01, 0.01, 0.01]",
            "gyro_std_radps = [0.01, 0.01]",
            "measurement_noise.gyro_std_radps",
        ),
        (
            "pitot_std_mps = 0.2",
            "pitot_std_mps = 0.0",
            "measurement_noise.pitot_std_mps",
        ),
        (
            "wind_std_mps = [5.0, 5.0, 2.0]",
            "wind_std_mps = [5.0, 5.0, nan]",
            "initial.wind_std_mps[2]",
        ),
        (
            "wind = [2.0, 2.0, 1.0]",
            "wind = [2.0, -2.0, 1.0]",
            "process_noise.wind[1]",
        ),
        (
            "pitot = { probability = 0.9999 }",
            "pitot = { probability = 1.5 }",
            "gating.pitot.probability",
        ),
        (
            "start_gross_nis_per_row = 100.0",
            "start_gross_nis_per_row = 0.0",
            "gating.start_gross_nis_per_row",
        ),
        (
            "pitot = { probability = 0.9999 }",
            "pitot = { probability = 0.99, threshold = 3.0 }",
            "gating.pitot",
        ),
        (
            "rates = { probability = 0.999999 }",
            "rates = { threshold = -1.0 }",
            "gating.rates.threshold",
        ),
        (
            "max_consecutive_rejections = 25",
            "max_consecutive_rejections = 0",
            "gating.max_consecutive_rejections",
        ),
        (
            "estimate_every = 1",
            "estimate_every = 0",
            "output.estimate_every",
        ),
        (
            r#"imu_topic = "/filtered/imu""#,
            r#"imu_topic = "filtered imu""#,
            "inputs.imu_topic",
        ),
        (
            r#"mass_form = "physical""#,
            r#"mass_form = "heavy""#,
            "model.mass_form",
        ),
        (
            r#"sigma_points = "julier""#,
            r#"sigma_points = "scaled""#,
            "ukf.alpha",
        ),
        ("kappa = 1.0", "kappa = -16.0", "ukf"),
        ("max_dt_s = 0.5", "max_dt_s = 0.0", "stage.max_dt_s"),
        (
            "wind_std_mps = 1.5",
            "wind_std_mps = -1.0",
            "convergence.wind_std_mps",
        ),
    ];
    for (old, new, key) in cases {
        assert_eq!(key_of(&with(old, new)), key, "{new}");
    }
}

#[test]
fn the_gust_model_noise_comes_from_its_table_or_from_the_states_it_stands_for() {
    let c = EstimatorConfig::builtin().unwrap().filter;
    let like = [idx::WIND, idx::WIND + 1, idx::P + 1, idx::P + 2];
    assert_eq!(c.gust_initial_std, like.map(|i| c.initial_std[i]));
    assert_eq!(
        c.gust_per_sqrt_s,
        like.map(|i| c.process_noise_per_sqrt_s[i])
    );
    let table = "\n[gust_model]\ninitial_std = [1.0, 1.0, 0.1, 0.1]\nprocess_noise = [2.0, 2.0, 0.01, 0.0]\n";
    let text = format!("{DEFAULT_CONFIG_TOML}{table}");
    let c = EstimatorConfig::from_toml_str(&text, "test.toml")
        .unwrap()
        .filter;
    assert_eq!(c.gust_initial_std, [1.0, 1.0, 0.1, 0.1]);
    assert_eq!(c.gust_per_sqrt_s, [2.0, 2.0, 0.01, 0.0]);
    let short = format!(
        "{DEFAULT_CONFIG_TOML}{}",
        table.replace("0.1, 0.1]", "0.1]")
    );
    assert_eq!(key_of(&short), "gust_model.initial_std");
    let negative = format!(
        "{DEFAULT_CONFIG_TOML}{}",
        table.replace("0.01, 0.0]", "-0.01, 0.0]")
    );
    assert_eq!(key_of(&negative), "gust_model.process_noise[2]");
}
