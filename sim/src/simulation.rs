//! The simulation loop: integrates the truth vehicle in its wind at a fixed RK4 step, runs the
//! controller at the controls rate, samples every sensor at its own rate and yields the messages
//! in non-decreasing `t_ns` order across all topics ([`Simulation`] is an iterator of
//! [`Sample`]s).
//!
//! # Timing conventions
//!
//! - Recording starts after `settle_s` of flight; `t_ns` counts from 0 at that instant.
//! - A control command computed at `t` acts (after the file's delay, rounded to the step, and
//!   the actuator lag) from `t` on, held until the next command: zero-order hold, as a servo sees
//!   it.
//! - A sensor sample at `t` reflects the controls that acted *before* `t` (the left limit), so a
//!   filter that predicts from `t_k` to `t_k+1` with the command of `t_k` and then compares with
//!   the IMU at `t_k+1` sees exactly the truth. At equal `t_ns` the sensor samples come before the
//!   controls command of that instant.
//! - `/truth/state` carries the controls that act from its instant on (the right limit).
//! - With timestamp jitter a sample's `t_ns` moves by up to 40 % of its period; the loop holds
//!   samples back long enough to keep the output sorted.

use std::cmp::Ordering;
use std::collections::{BTreeMap, BinaryHeap};

use heliwind_shared::capture::AnyMessage;
use heliwind_shared::messages::{
    Air, Anemometer, Controls, Imu, Ins, Message, RotorSpeed, TruthState, TruthWind,
};
use heliwind_shared::topics;
use heliwind_shared::vehicle::{CONTROLS, GUST_STATES, STATES, Vehicle, limits as vehicle_limits};

use crate::control::{FlightMode, HoverController, LqrWeights, Reference, Stick};
use crate::dryden::DrydenParams;
use crate::error::SimError;
use crate::rng::{self, Stream};
use crate::scenario::{KNOT_MPS, STEP_NS, Scenario, period_ns};
use crate::sensors::{self, FaultAction, FaultInjector, ImuModel, Noise};
use crate::truth::{self, ACT, GUST, GUST_MODEL, N, POS, TruthModel, wrap_pi};
use crate::wind::WindField;

/// Declares [`Sample`] from one table: variant, message type and capture topic, in the order of
/// the topics at equal `t_ns` (sensors before the command of the same instant).
macro_rules! samples {
    ($($variant:ident($ty:ty) => $topic:ident),* $(,)?) => {
        /// One message of a simulated capture, tagged with the capture topic it goes on. What
        /// every message has (`t_ns`, `seq`, its schema and encoding) is [`AnyMessage`]'s.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub enum Sample {
            $(
                #[doc = concat!("On `topics::", stringify!($topic), "`.")]
                $variant($ty),
            )*
        }

        /// How many capture topics there are.
        const TOPIC_COUNT: usize = [$(stringify!($variant)),*].len();

        impl Sample {
            /// The topic it is published on.
            pub fn topic(&self) -> &'static str {
                match self { $(Sample::$variant(_) => topics::$topic.name()),* }
            }

            /// The message.
            pub fn message(&self) -> AnyMessage {
                match *self { $(Sample::$variant(m) => m.into()),* }
            }

            fn set_seq(&mut self, seq: u64) {
                match self { $(Sample::$variant(m) => m.set_seq(seq)),* }
            }

            /// Its topic's place in the table, from 0.
            fn rank(&self) -> usize {
                let mut rank = 0;
                $(
                    if matches!(self, Sample::$variant(_)) {
                        return rank;
                    }
                    rank += 1;
                )*
                rank
            }
        }
    };
}

samples! {
    Imu(Imu) => SENSORS_IMU,
    Ins(Ins) => SENSORS_INS,
    Air(Air) => SENSORS_AIR,
    Rotor(RotorSpeed) => SENSORS_ROTOR,
    Controls(Controls) => FCS_CONTROLS,
    Anemometer(Anemometer) => REFERENCE_ANEMOMETER,
    TruthState(TruthState) => TRUTH_STATE,
    TruthWind(TruthWind) => TRUTH_WIND,
}

impl Sample {
    /// Its `t_ns`.
    pub fn t_ns(&self) -> u64 {
        self.message().t_ns()
    }

