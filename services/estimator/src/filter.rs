//! The wind filter: the paper's unscented Kalman filter (Eqs. 25–37) on the quasi-nonlinear
//! helicopter model of [`crate::model`], with the augmented state
//! `Xa = [U V W P Q R Φ Θ Ψ β1c β1s κ1c κ1s W_N W_E W_D]` (Eq. 38) and the measurement
//! `Z = [P Q R a_x a_y a_z Θ Φ Ψ V_i V_N V_E V_D]` (Eq. 41).
//!
//! One [`WindFilter::step`] per IMU sample: predict over the interval since the previous IMU
//! sample with the delayed controls held (Eq. 45), then update with the rows of Z that have a
//! fresh measurement: rates and accelerations always, attitude and velocity when an INS sample
//! arrived, the Pitot when a valid one arrived and the airspeed is high enough. Sensors at
//! different rates are thus partial updates with a row mask.
//!
//! Beyond the paper (method.md §3), all of it counted, never a panic, never a NaN out:
//! - Yaw means and innovations are circular (a mean near ±π does not average to 0).
//! - χ² gating per measurement group on the group's own innovation covariance; a gate never
//!   locks a group out: after `max_consecutive_rejections` rejections in a row, a group that
//!   measures states directly (rates, attitude, velocity) has those states reset to the
//!   measurement (their covariance to P0, decoupled from the rest, so that the wind is not
//!   dragged along), and the accelerometer or Pitot sample is fused; nothing is gated for
//!   `ungated_after_start_s` after a (re)start.
//! - The Pitot is switched on and off (with hysteresis) on the *predicted* airspeed only
//!   (method.md §2); the measured value is checked only against a low fixed floor where the
//!   sensor still reads, and by the χ² gate. Switching on the measurement keeps only the
//!   samples noise lifted above the threshold and biases the estimate high.
//! - Symmetrised covariances and a guarded Cholesky (in [`crate::ukf`]); a failure that cannot
//!   be repaired, or a state outside physical bounds, re-initialises the filter from the latest
//!   INS sample (the report says so: status bit 16).
//!
//! Initialisation (the paper's step 1): attitude and velocity from the first INS sample
//! (`V_B = C V_NED`), rates from the gyro, flapping at trim, wind zero with covariance `P_w(0)`.
//!
//! Process noise is a density: `Q = diag(q²)·dt` for a step of `dt` seconds. The measurement
//! prediction at step k uses the controls at the measurement instant (the accelerometer sees
//! the force of the control acting then); the prediction holds the controls of the start of
//! the interval. No air-density correction of the derivatives is applied.
//!
//! # State models
//! [`WindFilter`] is generic over the augmented state size: `WindFilter<16, 33>` (the default
//! type, [`StateModel::Paper`]) is the paper's filter; `WindFilter<19, 39>`
//! ([`StateModel::AccelBias`]) adds the accelerometer biases `[b_ax b_ay b_az]` (body FRD,
//! m/s², states 16–18) as random walks: the accelerometer rows predict `a + b`, nothing else
//! sees them. A vehicle with a `[gust]` table adds the gust model's `[u_g v_g q_g r_g]`
//! (method.md §7) right after the paper's 16 (`WindFilter<20, 41>`, or `<23, 47>` with the
//! biases, which then start at [`N_GUST`]): they follow the body wind by Eqs. 46–47 and
//! reach the force, moment and flapping rows by Eqs. 48–50; their initial 1σ and process
//! noise are the configuration's `[gust_model]` ([`FilterConfig::gust_initial_std`]).
//! [`AnyFilter`] holds whichever the configuration and the vehicle
//! say. A re-initialisation (a gap, or a numerical failure) keeps the wind, the gust and the
//! bias states with their covariance.
//!
//! Pure algorithm: no messages, no clock, no logging; no heap allocation after construction.

use heliwind_shared::vehicle::Vehicle;
use nalgebra::{SMatrix, SVector, Vector3};
use thiserror::Error;

use crate::config::{FilterConfig, GROUPS, Gate, Group, StateModel};
use crate::model::{
    AeroOutputs, Control, GustState, MassForm, Model, ModelError, N, N_GUST, NG, NZ, Observation,
    State, dcm_inertial_to_body, idx, wrap_pi, zidx,
};
use crate::ukf::{
    MeasurementModel, ProcessModel, Ukf, UkfConfig, UkfError, index_mask, sigma_count,
};

