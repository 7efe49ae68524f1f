//! The estimator stage: input messages → [`AnyFilter`] → output messages. No IPC and no
//! clock: time comes only from the messages' `t_ns`, so a replay is deterministic.
//!
//! - One filter step per IMU sample: predict from the previous IMU time to this one, update
//!   with what arrived. INS and Pitot samples are buffered (the latest of each) until the
//!   first IMU step whose time reaches theirs, and fused there; one older than
//!   `max_measurement_age_s` at that step is dropped.
//! - The controls go into a fixed-capacity history ([`CONTROL_HISTORY`] samples) so that
//!   each channel i gets its own delay τᵢ (the vehicle's `delay_s`, Eq. 45): the delayed
//!   control is the history linearly interpolated at `t − τᵢ`; it is held, and flagged
//!   (status bit 32), when the history does not reach back that far, when its newest sample
//!   is older than `control_stale_s` at `t − τᵢ`, or when no control has arrived (the trim
//!   controls are used then); it is interpolated but flagged when the two samples around
//!   `t − τᵢ` are more than [`CONTROL_GAP_S`] apart (a gap in the control stream). The prediction holds the controls at the start of the
//!   interval; the measurement prediction uses those at the IMU instant.
//! - Validation: a NaN or infinity in any field, an implausible magnitude (rates above
//!   50 rad/s, specific force above 500 m/s², speeds above 200 m/s, |roll|, |yaw| above 2π,
//!   |pitch| above π/2, |control| above 1000), a negative airspeed or density, a time that does
//!   not increase per topic: the sample is rejected, counted and flagged (status bit 8 on the
//!   next estimate), never propagated. An IMU interval longer than `max_dt_s`
//!   re-initialises the filter from the latest INS sample keeping the wind (bits 8 and 16).
//! - The filter initialises at the first IMU sample that has an INS sample at or before it;
//!   until then nothing is published.
//! - While the notch filter says it is still searching for the vibration lines
//!   (`/filtered/imu/status`), every estimate carries status bit 64 and not the converged bit:
//!   the IMU may still carry the rotor lines.
//! - Outputs per step: a [`WindEstimate`] (every field; wind σ from the covariance; status
//!   bits per the contract) and an [`EstimatorState`] (n = 16, or 19 with the
//!   accelerometer-bias states), each decimated as configured.
//!   `seq` is left 0 for the publisher to number.
//!
//! The Pitot density and the vehicle file's density are not used: no density correction of
//! the derivatives is applied.
//!
//! No heap allocation per message.

use heliwind_shared::messages::{
    Air, Controls, ESTIMATOR_STATE_MAX, EstimatorState, Imu, Ins, NotchStatus, WindEstimate,
    notch_status, status,
};
use heliwind_shared::vehicle::Vehicle;
use nalgebra::Vector3;
use thiserror::Error;

use crate::config::{EstimatorConfig, OutputDecimation, StageConfig};
use crate::filter::{
    AnyFilter, FilterError, ImuSample, InsSample, MAX_STATES, StepInputs, StepReport,
};
use crate::model::{Control, NU, idx};

/// Two control samples further apart than this are a gap: a control interpolated between them
/// is flagged stale (status bit 32), s.
pub const CONTROL_GAP_S: f64 = 0.1;

/// Capacity of the control history, samples (2.5 s at 100 Hz: far more than any delay).
pub const CONTROL_HISTORY: usize = 256;

/// Why a stage cannot be built.
#[derive(Debug, Error)]
pub enum StageError {
    /// The filter cannot be built.
    #[error(transparent)]
    Filter(#[from] FilterError),
}

/// Counters for the health topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StageCounters {
    /// Input samples received, all topics.
    pub received: u64,
    /// Input samples rejected: validation, a dropped stale measurement, a gated-out group
    /// sample, a too-long IMU interval.
    pub rejected: u64,
    /// Re-initialisations after the first initialisation.
    pub reinitialisations: u64,
    /// Filter steps run.
    pub steps: u64,
    /// Wind estimates produced.
    pub estimates: u64,
    /// Estimator states produced.
    pub states: u64,
}

/// What one IMU sample produced.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageOutput {
    /// The wind estimate of the step, unless decimated or not yet initialised.
    pub estimate: Option<WindEstimate>,
    /// The full estimator state of the step, unless decimated or not yet initialised.
    pub state: Option<EstimatorState>,
}

/// Control samples in time order, fixed capacity; the oldest is overwritten.
#[derive(Debug, Clone)]
struct ControlHistory {
    t_ns: [u64; CONTROL_HISTORY],
    u: [[f64; NU]; CONTROL_HISTORY],
    /// Index of the oldest sample.
    start: usize,
    len: usize,
}

