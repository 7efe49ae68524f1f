//! The sensors of the simulated helicopter and of the ground: IMU (noise, constant bias, rotor
//! vibration lines, lever-arm specific force), INS (attitude, NED velocity and position with
//! noise), Pitot (one-sided, floored), ultrasonic anemometer (noise, resolution), rotor speed,
//! and the fault injector (dropouts, outliers, NaN bursts, timestamp jitter).
//!
//! The accelerometer measures the specific force at its own location,
//! `a = F̄a + ω̇ × r + ω × (ω × r)` (the full rigid-body form; the paper's Eq. 43 without the
//! centripetal term), with ω̇ and F̄a from the truth model at the sample instant. The Pitot reads
//! the true airspeed along body x, `V_i = U − U_w` (Eq. 44) with the physical wind at the CG,
//! plus noise; it never reads below 0 and reads 0 below its floor (a Pitot has no useful dynamic
//! pressure at walking speed).

use rand::Rng;
use rand_chacha::ChaCha20Rng;
use rand_distr::StandardNormal;

use crate::rng::{self, Stream};

/// IMU errors.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct ImuParams {
    /// White noise σ of each gyro sample, rad/s.
    pub gyro_noise_radps: f64,
    /// White noise σ of each accelerometer sample, m/s².
    pub accel_noise_mps2: f64,
    /// σ of the constant gyro bias drawn per seed and axis, rad/s.
    pub gyro_bias_std_radps: f64,
    /// σ of the constant accelerometer bias drawn per seed and axis, m/s².
    pub accel_bias_std_mps2: f64,
    /// Accelerometer vibration amplitude of the main-rotor 1/rev, 2/rev and tail-rotor 1/rev
    /// lines on the z axis (x and y carry half), m/s².
    pub vibration_accel_mps2: [f64; 3],
    /// Gyro vibration amplitude of the same lines on x and y (z carries half), rad/s.
    pub vibration_gyro_radps: [f64; 3],
}

/// INS errors (white).
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct InsParams {
    /// σ of roll, pitch, yaw, rad.
    pub euler_noise_rad: [f64; 3],
    /// σ of each NED velocity component, m/s.
    pub velocity_noise_mps: f64,
    /// σ of the north, east, down position, m.
    pub position_noise_m: [f64; 3],
}

/// Pitot errors.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct PitotParams {
    /// White noise σ, m/s.
    pub noise_mps: f64,
    /// Below this reading the Pitot reports 0, m/s.
    pub floor_mps: f64,
}

/// The ground anemometer.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct AnemometerParams {
    /// Distance upwind of the hover point (same height), m.
    pub distance_m: f64,
    /// White noise σ per component, m/s.
    pub noise_mps: f64,
    /// Output resolution, m/s (0: none).
    pub resolution_mps: f64,
}

/// Faults of one topic.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct TopicFaults {
    /// Mean number of dropouts (gaps) per minute.
    pub dropouts_per_min: f64,
    /// Shortest and longest gap, s.
    pub dropout_s: [f64; 2],
    /// Probability that a sample carries a spike in one field.
    pub outlier_probability: f64,
    /// Mean number of NaN bursts per minute.
    pub nan_bursts_per_min: f64,
    /// Fewest and most samples of a NaN burst.
    pub nan_burst_samples: [u32; 2],
    /// σ of the timestamp jitter, s (clipped to ±3σ and below 40 % of the sample period).
    pub jitter_std_s: f64,
}

impl TopicFaults {
    /// No faults.
    pub const NONE: TopicFaults = TopicFaults {
        dropouts_per_min: 0.0,
        dropout_s: [0.0, 0.0],
        outlier_probability: 0.0,
        nan_bursts_per_min: 0.0,
        nan_burst_samples: [0, 0],
        jitter_std_s: 0.0,
    };

    /// Whether any fault is on.
    pub fn any(&self) -> bool {
        self.dropouts_per_min > 0.0
            || self.outlier_probability > 0.0
            || self.nan_bursts_per_min > 0.0
            || self.jitter_std_s > 0.0
    }
}