/// Number of sigma points of the paper's filter, 2n + 1.
pub const S: usize = sigma_count(N);
/// First of the accelerometer-bias states `[b_ax b_ay b_az]` (body FRD, m/s²) of a vehicle
/// without the gust model; with it they follow the gust states, at [`N_GUST`].
pub const ACCEL_BIAS: usize = N;
/// Number of states of the accelerometer-bias model.
pub const N_ACCEL_BIAS: usize = N + 3;
/// Number of sigma points of the accelerometer-bias model.
pub const S_ACCEL_BIAS: usize = sigma_count(N_ACCEL_BIAS);
/// Number of sigma points of the paper's filter with the gust model.
pub const S_GUST: usize = sigma_count(N_GUST);
/// Number of states of the accelerometer-bias model with the gust model.
pub const N_GUST_ACCEL_BIAS: usize = N_GUST + 3;
/// Number of sigma points of the accelerometer-bias model with the gust model.
pub const S_GUST_ACCEL_BIAS: usize = sigma_count(N_GUST_ACCEL_BIAS);
/// The largest augmented state any model has.
pub const MAX_STATES: usize = N_GUST_ACCEL_BIAS;

/// Physical bounds of a sane estimate; beyond them the filter has diverged and restarts.
const MAX_SPEED_MPS: f64 = 150.0;
const MAX_RATE_RADPS: f64 = 20.0;
const MAX_TILT_RAD: f64 = 1.5;
const MAX_FLAP_RAD: f64 = 1.0;
const MAX_WIND_MPS: f64 = 100.0;
/// An accelerometer bias beyond this is not a bias but a diverged estimate, m/s².
const MAX_ACCEL_BIAS_MPS2: f64 = 2.0;
const MAX_VARIANCE: f64 = 1e8;

/// The paper's 16 states of an augmented state (the caller guarantees `K ≥ N`).
fn head<const K: usize>(x: &SVector<f64, K>) -> State {
    State::from_fn(|i, _| x[i])
}

/// The paper's 16 states and the gust states of an augmented state (zero past `K`).
fn gust_head<const K: usize>(x: &SVector<f64, K>) -> GustState {
    GustState::from_fn(|i, _| if i < K { x[i] } else { 0.0 })
}

/// Where the accelerometer biases of a `K`-state filter on `model` start, if it has them.
fn accel_bias_index<const K: usize>(model: &Model) -> Option<usize> {
    let first = N + model.gust_states();
    (K >= first + 3).then_some(first)
}

// The model on any augmented state whose first 16 entries are the paper's, followed by the
// gust states when the vehicle has the gust model: the states after those are constant
// parameters (random walks through Q); accelerometer biases, when present, add to the
// predicted specific force.
impl<const K: usize> ProcessModel<K> for Model {
    type Input = Control;
    fn propagate(&self, x: &SVector<f64, K>, u: &Control, dt_s: f64) -> SVector<f64, K> {
        let mut out = *x;
        if self.gust_states() > 0 {
            let next = self.step_gust(&gust_head(x), u, dt_s);
            for i in 0..N_GUST.min(K) {
                out[i] = next[i];
            }
        } else {
            let next = self.step(&head(x), u, dt_s);
            for i in 0..N {
                out[i] = next[i];
            }
        }
        out
    }
}

impl<const K: usize> MeasurementModel<K, NZ> for Model {
    type Input = Control;
    fn measure(&self, x: &SVector<f64, K>, u: &Control) -> Observation {
        let mut z = if self.gust_states() > 0 {
            self.observe_gust(&gust_head(x), u)
        } else {
            self.observe(&head(x), u)
        };
        if let Some(first) = accel_bias_index::<K>(self) {
            for k in 0..3 {
                z[zidx::ACCEL + k] += x[first + k];
            }
        }
        z
    }
}

/// Why a filter cannot be built.
#[derive(Debug, Error)]
pub enum FilterError {
    /// The vehicle does not make a model.
    #[error("vehicle model: {0}")]
    Model(#[from] ModelError),
    /// The UKF rejects the configuration.
    #[error("unscented Kalman filter: {0}")]
    Ukf(#[from] UkfError),
    /// The configuration's state model (with the vehicle's gust states) has another number
    /// of states than this filter.
    #[error("the configuration's model has {wanted} states, this filter {have}")]
    StateCount {
        /// States the configuration asks for.
        wanted: usize,
        /// States of the filter type.
        have: usize,
    },
}

/// One IMU sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Body rates P Q R, body FRD, rad/s.
    pub gyro_radps: Vector3<f64>,
    /// Specific force at the IMU, body FRD, m/s².
    pub accel_mps2: Vector3<f64>,
}

/// One INS sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InsSample {
    /// Roll Φ, pitch Θ, yaw Ψ (3-2-1), rad.
    pub euler_rad: Vector3<f64>,
    /// Inertial CG velocity V_N V_E V_D, NED, m/s.
    pub vel_ned_mps: Vector3<f64>,
}

