//! A model-consistent simulated hover: the truth is the estimator's own model (RK4 at 1 kHz,
//! controls held between commands), flown in closed loop by a discrete LQR (from
//! `tests/data/r50_lqr.json`, made by `tests/data/make_lqr.py`) plus small random control
//! excitation; the sensors are the model's observation function plus Gaussian noise: IMU at
//! 200 Hz, INS at 50 Hz, Pitot at 50 Hz, controls at 100 Hz.

use std::sync::OnceLock;

use heliwind_estimator::model::{
    Control, MassForm, Model, State, dcm_inertial_to_body, idx, wrap_pi, zidx,
};
use heliwind_estimator::stage::{Stage, StageOutput};
use heliwind_shared::messages::{Air, Controls, EstimatorState, Imu, Ins, WindEstimate};
use heliwind_shared::vehicle::Vehicle;
use nalgebra::{SMatrix, SVector, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const LQR_JSON: &str = include_str!("../../data/r50_lqr.json");

/// The LQR gain K (4 × 16): U = U0 − K x, x = [13 model perturbations, heading-frame position].
pub fn lqr_gain() -> &'static SMatrix<f64, 4, 16> {
    static K: OnceLock<SMatrix<f64, 4, 16>> = OnceLock::new();
    K.get_or_init(|| {
        let v: serde_json::Value = serde_json::from_str(LQR_JSON).expect("LQR JSON");
        let rows = v["k"].as_array().expect("k rows");
        SMatrix::<f64, 4, 16>::from_fn(|i, j| rows[i][j].as_f64().expect("number"))
    })
}

/// Sensor noise, 1σ, and the control excitation.
#[derive(Debug, Clone, Copy)]
pub struct Noise {
    pub gyro_radps: f64,
    pub accel_mps2: f64,
    pub attitude_rad: f64,
    pub yaw_rad: f64,
    pub velocity_mps: f64,
    pub pitot_mps: f64,
    /// White excitation added to every control command, control units.
    pub control_excitation: f64,
    /// A constant accelerometer bias, body FRD, m/s².
    pub accel_bias_mps2: [f64; 3],
}

impl Default for Noise {
    fn default() -> Self {
        Noise {
            gyro_radps: 0.003,
            accel_mps2: 0.05,
            attitude_rad: 0.002,
            yaw_rad: 0.005,
            velocity_mps: 0.02,
            pitot_mps: 0.2,
            control_excitation: 0.01,
            accel_bias_mps2: [0.0; 3],
        }
    }
}

/// How the commanded heading moves.
#[derive(Debug, Clone, Copy)]
pub enum Heading {
    /// A fixed heading, rad.
    Constant(f64),
    /// From `from_rad`, turning at `rate_radps` after `start_s`, for `duration_s`.
    Sweep {
        from_rad: f64,
        rate_radps: f64,
        start_s: f64,
        duration_s: f64,
    },
}

impl Heading {
    fn at(&self, t_s: f64) -> f64 {
        match *self {
            Heading::Constant(h) => h,
            Heading::Sweep {
                from_rad,
                rate_radps,
                start_s,
                duration_s,
            } => wrap_pi(from_rad + rate_radps * (t_s - start_s).clamp(0.0, duration_s)),
        }
    }
}

/// One simulated flight's specification.
#[derive(Debug, Clone)]
pub struct FlightSpec {
    /// The truth vehicle.
    pub vehicle: Vehicle,
    pub duration_s: f64,
    /// Constant wind (where the air moves to), NED, m/s.
    pub wind_ned_mps: [f64; 3],
    pub heading: Heading,
    pub noise: Noise,
    pub seed: u64,
}

impl FlightSpec {
    pub fn hover(
        vehicle: Vehicle,
        duration_s: f64,
        wind_ned_mps: [f64; 3],
        heading_rad: f64,
        seed: u64,
    ) -> Self {
        FlightSpec {
            vehicle,
            duration_s,
            wind_ned_mps,
            heading: Heading::Constant(heading_rad),
            noise: Noise::default(),
            seed,
        }
    }
}

