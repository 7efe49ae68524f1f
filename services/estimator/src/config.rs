//! The estimator's configuration file (TOML): filter tuning (the paper's `Q`, `R`, `P0`,
//! `P_w(0)` of Eqs. 26 and the initialisation step, the sigma-point set of Eqs. 30–32), the
//! robustness options beyond the paper (χ² gates, Pitot minimum airspeed), the input topics
//! and the output decimation.
//!
//! Loading is strict and two-stage, like every heliwind configuration: the raw serde types
//! mirror the file (`deny_unknown_fields`, every key required except where noted), then
//! `EstimatorConfig::validate` checks values and produces the types the code uses; errors
//! name the file and the key. The shipped default `estimator.toml` is embedded
//! ([`DEFAULT_CONFIG_TOML`]) and is what [`EstimatorConfig::builtin`] returns; its comments
//! give the reasoning behind each number.
//!
//! Standard deviations are written as 1σ in the unit of the state or measurement; process
//! noise is a continuous-time density written as 1σ growth per √s, so the covariance added
//! over a filter step of `dt` seconds is `Q = diag(q²)·dt` whatever the IMU rate.

use std::path::Path;

use heliwind_shared::config::{self, ConfigError};
use heliwind_shared::messages::{Air, Controls, Imu, Ins};
use heliwind_shared::topics::{self, Topic};
use nalgebra::SVector;
use serde::Deserialize;

use crate::model::{MassForm, N, NZ, idx, zidx};
use crate::ukf::{MeasurementSigmas, SigmaPoints, SigmaSet, chi2_quantile, sigma_count};

/// The shipped default configuration (`services/estimator/estimator.toml`).
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../estimator.toml");
/// The name under which errors refer to the built-in default configuration.
pub const DEFAULT_CONFIG_ORIGIN: &str = "services/estimator/estimator.toml (built in)";

/// Measurement groups that are fused and gated together.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    /// Gyro P Q R (every step).
    Rates = 0,
    /// Accelerometer a_x a_y a_z (every step).
    Accel = 1,
    /// INS attitude Θ Φ Ψ.
    Attitude = 2,
    /// Pitot airspeed V_i.
    Pitot = 3,
    /// INS velocity V_N V_E V_D.
    Velocity = 4,
}

/// Number of measurement groups.
pub const GROUPS: usize = 5;

impl Group {
    /// All groups, in index order.
    pub const ALL: [Group; GROUPS] = [
        Group::Rates,
        Group::Accel,
        Group::Attitude,
        Group::Pitot,
        Group::Velocity,
    ];

    /// The measurement rows `(first, count)` of the group in Z.
    pub const fn rows(self) -> (usize, usize) {
        match self {
            Group::Rates => (zidx::RATES, 3),
            Group::Accel => (zidx::ACCEL, 3),
            Group::Attitude => (zidx::THETA, 3),
            Group::Pitot => (zidx::PITOT, 1),
            Group::Velocity => (zidx::VEL, 3),
        }
    }

    /// The group's name as the configuration file writes it.
    pub const fn name(self) -> &'static str {
        match self {
            Group::Rates => "rates",
            Group::Accel => "accel",
            Group::Attitude => "attitude",
            Group::Pitot => "pitot",
            Group::Velocity => "velocity",
        }
    }
}

/// A χ² innovation gate of one group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gate {
    /// Every sample of the group is fused.
    Off,
    /// A sample whose group NIS exceeds this value is rejected.
    Threshold(f64),
}

/// The Pitot's floor when the file has no `[pitot] floor_mps`: where a typical Pitot still
/// reads, m/s.
pub const DEFAULT_PITOT_FLOOR_MPS: f64 = 1.0;