    /// Its `seq`.
    pub fn seq(&self) -> u64 {
        self.message().seq()
    }
}

#[derive(Debug)]
struct Pending {
    t_ns: u64,
    rank: usize,
    order: u64,
    sample: Sample,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    // Reversed: BinaryHeap is a max-heap and the earliest sample must come out first.
    fn cmp(&self, other: &Self) -> Ordering {
        (other.t_ns, other.rank, other.order).cmp(&(self.t_ns, self.rank, self.order))
    }
}

/// Ring buffer of control commands, to apply the per-channel delay.
#[derive(Debug, Clone)]
struct CommandHistory {
    entries: Vec<(u64, [f64; CONTROLS])>,
    next: usize,
    len: usize,
}

impl CommandHistory {
    fn new(capacity: usize, t_ns: u64, command: [f64; CONTROLS]) -> Self {
        let mut h = CommandHistory {
            entries: vec![(0, command); capacity.max(2)],
            next: 0,
            len: 0,
        };
        h.push(t_ns, command);
        h
    }

    fn push(&mut self, t_ns: u64, command: [f64; CONTROLS]) {
        let cap = self.entries.len();
        if let Some(slot) = self.entries.get_mut(self.next) {
            *slot = (t_ns, command);
        }
        self.next = (self.next + 1) % cap;
        self.len = (self.len + 1).min(cap);
    }

    /// The latest command issued at or before `t_ns` (the oldest kept if none).
    fn at(&self, t_ns: u64) -> [f64; CONTROLS] {
        let cap = self.entries.len();
        let mut oldest = [0.0; CONTROLS];
        for back in 1..=self.len {
            let i = (self.next + cap - back) % cap;
            if let Some((t, c)) = self.entries.get(i) {
                if *t <= t_ns {
                    return *c;
                }
                oldest = *c;
            }
        }
        oldest
    }
}

#[derive(Debug, Clone, Copy)]
struct Periods {
    imu: u64,
    ins: u64,
    air: u64,
    controls: u64,
    rotor: Option<u64>,
    anemometer: Option<u64>,
    truth: u64,
}

#[derive(Debug, Clone, Default)]
struct Stats {
    n: u64,
    pos_sq: f64,
    pos_max: f64,
    height_max: f64,
    heading_sq: f64,
    heading_max: f64,
    w0_sum: [f64; 2],
    speed_sum: f64,
    speed_min: f64,
    speed_max: f64,
    turb_sum: [f64; 3],
    turb_sq: [f64; 3],
}

/// What a simulation did: the numbers a user checks first.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Recorded duration, s.
    pub duration_s: f64,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
    /// Largest distance of the CG from the hover point, m.
    pub position_error_max_m: f64,
    /// RMS distance of the CG from the hover point, m.
    pub position_error_rms_m: f64,
    /// Largest height error, m.
    pub height_error_max_m: f64,
    /// Largest heading error against the commanded heading, degrees.
    pub heading_error_max_deg: f64,
    /// RMS heading error, degrees.
    pub heading_error_rms_deg: f64,
    /// Mean of the truth sustained wind at the CG: speed of the mean vector, kt.
    pub sustained_speed_mean_kt: f64,
    /// Smallest and largest truth sustained speed at the CG, kt.
    pub sustained_speed_range_kt: [f64; 2],
    /// Direction the mean sustained wind comes from, degrees [0, 360).
    pub sustained_direction_from_deg: f64,
    /// σ of the truth turbulence at the CG, NED, m/s.
    pub turbulence_std_ned_mps: [f64; 3],
    /// The Dryden parameters in use (`None` without turbulence).
    pub dryden: Option<DrydenParams>,
    /// Speed at which the frozen turbulence blows past, m/s.
    pub advection_speed_mps: f64,
    /// Time an eddy takes from the anemometer to the hover point, s.
    pub anemometer_lead_s: f64,
    /// Truth mass, kg.
    pub truth_mass_kg: f64,
    /// RMS relative error of the truth's aerodynamic derivatives against the file.
    pub derivative_error_rms: f64,
    /// Controls of the truth hover trim at the start, `[ped lat lon col]`.
    pub trim_controls: [f64; CONTROLS],
    /// Roll and pitch of the truth hover trim at the start, degrees.
    pub trim_attitude_deg: [f64; 2],
    /// Whether the trim solve converged (otherwise the flight started at the file's trim).
    pub trim_converged: bool,
    /// Constant IMU biases of this seed: gyro rad/s, accel m/s².
    pub imu_bias: ([f64; 3], [f64; 3]),
}