/// One input message of the estimator.
#[derive(Debug, Clone, Copy)]
pub enum Msg {
    Imu(Imu),
    Ins(Ins),
    Air(Air),
    Controls(Controls),
}

impl Msg {
    pub fn t_ns(&self) -> u64 {
        match self {
            Msg::Imu(m) => m.t_ns,
            Msg::Ins(m) => m.t_ns,
            Msg::Air(m) => m.t_ns,
            Msg::Controls(m) => m.t_ns,
        }
    }
}

/// A simulated flight: the input messages in time order (at equal times controls, INS and
/// air before the IMU, as a time-ordered capture would deliver them) and the truth.
#[derive(Debug, Clone)]
pub struct Flight {
    pub messages: Vec<Msg>,
    /// Truth at every IMU sample: (t_ns, augmented state with the wind).
    pub truth: Vec<(u64, State)>,
}

/// Feed-forward controls that hover a helicopter `mass_ratio` times heavier than its model
/// (the collective carries the extra weight, the pedal cancels its yaw moment).
pub fn hover_controls(vehicle: &Vehicle) -> Control {
    let ratio = vehicle.mass.current_kg / vehicle.mass.base_kg;
    let g = heliwind_estimator::model::G_MPS2;
    let d_col = -(ratio - 1.0) * g / vehicle.b[2][3];
    let d_ped = -vehicle.b[5][3] * d_col / vehicle.b[5][0];
    let mut u = Control::from_column_slice(&vehicle.trim.controls);
    u[3] += d_col;
    u[0] += d_ped;
    u
}

/// Flies the specification.
pub fn fly(spec: &FlightSpec) -> Flight {
    let model = Model::new(&spec.vehicle, MassForm::Physical).expect("truth model");
    let k = lqr_gain();
    let u_ff = hover_controls(&spec.vehicle);
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let n = |s: f64| Normal::new(0.0, s.max(1e-300)).expect("normal");
    let n_gyro = n(spec.noise.gyro_radps);
    let n_accel = n(spec.noise.accel_mps2);
    let n_att = n(spec.noise.attitude_rad);
    let n_yaw = n(spec.noise.yaw_rad);
    let n_vel = n(spec.noise.velocity_mps);
    let n_pitot = n(spec.noise.pitot_mps);
    let n_exc = n(spec.noise.control_excitation);

    let mut x = model.trim_state();
    x[idx::PSI] = spec.heading.at(0.0);
    for kk in 0..3 {
        x[idx::WIND + kk] = spec.wind_ned_mps[kk];
    }
    let mut pos = Vector3::<f64>::zeros();
    let mut u = u_ff;
    let steps_ms = (spec.duration_s * 1000.0).round() as u64;
    let mut messages = Vec::with_capacity((steps_ms / 5 * 2) as usize);
    let mut truth = Vec::with_capacity((steps_ms / 5) as usize);
    let dt = 1e-3;
    for ms in 0..=steps_ms {
        let t_ns = ms * 1_000_000;
        let t_s = ms as f64 * 1e-3;
        if ms % 10 == 0 {
            let psi_ref = spec.heading.at(t_s);
            let mut e = SVector::<f64, 16>::zeros();
            for i in 0..13 {
                e[i] = x[i] - model.trim_state()[i];
            }
            e[idx::PSI] = wrap_pi(x[idx::PSI] - psi_ref);
            let (s, c) = x[idx::PSI].sin_cos();
            e[13] = c * pos.x + s * pos.y;
            e[14] = -s * pos.x + c * pos.y;
            e[15] = pos.z;
            u = u_ff - k * e;
            for ch in 0..4 {
                u[ch] += n_exc.sample(&mut rng);
            }
            messages.push(Msg::Controls(Controls {
                t_ns,
                controls: [u[0], u[1], u[2], u[3]],
                ..Controls::default()
            }));
        }
        if ms % 20 == 0 {
            let c = dcm_inertial_to_body(x[idx::PHI], x[idx::THETA], x[idx::PSI]);
            let v = c.transpose() * Vector3::new(x[0], x[1], x[2]);
            messages.push(Msg::Ins(Ins {
                t_ns,
                euler_rad: [
                    x[idx::PHI] + n_att.sample(&mut rng),
                    x[idx::THETA] + n_att.sample(&mut rng),
                    wrap_pi(x[idx::PSI] + n_yaw.sample(&mut rng)),
                ],
                vel_ned_mps: [
                    v.x + n_vel.sample(&mut rng),
                    v.y + n_vel.sample(&mut rng),
                    v.z + n_vel.sample(&mut rng),
                ],
                pos_ned_m: [pos.x, pos.y, pos.z],
                ..Ins::default()
            }));
        }
        if ms % 20 == 10 {
            let z = model.observe(&x, &u);
            messages.push(Msg::Air(Air {
                t_ns,
                airspeed_mps: (z[zidx::PITOT] + n_pitot.sample(&mut rng)).max(0.0),
                density_kgpm3: 1.225,
                ..Air::default()
            }));
        }
        if ms % 5 == 0 {
            let z = model.observe(&x, &u);
            messages.push(Msg::Imu(Imu {
                t_ns,
                gyro_radps: [
                    z[0] + n_gyro.sample(&mut rng),
                    z[1] + n_gyro.sample(&mut rng),
                    z[2] + n_gyro.sample(&mut rng),
                ],
                accel_mps2: [
                    z[3] + spec.noise.accel_bias_mps2[0] + n_accel.sample(&mut rng),
                    z[4] + spec.noise.accel_bias_mps2[1] + n_accel.sample(&mut rng),
                    z[5] + spec.noise.accel_bias_mps2[2] + n_accel.sample(&mut rng),
                ],
                ..Imu::default()
            }));
            truth.push((t_ns, x));
        }
        let c = dcm_inertial_to_body(x[idx::PHI], x[idx::THETA], x[idx::PSI]);
        pos += c.transpose() * Vector3::new(x[0], x[1], x[2]) * dt;
        x = model.step(&x, &u, dt);
    }
    Flight { messages, truth }
}