/// What one filter step consumes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInputs {
    /// The IMU sample that ends the interval.
    pub imu: ImuSample,
    /// An INS sample that arrived since the previous step, if any.
    pub ins: Option<InsSample>,
    /// A Pitot airspeed (body x, never negative) that arrived since the previous step, m/s.
    pub pitot_mps: Option<f64>,
    /// Delayed controls held over the prediction interval (those at its start).
    pub controls_predict: Control,
    /// Delayed controls at the measurement instant.
    pub controls_observe: Control,
}

/// What one filter step did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// The filter was (re)initialised in this step.
    pub reinitialised: bool,
    /// INS rows (attitude or velocity) were fused.
    pub ins_fused: bool,
    /// The Pitot row was fused.
    pub pitot_fused: bool,
    /// Groups whose sample the gate rejected, indexed by [`Group`].
    pub rejected: [bool; GROUPS],
    /// Every wind 1σ is below the configured bound.
    pub converged: bool,
    /// Normalised innovation squared of the update over the fused rows (0 with none).
    pub nis: f64,
    /// Number of rows the update fused.
    pub nis_dof: u32,
}

impl StepReport {
    /// Whether any group's sample was rejected by its gate.
    pub fn any_rejected(&self) -> bool {
        self.rejected.iter().any(|r| *r)
    }
}

/// Health counters of the filter since construction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FilterCounters {
    /// Steps run (predict + update).
    pub steps: u64,
    /// (Re)initialisations, the first one included.
    pub initialisations: u64,
    /// Numerical failures or divergences that forced a re-initialisation.
    pub failures: u64,
    /// Samples rejected by the gate, per group.
    pub rejections: [u64; GROUPS],
    /// Samples the gate would reject that were used anyway because the group had hit the cap
    /// (its states reset to them, or fused), per group.
    pub forced: [u64; GROUPS],
    /// Σ NIS of each group's own rows (on the group's block of P_z), per group, over the
    /// samples fused after the ungated start (a sample the gate rejects is not counted): with
    /// [`FilterCounters::group_rows`] the consistency of each sensor's stated noise and the
    /// model's prediction of it.
    pub group_nis: [f64; GROUPS],
    /// Σ rows behind [`FilterCounters::group_nis`], per group.
    pub group_rows: [u64; GROUPS],
}

impl FilterCounters {
    /// Mean NIS per row of each group (`None` for a group that never reached the filter).
    pub fn group_nis_per_dof(&self) -> [Option<f64>; GROUPS] {
        std::array::from_fn(|g| {
            (self.group_rows[g] > 0).then(|| self.group_nis[g] / self.group_rows[g] as f64)
        })
    }
}

/// The wind estimator's unscented Kalman filter on `NA` augmented states with `SA = 2·NA + 1`
/// sigma points (the default: the paper's 16).
#[derive(Debug, Clone)]
pub struct WindFilter<const NA: usize = N, const SA: usize = S> {
    model: Model,
    ukf: Ukf<NA, SA, NZ>,
    config: FilterConfig,
    p0: SMatrix<f64, NA, NA>,
    q_density: SVector<f64, NA>,
    initialised: bool,
    since_start_s: f64,
    consecutive: [u32; GROUPS],
    pitot_fusing: bool,
    last_imu: Option<ImuSample>,
    last_ins: Option<InsSample>,
    counters: FilterCounters,
}

impl StateModel {
    /// Number of augmented states of the model.
    pub const fn states(self) -> usize {
        match self {
            StateModel::Paper => N,
            StateModel::AccelBias => N_ACCEL_BIAS,
        }
    }
}

impl WindFilter {
    /// Builds the paper's 16-state filter for `vehicle` (a configuration with another state
    /// model is an error: use [`AnyFilter::new`]); it waits for its first INS sample to
    /// initialise.
    pub fn new(vehicle: &Vehicle, config: &FilterConfig) -> Result<WindFilter, FilterError> {
        WindFilter::build(vehicle, config)
    }
}