/// A running simulation: an iterator over the capture's messages in time order.
#[derive(Debug)]
pub struct Simulation {
    scenario: Scenario,
    seed: u64,
    vehicle_density: f64,
    imu_offset_m: [f64; 3],
    rotor_rpm: Option<f64>,
    truth: TruthModel,
    wind: WindField,
    controller: HoverController,
    imu: ImuModel,
    ins_noise: Noise,
    air_noise: Noise,
    anemometer_noise: Noise,
    rotor_noise: Noise,
    faults: [FaultInjector; 4],
    x: [f64; N],
    t_ns: u64,
    settle_ns: u64,
    duration_ns: u64,
    periods: Periods,
    next_anemometer_ns: u64,
    command: [f64; CONTROLS],
    history: CommandHistory,
    delay_ns: [u64; CONTROLS],
    hover_ned_m: [f64; 3],
    heading0_rad: f64,
    anemometer_ned_m: [f64; 3],
    heap: BinaryHeap<Pending>,
    horizon_ns: u64,
    order: u64,
    seq: [u64; TOPIC_COUNT],
    stats: Stats,
    trim_controls: [f64; CONTROLS],
    trim_attitude: [f64; 2],
    trim_converged: bool,
    done: bool,
}

fn add3(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

impl Simulation {
    /// Sets up `scenario` on `vehicle` for `duration_s` of recording with `seed`.
    pub fn new(
        scenario: &Scenario,
        vehicle: &Vehicle,
        seed: u64,
        duration_s: f64,
    ) -> Result<Simulation, SimError> {
        scenario.validate(duration_s)?;
        let s = scenario.clone();
        // The helicopter as built: the file with the flight's IMU position and control delays.
        let installed = s.installed_vehicle(vehicle);
        let vehicle = &installed;
        let invalid = |field: &str, reason: &str| SimError::InvalidScenario {
            scenario: s.name.clone(),
            field: field.to_owned(),
            reason: reason.to_owned(),
        };
        let period = |hz: f64, field: &str| {
            period_ns(hz).ok_or_else(|| invalid(field, "has no whole-nanosecond period"))
        };
        // The rotor that really turns: the scenario's, else the file's.
        let true_rotor = s.rotor.rotor.or(vehicle.rotor);
        let periods = Periods {
            imu: period(s.rates.imu_hz, "rates.imu_hz")?,
            ins: period(s.rates.ins_hz, "rates.ins_hz")?,
            air: period(s.rates.air_hz, "rates.air_hz")?,
            controls: period(s.rates.controls_hz, "rates.controls_hz")?,
            rotor: if s.rates.rotor_hz > 0.0 && true_rotor.is_some() {
                Some(period(s.rates.rotor_hz, "rates.rotor_hz")?)
            } else {
                None
            },
            anemometer: if s.rates.anemometer_hz > 0.0 {
                Some(period(s.rates.anemometer_hz, "rates.anemometer_hz")?)
            } else {
                None
            },
            truth: period(s.rates.truth_hz, "rates.truth_hz")?,
        };
        let settle_ns = (s.settle_s * 1e9).round() as u64;
        let duration_ns = (duration_s * 1e9).round() as u64;
        let step_s = STEP_NS as f64 * 1e-9;

        let truth = TruthModel::new(vehicle, &s.truth, seed)?;

        let h = s.flight.hover_height_m;
        let hover_ned_m = [0.0, 0.0, -h];
        let dist = s.sensors.anemometer.distance_m;
        let mut wind = WindField::new(&s.wind, hover_ned_m, dist, seed)?;
        wind.prepare(step_s);
        let chi = s.wind.direction_from_deg.to_radians();
        // The air moves to χ + π, so upwind is towards χ.
        let anemometer_ned_m = [dist * chi.cos(), dist * chi.sin(), -h];
        let heading0_rad = wrap_pi(chi - s.flight.sideslip_deg.to_radians());

        let controls_dt = periods.controls as f64 * 1e-9;
        let (weights, stick) = match s.flight.mode {
            FlightMode::Autopilot => (LqrWeights::AUTOPILOT, None),
            FlightMode::Pilot => (
                LqrWeights::PILOT,
                Some(Stick::new(
                    s.flight.pilot_stick_std,
                    s.flight.pilot_stick_tau_s,
                    controls_dt,
                    rng::stream(seed, Stream::Pilot),
                )),
            ),
        };
        let mut controller = HoverController::new(vehicle, controls_dt, &weights, stick)?;

        let w0 = wind.sustained(0.0, &hover_ned_m);
        let (trim_state, trim_controls, trim_converged) = match truth.hover_trim(heading0_rad, &w0)
        {
            Some((x, u)) => (x, u, true),
            None => {
                let mut x = vehicle.trim.state;
                x[8] = heading0_rad;
                (x, vehicle.trim.controls, false)
            }
        };
        let mut x = [0.0; N];
        x[..STATES].copy_from_slice(&trim_state);
        x[POS..POS + 3].copy_from_slice(&hover_ned_m);
        x[ACT..ACT + CONTROLS].copy_from_slice(&trim_controls);
        let dw = wind.turbulence(0.0, &hover_ned_m);
        x[GUST..GUST + 3].copy_from_slice(&dw);
        if s.truth.gust_model.is_some() {
            // At rest in the wind the aerodynamics feel at the start.
            let c = truth::dcm(x[6], x[7], x[8]);
            let (w0_b, dw_b) = (truth::rotate(&c, &w0), truth::rotate(&c, &dw));
            let k = s.truth.gust_gain;
            let felt: [f64; 3] = std::array::from_fn(|i| w0_b[i] + k[i] * dw_b[i]);
            x[GUST_MODEL..GUST_MODEL + GUST_STATES]
                .copy_from_slice(&truth::gust_states_at_rest(&felt));
        }
        let reference = Reference {
            pos_ned_m: hover_ned_m,
            heading_rad: heading0_rad,
            yaw_rate_radps: 0.0,
        };
        controller.start_at(&x, &reference, &trim_controls);

        // The command history holds the longest delay: a vehicle built in code (not loaded, so
        // not validated) with a delay of 1e9 s must be refused, not sized into terabytes.
        if let Some(tau) = vehicle
            .delay_s
            .iter()
            .find(|d| !(0.0..=vehicle_limits::DELAY_S).contains(*d))
        {
            return Err(SimError::Vehicle {
                vehicle: vehicle.name.clone(),
                reason: format!(
                    "control delay {tau} s is outside 0 to {} s",
                    vehicle_limits::DELAY_S
                ),
            });
        }
        let mut delay_ns = [0u64; CONTROLS];
        for (d, tau) in delay_ns.iter_mut().zip(vehicle.delay_s) {
            *d = ((tau * 1e9 / STEP_NS as f64).round() as u64) * STEP_NS;
        }
        let max_delay = delay_ns.iter().copied().max().unwrap_or(0);
        let history = CommandHistory::new(
            (max_delay / periods.controls) as usize + 4,
            0,
            trim_controls,
        );

        let lines_hz = true_rotor.map(|r| {
            let main = r.main_hz();
            [main, 2.0 * main, r.tail_hz()]
        });
        let imu = ImuModel::new(s.sensors.imu, lines_hz, seed).with_rotor_drift(s.rotor);
        let f = &s.faults;
        let faults = [
            FaultInjector::new(
                f.imu,
                6,
                periods.imu as f64 * 1e-9,
                rng::stream(seed, Stream::FaultsImu),
            ),
            FaultInjector::new(
                f.ins,
                9,
                periods.ins as f64 * 1e-9,
                rng::stream(seed, Stream::FaultsIns),
            ),
            FaultInjector::new(
                f.air,
                1,
                periods.air as f64 * 1e-9,
                rng::stream(seed, Stream::FaultsAir),
            ),
            FaultInjector::new(
                f.controls,
                4,
                periods.controls as f64 * 1e-9,
                rng::stream(seed, Stream::FaultsControls),
            ),
        ];
        let horizon_ns = [
            (f.imu, periods.imu),
            (f.ins, periods.ins),
            (f.air, periods.air),
            (f.controls, periods.controls),
        ]
        .iter()
        .map(|(tf, p)| {
            let clip = (3.0 * tf.jitter_std_s).min(0.4 * *p as f64 * 1e-9);
            (clip * 1e9).ceil() as u64 + 1
        })
        .max()
        .unwrap_or(0);

        Ok(Simulation {
            seed,
            vehicle_density: vehicle.air_density_kgpm3,
            imu_offset_m: vehicle.imu_offset_m,
            rotor_rpm: true_rotor.map(|r| r.main_rpm),
            truth,
            wind,
            controller,
            imu,
            ins_noise: Noise::new(seed, Stream::InsNoise),
            air_noise: Noise::new(seed, Stream::AirNoise),
            anemometer_noise: Noise::new(seed, Stream::AnemometerNoise),
            rotor_noise: Noise::new(seed, Stream::RotorNoise),
            faults,
            x,
            t_ns: 0,
            settle_ns,
            duration_ns,
            periods,
            next_anemometer_ns: settle_ns,
            command: trim_controls,
            history,
            delay_ns,
            hover_ned_m,
            heading0_rad,
            anemometer_ned_m,
            heap: BinaryHeap::with_capacity(4096),
            horizon_ns,
            order: 0,
            seq: [0; TOPIC_COUNT],
            stats: Stats {
                speed_min: f64::INFINITY,
                speed_max: f64::NEG_INFINITY,
                ..Stats::default()
            },
            trim_controls,
            trim_attitude: [trim_state[6], trim_state[7]],
            trim_converged,
            done: false,
            scenario: s,
        })
    }

    /// The scenario being flown.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The truth state now (13 states, position, actuator and gust-lag states).
    pub fn truth_state(&self) -> &[f64; N] {
        &self.x
    }

    /// The wind field.
    pub fn wind(&self) -> &WindField {
        &self.wind
    }

    /// The truth vehicle.
    pub fn truth(&self) -> &TruthModel {
        &self.truth
    }

    /// The anemometer's position, NED, m.
    pub fn anemometer_ned_m(&self) -> [f64; 3] {
        self.anemometer_ned_m
    }

    /// The hover point, NED, m.
    pub fn hover_ned_m(&self) -> [f64; 3] {
        self.hover_ned_m
    }

    fn reference(&self, t_ns: u64) -> Reference {
        let rate = self.scenario.flight.heading_rate_degps.to_radians();
        let recorded_s = t_ns.saturating_sub(self.settle_ns) as f64 * 1e-9;
        let turning = t_ns >= self.settle_ns && rate != 0.0;
        Reference {
            pos_ned_m: self.hover_ned_m,
            heading_rad: wrap_pi(self.heading0_rad + rate * recorded_s),
            yaw_rate_radps: if turning { rate } else { 0.0 },
        }
    }

    fn push(&mut self, sample: Sample) {
        let t_ns = sample.t_ns();
        let rank = sample.rank();
        self.order += 1;
        self.heap.push(Pending {
            t_ns,
            rank,
            order: self.order,
            sample,
        });
    }

    fn stamp(t_out_ns: u64, action: &FaultAction) -> u64 {
        (t_out_ns as i64).saturating_add(action.jitter_ns).max(0) as u64
    }

    fn wind_at_cg(&self, t_s: f64) -> ([f64; 3], [f64; 3]) {
        let pos = [self.x[POS], self.x[POS + 1], self.x[POS + 2]];
        self.wind.at(t_s, &pos)
    }

    /// One integration step and everything that happens at its end.
    fn advance(&mut self) {
        let t0 = self.t_ns;
        let t1 = t0 + STEP_NS;
        let t0_s = t0 as f64 * 1e-9;
        let t1_s = t1 as f64 * 1e-9;
        let dt_s = STEP_NS as f64 * 1e-9;
        self.wind.prepare(t1_s);
        let command = self.history_command(t0);
        {
            let wind = &self.wind;
            self.truth
                .rk4_step(&mut self.x, t0_s, dt_s, &command, &|t, p| wind.at(t, p));
        }
        self.t_ns = t1;
        let recording = t1 >= self.settle_ns;
        let t_out = t1.saturating_sub(self.settle_ns);
        let (w0, dw) = self.wind_at_cg(t1_s);
        let p = self.periods;

        if recording {
            let c = truth::dcm(self.x[6], self.x[7], self.x[8]);
            if t_out.is_multiple_of(p.imu) {
                let d = self.truth.derivative(&self.x, &command, &w0, &dw);
                let accel = truth::imu_specific_force(&self.x, &d, &self.imu_offset_m);
                let omega = [self.x[3], self.x[4], self.x[5]];
                let (gyro, accel) = self.imu.measure(t1_s, &omega, &accel);
                let mut m = Imu {
                    gyro_radps: gyro,
                    accel_mps2: accel,
                    ..Imu::default()
                };
                let action = self.faults[0].decide(t_out as f64 * 1e-9);
                if !action.drop {
                    let [g0, g1, g2] = &mut m.gyro_radps;
                    let [a0, a1, a2] = &mut m.accel_mps2;
                    sensors::apply(
                        &action,
                        &mut [g0, g1, g2, a0, a1, a2],
                        &[1.0, 1.0, 1.0, 20.0, 20.0, 20.0],
                    );
                    m.t_ns = Self::stamp(t_out, &action);
                    self.push(Sample::Imu(m));
                }
            }
            if t_out.is_multiple_of(p.ins) {
                let e = self.scenario.sensors.ins.euler_noise_rad;
                let ne = self.ins_noise.draw3(&e);
                let vn = self.scenario.sensors.ins.velocity_noise_mps;
                let nv = self.ins_noise.draw3(&[vn, vn, vn]);
                let np = self
                    .ins_noise
                    .draw3(&self.scenario.sensors.ins.position_noise_m);
                let v_ned = truth::rotate_back(&c, &[self.x[0], self.x[1], self.x[2]]);
                let mut m = Ins {
                    euler_rad: [self.x[6] + ne[0], self.x[7] + ne[1], self.x[8] + ne[2]],
                    vel_ned_mps: add3(&v_ned, &nv),
                    pos_ned_m: [
                        self.x[POS] + np[0],
                        self.x[POS + 1] + np[1],
                        self.x[POS + 2] + np[2],
                    ],
                    ..Ins::default()
                };
                let action = self.faults[1].decide(t_out as f64 * 1e-9);
                if !action.drop {
                    let [e0, e1, e2] = &mut m.euler_rad;
                    let [v0, v1, v2] = &mut m.vel_ned_mps;
                    let [p0, p1, p2] = &mut m.pos_ned_m;
                    sensors::apply(
                        &action,
                        &mut [e0, e1, e2, v0, v1, v2, p0, p1, p2],
                        &[0.3, 0.3, 0.5, 5.0, 5.0, 5.0, 20.0, 20.0, 20.0],
                    );
                    if m.euler_rad[2].is_finite() {
                        m.euler_rad[2] = wrap_pi(m.euler_rad[2]);
                    }
                    m.t_ns = Self::stamp(t_out, &action);
                    self.push(Sample::Ins(m));
                }
            }
            if t_out.is_multiple_of(p.air) {
                let w_b = truth::rotate(&c, &add3(&w0, &dw));
                let true_airspeed = self.x[0] - w_b[0];
                let noise = self.air_noise.draw(self.scenario.sensors.pitot.noise_mps);
                let mut m = Air {
                    airspeed_mps: sensors::pitot(
                        &self.scenario.sensors.pitot,
                        true_airspeed,
                        noise,
                    ),
                    density_kgpm3: self.vehicle_density,
                    ..Air::default()
                };
                let action = self.faults[2].decide(t_out as f64 * 1e-9);
                if !action.drop {
                    sensors::apply(&action, &mut [&mut m.airspeed_mps], &[10.0]);
                    // A spike cannot make a Pitot read below zero.
                    if m.airspeed_mps < 0.0 {
                        m.airspeed_mps = 0.0;
                    }
                    m.t_ns = Self::stamp(t_out, &action);
                    self.push(Sample::Air(m));
                }
            }
            if let (Some(period), Some(rpm)) = (p.rotor, self.rotor_rpm)
                && t_out.is_multiple_of(period)
            {
                let noise = self.rotor_noise.draw(self.scenario.sensors.rotor_noise_rpm);
                self.push(Sample::Rotor(RotorSpeed {
                    t_ns: t_out,
                    main_rpm: rpm * self.scenario.rotor.speed_factor(t1_s) + noise,
                    ..RotorSpeed::default()
                }));
            }
        }

        if t1.is_multiple_of(p.controls) {
            let reference = self.reference(t1);
            self.command = self.controller.command(&self.x, &reference);
            self.history.push(t1, self.command);
            if recording {
                let mut m = Controls {
                    controls: self.command,
                    ..Controls::default()
                };
                let action = self.faults[3].decide(t_out as f64 * 1e-9);
                if !action.drop {
                    let [c0, c1, c2, c3] = &mut m.controls;
                    sensors::apply(&action, &mut [c0, c1, c2, c3], &[0.3, 0.3, 0.3, 0.3]);
                    m.t_ns = Self::stamp(t_out, &action);
                    self.push(Sample::Controls(m));
                }
            }
        }

        if recording && t_out.is_multiple_of(p.truth) {
            let next_command = self.history_command(t1);
            let acting = self.truth.acting_controls(&self.x, &next_command);
            let mut state = [0.0; STATES];
            state.copy_from_slice(&self.x[..STATES]);
            state[8] = wrap_pi(state[8]);
            self.push(Sample::TruthState(TruthState {
                t_ns: t_out,
                state,
                controls: acting,
                mass_kg: self.truth.mass_kg(),
                ..TruthState::default()
            }));
            self.push(Sample::TruthWind(TruthWind {
                t_ns: t_out,
                wind_ned_mps: add3(&w0, &dw),
                sustained_ned_mps: w0,
                ..TruthWind::default()
            }));
            self.update_stats(t1, &w0, &dw);
        }

        if let Some(period) = p.anemometer {
            while self.next_anemometer_ns <= t1 {
                let t = self.next_anemometer_ns;
                self.next_anemometer_ns += period;
                let t_rec = t.saturating_sub(self.settle_ns);
                if t < self.settle_ns || t_rec >= self.duration_ns {
                    continue;
                }
                let (a0, adw) = self.wind.at(t as f64 * 1e-9, &self.anemometer_ned_m);
                let s = self.scenario.sensors.anemometer;
                let n = self
                    .anemometer_noise
                    .draw3(&[s.noise_mps, s.noise_mps, s.noise_mps]);
                let w = add3(&add3(&a0, &adw), &n);
                self.push(Sample::Anemometer(Anemometer {
                    t_ns: t_rec,
                    wind_ned_mps: [
                        sensors::quantize(w[0], s.resolution_mps),
                        sensors::quantize(w[1], s.resolution_mps),
                        sensors::quantize(w[2], s.resolution_mps),
                    ],
                    ..Anemometer::default()
                }));
            }
        }
    }

    /// The delayed command per channel for the step starting at `t_ns`.
    fn history_command(&self, t_ns: u64) -> [f64; CONTROLS] {
        let mut out = [0.0; CONTROLS];
        for (i, o) in out.iter_mut().enumerate() {
            let c = self.history.at(t_ns.saturating_sub(self.delay_ns[i]));
            *o = c[i];
            if t_ns < self.delay_ns[i] {
                *o = self.trim_controls[i];
            }
        }
        out
    }

    fn update_stats(&mut self, t_ns: u64, w0: &[f64; 3], dw: &[f64; 3]) {
        let s = &mut self.stats;
        let d = [
            self.x[POS] - self.hover_ned_m[0],
            self.x[POS + 1] - self.hover_ned_m[1],
            self.x[POS + 2] - self.hover_ned_m[2],
        ];
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        s.n += 1;
        s.pos_sq += dist * dist;
        s.pos_max = s.pos_max.max(dist);
        s.height_max = s.height_max.max(d[2].abs());
        let reference = {
            let rate = self.scenario.flight.heading_rate_degps.to_radians();
            let recorded_s = t_ns.saturating_sub(self.settle_ns) as f64 * 1e-9;
            wrap_pi(self.heading0_rad + rate * recorded_s)
        };
        let he = wrap_pi(self.x[8] - reference).abs();
        s.heading_sq += he * he;
        s.heading_max = s.heading_max.max(he);
        s.w0_sum[0] += w0[0];
        s.w0_sum[1] += w0[1];
        let speed = (w0[0] * w0[0] + w0[1] * w0[1]).sqrt();
        s.speed_sum += speed;
        s.speed_min = s.speed_min.min(speed);
        s.speed_max = s.speed_max.max(speed);
        for (i, d) in dw.iter().enumerate() {
            s.turb_sum[i] += d;
            s.turb_sq[i] += d * d;
        }
    }

    /// What the simulation did so far.
    pub fn summary(&self) -> Summary {
        let s = &self.stats;
        let n = s.n.max(1) as f64;
        let mean_w0 = [s.w0_sum[0] / n, s.w0_sum[1] / n];
        let dir = (-mean_w0[1])
            .atan2(-mean_w0[0])
            .to_degrees()
            .rem_euclid(360.0);
        let mut messages = BTreeMap::new();
        for (rank, topic) in [
            topics::SENSORS_IMU.name(),
            topics::SENSORS_INS.name(),
            topics::SENSORS_AIR.name(),
            topics::SENSORS_ROTOR.name(),
            topics::FCS_CONTROLS.name(),
            topics::REFERENCE_ANEMOMETER.name(),
            topics::TRUTH_STATE.name(),
            topics::TRUTH_WIND.name(),
        ]
        .iter()
        .enumerate()
        {
            if let Some(count) = self.seq.get(rank)
                && *count > 0
            {
                messages.insert((*topic).to_owned(), *count);
            }
        }
        let mut turb = [0.0; 3];
        for (i, t) in turb.iter_mut().enumerate() {
            let mean = s.turb_sum[i] / n;
            *t = (s.turb_sq[i] / n - mean * mean).max(0.0).sqrt();
        }
        let adv = self.wind.advection_mps();
        Summary {
            scenario: self.scenario.name.clone(),
            seed: self.seed,
            duration_s: self.duration_ns as f64 * 1e-9,
            messages,
            position_error_max_m: s.pos_max,
            position_error_rms_m: (s.pos_sq / n).sqrt(),
            height_error_max_m: s.height_max,
            heading_error_max_deg: s.heading_max.to_degrees(),
            heading_error_rms_deg: (s.heading_sq / n).sqrt().to_degrees(),
            sustained_speed_mean_kt: (mean_w0[0] * mean_w0[0] + mean_w0[1] * mean_w0[1]).sqrt()
                / KNOT_MPS,
            sustained_speed_range_kt: if s.n > 0 {
                [s.speed_min / KNOT_MPS, s.speed_max / KNOT_MPS]
            } else {
                [0.0, 0.0]
            },
            sustained_direction_from_deg: dir,
            turbulence_std_ned_mps: turb,
            dryden: self.wind.dryden(),
            advection_speed_mps: adv,
            anemometer_lead_s: self.scenario.sensors.anemometer.distance_m / adv,
            truth_mass_kg: self.truth.mass_kg(),
            derivative_error_rms: self.truth.derivative_error_rms(),
            trim_controls: self.trim_controls,
            trim_attitude_deg: [
                self.trim_attitude[0].to_degrees(),
                self.trim_attitude[1].to_degrees(),
            ],
            trim_converged: self.trim_converged,
            imu_bias: self.imu.biases(),
        }
    }

    fn recorded_now_ns(&self) -> Option<u64> {
        (self.t_ns >= self.settle_ns).then(|| self.t_ns - self.settle_ns)
    }
}

impl Iterator for Simulation {
    type Item = Sample;

    fn next(&mut self) -> Option<Sample> {
        loop {
            let release = match (self.done, self.recorded_now_ns()) {
                (true, _) => true,
                (false, Some(now)) => self
                    .heap
                    .peek()
                    .is_some_and(|p| p.t_ns.saturating_add(self.horizon_ns) <= now),
                (false, None) => false,
            };
            if release && let Some(p) = self.heap.pop() {
                let mut sample = p.sample;
                let rank = sample.rank();
                if let Some(seq) = self.seq.get_mut(rank) {
                    sample.set_seq(*seq);
                    *seq += 1;
                }
                return Some(sample);
            }
            if self.done {
                return None;
            }
            let next_recorded = (self.t_ns + STEP_NS).checked_sub(self.settle_ns);
            if next_recorded.is_some_and(|t| t >= self.duration_ns) {
                self.done = true;
                continue;
            }
            self.advance();
        }
    }
}