/// Faults of the raw input topics.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct Faults {
    /// `/sensors/imu`.
    pub imu: TopicFaults,
    /// `/sensors/ins`.
    pub ins: TopicFaults,
    /// `/sensors/air`.
    pub air: TopicFaults,
    /// `/fcs/controls`.
    pub controls: TopicFaults,
}

impl Faults {
    /// No faults anywhere.
    pub const NONE: Faults = Faults {
        imu: TopicFaults::NONE,
        ins: TopicFaults::NONE,
        air: TopicFaults::NONE,
        controls: TopicFaults::NONE,
    };
}

/// What the injector does to one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultAction {
    /// The sample is lost.
    pub drop: bool,
    /// Field to set to NaN (index into the message's data fields), if any.
    pub nan_field: Option<usize>,
    /// Field to spike and the spike's sign and size in units of the field's typical outlier
    /// magnitude, if any.
    pub outlier: Option<(usize, f64)>,
    /// Timestamp shift, ns.
    pub jitter_ns: i64,
}

/// Seeded fault process of one topic.
#[derive(Debug, Clone)]
pub struct FaultInjector {
    params: TopicFaults,
    fields: usize,
    jitter_clip_s: f64,
    rng: ChaCha20Rng,
    next_dropout_s: f64,
    dropout_until_s: f64,
    next_nan_s: f64,
    nan_left: u32,
    nan_field: usize,
}

fn exponential(rng: &mut ChaCha20Rng, rate_per_s: f64) -> f64 {
    if rate_per_s <= 0.0 {
        return f64::INFINITY;
    }
    let u: f64 = rng.random::<f64>();
    -(1.0 - u).ln() / rate_per_s
}

impl FaultInjector {
    /// An injector for a topic whose messages have `fields` data fields and period `period_s`.
    pub fn new(params: TopicFaults, fields: usize, period_s: f64, mut rng: ChaCha20Rng) -> Self {
        let next_dropout_s = exponential(&mut rng, params.dropouts_per_min / 60.0);
        let next_nan_s = exponential(&mut rng, params.nan_bursts_per_min / 60.0);
        FaultInjector {
            params,
            fields: fields.max(1),
            jitter_clip_s: (3.0 * params.jitter_std_s).min(0.4 * period_s),
            rng,
            next_dropout_s,
            dropout_until_s: f64::NEG_INFINITY,
            next_nan_s,
            nan_left: 0,
            nan_field: 0,
        }
    }

    /// The faults of the sample at `t_s` (recorded time).
    pub fn decide(&mut self, t_s: f64) -> FaultAction {
        let p = self.params;
        let mut action = FaultAction {
            drop: false,
            nan_field: None,
            outlier: None,
            jitter_ns: 0,
        };
        if !p.any() {
            return action;
        }
        while t_s >= self.next_dropout_s {
            let [lo, hi] = p.dropout_s;
            let len = lo + (hi - lo).max(0.0) * self.rng.random::<f64>();
            self.dropout_until_s = self.next_dropout_s + len;
            self.next_dropout_s += len + exponential(&mut self.rng, p.dropouts_per_min / 60.0);
        }
        if t_s < self.dropout_until_s {
            action.drop = true;
            return action;
        }
        if self.nan_left == 0 && t_s >= self.next_nan_s {
            let [lo, hi] = p.nan_burst_samples;
            self.nan_left = lo + self.rng.random_range(0..=hi.saturating_sub(lo));
            self.nan_field = self.rng.random_range(0..self.fields);
            self.next_nan_s = t_s + exponential(&mut self.rng, p.nan_bursts_per_min / 60.0);
        }
        if self.nan_left > 0 {
            self.nan_left -= 1;
            action.nan_field = Some(self.nan_field);
        } else if p.outlier_probability > 0.0 && self.rng.random::<f64>() < p.outlier_probability {
            let field = self.rng.random_range(0..self.fields);
            let size = 3.0 + 7.0 * self.rng.random::<f64>();
            let sign = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
            action.outlier = Some((field, sign * size));
        }
        if p.jitter_std_s > 0.0 {
            let n: f64 = self.rng.sample(StandardNormal);
            let j = (n * p.jitter_std_s).clamp(-self.jitter_clip_s, self.jitter_clip_s);
            action.jitter_ns = (j * 1e9).round() as i64;
        }
        action
    }
}