impl<const NA: usize, const SA: usize> WindFilter<NA, SA> {
    /// Builds the filter for `vehicle` when `config`'s state model has `NA` states.
    /// The vehicle's gust-model states, when it has a `[gust]` table, follow the paper's 16.
    pub fn build(
        vehicle: &Vehicle,
        config: &FilterConfig,
    ) -> Result<WindFilter<NA, SA>, FilterError> {
        let model = Model::new(vehicle, config.mass_form)?;
        let wanted = config.state_model.states() + model.gust_states();
        if wanted != NA {
            return Err(FilterError::StateCount { wanted, have: NA });
        }
        let ukf_config = UkfConfig::<NA, NZ> {
            sigma_set: config.sigma_set,
            measurement_sigmas: config.measurement_sigmas,
            state_angles: index_mask([idx::PSI])?,
            measurement_angles: index_mask([zidx::PSI])?,
        };
        let mut initial_std = SVector::<f64, NA>::zeros();
        let mut noise = SVector::<f64, NA>::zeros();
        for i in 0..N {
            initial_std[i] = config.initial_std[i];
            noise[i] = config.process_noise_per_sqrt_s[i];
        }
        if model.gust_states() > 0 {
            for k in 0..NG {
                initial_std[idx::GUST + k] = config.gust_initial_std[k];
                noise[idx::GUST + k] = config.gust_per_sqrt_s[k];
            }
        }
        if let Some(first) = accel_bias_index::<NA>(&model) {
            for k in 0..3 {
                initial_std[first + k] = config.accel_bias_std_mps2[k];
                noise[first + k] = config.accel_bias_per_sqrt_s[k];
            }
        }
        let p0 = SMatrix::from_diagonal(&initial_std.component_mul(&initial_std));
        let r = SMatrix::from_diagonal(
            &config
                .measurement_std
                .component_mul(&config.measurement_std),
        );
        let q_density = noise.component_mul(&noise);
        let ukf = Ukf::new(&ukf_config, Self::trim(&model), p0, SMatrix::zeros(), r)?;
        Ok(WindFilter {
            model,
            ukf,
            config: config.clone(),
            p0,
            q_density,
            initialised: false,
            since_start_s: 0.0,
            consecutive: [0; GROUPS],
            pitot_fusing: false,
            last_imu: None,
            last_ins: None,
            counters: FilterCounters::default(),
        })
    }

    /// The trim state of the model, extra states at zero.
    fn trim(model: &Model) -> SVector<f64, NA> {
        let t = model.trim_state();
        SVector::from_fn(|i, _| if i < N { t[i] } else { 0.0 })
    }

    /// Whether the filter has been initialised (it needs an INS sample).
    pub fn is_initialised(&self) -> bool {
        self.initialised
    }

    /// The model the filter runs on.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The mass form of the model.
    pub fn mass_form(&self) -> MassForm {
        self.model.mass_form()
    }

    /// The configuration the filter was built with.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// Health counters.
    pub fn counters(&self) -> &FilterCounters {
        &self.counters
    }

    /// The state estimate X̂.
    pub fn x(&self) -> &SVector<f64, NA> {
        self.ukf.x()
    }

    /// The state covariance P.
    pub fn p(&self) -> &SMatrix<f64, NA, NA> {
        self.ukf.p()
    }

    /// One standard deviation of each state.
    pub fn std(&self) -> SVector<f64, NA> {
        self.ukf.p().diagonal().map(|v| v.max(0.0).sqrt())
    }

    /// The estimated accelerometer bias, body FRD, m/s² (`None` without bias states).
    pub fn accel_bias_mps2(&self) -> Option<Vector3<f64>> {
        accel_bias_index::<NA>(&self.model).map(|first| {
            let x = self.ukf.x();
            Vector3::new(x[first], x[first + 1], x[first + 2])
        })
    }

    /// The gust-model states `[u_g v_g q_g r_g]` (m/s, m/s, rad/s, rad/s; `None` for a
    /// vehicle without the gust model).
    pub fn gust_states(&self) -> Option<[f64; NG]> {
        (self.model.gust_states() > 0).then(|| {
            let x = self.ukf.x();
            std::array::from_fn(|k| x[idx::GUST + k])
        })
    }

    /// The wind estimate W_N W_E W_D, NED, m/s.
    pub fn wind_ned_mps(&self) -> Vector3<f64> {
        self.ukf.x().fixed_rows::<3>(idx::WIND).into_owned()
    }

    /// One standard deviation of the wind estimate, NED, m/s.
    pub fn wind_ned_std_mps(&self) -> Vector3<f64> {
        self.std().fixed_rows::<3>(idx::WIND).into_owned()
    }

    /// Whether every wind 1σ is below the configured bound.
    pub fn converged(&self) -> bool {
        self.initialised
            && self
                .wind_ned_std_mps()
                .iter()
                .all(|s| *s < self.config.converged_wind_std_mps)
    }

    /// Aerodynamic force and moment, body wind and air-relative velocity of the estimate.
    pub fn outputs(&self, controls: &Control) -> AeroOutputs {
        if self.model.gust_states() > 0 {
            self.model.outputs_gust(&gust_head(self.ukf.x()), controls)
        } else {
            self.model.outputs(&head(self.ukf.x()), controls)
        }
    }

