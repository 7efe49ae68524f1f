//! The scenarios: every parameter of a simulated flight, public, with the named presets of
//! [`scenarios`] and [`Scenario::by_name`].

use crate::control::FlightMode;
use crate::dryden::FOOT_M;
use crate::error::SimError;
use crate::sensors::{
    AnemometerParams, Faults, ImuParams, InsParams, PitotParams, RotorTruth, TopicFaults,
};
use crate::truth::Mismatch;
use crate::wind::{TurbulenceParams, WindParams};
use heliwind_shared::vehicle::{Gust, Vehicle, limits as vehicle_limits};

/// 1 kt in m/s.
pub const KNOT_MPS: f64 = 1852.0 / 3600.0;

/// The fixed internal integration step, ns (RK4). Every vehicle-dependent sensor period must be
/// a multiple of it.
pub const STEP_NS: u64 = 2_500_000;

/// One named scenario: what it is and what it is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScenarioInfo {
    /// Name, as `heliwind sim NAME`.
    pub name: &'static str,
    /// One line: what is flown.
    pub description: &'static str,
    /// One line: what it tests.
    pub purpose: &'static str,
}

static SCENARIOS: [ScenarioInfo; 14] = [
    ScenarioInfo {
        name: "paper-closed",
        description: "the paper's flight test on autopilot: hover at 4.5 m, 10 kt from 135°, nose 40° off the wind, 20 % heavier than the model, anemometer 5 m upwind, 6 min",
        purpose: "headline accuracy against truth and the anemometer (the paper reports 0.3 kt / 4.2° RMS)",
    },
    ScenarioInfo {
        name: "paper-open",
        description: "the paper's flight test flown by a loose pilot loop with small random stick inputs instead of the autopilot, 6 min",
        purpose: "the paper's open-loop test: larger, slower motions and control activity",
    },
    ScenarioInfo {
        name: "model-consistent",
        description: "paper-closed with every truth-vehicle mismatch off: the truth is the vehicle file exactly (mass as in the file, no derivative error, no actuator lag, gust response = airspeed response)",
        purpose: "isolates the filter: any remaining error is the estimator's, not the model's",
    },
    ScenarioInfo {
        name: "calm",
        description: "no wind and no turbulence, hover at 4.5 m heading north on autopilot, 2 min",
        purpose: "zero-wind bias of the estimator; a clean vibration survey for the notch filters",
    },
    ScenarioInfo {
        name: "strong",
        description: "the paper set-up in 25 kt (turbulence from MIL-F-8785C for that wind), 6 min",
        purpose: "the limit of the hover model: large sideslip airspeed and attitude",
    },
    ScenarioInfo {
        name: "gusty",
        description: "15 kt with moderate turbulence (W20 = 30 kt), the wind's speed drifting ±10 % and its direction ±15° over minutes, 6 min",
        purpose: "turbulence estimation and a moving sustained wind",
    },
    ScenarioInfo {
        name: "heading-sweep",
        description: "10 kt; the helicopter turns slowly through 360° (1°/s) so the wind comes from every side, 6 min",
        purpose: "direction-dependent errors (derivative errors turn the estimate with sideslip)",
    },
    ScenarioInfo {
        name: "faults",
        description: "paper-closed plus sensor faults: dropouts, outliers, NaN bursts and timestamp jitter on the IMU, INS, Pitot and controls",
        purpose: "robustness of the pipeline: gating, gap handling, no NaN in the output",
    },
    ScenarioInfo {
        name: "harsh",
        description: "paper-closed with harsher truth and installation: derivatives off by up to ±25 %, accelerometer biases of 0.05 m/s² (1σ), Pitot noise 0.3 m/s, the IMU 0.25 m from the CG, 20 ms control delays on every channel (the vehicle file as flown carries the lever arm and the delays), 6 min",
        purpose: "the estimator paths the default vehicle never uses (lever arm, control delays) and larger model and sensor errors",
    },
    ScenarioInfo {
        name: "sweep-harsh",
        description: "heading-sweep (10 kt, 360° at 1°/s) with the harsh truth, sensors and installation, 6 min",
        purpose: "direction-dependent errors under the harsher model errors: the calibration of body-fixed parameters",
    },
    ScenarioInfo {
        name: "unknown-rotor",
        description: "paper-closed with the rotor at 678 rpm (vibration lines 11.3 Hz 1/rev, 22.6 Hz 2/rev, 62.15 Hz tail), a speed the vehicle file does not give, and no /sensors/rotor",
        purpose: "the notch filter finding the lines itself (replay with a vehicle file without [rotor], or with a wrong one for the cross-check)",
    },
    ScenarioInfo {
        name: "rotor-drift",
        description: "unknown-rotor with the rotor speed drifting ±5 % (sinusoid, 40 s period), no /sensors/rotor",
        purpose: "the notch filter following drifting lines it was never told",
    },
    ScenarioInfo {
        name: "gust-open",
        description: "paper-open whose truth answers gusts through the paper's dynamic gust model (Table 3 and Eq. 63: gust states u_g v_g q_g r_g, coupling M_g) instead of a lag and gains, 6 min",
        purpose: "the flight `heliwind identify` identifies the gust model from (the truth's values are known)",
    },
    ScenarioInfo {
        name: "gust-closed",
        description: "paper-closed with gust-open's truth gust model, 6 min",
        purpose: "a held-out flight of the same aircraft: the estimator with and without the identified [gust] table",
    },
];