impl ControlHistory {
    fn new() -> Self {
        ControlHistory {
            t_ns: [0; CONTROL_HISTORY],
            u: [[0.0; NU]; CONTROL_HISTORY],
            start: 0,
            len: 0,
        }
    }

    fn slot(&self, i: usize) -> usize {
        (self.start + i) % CONTROL_HISTORY
    }

    fn push(&mut self, t_ns: u64, u: [f64; NU]) {
        if self.len < CONTROL_HISTORY {
            let s = self.slot(self.len);
            self.t_ns[s] = t_ns;
            self.u[s] = u;
            self.len += 1;
        } else {
            self.t_ns[self.start] = t_ns;
            self.u[self.start] = u;
            self.start = (self.start + 1) % CONTROL_HISTORY;
        }
    }

    /// Channel `ch` at time `t_ns` (may be before the epoch): interpolated, or held and
    /// flagged stale.
    fn at(&self, ch: usize, t_ns: i128, stale_ns: i128) -> Option<(f64, bool)> {
        if self.len == 0 {
            return None;
        }
        let time = |i: usize| i128::from(self.t_ns[self.slot(i)]);
        let value = |i: usize| self.u[self.slot(i)].get(ch).copied().unwrap_or(0.0);
        let newest = self.len - 1;
        if t_ns >= time(newest) {
            return Some((value(newest), t_ns - time(newest) > stale_ns));
        }
        if t_ns < time(0) {
            return Some((value(0), true));
        }
        // Newest first: the delayed time is usually near the end.
        let mut i = newest;
        while i > 0 && time(i - 1) > t_ns {
            i -= 1;
        }
        let (i0, i1) = (i.saturating_sub(1), i);
        let (t0, t1) = (time(i0), time(i1));
        let span = t1 - t0;
        let f = if span > 0 {
            (t_ns - t0) as f64 / span as f64
        } else {
            1.0
        };
        let gap = span > seconds_to_ns(CONTROL_GAP_S);
        Some((value(i0) + f * (value(i1) - value(i0)), gap))
    }
}

/// The estimator stage.
#[derive(Debug, Clone)]
pub struct Stage {
    filter: AnyFilter,
    config: StageConfig,
    output: OutputDecimation,
    controls: ControlHistory,
    trim_controls: Control,
    delay_ns: [i128; NU],
    stale_ns: i128,
    max_age_ns: u64,
    last_imu_t: Option<u64>,
    last_ins_t: Option<u64>,
    last_air_t: Option<u64>,
    last_control_t: Option<u64>,
    pending_ins: Option<(u64, InsSample)>,
    pending_air: Option<(u64, f64)>,
    /// Status bits to report on the next published estimate (rejections between steps).
    pending_status: u32,
    /// The notch filter is still searching for the vibration lines.
    vibration_searching: bool,
    counters: StageCounters,
    /// Steps that could publish (the decimation counter).
    produced: u64,
}

// The state message must hold the augmented state.
const _: () = assert!(MAX_STATES <= ESTIMATOR_STATE_MAX);

/// Plausibility limits of the inputs: a sample beyond them is as bad as a NaN.
const MAX_RATE_RADPS: f64 = 50.0;
const MAX_ACCEL_MPS2: f64 = 500.0;
const MAX_SPEED_MPS: f64 = 200.0;
const MAX_CONTROL: f64 = 1e3;

fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

fn within(values: &[f64], limit: f64) -> bool {
    values.iter().all(|v| v.is_finite() && v.abs() <= limit)
}

fn seconds_to_ns(s: f64) -> i128 {
    (s * 1e9).round() as i128
}

impl Stage {
    /// Builds the stage for `vehicle` with `config`.
    pub fn new(vehicle: &Vehicle, config: &EstimatorConfig) -> Result<Stage, StageError> {
        let filter = AnyFilter::new(vehicle, &config.filter)?;
        // Entries of the file the model does not use: said once, where the model is built.
        for w in vehicle.warnings() {
            tracing::warn!("{w}");
        }
        let trim_controls = filter.model().trim_controls();
        Ok(Stage {
            filter,
            config: config.stage,
            output: config.output,
            controls: ControlHistory::new(),
            trim_controls,
            delay_ns: vehicle.delay_s.map(seconds_to_ns),
            stale_ns: seconds_to_ns(config.stage.control_stale_s),
            max_age_ns: u64::try_from(seconds_to_ns(config.stage.max_measurement_age_s))
                .unwrap_or(0),
            last_imu_t: None,
            last_ins_t: None,
            last_air_t: None,
            last_control_t: None,
            pending_ins: None,
            pending_air: None,
            pending_status: 0,
            vibration_searching: false,
            counters: StageCounters::default(),
            produced: 0,
        })
    }