    /// Initialises from an INS and an IMU sample (the paper's step 1) with the wind at zero
    /// and covariance P_w(0). Returns false (and stays as it was) if the samples are not
    /// finite.
    pub fn initialise(&mut self, imu: &ImuSample, ins: &InsSample) -> bool {
        self.last_imu = Some(*imu);
        self.last_ins = Some(*ins);
        self.start(imu, ins, None, 0.0)
    }

    /// Restarts after a gap of `gap_s` seconds without IMU data: state from `ins` (or the
    /// latest INS sample before it) and `imu` as at initialisation, but the wind estimate and
    /// the parameter states are kept, their covariance grown by the process noise over the
    /// gap. Returns false if there is nothing to restart from (no INS sample yet); then the
    /// filter waits for one.
    pub fn restart(&mut self, imu: &ImuSample, ins: Option<&InsSample>, gap_s: f64) -> bool {
        self.last_imu = Some(*imu);
        if let Some(ins) = ins {
            self.last_ins = Some(*ins);
        }
        let Some(ins) = self.last_ins else {
            self.initialised = false;
            return false;
        };
        let keep = (self.initialised && self.x().iter().all(|v| v.is_finite()))
            .then(|| (*self.ukf.x(), *self.ukf.p()));
        let gap = if gap_s.is_finite() {
            gap_s.max(0.0)
        } else {
            0.0
        };
        self.start(imu, &ins, keep.as_ref(), gap)
    }

    /// (Re)starts from an INS and an IMU sample; with `keep`, the wind and parameter states
    /// (and their covariance block, grown by `gap_s` of process noise) come from that
    /// previous estimate.
    fn start(
        &mut self,
        imu: &ImuSample,
        ins: &InsSample,
        keep: Option<&(SVector<f64, NA>, SMatrix<f64, NA, NA>)>,
        gap_s: f64,
    ) -> bool {
        let (phi, theta, psi) = (ins.euler_rad.x, ins.euler_rad.y, ins.euler_rad.z);
        let c = dcm_inertial_to_body(phi, theta, psi);
        let mut x = Self::trim(&self.model);
        let v_b = c * ins.vel_ned_mps;
        for k in 0..3 {
            x[idx::U + k] = v_b[k];
            x[idx::P + k] = imu.gyro_radps[k];
        }
        x[idx::PHI] = phi;
        x[idx::THETA] = theta;
        x[idx::PSI] = wrap_pi(psi);
        let mut p = self.p0;
        if let Some((old_x, old_p)) = keep {
            // The wind (13–15) and the parameter states after it are what the restart keeps.
            for i in idx::WIND..NA {
                x[i] = old_x[i];
                for j in idx::WIND..NA {
                    p[(i, j)] = old_p[(i, j)];
                }
                p[(i, i)] += self.q_density[i] * gap_s;
            }
        }
        if self.ukf.reset(x, p).is_err() {
            return false;
        }
        self.initialised = true;
        self.since_start_s = 0.0;
        self.consecutive = [0; GROUPS];
        self.pitot_fusing = false;
        self.counters.initialisations += 1;
        true
    }

    /// One filter step over `dt_s` seconds ending at the IMU sample of `inputs`. Before the
    /// first INS sample it only waits (or initialises, when `inputs` carries one). Never
    /// panics; a failure re-initialises and is reported.
    pub fn step(&mut self, dt_s: f64, inputs: &StepInputs) -> StepReport {
        let mut report = StepReport::default();
        self.last_imu = Some(inputs.imu);
        if let Some(ins) = inputs.ins {
            self.last_ins = Some(ins);
        }
        if !self.initialised {
            if let Some(ins) = self.last_ins {
                report.reinitialised = self.start(&inputs.imu, &ins, None, 0.0);
            }
            report.converged = self.converged();
            return report;
        }
        // The estimate before the step: a numerical failure restarts from its wind and
        // parameters (it passed the sanity check at the end of the previous step).
        let before = (*self.ukf.x(), *self.ukf.p());
        let healthy = self.try_step(dt_s, inputs, &mut report).is_ok() && self.sane();
        if !healthy {
            self.counters.failures += 1;
            report = StepReport {
                rejected: report.rejected,
                ..StepReport::default()
            };
            if let Some(ins) = self.last_ins {
                let gap = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
                report.reinitialised = self.start(&inputs.imu, &ins, Some(&before), gap);
            }
            if !report.reinitialised {
                self.initialised = false;
            }
        }
        report.converged = self.converged();
        report
    }