/// The named scenarios, in the order `heliwind sim --list` shows them.
pub fn scenarios() -> &'static [ScenarioInfo] {
    &SCENARIOS
}

/// Sample rates of the topics.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct Rates {
    /// `/sensors/imu`, Hz.
    pub imu_hz: f64,
    /// `/sensors/ins`, Hz.
    pub ins_hz: f64,
    /// `/sensors/air`, Hz.
    pub air_hz: f64,
    /// `/fcs/controls` (also the controller's loop rate), Hz.
    pub controls_hz: f64,
    /// `/sensors/rotor`, Hz (0: not published).
    pub rotor_hz: f64,
    /// `/reference/anemometer`, Hz (0: not published).
    pub anemometer_hz: f64,
    /// `/truth/state` and `/truth/wind`, Hz.
    pub truth_hz: f64,
}

/// How the helicopter is flown.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct FlightParams {
    /// Autopilot or pilot.
    pub mode: FlightMode,
    /// Hover height of the CG above ground, m.
    pub hover_height_m: f64,
    /// Sideslip of the commanded heading: heading = direction the wind comes from − this, so a
    /// positive value puts the wind on the right of the nose, degrees.
    pub sideslip_deg: f64,
    /// Commanded yaw rate once recording starts, deg/s (0: hold the heading).
    pub heading_rate_degps: f64,
    /// σ of the pilot's random stick inputs, control units (pilot mode only).
    pub pilot_stick_std: f64,
    /// Correlation time of the pilot's stick inputs, s.
    pub pilot_stick_tau_s: f64,
}

/// Where the sensors sit and how the controls reach the rotor, when the flight's vehicle file
/// says so (it overrides the file's `[imu] offset_m` and `[linear] delay_s`). The estimator of
/// such a flight is given the same file ([`Scenario::vehicle_as_flown`]): these are installation
/// facts that are measured, not model errors.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct Installation {
    /// IMU position relative to the CG, body FRD, m (`None`: the file's).
    pub imu_offset_m: Option<[f64; 3]>,
    /// Pure control delay per channel `[ped lat lon col]`, s (`None`: the file's).
    pub control_delay_s: Option<[f64; 4]>,
}

/// All sensor parameters.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct SensorParams {
    /// IMU.
    pub imu: ImuParams,
    /// INS.
    pub ins: InsParams,
    /// Pitot.
    pub pitot: PitotParams,
    /// Ground anemometer.
    pub anemometer: AnemometerParams,
    /// σ of the rotor-speed measurement, rpm.
    pub rotor_noise_rpm: f64,
}

impl SensorParams {
    /// The default sensor set (a small-UAS MEMS IMU, GPS/INS, Pitot, ultrasonic anemometer).
    pub const DEFAULT: SensorParams = SensorParams {
        imu: ImuParams {
            gyro_noise_radps: 0.003,
            accel_noise_mps2: 0.04,
            gyro_bias_std_radps: 0.001,
            accel_bias_std_mps2: 0.02,
            vibration_accel_mps2: [0.4, 1.2, 0.3],
            vibration_gyro_radps: [0.01, 0.02, 0.005],
        },
        ins: InsParams {
            euler_noise_rad: [0.002, 0.002, 0.005],
            velocity_noise_mps: 0.03,
            position_noise_m: [0.3, 0.3, 0.5],
        },
        pitot: PitotParams {
            noise_mps: 0.15,
            floor_mps: 1.0,
        },
        anemometer: AnemometerParams {
            distance_m: 5.0,
            noise_mps: 0.02,
            resolution_mps: 0.01,
        },
        rotor_noise_rpm: 1.0,
    };