    /// The filter.
    pub fn filter(&self) -> &AnyFilter {
        &self.filter
    }

    /// Health counters.
    pub fn counters(&self) -> &StageCounters {
        &self.counters
    }

    fn reject(&mut self) {
        self.counters.rejected += 1;
        self.pending_status |= status::INPUT_REJECTED;
    }

    /// Accepts a time only if it increases on its topic.
    fn increasing(last: &mut Option<u64>, t_ns: u64) -> bool {
        match *last {
            Some(prev) if t_ns <= prev => false,
            _ => {
                *last = Some(t_ns);
                true
            }
        }
    }

    /// An INS sample: validated and buffered until the IMU step that reaches it.
    pub fn on_ins(&mut self, ins: &Ins) {
        self.counters.received += 1;
        let [roll, pitch, yaw] = ins.euler_rad;
        let ok = within(&[roll, yaw], 2.0 * std::f64::consts::PI)
            && within(&[pitch], std::f64::consts::FRAC_PI_2)
            && within(&ins.vel_ned_mps, MAX_SPEED_MPS)
            && finite(&ins.pos_ned_m);
        if !ok || !Self::increasing(&mut self.last_ins_t, ins.t_ns) {
            self.reject();
            return;
        }
        let sample = InsSample {
            euler_rad: Vector3::from(ins.euler_rad),
            vel_ned_mps: Vector3::from(ins.vel_ned_mps),
        };
        self.pending_ins = Some((ins.t_ns, sample));
    }

    /// A Pitot sample: validated and buffered until the IMU step that reaches it.
    pub fn on_air(&mut self, air: &Air) {
        self.counters.received += 1;
        let ok = within(&[air.airspeed_mps], MAX_SPEED_MPS)
            && air.density_kgpm3.is_finite()
            && air.airspeed_mps >= 0.0
            && air.density_kgpm3 >= 0.0;
        if !ok || !Self::increasing(&mut self.last_air_t, air.t_ns) {
            self.reject();
            return;
        }
        self.pending_air = Some((air.t_ns, air.airspeed_mps));
    }

    /// A notch-filter status: whether the vibration lines are still being searched for
    /// (it holds for the IMU samples from its `t_ns` on).
    pub fn on_notch_status(&mut self, s: &NotchStatus) {
        self.vibration_searching = s.flags & notch_status::SEARCHING != 0;
    }

    /// A control sample: validated and appended to the history.
    pub fn on_controls(&mut self, controls: &Controls) {
        self.counters.received += 1;
        if !within(&controls.controls, MAX_CONTROL)
            || !Self::increasing(&mut self.last_control_t, controls.t_ns)
        {
            self.reject();
            return;
        }
        self.controls.push(controls.t_ns, controls.controls);
    }

    /// The delayed controls at `t_ns`, and whether any channel is stale.
    fn delayed_controls(&self, t_ns: u64) -> (Control, bool) {
        let mut u = self.trim_controls;
        let mut stale = false;
        for ch in 0..NU {
            let t = i128::from(t_ns) - self.delay_ns[ch];
            match self.controls.at(ch, t, self.stale_ns) {
                Some((v, s)) => {
                    u[ch] = v;
                    stale |= s;
                }
                None => stale = true,
            }
        }
        (u, stale)
    }

    /// Takes a buffered measurement if the step at `t_ns` reaches it; drops it if too old.
    fn take_due<T: Copy>(
        &mut self,
        pending: Option<(u64, T)>,
        t_ns: u64,
    ) -> (Option<(u64, T)>, Option<T>) {
        match pending {
            Some((t, v)) if t <= t_ns => {
                if t_ns - t > self.max_age_ns {
                    self.reject();
                    (None, None)
                } else {
                    (None, Some(v))
                }
            }
            other => (other, None),
        }
    }