    fn try_step(
        &mut self,
        dt_s: f64,
        inputs: &StepInputs,
        report: &mut StepReport,
    ) -> Result<(), UkfError> {
        if !(dt_s.is_finite() && dt_s >= 0.0) {
            return Err(UkfError::NonFinite("time step dt"));
        }
        self.ukf.set_q_diagonal(&(self.q_density * dt_s))?;
        self.ukf
            .predict(&self.model, &inputs.controls_predict, dt_s)?;
        self.since_start_s += dt_s;
        self.counters.steps += 1;

        let mut z = Observation::zeros();
        let mut present = [false; GROUPS];
        z.fixed_rows_mut::<3>(zidx::RATES)
            .copy_from(&inputs.imu.gyro_radps);
        z.fixed_rows_mut::<3>(zidx::ACCEL)
            .copy_from(&inputs.imu.accel_mps2);
        present[Group::Rates as usize] = true;
        present[Group::Accel as usize] = true;
        if let Some(ins) = inputs.ins {
            z[zidx::PHI] = ins.euler_rad.x;
            z[zidx::THETA] = ins.euler_rad.y;
            z[zidx::PSI] = wrap_pi(ins.euler_rad.z);
            z.fixed_rows_mut::<3>(zidx::VEL).copy_from(&ins.vel_ned_mps);
            present[Group::Attitude as usize] = true;
            present[Group::Velocity as usize] = true;
        }
        if let Some(v) = inputs.pitot_mps {
            z[zidx::PITOT] = v;
        }
        let innovation = self
            .ukf
            .innovation(&self.model, &inputs.controls_observe, &z)?;
        if let Some(v) = inputs.pitot_mps {
            present[Group::Pitot as usize] = self.pitot_window(v, innovation.z_pred[zidx::PITOT]);
        }

        let gating = self.since_start_s >= self.config.ungated_after_start_s;
        let mut active = [false; NZ];
        let mut reset = [false; GROUPS];
        for group in Group::ALL {
            let g = group as usize;
            if !present[g] {
                continue;
            }
            let (first, count) = group.rows();
            // The group's limit: its gate, or during the start only the gross-error limit.
            let limit = match (self.config.gates[g], gating) {
                (Gate::Threshold(limit), true) => Some(limit),
                (Gate::Threshold(_), false) => self
                    .config
                    .start_gross_nis_per_row
                    .map(|per_row| per_row * count as f64),
                _ => None,
            };
            // The group's own NIS, on its block of P_z: for the gate and the group's consistency.
            let nis = if gating || limit.is_some() {
                innovation.group_nis(first..first + count)?.value
            } else {
                0.0
            };
            let accept = match limit {
                Some(limit) => {
                    if nis <= limit {
                        self.consecutive[g] = 0;
                        true
                    } else if self.consecutive[g] >= self.config.max_consecutive_rejections {
                        self.counters.forced[g] += 1;
                        self.consecutive[g] = 0;
                        match group {
                            Group::Rates | Group::Attitude | Group::Velocity => {
                                reset[g] = true;
                                false
                            }
                            Group::Accel | Group::Pitot => true,
                        }
                    } else {
                        self.consecutive[g] += 1;
                        self.counters.rejections[g] += 1;
                        report.rejected[g] = true;
                        false
                    }
                }
                _ => {
                    self.consecutive[g] = 0;
                    true
                }
            };
            if accept {
                for row in active.iter_mut().skip(first).take(count) {
                    *row = true;
                }
                if gating {
                    self.counters.group_nis[g] += nis;
                    self.counters.group_rows[g] += count as u64;
                }
            }
        }
        let nis = self.ukf.update_with(&innovation, &active)?;
        report.nis = nis.value;
        report.nis_dof = u32::try_from(nis.dof).unwrap_or(u32::MAX);
        report.ins_fused = active[zidx::THETA] || active[zidx::VEL];
        report.pitot_fused = active[zidx::PITOT];
        if reset.iter().any(|r| *r) {
            self.reset_to_measurement(&reset, inputs)?;
            report.ins_fused |= reset[Group::Attitude as usize] || reset[Group::Velocity as usize];
        }
        Ok(())
    }