    /// Perfect sensors: no noise, bias, vibration or quantisation (Pitot floor kept at 0).
    pub const IDEAL: SensorParams = SensorParams {
        imu: ImuParams {
            gyro_noise_radps: 0.0,
            accel_noise_mps2: 0.0,
            gyro_bias_std_radps: 0.0,
            accel_bias_std_mps2: 0.0,
            vibration_accel_mps2: [0.0; 3],
            vibration_gyro_radps: [0.0; 3],
        },
        ins: InsParams {
            euler_noise_rad: [0.0; 3],
            velocity_noise_mps: 0.0,
            position_noise_m: [0.0; 3],
        },
        pitot: PitotParams {
            noise_mps: 0.0,
            floor_mps: 0.0,
        },
        anemometer: AnemometerParams {
            distance_m: 5.0,
            noise_mps: 0.0,
            resolution_mps: 0.0,
        },
        rotor_noise_rpm: 0.0,
    };
}

/// Every parameter of a simulated flight.
#[derive(serde::Serialize, Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name (metadata of the capture).
    pub name: String,
    /// Default recorded duration, s (the caller may override it).
    pub duration_s: f64,
    /// Flight before recording starts (controller and turbulence settle), s; a multiple of 1 s.
    pub settle_s: f64,
    /// Sustained wind and turbulence.
    pub wind: WindParams,
    /// How the helicopter is flown.
    pub flight: FlightParams,
    /// How the truth vehicle differs from its file.
    pub truth: Mismatch,
    /// Sensors.
    pub sensors: SensorParams,
    /// Sensor faults.
    pub faults: Faults,
    /// Topic rates.
    pub rates: Rates,
    /// IMU lever arm and control delays of the flight's vehicle file.
    pub installation: Installation,
    /// The rotor as it really turns (the vibration lines and `/sensors/rotor`).
    pub rotor: RotorTruth,
}

/// Main-rotor speed of the `unknown-rotor` scenarios, rpm: 1/rev at 11.3 Hz.
pub const UNKNOWN_ROTOR_RPM: f64 = 678.0;

/// The paper's test: 10 kt at 4.5 m from 135°, 40° sideslip, 20 % heavier, anemometer 5 m upwind.
fn paper(name: &str, mode: FlightMode) -> Scenario {
    Scenario {
        name: name.to_owned(),
        duration_s: 360.0,
        settle_s: 20.0,
        wind: WindParams {
            speed_mps: 10.0 * KNOT_MPS,
            reference_height_m: 4.5,
            direction_from_deg: 135.0,
            speed_drift_fraction: 0.0,
            speed_drift_period_s: 0.0,
            direction_drift_deg: 0.0,
            direction_drift_period_s: 0.0,
            log_profile: true,
            roughness_m: 0.15 * FOOT_M,
            turbulence: TurbulenceParams {
                enabled: true,
                w20_mps: None,
                advection_floor_mps: 1.0,
            },
        },
        flight: FlightParams {
            mode,
            hover_height_m: 4.5,
            sideslip_deg: 40.0,
            heading_rate_degps: 0.0,
            pilot_stick_std: 0.01,
            pilot_stick_tau_s: 1.5,
        },
        truth: Mismatch {
            mass_ratio: Some(1.2),
            derivative_spread: 0.15,
            actuator_lag_s: [0.03; 4],
            gust_gain: [0.9, 0.8, 0.9],
            gust_lag_s: 0.15,
            gust_model: None,
            velocity_gain: [1.0; 3],
            airframe_seed: None,
        },
        sensors: SensorParams::DEFAULT,
        faults: Faults::NONE,
        rates: Rates {
            imu_hz: 200.0,
            ins_hz: 50.0,
            air_hz: 50.0,
            controls_hz: 100.0,
            rotor_hz: 10.0,
            anemometer_hz: 32.0,
            truth_hz: 50.0,
        },
        installation: Installation::default(),
        rotor: RotorTruth::FILE,
    }
}