    /// An IMU sample: one filter step, and the outputs of that step.
    pub fn on_imu(&mut self, imu: &Imu) -> StageOutput {
        self.counters.received += 1;
        if !within(&imu.gyro_radps, MAX_RATE_RADPS) || !within(&imu.accel_mps2, MAX_ACCEL_MPS2) {
            self.reject();
            return StageOutput::default();
        }
        let previous = self.last_imu_t;
        if !Self::increasing(&mut self.last_imu_t, imu.t_ns) {
            self.reject();
            return StageOutput::default();
        }
        let (pending_ins, ins) = self.take_due(self.pending_ins, imu.t_ns);
        self.pending_ins = pending_ins;
        let (pending_air, pitot) = self.take_due(self.pending_air, imu.t_ns);
        self.pending_air = pending_air;
        let sample = ImuSample {
            gyro_radps: Vector3::from(imu.gyro_radps),
            accel_mps2: Vector3::from(imu.accel_mps2),
        };
        let (u_obs, stale_obs) = self.delayed_controls(imu.t_ns);

        let mut report = StepReport::default();
        match previous.filter(|_| self.filter.is_initialised()) {
            None => {
                let Some(ins) = ins else {
                    return StageOutput::default();
                };
                report.reinitialised = self.filter.initialise(&sample, &ins);
            }
            Some(prev) => {
                let dt_s = (imu.t_ns - prev) as f64 * 1e-9;
                if dt_s > self.config.max_dt_s {
                    self.reject();
                    report.reinitialised = self.filter.restart(&sample, ins.as_ref(), dt_s);
                } else {
                    let (u_pred, stale_pred) = self.delayed_controls(prev);
                    let inputs = StepInputs {
                        imu: sample,
                        ins,
                        pitot_mps: pitot,
                        controls_predict: u_pred,
                        controls_observe: u_obs,
                    };
                    report = self.filter.step(dt_s, &inputs);
                    self.counters.steps += 1;
                    if stale_pred {
                        self.pending_status |= status::CONTROL_STALE;
                    }
                }
            }
        }
        if !self.filter.is_initialised() {
            return StageOutput::default();
        }
        if report.reinitialised && self.filter.counters().initialisations > 1 {
            self.counters.reinitialisations += 1;
        }
        let rejected_groups = report.rejected.iter().filter(|r| **r).count() as u64;
        self.counters.rejected += rejected_groups;

        let mut bits = self.pending_status;
        if stale_obs {
            bits |= status::CONTROL_STALE;
        }
        if self.vibration_searching {
            bits |= status::VIBRATION_SEARCHING;
        } else if report.converged || self.filter.converged() {
            bits |= status::CONVERGED;
        }
        if report.pitot_fused {
            bits |= status::PITOT_FUSED;
        }
        if report.ins_fused {
            bits |= status::INS_FUSED;
        }
        if rejected_groups > 0 {
            bits |= status::INPUT_REJECTED;
        }
        if report.reinitialised {
            bits |= status::REINITIALISED;
        }
        self.pending_status = bits & (status::INPUT_REJECTED | status::CONTROL_STALE);

        let produced = self.produced;
        self.produced += 1;
        let mut out = StageOutput::default();
        if produced.is_multiple_of(u64::from(self.output.estimate_every)) {
            out.estimate = Some(self.estimate(imu, &u_obs, &report, bits));
            self.pending_status = 0;
            self.counters.estimates += 1;
        }
        if produced.is_multiple_of(u64::from(self.output.state_every)) {
            out.state = Some(self.state(imu));
            self.counters.states += 1;
        }
        out
    }

    fn estimate(&self, imu: &Imu, u: &Control, report: &StepReport, bits: u32) -> WindEstimate {
        let x = self.filter.x();
        let aero = self.filter.outputs(u);
        WindEstimate {
            seq: 0,
            t_ns: imu.t_ns,
            ingest_ns: imu.ingest_ns,
            wind_ned_mps: self.filter.wind_ned_mps().into(),
            wind_ned_std_mps: self.filter.wind_ned_std_mps().into(),
            euler_rad: [x[idx::PHI], x[idx::THETA], x[idx::PSI]],
            wind_body_mps: aero.wind_body_mps.into(),
            air_velocity_body_mps: aero.air_velocity_body_mps.into(),
            aero_force_mps2: aero.force_mps2.into(),
            aero_moment_nm: aero.moment_nm.into(),
            nis: if report.nis_dof == 0 { 0.0 } else { report.nis },
            nis_dof: report.nis_dof,
            status: bits,
        }
    }