    /// Resets the states a group measures directly to its measurement, with their initial
    /// covariance and no correlation with the other states.
    fn reset_to_measurement(
        &mut self,
        groups: &[bool; GROUPS],
        inputs: &StepInputs,
    ) -> Result<(), UkfError> {
        let mut x = *self.ukf.x();
        let mut p = *self.ukf.p();
        let set = |p: &mut SMatrix<f64, NA, NA>, first: usize| {
            for i in first..first + 3 {
                for j in 0..NA {
                    p[(i, j)] = 0.0;
                    p[(j, i)] = 0.0;
                }
                p[(i, i)] = self.p0[(i, i)];
            }
        };
        if groups[Group::Rates as usize] {
            for k in 0..3 {
                x[idx::P + k] = inputs.imu.gyro_radps[k];
            }
            set(&mut p, idx::P);
        }
        if let Some(ins) = inputs.ins {
            if groups[Group::Attitude as usize] {
                x[idx::PHI] = ins.euler_rad.x;
                x[idx::THETA] = ins.euler_rad.y;
                x[idx::PSI] = wrap_pi(ins.euler_rad.z);
                set(&mut p, idx::PHI);
            }
            if groups[Group::Velocity as usize] {
                let c = dcm_inertial_to_body(x[idx::PHI], x[idx::THETA], x[idx::PSI]);
                let v_b = c * ins.vel_ned_mps;
                for k in 0..3 {
                    x[idx::U + k] = v_b[k];
                }
                set(&mut p, idx::U);
            }
        }
        self.ukf.reset(x, p)
    }

    /// The Pitot fusion window of [`pitot_window`] with this filter's configuration.
    fn pitot_window(&mut self, measured_mps: f64, predicted_mps: f64) -> bool {
        let (fusing, fuse) =
            pitot_window(&self.config, self.pitot_fusing, measured_mps, predicted_mps);
        self.pitot_fusing = fusing;
        fuse
    }

    /// Whether the estimate is finite and physically possible.
    fn sane(&self) -> bool {
        let x = self.ukf.x();
        let p = self.ukf.p();
        if !x.iter().all(|v| v.is_finite()) {
            return false;
        }
        let norm3 = |first: usize| x.fixed_rows::<3>(first).norm();
        let variances_ok = p
            .diagonal()
            .iter()
            .all(|v| v.is_finite() && *v > 0.0 && *v < MAX_VARIANCE);
        let gust_ok = self.model.gust_states() == 0
            || (x[idx::GUST].hypot(x[idx::GUST + 1]) <= MAX_WIND_MPS
                && x[idx::GUST + 2].hypot(x[idx::GUST + 3]) <= MAX_RATE_RADPS);
        variances_ok
            && norm3(idx::U) <= MAX_SPEED_MPS
            && norm3(idx::P) <= MAX_RATE_RADPS
            && x[idx::PHI].abs() <= MAX_TILT_RAD
            && x[idx::THETA].abs() <= MAX_TILT_RAD
            && x.fixed_rows::<4>(idx::FLAP).amax() <= MAX_FLAP_RAD
            && norm3(idx::WIND) <= MAX_WIND_MPS
            && gust_ok
            && accel_bias_index::<NA>(&self.model)
                .is_none_or(|first| norm3(first) <= MAX_ACCEL_BIAS_MPS2)
    }
}

/// The measurement rows of a group as a mask (for tests and tools).
pub fn group_mask(group: Group) -> [bool; NZ] {
    let (first, count) = group.rows();
    let mut mask = [false; NZ];
    for row in mask.iter_mut().skip(first).take(count) {
        *row = true;
    }
    mask
}

/// The Pitot fusion window (method.md §2): switched on while the *predicted* airspeed is at
/// least `pitot_min_airspeed_mps` and, once on, off only below the minimum less
/// `pitot_hysteresis_mps`; a measured value below `pitot_floor_mps` (where the sensor does not
/// read) is not fused and does not switch the window. Returns (window on, fuse this sample).
/// The measured value never switches the window: doing so keeps only the samples noise lifted
/// above the threshold and biases the estimate high.
pub fn pitot_window(
    config: &FilterConfig,
    fusing: bool,
    measured_mps: f64,
    predicted_mps: f64,
) -> (bool, bool) {
    let on = config.pitot_min_airspeed_mps;
    let threshold = if fusing {
        on - config.pitot_hysteresis_mps
    } else {
        on
    };
    let fusing = predicted_mps >= threshold;
    (fusing, fusing && measured_mps >= config.pitot_floor_mps)
}

/// The filter of any state model, as the configuration ([`StateModel`]) and the vehicle (a
/// `[gust]` table or not) choose.
#[derive(Debug, Clone)]
pub enum AnyFilter {
    /// The paper's 16 states.
    Paper(Box<WindFilter>),
    /// The paper's 16 states and the accelerometer biases.
    AccelBias(Box<WindFilter<N_ACCEL_BIAS, S_ACCEL_BIAS>>),
    /// The paper's 16 states and the gust model's 4.
    Gust(Box<WindFilter<N_GUST, S_GUST>>),
    /// The paper's 16 states, the gust model's 4 and the accelerometer biases.
    GustAccelBias(Box<WindFilter<N_GUST_ACCEL_BIAS, S_GUST_ACCEL_BIAS>>),
}

