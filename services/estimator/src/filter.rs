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
//! - The Pitot is fused only while the measured *and* the predicted airspeed are above the
//!   minimum, with hysteresis (gating on the measurement alone keeps only the samples noise
//!   lifted above the threshold and biases the estimate high).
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
//! Pure algorithm: no messages, no clock, no logging; no heap allocation after construction.

use heliwind_shared::vehicle::Vehicle;
use nalgebra::{SMatrix, Vector3};
use thiserror::Error;

use crate::config::{FilterConfig, GROUPS, Gate, Group};
use crate::model::{
    AeroOutputs, Control, MassForm, Model, ModelError, N, NZ, Observation, State,
    dcm_inertial_to_body, idx, wrap_pi, zidx,
};
use crate::ukf::{
    MeasurementModel, ProcessModel, Ukf, UkfConfig, UkfError, index_mask, sigma_count,
};

/// Number of sigma points, 2n + 1.
pub const S: usize = sigma_count(N);

/// Physical bounds of a sane estimate; beyond them the filter has diverged and restarts.
const MAX_SPEED_MPS: f64 = 150.0;
const MAX_RATE_RADPS: f64 = 20.0;
const MAX_TILT_RAD: f64 = 1.5;
const MAX_FLAP_RAD: f64 = 1.0;
const MAX_WIND_MPS: f64 = 100.0;
const MAX_VARIANCE: f64 = 1e8;

impl ProcessModel<N> for Model {
    type Input = Control;
    fn propagate(&self, x: &State, u: &Control, dt_s: f64) -> State {
        self.step(x, u, dt_s)
    }
}