/// Which augmented state the filter estimates (`[model] model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StateModel {
    /// The paper's 16 states `[U V W P Q R Φ Θ Ψ β1c β1s κ1c κ1s W_N W_E W_D]`.
    #[default]
    Paper,
    /// The paper's 16 states and the accelerometer biases `[b_ax b_ay b_az]` (body FRD, m/s²),
    /// 19 states: a body-fixed constant the heading changes separate from the earth-fixed wind
    /// (docs/estimator-v2.md).
    AccelBias,
}

/// The validated filter configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterConfig {
    /// Which states are estimated.
    pub state_model: StateModel,
    /// Initial 1σ of the accelerometer biases (with [`StateModel::AccelBias`]), body FRD, m/s².
    pub accel_bias_std_mps2: [f64; 3],
    /// Random-walk density of the accelerometer biases, 1σ growth per √s, body FRD,
    /// (m/s²)/√s.
    pub accel_bias_per_sqrt_s: [f64; 3],
    /// Initial 1σ of the gust-model states `[u_g v_g q_g r_g]` (used when the vehicle has a
    /// `[gust]` table), m/s, m/s, rad/s, rad/s.
    pub gust_initial_std: [f64; 4],
    /// Process-noise density of the gust-model states, 1σ growth per √s.
    pub gust_per_sqrt_s: [f64; 4],
    /// How the aerodynamic force accounts for the current mass (Eq. 18).
    pub mass_form: MassForm,
    /// Sigma-point set (Eqs. 30–32: Julier κ = 1 by default).
    pub sigma_set: SigmaSet,
    /// Which sigma points predict the measurement (Eq. 33: the propagated ones by default).
    pub measurement_sigmas: MeasurementSigmas,
    /// Initial 1σ of each augmented state; the wind entries are P_w(0). SI units of the state.
    pub initial_std: SVector<f64, N>,
    /// Process-noise density per state, 1σ growth per √s (`Q = diag(q²)·dt`).
    pub process_noise_per_sqrt_s: SVector<f64, N>,
    /// Measurement 1σ per row of Z, in the row's unit.
    pub measurement_std: SVector<f64, NZ>,
    /// Gate of each group, indexed by [`Group`].
    pub gates: [Gate; GROUPS],
    /// After this many consecutive rejections of a group, its samples are fused until one
    /// passes the gate again (a gate must never lock a group out).
    pub max_consecutive_rejections: u32,
    /// No gating for this long after a (re)initialisation, s.
    pub ungated_after_start_s: f64,
    /// During that start, a group's sample is still refused when its NIS per row exceeds
    /// this (a gross error, not a measurement: 100 is a 10σ sample); `None`: every sample is
    /// fused during the start. Groups whose gate is off (`{}`) are never refused.
    pub start_gross_nis_per_row: Option<f64>,
    /// The Pitot is fused only while the predicted airspeed is at least this (with
    /// hysteresis), m/s.
    pub pitot_min_airspeed_mps: f64,
    /// A measured airspeed below this is not fused: below it the sensor does not read, m/s.
    /// Without `[pitot] floor_mps` in the file, [`DEFAULT_PITOT_FLOOR_MPS`] (or the minimum
    /// airspeed, if that is lower).
    pub pitot_floor_mps: f64,
    /// Once fusing, the Pitot stops only below `pitot_min_airspeed_mps − hysteresis`, m/s.
    pub pitot_hysteresis_mps: f64,
    /// The estimate is converged while every wind 1σ is below this, m/s.
    pub converged_wind_std_mps: f64,
}

/// Input topics of the estimator, checked against the topic table: the IMU after the notch
/// filter or raw, and the pipeline's only INS, air-data and control topics.
#[derive(Debug, Clone, Copy)]
pub struct InputTopics {
    /// IMU topic: `/filtered/imu` (after the notch filter) or `/sensors/imu`.
    pub imu: Topic<Imu>,
    /// INS topic.
    pub ins: Topic<Ins>,
    /// Air-data topic.
    pub air: Topic<Air>,
    /// Controls topic.
    pub controls: Topic<Controls>,
}