/// Runs the same expression on whichever filter `$any` holds.
macro_rules! each {
    ($any:expr, $f:ident => $e:expr) => {
        match $any {
            AnyFilter::Paper($f) => $e,
            AnyFilter::AccelBias($f) => $e,
            AnyFilter::Gust($f) => $e,
            AnyFilter::GustAccelBias($f) => $e,
        }
    };
}

impl AnyFilter {
    /// Builds the filter of `config`'s state model for `vehicle`, with the gust model when
    /// the vehicle has a `[gust]` table.
    pub fn new(vehicle: &Vehicle, config: &FilterConfig) -> Result<AnyFilter, FilterError> {
        let gust = vehicle.gust.is_some();
        Ok(match (config.state_model, gust) {
            (StateModel::Paper, false) => {
                AnyFilter::Paper(Box::new(WindFilter::build(vehicle, config)?))
            }
            (StateModel::AccelBias, false) => {
                AnyFilter::AccelBias(Box::new(WindFilter::build(vehicle, config)?))
            }
            (StateModel::Paper, true) => {
                AnyFilter::Gust(Box::new(WindFilter::build(vehicle, config)?))
            }
            (StateModel::AccelBias, true) => {
                AnyFilter::GustAccelBias(Box::new(WindFilter::build(vehicle, config)?))
            }
        })
    }

    /// Number of augmented states.
    pub fn states(&self) -> usize {
        each!(self, f => f.x().len())
    }

    /// Whether the filter has been initialised.
    pub fn is_initialised(&self) -> bool {
        each!(self, f => f.is_initialised())
    }

    /// The model the filter runs on.
    pub fn model(&self) -> &Model {
        each!(self, f => f.model())
    }

    /// The configuration the filter was built with.
    pub fn config(&self) -> &FilterConfig {
        each!(self, f => f.config())
    }

    /// Health counters.
    pub fn counters(&self) -> &FilterCounters {
        each!(self, f => f.counters())
    }

    /// The state estimate, [`AnyFilter::states`] entries.
    pub fn x(&self) -> &[f64] {
        each!(self, f => f.x().as_slice())
    }

    /// One standard deviation of each state; entries past [`AnyFilter::states`] are 0.
    pub fn std(&self) -> [f64; MAX_STATES] {
        let mut out = [0.0; MAX_STATES];
        each!(self, f => {
            for (o, s) in out.iter_mut().zip(f.std().iter()) {
                *o = *s;
            }
        });
        out
    }

    /// The wind estimate W_N W_E W_D, NED, m/s.
    pub fn wind_ned_mps(&self) -> Vector3<f64> {
        each!(self, f => f.wind_ned_mps())
    }

    /// One standard deviation of the wind estimate, NED, m/s.
    pub fn wind_ned_std_mps(&self) -> Vector3<f64> {
        each!(self, f => f.wind_ned_std_mps())
    }

    /// The estimated accelerometer bias, body FRD, m/s² (`None` without bias states).
    pub fn accel_bias_mps2(&self) -> Option<Vector3<f64>> {
        each!(self, f => f.accel_bias_mps2())
    }

    /// The gust-model states `[u_g v_g q_g r_g]` (`None` without the gust model).
    pub fn gust_states(&self) -> Option<[f64; NG]> {
        each!(self, f => f.gust_states())
    }

    /// Whether every wind 1σ is below the configured bound.
    pub fn converged(&self) -> bool {
        each!(self, f => f.converged())
    }

    /// Aerodynamic force and moment, body wind and air-relative velocity of the estimate.
    pub fn outputs(&self, controls: &Control) -> AeroOutputs {
        each!(self, f => f.outputs(controls))
    }

    /// See [`WindFilter::initialise`].
    pub fn initialise(&mut self, imu: &ImuSample, ins: &InsSample) -> bool {
        each!(self, f => f.initialise(imu, ins))
    }

    /// See [`WindFilter::restart`].
    pub fn restart(&mut self, imu: &ImuSample, ins: Option<&InsSample>, gap_s: f64) -> bool {
        each!(self, f => f.restart(imu, ins, gap_s))
    }

    /// See [`WindFilter::step`].
    pub fn step(&mut self, dt_s: f64, inputs: &StepInputs) -> StepReport {
        each!(self, f => f.step(dt_s, inputs))
    }
}