/// The harsh variant of a scenario: larger derivative errors, accelerometer biases and Pitot
/// noise, an IMU away from the CG and control delays.
fn harsh(mut s: Scenario) -> Scenario {
    s.truth.derivative_spread = 0.25;
    s.sensors.imu.accel_bias_std_mps2 = 0.05;
    s.sensors.pitot.noise_mps = 0.3;
    s.installation = Installation {
        // Below and behind the CG, a little to the right: a typical avionics-bay position.
        imu_offset_m: Some([-0.1, 0.05, 0.25]),
        control_delay_s: Some([0.02; 4]),
    };
    s
}

/// The variant of a scenario whose truth answers gusts through the paper's dynamic gust model
/// (its Table 3 values) rather than through a lag and per-axis gains.
fn with_gust_model(mut s: Scenario) -> Scenario {
    s.truth.gust_model = Some(Gust::PAPER_TABLE_3);
    s.truth.gust_gain = [1.0; 3];
    s.truth.gust_lag_s = 0.0;
    s
}

impl Scenario {
    /// The named scenario (see [`scenarios`]).
    pub fn by_name(name: &str) -> Option<Scenario> {
        let mut s = match name {
            "paper-closed" => paper(name, FlightMode::Autopilot),
            "paper-open" => paper(name, FlightMode::Pilot),
            "model-consistent" => paper(name, FlightMode::Autopilot).model_consistent(),
            "calm" => {
                let mut s = paper(name, FlightMode::Autopilot);
                s.duration_s = 120.0;
                s.wind.speed_mps = 0.0;
                s.wind.direction_from_deg = 0.0;
                s.wind.turbulence.enabled = false;
                s.flight.sideslip_deg = 0.0;
                s
            }
            "strong" => {
                let mut s = paper(name, FlightMode::Autopilot);
                s.wind.speed_mps = 25.0 * KNOT_MPS;
                s
            }
            "gusty" => {
                let mut s = paper(name, FlightMode::Autopilot);
                s.wind.speed_mps = 15.0 * KNOT_MPS;
                s.wind.turbulence.w20_mps = Some(30.0 * KNOT_MPS);
                s.wind.speed_drift_fraction = 0.1;
                s.wind.speed_drift_period_s = 150.0;
                s.wind.direction_drift_deg = 15.0;
                s.wind.direction_drift_period_s = 300.0;
                s
            }
            "heading-sweep" => {
                let mut s = paper(name, FlightMode::Autopilot);
                s.flight.sideslip_deg = 0.0;
                s.flight.heading_rate_degps = 1.0;
                s
            }
            "harsh" => harsh(paper(name, FlightMode::Autopilot)),
            "sweep-harsh" => {
                let mut s = harsh(paper(name, FlightMode::Autopilot));
                s.flight.sideslip_deg = 0.0;
                s.flight.heading_rate_degps = 1.0;
                s
            }
            "faults" => {
                let mut s = paper(name, FlightMode::Autopilot);
                s.faults = Faults {
                    imu: TopicFaults {
                        dropouts_per_min: 0.5,
                        dropout_s: [0.05, 0.3],
                        outlier_probability: 0.001,
                        nan_bursts_per_min: 0.5,
                        nan_burst_samples: [1, 5],
                        jitter_std_s: 0.0002,
                    },
                    ins: TopicFaults {
                        dropouts_per_min: 1.0,
                        dropout_s: [0.2, 2.0],
                        outlier_probability: 0.003,
                        nan_bursts_per_min: 0.5,
                        nan_burst_samples: [1, 3],
                        jitter_std_s: 0.001,
                    },
                    air: TopicFaults {
                        dropouts_per_min: 1.0,
                        dropout_s: [0.5, 3.0],
                        outlier_probability: 0.005,
                        nan_bursts_per_min: 0.5,
                        nan_burst_samples: [1, 3],
                        jitter_std_s: 0.001,
                    },
                    controls: TopicFaults {
                        dropouts_per_min: 0.5,
                        dropout_s: [0.05, 0.5],
                        outlier_probability: 0.001,
                        nan_bursts_per_min: 0.3,
                        nan_burst_samples: [1, 3],
                        jitter_std_s: 0.0005,
                    },
                };
                s
            }
            "unknown-rotor" => paper(name, FlightMode::Autopilot).unknown_rotor(),
            "gust-open" => with_gust_model(paper(name, FlightMode::Pilot)),
            "gust-closed" => with_gust_model(paper(name, FlightMode::Autopilot)),
            "rotor-drift" => {
                let mut s = paper(name, FlightMode::Autopilot).unknown_rotor();
                s.rotor.drift_fraction = 0.05;
                s.rotor.drift_period_s = 40.0;
                s
            }
            _ => return None,
        };
        s.name = name.to_owned();
        Some(s)
    }