impl PartialEq for InputTopics {
    fn eq(&self, other: &Self) -> bool {
        [
            self.imu.name(),
            self.ins.name(),
            self.air.name(),
            self.controls.name(),
        ] == [
            other.imu.name(),
            other.ins.name(),
            other.air.name(),
            other.controls.name(),
        ]
    }
}

/// Output decimation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputDecimation {
    /// Publish a `WindEstimate` every this many filter steps (1 = every step).
    pub estimate_every: u32,
    /// Publish an `EstimatorState` every this many filter steps (1 = every step).
    pub state_every: u32,
}

/// Input handling of the stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageConfig {
    /// An IMU interval longer than this re-initialises the filter instead of predicting, s.
    pub max_dt_s: f64,
    /// A control history whose newest sample is older than this (at the delayed time) is
    /// stale: the control is held and flagged, s.
    pub control_stale_s: f64,
    /// An INS or Pitot sample older than this at the first IMU step that reaches it is
    /// dropped instead of fused, s.
    pub max_measurement_age_s: f64,
}

/// The whole validated estimator configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorConfig {
    /// Input topics.
    pub inputs: InputTopics,
    /// Output decimation.
    pub output: OutputDecimation,
    /// Filter tuning.
    pub filter: FilterConfig,
    /// Stage input handling.
    pub stage: StageConfig,
    /// Real-time habits of the service process (the optional `[realtime]` table).
    pub realtime: RealtimeConfig,
}

/// How the estimator process waits for its inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WakeMode {
    /// Sleep in a WaitSet until the IMU topic's event arrives (the default).
    #[default]
    Event,
    /// Busy-poll the inputs: only on a core dedicated to the estimator.
    Poll,
}