/// Everything the stage published for a flight.
#[derive(Debug, Default)]
pub struct Run {
    pub estimates: Vec<WindEstimate>,
    pub states: Vec<EstimatorState>,
}

/// Feeds one message to the stage.
pub fn feed(stage: &mut Stage, msg: &Msg) -> StageOutput {
    match msg {
        Msg::Imu(m) => stage.on_imu(m),
        Msg::Ins(m) => {
            stage.on_ins(m);
            StageOutput::default()
        }
        Msg::Air(m) => {
            stage.on_air(m);
            StageOutput::default()
        }
        Msg::Controls(m) => {
            stage.on_controls(m);
            StageOutput::default()
        }
    }
}

/// Feeds every message to the stage and collects its outputs.
pub fn run(stage: &mut Stage, messages: &[Msg]) -> Run {
    let mut out = Run::default();
    for m in messages {
        let o = feed(stage, m);
        if let Some(e) = o.estimate {
            out.estimates.push(e);
        }
        if let Some(s) = o.state {
            out.states.push(s);
        }
    }
    out
}

/// The largest horizontal-plus-vertical wind error of the estimates after `from_s`, m/s.
pub fn max_wind_error_after(estimates: &[WindEstimate], truth_ned: [f64; 3], from_s: f64) -> f64 {
    estimates
        .iter()
        .filter(|e| e.t_ns as f64 * 1e-9 >= from_s)
        .map(|e| {
            (0..3)
                .map(|k| (e.wind_ned_mps[k] - truth_ned[k]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

/// The mean estimated wind after `from_s`, NED, m/s.
pub fn mean_wind_after(estimates: &[WindEstimate], from_s: f64) -> [f64; 3] {
    let sel: Vec<_> = estimates
        .iter()
        .filter(|e| e.t_ns as f64 * 1e-9 >= from_s)
        .collect();
    let n = sel.len().max(1) as f64;
    std::array::from_fn(|k| sel.iter().map(|e| e.wind_ned_mps[k]).sum::<f64>() / n)
}