    /// The same flight with every truth-vehicle mismatch off: the truth is the vehicle file
    /// exactly (its `current_kg`, its derivatives, no actuator lag, the gust response equal to
    /// the airspeed response). Sensor errors are untouched (see [`Scenario::ideal_sensors`]).
    pub fn model_consistent(mut self) -> Scenario {
        self.truth = Mismatch::NONE;
        self
    }

    /// The same flight with the vibration of a rotor the vehicle file does not describe:
    /// 678 rpm, 2 blades, tail gear ratio 5.5 (lines at 11.3, 22.6 and 62.15 Hz), and no
    /// `/sensors/rotor` (nothing tells the pipeline where the lines are).
    pub fn unknown_rotor(mut self) -> Scenario {
        self.rotor.rotor = Some(heliwind_shared::vehicle::Rotor {
            main_rpm: UNKNOWN_ROTOR_RPM,
            blades: 2,
            tail_gear_ratio: 5.5,
        });
        self.rates.rotor_hz = 0.0;
        self
    }

    /// The same flight with perfect sensors and no faults (anemometer distance kept).
    pub fn ideal_sensors(mut self) -> Scenario {
        let distance = self.sensors.anemometer.distance_m;
        self.sensors = SensorParams::IDEAL;
        self.sensors.anemometer.distance_m = distance;
        self.faults = Faults::NONE;
        self
    }

    /// `file` with this flight's installation (IMU lever arm, control delays) applied: the
    /// vehicle the simulated helicopter was built from.
    pub fn installed_vehicle(&self, file: &Vehicle) -> Vehicle {
        let mut v = file.clone();
        if let Some(offset) = self.installation.imu_offset_m {
            v.imu_offset_m = offset;
        }
        if let Some(delay) = self.installation.control_delay_s {
            v.delay_s = delay;
        }
        v
    }

    /// The vehicle file an estimator of this flight is given: the installed vehicle with the
    /// flight's take-off mass as `current_kg` (as the paper's estimator was told its mass).
    pub fn vehicle_as_flown(&self, file: &Vehicle) -> Vehicle {
        let mut v = self.installed_vehicle(file);
        if let Some(ratio) = self.truth.mass_ratio {
            v.mass.current_kg = ratio * file.mass.base_kg;
        }
        v
    }