/// The optional `[realtime]` table: what the service asks the system for at start-up. A
/// refusal (no privilege, no such CPU) is a warning, not a failure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RealtimeConfig {
    /// Lock all memory (mlockall) and pre-fault the stack.
    #[serde(default)]
    pub lock_memory: bool,
    /// SCHED_FIFO priority, 1–99.
    #[serde(default)]
    pub fifo_priority: Option<i32>,
    /// The CPU to pin the process to.
    #[serde(default)]
    pub cpu: Option<usize>,
    /// Event wake-up or polling.
    #[serde(default)]
    pub wake: WakeMode,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    inputs: RawInputs,
    output: RawOutput,
    model: RawModel,
    ukf: RawUkf,
    initial: RawInitial,
    process_noise: RawProcessNoise,
    measurement_noise: RawMeasurementNoise,
    gating: RawGating,
    pitot: RawPitot,
    convergence: RawConvergence,
    stage: RawStage,
    #[serde(default)]
    realtime: RealtimeConfig,
    #[serde(default)]
    calibration: Option<RawCalibration>,
    #[serde(default)]
    gust_model: Option<RawGustModel>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGustModel {
    initial_std: Vec<f64>,
    process_noise: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInputs {
    imu_topic: String,
    ins_topic: String,
    air_topic: String,
    controls_topic: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    estimate_every: u32,
    state_every: u32,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
enum RawMassForm {
    Physical,
    Paper,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    mass_form: RawMassForm,
    #[serde(default)]
    model: Option<RawStateModel>,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum RawStateModel {
    Paper,
    AccelBias,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCalibration {
    accel_bias_std_mps2: Vec<f64>,
    accel_bias_per_sqrt_s: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
enum RawSigmaPoints {
    Julier,
    Scaled,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
enum RawMeasurementSigmas {
    Propagated,
    Redrawn,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawUkf {
    sigma_points: RawSigmaPoints,
    kappa: f64,
    alpha: Option<f64>,
    beta: Option<f64>,
    measurement_sigmas: RawMeasurementSigmas,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    velocity_std_mps: Vec<f64>,
    rates_std_radps: Vec<f64>,
    attitude_std_rad: Vec<f64>,
    flapping_std_rad: Vec<f64>,
    wind_std_mps: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProcessNoise {
    velocity: Vec<f64>,
    rates: Vec<f64>,
    attitude: Vec<f64>,
    flapping: Vec<f64>,
    wind: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMeasurementNoise {
    gyro_std_radps: Vec<f64>,
    accel_std_mps2: Vec<f64>,
    attitude_std_rad: Vec<f64>,
    pitot_std_mps: f64,
    velocity_std_mps: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGate {
    probability: Option<f64>,
    threshold: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGating {
    max_consecutive_rejections: u32,
    ungated_after_start_s: f64,
    #[serde(default)]
    start_gross_nis_per_row: Option<f64>,
    rates: RawGate,
    accel: RawGate,
    attitude: RawGate,
    pitot: RawGate,
    velocity: RawGate,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPitot {
    min_airspeed_mps: f64,
    hysteresis_mps: f64,
    #[serde(default)]
    floor_mps: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConvergence {
    wind_std_mps: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStage {
    max_dt_s: f64,
    control_stale_s: f64,
    max_measurement_age_s: f64,
}

/// Checks a fixed-length list of finite numbers that must be positive (or non-negative).
fn numbers<const K: usize>(
    file: &str,
    key: &str,
    values: &[f64],
    allow_zero: bool,
) -> Result<[f64; K], ConfigError> {
    let out: [f64; K] = values.try_into().map_err(|_| {
        ConfigError::invalid(
            file,
            key,
            format!("needs {K} numbers, got {}", values.len()),
        )
    })?;
    config::require_finite(file, key, &out)?;
    for (i, v) in out.iter().enumerate() {
        if *v < 0.0 || (!allow_zero && *v == 0.0) {
            let what = if allow_zero {
                "must not be negative"
            } else {
                "must be positive"
            };
            let key = if K > 1 {
                format!("{key}[{i}]")
            } else {
                key.to_owned()
            };
            return Err(ConfigError::invalid(file, key, format!("{what} (got {v})")));
        }
    }
    Ok(out)
}

fn scalar(file: &str, key: &str, value: f64, allow_zero: bool) -> Result<f64, ConfigError> {
    Ok(numbers::<1>(file, key, &[value], allow_zero)?[0])
}

/// The topic of `candidates` named `value`, or an error naming the key and what it may be.
fn topic<T: heliwind_shared::messages::Message>(
    file: &str,
    key: &str,
    value: &str,
    candidates: &[Topic<T>],
) -> Result<Topic<T>, ConfigError> {
    candidates
        .iter()
        .copied()
        .find(|t| t.name() == value)
        .ok_or_else(|| {
            let names: Vec<_> = candidates
                .iter()
                .map(|t| format!("`{}`", t.name()))
                .collect();
            ConfigError::invalid(
                file,
                key,
                format!(
                    "`{value}`: the pipeline carries this input only on {}",
                    names.join(" or ")
                ),
            )
        })
}

fn gate(file: &str, group: Group, raw: &RawGate) -> Result<Gate, ConfigError> {
    let key = format!("gating.{}", group.name());
    let (_, dof) = group.rows();
    match (raw.probability, raw.threshold) {
        (None, None) => Ok(Gate::Off),
        (Some(_), Some(_)) => Err(ConfigError::invalid(
            file,
            key,
            "give either `probability` or `threshold`, not both",
        )),
        (Some(p), None) => {
            let key = format!("{key}.probability");
            if !(p > 0.0 && p < 1.0) {
                return Err(ConfigError::invalid(
                    file,
                    key,
                    format!("must be strictly between 0 and 1 (got {p})"),
                ));
            }
            let t = chi2_quantile(dof, p)
                .map_err(|e| ConfigError::invalid(file, key.as_str(), e.to_string()))?;
            Ok(Gate::Threshold(t))
        }
        (None, Some(t)) => Ok(Gate::Threshold(scalar(
            file,
            &format!("{key}.threshold"),
            t,
            false,
        )?)),
    }
}

impl EstimatorConfig {
    /// Loads and validates a configuration file.
    pub fn load(path: &Path) -> Result<EstimatorConfig, ConfigError> {
        let raw: RawConfig = config::load_toml(path)?;
        EstimatorConfig::validate(raw, &path.display().to_string())
    }

    /// Parses and validates configuration TOML; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<EstimatorConfig, ConfigError> {
        let raw: RawConfig = config::parse_toml(text, origin)?;
        EstimatorConfig::validate(raw, origin)
    }

    /// The shipped default configuration.
    pub fn builtin() -> Result<EstimatorConfig, ConfigError> {
        EstimatorConfig::from_toml_str(DEFAULT_CONFIG_TOML, DEFAULT_CONFIG_ORIGIN)
    }

    /// The file at `path`, or the built-in default when `path` is `None`.
    pub fn load_or_default(path: Option<&Path>) -> Result<EstimatorConfig, ConfigError> {
        match path {
            Some(path) => EstimatorConfig::load(path),
            None => EstimatorConfig::builtin(),
        }
    }

    fn validate(raw: RawConfig, file: &str) -> Result<EstimatorConfig, ConfigError> {
        let inputs = InputTopics {
            imu: topic(
                file,
                "inputs.imu_topic",
                &raw.inputs.imu_topic,
                &[topics::FILTERED_IMU, topics::SENSORS_IMU],
            )?,
            ins: topic(
                file,
                "inputs.ins_topic",
                &raw.inputs.ins_topic,
                &[topics::SENSORS_INS],
            )?,
            air: topic(
                file,
                "inputs.air_topic",
                &raw.inputs.air_topic,
                &[topics::SENSORS_AIR],
            )?,
            controls: topic(
                file,
                "inputs.controls_topic",
                &raw.inputs.controls_topic,
                &[topics::FCS_CONTROLS],
            )?,
        };
        for (key, value) in [
            ("output.estimate_every", raw.output.estimate_every),
            ("output.state_every", raw.output.state_every),
        ] {
            if value == 0 {
                return Err(ConfigError::invalid(file, key, "must be at least 1"));
            }
        }
        let output = OutputDecimation {
            estimate_every: raw.output.estimate_every,
            state_every: raw.output.state_every,
        };

        let mass_form = match raw.model.mass_form {
            RawMassForm::Physical => MassForm::Physical,
            RawMassForm::Paper => MassForm::Paper,
        };
        let state_model = match raw.model.model {
            None | Some(RawStateModel::Paper) => StateModel::Paper,
            Some(RawStateModel::AccelBias) => StateModel::AccelBias,
        };
        let (accel_bias_std_mps2, accel_bias_per_sqrt_s) = match (&raw.calibration, state_model) {
            (Some(c), _) => (
                numbers::<3>(
                    file,
                    "calibration.accel_bias_std_mps2",
                    &c.accel_bias_std_mps2,
                    false,
                )?,
                numbers::<3>(
                    file,
                    "calibration.accel_bias_per_sqrt_s",
                    &c.accel_bias_per_sqrt_s,
                    true,
                )?,
            ),
            (None, StateModel::Paper) => ([0.0; 3], [0.0; 3]),
            (None, StateModel::AccelBias) => {
                return Err(ConfigError::invalid(
                    file,
                    "calibration",
                    "model = \"accel-bias\" needs the [calibration] table",
                ));
            }
        };
        let kappa = raw.ukf.kappa;
        config::require_finite(file, "ukf.kappa", &[kappa])?;
        let sigma_set = match raw.ukf.sigma_points {
            RawSigmaPoints::Julier => SigmaSet::Julier { kappa },
            RawSigmaPoints::Scaled => {
                let alpha = raw.ukf.alpha.ok_or_else(|| {
                    ConfigError::invalid(file, "ukf.alpha", "the scaled set needs `alpha`")
                })?;
                let beta = raw.ukf.beta.ok_or_else(|| {
                    ConfigError::invalid(file, "ukf.beta", "the scaled set needs `beta`")
                })?;
                config::require_finite(file, "ukf.alpha", &[alpha])?;
                config::require_finite(file, "ukf.beta", &[beta])?;
                SigmaSet::MerweScaled { alpha, beta, kappa }
            }
        };
        SigmaPoints::<N, { sigma_count(N) }>::new(sigma_set)
            .map_err(|e| ConfigError::invalid(file, "ukf", e.to_string()))?;
        let measurement_sigmas = match raw.ukf.measurement_sigmas {
            RawMeasurementSigmas::Propagated => MeasurementSigmas::Propagated,
            RawMeasurementSigmas::Redrawn => MeasurementSigmas::Redrawn,
        };

        let i = &raw.initial;
        let initial_std = state_vector(
            numbers::<3>(file, "initial.velocity_std_mps", &i.velocity_std_mps, false)?,
            numbers::<3>(file, "initial.rates_std_radps", &i.rates_std_radps, false)?,
            numbers::<3>(file, "initial.attitude_std_rad", &i.attitude_std_rad, false)?,
            numbers::<4>(file, "initial.flapping_std_rad", &i.flapping_std_rad, false)?,
            numbers::<3>(file, "initial.wind_std_mps", &i.wind_std_mps, false)?,
        );
        let q = &raw.process_noise;
        let process_noise_per_sqrt_s = state_vector(
            numbers::<3>(file, "process_noise.velocity", &q.velocity, true)?,
            numbers::<3>(file, "process_noise.rates", &q.rates, true)?,
            numbers::<3>(file, "process_noise.attitude", &q.attitude, true)?,
            numbers::<4>(file, "process_noise.flapping", &q.flapping, true)?,
            numbers::<3>(file, "process_noise.wind", &q.wind, true)?,
        );
        let like = [idx::WIND, idx::WIND + 1, idx::P + 1, idx::P + 2];
        let (gust_initial_std, gust_per_sqrt_s) = match &raw.gust_model {
            Some(g) => (
                numbers::<4>(file, "gust_model.initial_std", &g.initial_std, false)?,
                numbers::<4>(file, "gust_model.process_noise", &g.process_noise, true)?,
            ),
            None => (
                // As uncertain, and as fast-varying, as what each stands for: u_g and v_g
                // settle at −(the body wind), q_g and r_g act as pitch and yaw rates
                // (docs/gust-model.md has what other values measured).
                like.map(|i| initial_std[i]),
                like.map(|i| process_noise_per_sqrt_s[i]),
            ),
        };
        let r = &raw.measurement_noise;
        let gyro = numbers::<3>(
            file,
            "measurement_noise.gyro_std_radps",
            &r.gyro_std_radps,
            false,
        )?;
        let accel = numbers::<3>(
            file,
            "measurement_noise.accel_std_mps2",
            &r.accel_std_mps2,
            false,
        )?;
        let attitude = numbers::<3>(
            file,
            "measurement_noise.attitude_std_rad",
            &r.attitude_std_rad,
            false,
        )?;
        let pitot = scalar(
            file,
            "measurement_noise.pitot_std_mps",
            r.pitot_std_mps,
            false,
        )?;
        let velocity = numbers::<3>(
            file,
            "measurement_noise.velocity_std_mps",
            &r.velocity_std_mps,
            false,
        )?;
        let mut measurement_std = SVector::<f64, NZ>::zeros();
        for k in 0..3 {
            measurement_std[zidx::RATES + k] = gyro[k];
            measurement_std[zidx::ACCEL + k] = accel[k];
            measurement_std[zidx::VEL + k] = velocity[k];
        }
        // The file writes attitude as the INS does (roll, pitch, yaw); Z has Θ before Φ.
        measurement_std[zidx::PHI] = attitude[0];
        measurement_std[zidx::THETA] = attitude[1];
        measurement_std[zidx::PSI] = attitude[2];
        measurement_std[zidx::PITOT] = pitot;

        let g = &raw.gating;
        if g.max_consecutive_rejections == 0 {
            return Err(ConfigError::invalid(
                file,
                "gating.max_consecutive_rejections",
                "must be at least 1",
            ));
        }
        let gates = [
            gate(file, Group::Rates, &g.rates)?,
            gate(file, Group::Accel, &g.accel)?,
            gate(file, Group::Attitude, &g.attitude)?,
            gate(file, Group::Pitot, &g.pitot)?,
            gate(file, Group::Velocity, &g.velocity)?,
        ];
        let ungated_after_start_s = scalar(
            file,
            "gating.ungated_after_start_s",
            g.ungated_after_start_s,
            true,
        )?;
        let start_gross_nis_per_row = g
            .start_gross_nis_per_row
            .map(|v| scalar(file, "gating.start_gross_nis_per_row", v, false))
            .transpose()?;

        let pitot_min_airspeed_mps = scalar(
            file,
            "pitot.min_airspeed_mps",
            raw.pitot.min_airspeed_mps,
            true,
        )?;
        let pitot_hysteresis_mps =
            scalar(file, "pitot.hysteresis_mps", raw.pitot.hysteresis_mps, true)?;
        let pitot_floor_mps = match raw.pitot.floor_mps {
            Some(v) => scalar(file, "pitot.floor_mps", v, true)?,
            None => DEFAULT_PITOT_FLOOR_MPS.min(pitot_min_airspeed_mps),
        };
        let converged_wind_std_mps = scalar(
            file,
            "convergence.wind_std_mps",
            raw.convergence.wind_std_mps,
            false,
        )?;

        let stage = StageConfig {
            max_dt_s: scalar(file, "stage.max_dt_s", raw.stage.max_dt_s, false)?,
            control_stale_s: scalar(
                file,
                "stage.control_stale_s",
                raw.stage.control_stale_s,
                false,
            )?,
            max_measurement_age_s: scalar(
                file,
                "stage.max_measurement_age_s",
                raw.stage.max_measurement_age_s,
                true,
            )?,
        };

        Ok(EstimatorConfig {
            inputs,
            output,
            filter: FilterConfig {
                state_model,
                accel_bias_std_mps2,
                accel_bias_per_sqrt_s,
                gust_initial_std,
                gust_per_sqrt_s,
                mass_form,
                sigma_set,
                measurement_sigmas,
                initial_std,
                process_noise_per_sqrt_s,
                measurement_std,
                gates,
                max_consecutive_rejections: g.max_consecutive_rejections,
                start_gross_nis_per_row,
                ungated_after_start_s,
                pitot_min_airspeed_mps,
                pitot_hysteresis_mps,
                pitot_floor_mps,
                converged_wind_std_mps,
            },
            stage,
            realtime: {
                if let Some(p) = raw.realtime.fifo_priority
                    && !(1..=99).contains(&p)
                {
                    return Err(ConfigError::invalid(
                        file,
                        "realtime.fifo_priority",
                        format!("must be 1–99 (got {p})"),
                    ));
                }
                raw.realtime
            },
        })
    }
}

fn state_vector(
    velocity: [f64; 3],
    rates: [f64; 3],
    attitude: [f64; 3],
    flapping: [f64; 4],
    wind: [f64; 3],
) -> SVector<f64, N> {
    let mut x = SVector::<f64, N>::zeros();
    for k in 0..3 {
        x[idx::U + k] = velocity[k];
        x[idx::P + k] = rates[k];
        x[idx::PHI + k] = attitude[k];
        x[idx::WIND + k] = wind[k];
    }
    for k in 0..4 {
        x[idx::FLAP + k] = flapping[k];
    }
    x
}