impl MeasurementModel<N, NZ> for Model {
    type Input = Control;
    fn measure(&self, x: &State, u: &Control) -> Observation {
        self.observe(x, u)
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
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
}

/// The wind estimator's unscented Kalman filter.
#[derive(Debug, Clone)]
pub struct WindFilter {
    model: Model,
    ukf: Ukf<N, S, NZ>,
    config: FilterConfig,
    p0: SMatrix<f64, N, N>,
    q_density: State,
    initialised: bool,
    since_start_s: f64,
    consecutive: [u32; GROUPS],
    pitot_fusing: bool,
    last_imu: Option<ImuSample>,
    last_ins: Option<InsSample>,
    counters: FilterCounters,
}

impl WindFilter {
    /// Builds the filter for `vehicle`; it waits for its first INS sample to initialise.
    pub fn new(vehicle: &Vehicle, config: &FilterConfig) -> Result<WindFilter, FilterError> {
        let model = Model::new(vehicle, config.mass_form)?;
        let ukf_config = UkfConfig::<N, NZ> {
            sigma_set: config.sigma_set,
            measurement_sigmas: config.measurement_sigmas,
            state_angles: index_mask([idx::PSI])?,
            measurement_angles: index_mask([zidx::PSI])?,
        };
        let p0 = SMatrix::from_diagonal(&config.initial_std.component_mul(&config.initial_std));
        let r = SMatrix::from_diagonal(
            &config
                .measurement_std
                .component_mul(&config.measurement_std),
        );
        let q_density = config
            .process_noise_per_sqrt_s
            .component_mul(&config.process_noise_per_sqrt_s);
        let ukf = Ukf::new(&ukf_config, model.trim_state(), p0, SMatrix::zeros(), r)?;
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
    pub fn x(&self) -> &State {
        self.ukf.x()
    }

    /// The state covariance P.
    pub fn p(&self) -> &SMatrix<f64, N, N> {
        self.ukf.p()
    }

    /// One standard deviation of each state.
    pub fn std(&self) -> State {
        self.ukf.p().diagonal().map(|v| v.max(0.0).sqrt())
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
        self.model.outputs(self.ukf.x(), controls)
    }

    /// Initialises from an INS and an IMU sample (the paper's step 1) with the wind at zero
    /// and covariance P_w(0). Returns false (and stays as it was) if the samples are not
    /// finite.
    pub fn initialise(&mut self, imu: &ImuSample, ins: &InsSample) -> bool {
        self.last_imu = Some(*imu);
        self.last_ins = Some(*ins);
        self.start(imu, ins, None)
    }

    /// Restarts after a gap of `gap_s` seconds without IMU data: state from `ins` (or the
    /// latest INS sample before it) and `imu` as at initialisation, but the wind estimate is
    /// kept, its covariance grown by the process noise over the gap. Returns false if there is
    /// nothing to restart from (no INS sample yet); then the filter waits for one.
    pub fn restart(&mut self, imu: &ImuSample, ins: Option<&InsSample>, gap_s: f64) -> bool {
        self.last_imu = Some(*imu);
        if let Some(ins) = ins {
            self.last_ins = Some(*ins);
        }
        let Some(ins) = self.last_ins else {
            self.initialised = false;
            return false;
        };
        let keep = self.initialised && self.x().iter().all(|v| v.is_finite());
        let wind = keep.then(|| {
            let mut cov = self
                .p()
                .fixed_view::<3, 3>(idx::WIND, idx::WIND)
                .into_owned();
            let gap = if gap_s.is_finite() {
                gap_s.max(0.0)
            } else {
                0.0
            };
            for k in 0..3 {
                cov[(k, k)] += self.q_density[idx::WIND + k] * gap;
            }
            (self.wind_ned_mps(), cov)
        });
        self.start(imu, &ins, wind)
    }

    fn start(
        &mut self,
        imu: &ImuSample,
        ins: &InsSample,
        wind: Option<(Vector3<f64>, SMatrix<f64, 3, 3>)>,
    ) -> bool {
        let (phi, theta, psi) = (ins.euler_rad.x, ins.euler_rad.y, ins.euler_rad.z);
        let c = dcm_inertial_to_body(phi, theta, psi);
        let mut x = self.model.trim_state();
        x.fixed_rows_mut::<3>(idx::U)
            .copy_from(&(c * ins.vel_ned_mps));
        x.fixed_rows_mut::<3>(idx::P).copy_from(&imu.gyro_radps);
        x[idx::PHI] = phi;
        x[idx::THETA] = theta;
        x[idx::PSI] = wrap_pi(psi);
        let mut p = self.p0;
        if let Some((w, cov)) = wind {
            x.fixed_rows_mut::<3>(idx::WIND).copy_from(&w);
            p.fixed_view_mut::<3, 3>(idx::WIND, idx::WIND)
                .copy_from(&cov);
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
                report.reinitialised = self.start(&inputs.imu, &ins, None);
            }
            report.converged = self.converged();
            return report;
        }
        let healthy = self.try_step(dt_s, inputs, &mut report).is_ok() && self.sane();
        if !healthy {
            self.counters.failures += 1;
            report = StepReport {
                rejected: report.rejected,
                ..StepReport::default()
            };
            if let Some(ins) = self.last_ins {
                report.reinitialised = self.start(&inputs.imu, &ins, None);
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
        self.ukf
            .set_q(SMatrix::from_diagonal(&(self.q_density * dt_s)))?;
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
            let accept = match self.config.gates[g] {
                Gate::Threshold(limit) if gating => {
                    let nis = innovation.group_nis(first..first + count)?.value;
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
        let set = |p: &mut SMatrix<f64, N, N>, first: usize| {
            for i in first..first + 3 {
                for j in 0..N {
                    p[(i, j)] = 0.0;
                    p[(j, i)] = 0.0;
                }
                p[(i, i)] = self.p0[(i, i)];
            }
        };
        if groups[Group::Rates as usize] {
            x.fixed_rows_mut::<3>(idx::P)
                .copy_from(&inputs.imu.gyro_radps);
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
                x.fixed_rows_mut::<3>(idx::U)
                    .copy_from(&(c * ins.vel_ned_mps));
                set(&mut p, idx::U);
            }
        }
        self.ukf.reset(x, p)
    }

    /// The Pitot fusion window with hysteresis, on the measured and the predicted airspeed.
    fn pitot_window(&mut self, measured_mps: f64, predicted_mps: f64) -> bool {
        let on = self.config.pitot_min_airspeed_mps;
        let threshold = if self.pitot_fusing {
            on - self.config.pitot_hysteresis_mps
        } else {
            on
        };
        self.pitot_fusing = measured_mps >= threshold && predicted_mps >= threshold;
        self.pitot_fusing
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
        variances_ok
            && norm3(idx::U) <= MAX_SPEED_MPS
            && norm3(idx::P) <= MAX_RATE_RADPS
            && x[idx::PHI].abs() <= MAX_TILT_RAD
            && x[idx::THETA].abs() <= MAX_TILT_RAD
            && x.fixed_rows::<4>(idx::FLAP).amax() <= MAX_FLAP_RAD
            && norm3(idx::WIND) <= MAX_WIND_MPS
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