    /// The description of a named scenario, if this is one.
    pub fn info(&self) -> Option<&'static ScenarioInfo> {
        scenarios().iter().find(|i| i.name == self.name)
    }

    /// Checks every parameter; the simulation runs only on a valid scenario.
    pub fn validate(&self, duration_s: f64) -> Result<(), SimError> {
        let bad = |field: &str, reason: String| SimError::InvalidScenario {
            scenario: self.name.clone(),
            field: field.to_owned(),
            reason,
        };
        let finite_nonneg = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(bad(field, format!("must be finite and ≥ 0 (got {v})")))
            }
        };
        if !(duration_s.is_finite() && duration_s > 0.0 && duration_s < 1.0e6) {
            return Err(bad(
                "duration_s",
                format!("must be in (0, 10⁶) s (got {duration_s})"),
            ));
        }
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0 && self.settle_s.fract() == 0.0) {
            return Err(bad(
                "settle_s",
                format!(
                    "must be a whole number of seconds ≥ 0 (got {})",
                    self.settle_s
                ),
            ));
        }
        let w = &self.wind;
        finite_nonneg("wind.speed_mps", w.speed_mps)?;
        finite_nonneg("wind.speed_drift_fraction", w.speed_drift_fraction)?;
        finite_nonneg("wind.speed_drift_period_s", w.speed_drift_period_s)?;
        finite_nonneg("wind.direction_drift_period_s", w.direction_drift_period_s)?;
        finite_nonneg(
            "wind.turbulence.advection_floor_mps",
            w.turbulence.advection_floor_mps,
        )?;
        if w.speed_drift_fraction >= 1.0 {
            return Err(bad("wind.speed_drift_fraction", "must be below 1".into()));
        }
        if !w.direction_from_deg.is_finite() || !w.direction_drift_deg.is_finite() {
            return Err(bad("wind.direction_from_deg", "must be finite".into()));
        }
        if !(w.roughness_m.is_finite() && w.roughness_m > 0.0 && w.roughness_m < 1.0) {
            return Err(bad("wind.roughness_m", "must be in (0, 1) m".into()));
        }
        if !(w.reference_height_m.is_finite() && w.reference_height_m > w.roughness_m) {
            return Err(bad(
                "wind.reference_height_m",
                "must be above the roughness length".into(),
            ));
        }
        if let Some(w20) = w.turbulence.w20_mps {
            finite_nonneg("wind.turbulence.w20_mps", w20)?;
        }
        let f = &self.flight;
        if !(f.hover_height_m.is_finite() && f.hover_height_m > 0.5 && f.hover_height_m < 300.0) {
            return Err(bad(
                "flight.hover_height_m",
                "must be in (0.5, 300) m".into(),
            ));
        }
        if !f.sideslip_deg.is_finite() || !f.heading_rate_degps.is_finite() {
            return Err(bad("flight.sideslip_deg", "must be finite".into()));
        }
        finite_nonneg("flight.pilot_stick_std", f.pilot_stick_std)?;
        finite_nonneg("flight.pilot_stick_tau_s", f.pilot_stick_tau_s)?;
        let t = &self.truth;
        if let Some(r) = t.mass_ratio
            && !(r.is_finite() && r > 0.2 && r < 5.0)
        {
            return Err(bad(
                "truth.mass_ratio",
                format!("must be in (0.2, 5) (got {r})"),
            ));
        }
        if !(t.derivative_spread.is_finite() && (0.0..1.0).contains(&t.derivative_spread)) {
            return Err(bad("truth.derivative_spread", "must be in [0, 1)".into()));
        }
        for v in t.actuator_lag_s {
            finite_nonneg("truth.actuator_lag_s", v)?;
        }
        finite_nonneg("truth.gust_lag_s", t.gust_lag_s)?;
        for v in t.gust_gain {
            finite_nonneg("truth.gust_gain", v)?;
        }
        if !t
            .velocity_gain
            .iter()
            .all(|g| g.is_finite() && (0.2..=5.0).contains(g))
        {
            return Err(bad(
                "truth.velocity_gain",
                format!("must be in [0.2, 5] (got {:?})", t.velocity_gain),
            ));
        }
        if let Some(g) = &t.gust_model {
            if !g
                .tau_s
                .iter()
                .all(|tau| tau.is_finite() && *tau > 0.0 && *tau <= vehicle_limits::GUST_TAU_S)
            {
                return Err(bad(
                    "truth.gust_model.tau_s",
                    format!("must be in (0, {}] s", vehicle_limits::GUST_TAU_S),
                ));
            }
            let gains = [g.k_qg_ug, g.k_rg_vg];
            if !gains
                .iter()
                .chain(g.m_g.iter().flatten())
                .all(|v| v.is_finite())
            {
                return Err(bad(
                    "truth.gust_model",
                    "k_qg_ug, k_rg_vg and m_g must be finite".into(),
                ));
            }
        }
        let s = &self.sensors;
        for v in [
            s.imu.gyro_noise_radps,
            s.imu.accel_noise_mps2,
            s.imu.gyro_bias_std_radps,
            s.imu.accel_bias_std_mps2,
            s.ins.velocity_noise_mps,
            s.pitot.noise_mps,
            s.pitot.floor_mps,
            s.anemometer.distance_m,
            s.anemometer.noise_mps,
            s.anemometer.resolution_mps,
            s.rotor_noise_rpm,
        ]
        .into_iter()
        .chain(s.imu.vibration_accel_mps2)
        .chain(s.imu.vibration_gyro_radps)
        .chain(s.ins.euler_noise_rad)
        .chain(s.ins.position_noise_m)
        {
            finite_nonneg("sensors", v)?;
        }
        if let Some(offset) = self.installation.imu_offset_m
            && !offset.iter().all(|v| v.is_finite() && v.abs() <= 5.0)
        {
            return Err(bad(
                "installation.imu_offset_m",
                format!("must be finite and within 5 m of the CG (got {offset:?})"),
            ));
        }
        if let Some(delay) = self.installation.control_delay_s
            && !delay
                .iter()
                .all(|v| v.is_finite() && (0.0..=1.0).contains(v))
        {
            return Err(bad(
                "installation.control_delay_s",
                format!("must be in [0, 1] s (got {delay:?})"),
            ));
        }
        if s.anemometer.distance_m > 1000.0 {
            return Err(bad(
                "sensors.anemometer.distance_m",
                "must be at most 1000 m".into(),
            ));
        }
        for (name, tf) in [
            ("faults.imu", &self.faults.imu),
            ("faults.ins", &self.faults.ins),
            ("faults.air", &self.faults.air),
            ("faults.controls", &self.faults.controls),
        ] {
            for v in [
                tf.dropouts_per_min,
                tf.dropout_s[0],
                tf.dropout_s[1],
                tf.nan_bursts_per_min,
                tf.jitter_std_s,
            ] {
                finite_nonneg(name, v)?;
            }
            if !(0.0..=1.0).contains(&tf.outlier_probability) {
                return Err(bad(name, "outlier_probability must be in [0, 1]".into()));
            }
            if tf.dropout_s[1] < tf.dropout_s[0]
                || tf.nan_burst_samples[1] < tf.nan_burst_samples[0]
            {
                return Err(bad(name, "ranges must be [low, high]".into()));
            }
        }
        let rt = &self.rotor;
        if let Some(rotor) = &rt.rotor
            && !(rotor.main_rpm.is_finite()
                && rotor.main_rpm > 0.0
                && rotor.tail_gear_ratio.is_finite()
                && rotor.tail_gear_ratio > 0.0)
        {
            return Err(bad(
                "rotor.rotor",
                "main_rpm and tail_gear_ratio must be finite and > 0".into(),
            ));
        }
        if !(rt.drift_fraction.is_finite() && (0.0..0.5).contains(&rt.drift_fraction)) {
            return Err(bad("rotor.drift_fraction", "must be in [0, 0.5)".into()));
        }
        if rt.drift_fraction > 0.0 && !(rt.drift_period_s.is_finite() && rt.drift_period_s > 0.0) {
            return Err(bad(
                "rotor.drift_period_s",
                "must be finite and > 0 with a drift".into(),
            ));
        }
        let r = &self.rates;
        for (field, hz, vehicle_bound) in [
            ("rates.imu_hz", r.imu_hz, true),
            ("rates.ins_hz", r.ins_hz, true),
            ("rates.air_hz", r.air_hz, true),
            ("rates.controls_hz", r.controls_hz, true),
            ("rates.truth_hz", r.truth_hz, true),
            ("rates.rotor_hz", r.rotor_hz, true),
            ("rates.anemometer_hz", r.anemometer_hz, false),
        ] {
            if hz == 0.0 && (field == "rates.rotor_hz" || field == "rates.anemometer_hz") {
                continue;
            }
            let Some(period) = period_ns(hz) else {
                return Err(bad(
                    field,
                    format!("{hz} Hz has no whole-nanosecond period"),
                ));
            };
            if vehicle_bound && period % STEP_NS != 0 {
                return Err(bad(
                    field,
                    format!(
                        "{hz} Hz: the period must be a multiple of the {} ms integration step",
                        STEP_NS as f64 / 1e6
                    ),
                ));
            }
            if 1_000_000_000 % period != 0 && vehicle_bound {
                return Err(bad(field, format!("{hz} Hz: the period must divide 1 s")));
            }
        }
        Ok(())
    }
}

/// The period of a rate in whole nanoseconds, if it has one.
pub fn period_ns(hz: f64) -> Option<u64> {
    if !(hz.is_finite() && hz > 0.0 && hz <= 1.0e6) {
        return None;
    }
    let p = 1e9 / hz;
    let r = p.round();
    ((p - r).abs() < 1e-6 && r >= 1.0).then_some(r as u64)
}