/// Applies a fault action to a message's data fields (`fields[i]` mutable references, with the
/// typical outlier magnitude of each).
pub fn apply(action: &FaultAction, fields: &mut [&mut f64], outlier_magnitude: &[f64]) {
    if let Some(i) = action.nan_field
        && let Some(f) = fields.get_mut(i)
    {
        **f = f64::NAN;
    }
    if let Some((i, size)) = action.outlier
        && let (Some(f), Some(m)) = (fields.get_mut(i), outlier_magnitude.get(i))
    {
        **f += size * m;
    }
}

/// A white Gaussian noise source.
#[derive(Debug, Clone)]
pub struct Noise {
    rng: ChaCha20Rng,
}

impl Noise {
    /// Noise from `seed`'s `stream`.
    pub fn new(seed: u64, stream: Stream) -> Noise {
        Noise {
            rng: rng::stream(seed, stream),
        }
    }

    /// One sample of σ `std`.
    pub fn draw(&mut self, std: f64) -> f64 {
        let n: f64 = self.rng.sample(StandardNormal);
        n * std
    }

    /// Three samples of σ `std[i]`.
    pub fn draw3(&mut self, std: &[f64; 3]) -> [f64; 3] {
        [self.draw(std[0]), self.draw(std[1]), self.draw(std[2])]
    }
}

/// How the rotor really turns: what makes the vibration lines and what `/sensors/rotor` reads.
/// By default the vehicle file's `[rotor]` at a constant speed; a capture whose lines the
/// pipeline was never told gives another rotor here (the file may have none) and a drift.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct RotorTruth {
    /// The true rotor; `None`: the vehicle file's `[rotor]` (no vibration without one).
    pub rotor: Option<heliwind_shared::vehicle::Rotor>,
    /// Relative amplitude of a sinusoidal drift of the rotor speed (0.05: ±5 %), 0 none.
    pub drift_fraction: f64,
    /// Period of that drift, s.
    pub drift_period_s: f64,
}

impl RotorTruth {
    /// The vehicle file's rotor at its constant speed.
    pub const FILE: RotorTruth = RotorTruth {
        rotor: None,
        drift_fraction: 0.0,
        drift_period_s: 0.0,
    };

    /// The speed factor at `t_s`: the rotor turns at `main_rpm × factor`.
    pub fn speed_factor(&self, t_s: f64) -> f64 {
        if self.drift_fraction == 0.0 {
            return 1.0;
        }
        let w = std::f64::consts::TAU / self.drift_period_s;
        1.0 + self.drift_fraction * (w * t_s).sin()
    }

    /// ∫₀ᵗ speed factor dt, s: the time a rotor at constant speed would need for the
    /// revolutions made by `t_s` (the phase of every line is 2π f · this).
    pub fn revolution_time_s(&self, t_s: f64) -> f64 {
        if self.drift_fraction == 0.0 {
            return t_s;
        }
        let w = std::f64::consts::TAU / self.drift_period_s;
        t_s + self.drift_fraction * (1.0 - (w * t_s).cos()) / w
    }
}

/// The IMU: truth rates and specific force to a measurement.
#[derive(Debug, Clone)]
pub struct ImuModel {
    params: ImuParams,
    gyro_bias_radps: [f64; 3],
    accel_bias_mps2: [f64; 3],
    /// Vibration lines, Hz (main 1/rev, 2/rev, tail 1/rev); empty without rotor data.
    lines_hz: Option<[f64; 3]>,
    /// The rotor's drift (the lines move together).
    rotor: RotorTruth,
    /// Phase per line (3), sensor (gyro, accel) and axis (3), rad.
    phase_rad: [[[f64; 3]; 2]; 3],
    noise: Noise,
}