    fn state(&self, imu: &Imu) -> EstimatorState {
        let mut msg = EstimatorState {
            seq: 0,
            t_ns: imu.t_ns,
            ingest_ns: imu.ingest_ns,
            n: self.filter.states() as u32,
            ..EstimatorState::default()
        };
        let std = self.filter.std();
        for (k, (x, s)) in self.filter.x().iter().zip(std.iter()).enumerate() {
            if let (Some(mx), Some(ms)) = (msg.x.get_mut(k), msg.std.get_mut(k)) {
                *mx = *x;
                *ms = *s;
            }
        }
        msg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn the_control_history_interpolates_between_samples() {
        let mut h = ControlHistory::new();
        h.push(10 * MS, [0.0, 1.0, 2.0, 3.0]);
        h.push(20 * MS, [1.0, 3.0, 2.0, 0.0]);
        let stale = 200 * i128::from(MS);
        let (v, s) = h.at(0, i128::from(15 * MS), stale).unwrap();
        assert!((v - 0.5).abs() < 1e-12 && !s);
        let (v, s) = h.at(1, i128::from(12 * MS), stale).unwrap();
        assert!((v - 1.4).abs() < 1e-12 && !s);
        // Exactly on a sample.
        assert_eq!(h.at(3, i128::from(20 * MS), stale), Some((0.0, false)));
        assert_eq!(h.at(3, i128::from(10 * MS), stale), Some((3.0, false)));
    }

    #[test]
    fn the_control_history_holds_and_flags_outside_its_span() {
        let mut h = ControlHistory::new();
        assert_eq!(h.at(0, 0, 1), None);
        h.push(100 * MS, [1.0; NU]);
        h.push(110 * MS, [2.0; NU]);
        let stale = 50 * i128::from(MS);
        // Before the oldest sample: held, flagged.
        assert_eq!(h.at(0, i128::from(90 * MS), stale), Some((1.0, true)));
        assert_eq!(h.at(0, -5, stale), Some((1.0, true)));
        // After the newest: held, flagged only once older than the staleness.
        assert_eq!(h.at(0, i128::from(150 * MS), stale), Some((2.0, false)));
        assert_eq!(h.at(0, i128::from(170 * MS), stale), Some((2.0, true)));
    }

    #[test]
    fn interpolating_across_a_gap_in_the_controls_is_flagged() {
        let mut h = ControlHistory::new();
        h.push(100 * MS, [0.0; NU]);
        h.push(200 * MS, [1.0; NU]);
        h.push(301 * MS, [2.0; NU]);
        let stale = 500 * i128::from(MS);
        // 100 ms apart: not yet a gap.
        let (v, s) = h.at(0, i128::from(150 * MS), stale).unwrap();
        assert!((v - 0.5).abs() < 1e-12 && !s);
        // 101 ms apart: interpolated, flagged.
        let (v, s) = h.at(0, i128::from(250 * MS), stale).unwrap();
        assert!((v - (1.0 + 50.0 / 101.0)).abs() < 1e-12 && s);
    }

    #[test]
    fn the_control_history_keeps_the_newest_samples_when_full() {
        let mut h = ControlHistory::new();
        for k in 0..(CONTROL_HISTORY as u64 + 10) {
            h.push(k * MS, [k as f64; NU]);
        }
        assert_eq!(h.len, CONTROL_HISTORY);
        let newest = CONTROL_HISTORY as u64 + 9;
        assert_eq!(
            h.at(2, i128::from(newest * MS), 1),
            Some((newest as f64, false))
        );
        // The oldest kept is sample 10; sample 5 fell out.
        assert_eq!(h.at(2, i128::from(5 * MS), 1), Some((10.0, true)));
        let (v, s) = h.at(2, i128::from(100 * MS + MS / 2), 1).unwrap();
        assert!((v - 100.5).abs() < 1e-12 && !s);
    }

    #[test]
    fn each_channel_gets_its_own_delay() {
        let mut v = heliwind_shared::vehicle::Vehicle::default_r50().unwrap();
        v.delay_s = [0.0, 0.02, 0.05, 0.1];
        let config = EstimatorConfig::builtin().unwrap();
        let mut stage = Stage::new(&v, &config).unwrap();
        // A ramp: control = t in seconds on every channel, at 100 Hz.
        for k in 0..=50u64 {
            stage.on_controls(&Controls {
                t_ns: k * 10 * MS,
                controls: [k as f64 * 0.01; NU],
                ..Controls::default()
            });
        }
        let (u, stale) = stage.delayed_controls(455 * MS);
        assert!(!stale);
        // Channel 0 has no delay and the history ends at 0.5 s: interpolated at 0.455 s.
        let expected = [0.455, 0.435, 0.405, 0.355];
        for ch in 0..NU {
            assert!(
                (u[ch] - expected[ch]).abs() < 1e-12,
                "channel {ch}: {}",
                u[ch]
            );
        }
        // Delayed beyond the start of the history: flagged.
        let (_, stale) = stage.delayed_controls(60 * MS);
        assert!(stale, "channel 3 needs t = −40 ms");
        // No controls at all: trim, flagged.
        let fresh = Stage::new(&v, &config).unwrap();
        let (u, stale) = fresh.delayed_controls(MS);
        assert!(stale);
        assert_eq!(u, fresh.filter.model().trim_controls());
    }
}