impl ImuModel {
    /// The IMU of `seed`; `lines_hz` are the vibration frequencies (`None`: no vibration).
    pub fn new(params: ImuParams, lines_hz: Option<[f64; 3]>, seed: u64) -> ImuModel {
        let mut bias = Noise::new(seed, Stream::ImuBias);
        let g = params.gyro_bias_std_radps;
        let a = params.accel_bias_std_mps2;
        let gyro_bias_radps = bias.draw3(&[g, g, g]);
        let accel_bias_mps2 = bias.draw3(&[a, a, a]);
        let mut phases = rng::stream(seed, Stream::Vibration);
        let mut phase_rad = [[[0.0; 3]; 2]; 3];
        for line in &mut phase_rad {
            for sensor in line.iter_mut() {
                for p in sensor.iter_mut() {
                    *p = phases.random::<f64>() * std::f64::consts::TAU;
                }
            }
        }
        ImuModel {
            params,
            gyro_bias_radps,
            accel_bias_mps2,
            lines_hz,
            rotor: RotorTruth::FILE,
            phase_rad,
            noise: Noise::new(seed, Stream::ImuNoise),
        }
    }

    /// The same IMU with its lines drifting as `rotor` says (`lines_hz` at speed factor 1).
    pub fn with_rotor_drift(mut self, rotor: RotorTruth) -> ImuModel {
        self.rotor = rotor;
        self
    }

    /// The constant biases drawn for this seed: (gyro rad/s, accel m/s²).
    pub fn biases(&self) -> ([f64; 3], [f64; 3]) {
        (self.gyro_bias_radps, self.accel_bias_mps2)
    }

    /// The vibration added at `t_s`: (gyro rad/s, accel m/s²).
    pub fn vibration(&self, t_s: f64) -> ([f64; 3], [f64; 3]) {
        let mut gyro = [0.0; 3];
        let mut accel = [0.0; 3];
        let Some(lines) = self.lines_hz else {
            return (gyro, accel);
        };
        const GYRO_AXIS: [f64; 3] = [1.0, 1.0, 0.5];
        const ACCEL_AXIS: [f64; 3] = [0.5, 0.5, 1.0];
        let revolutions_t_s = self.rotor.revolution_time_s(t_s);
        for (l, f) in lines.iter().enumerate() {
            let arg = std::f64::consts::TAU * f * revolutions_t_s;
            for axis in 0..3 {
                gyro[axis] += self.params.vibration_gyro_radps[l]
                    * GYRO_AXIS[axis]
                    * (arg + self.phase_rad[l][0][axis]).sin();
                accel[axis] += self.params.vibration_accel_mps2[l]
                    * ACCEL_AXIS[axis]
                    * (arg + self.phase_rad[l][1][axis]).sin();
            }
        }
        (gyro, accel)
    }

    /// A measurement at `t_s` of body rates `omega_radps` and specific force `accel_mps2`.
    pub fn measure(
        &mut self,
        t_s: f64,
        omega_radps: &[f64; 3],
        accel_mps2: &[f64; 3],
    ) -> ([f64; 3], [f64; 3]) {
        let (vg, va) = self.vibration(t_s);
        let gn = self.params.gyro_noise_radps;
        let an = self.params.accel_noise_mps2;
        let ng = self.noise.draw3(&[gn, gn, gn]);
        let na = self.noise.draw3(&[an, an, an]);
        let mut gyro = [0.0; 3];
        let mut accel = [0.0; 3];
        for i in 0..3 {
            gyro[i] = omega_radps[i] + self.gyro_bias_radps[i] + vg[i] + ng[i];
            accel[i] = accel_mps2[i] + self.accel_bias_mps2[i] + va[i] + na[i];
        }
        (gyro, accel)
    }
}

/// Rounds to a resolution (0: unchanged).
pub fn quantize(value: f64, resolution: f64) -> f64 {
    if resolution > 0.0 {
        (value / resolution).round() * resolution
    } else {
        value
    }
}

/// The Pitot reading of a true airspeed along body x.
pub fn pitot(params: &PitotParams, true_mps: f64, noise_mps: f64) -> f64 {
    let v = true_mps + noise_mps;
    if v < params.floor_mps.max(0.0) {
        0.0
    } else {
        v
    }
}
