//! The estimator with the paper's dynamic gust model (method.md §7) on flights whose truth
//! answers gusts through such a model (the simulator's `gust-closed`, `gust-open`): the
//! horizontal tracking bandwidth of the wind estimate against the truth wind, in body axes as
//! the paper's Figs. 6 and 14 (coherence ≥ 0.5 and the PSD ratio within ±3 dB, the report's
//! definition), and the 60 s sustained-wind error, with and without the vehicle's `[gust]`
//! table.

use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::stage::Stage;
use heliwind_notch_filter::config::NotchConfig;
use heliwind_notch_filter::stage::NotchStage;
use heliwind_report::spectral::{self, Welch};
use heliwind_shared::frames::{dcm_ned_to_body, rotate};
use heliwind_shared::vehicle::{Gust, Vehicle};
use heliwind_sim::{Sample, Scenario, simulate};

const KT_MPS: f64 = 1852.0 / 3600.0;
/// The truth wind's rate, and the analysis grid, Hz.
const GRID_HZ: f64 = 50.0;
/// Analysis segment, samples (20.48 s: a bin spacing of 0.31 rad/s).
const NPERSEG: usize = 1024;
/// First recorded seconds left out (the filter converging).
const SETTLE_S: f64 = 30.0;

/// (t, estimated wind, truth wind), NED, m/s.
type Pair = (f64, [f64; 3], [f64; 3]);

/// What one flight gives.
#[derive(Debug, Clone, Copy)]
pub struct GustRun {
    /// Tracking bandwidth of body x and y, rad/s.
    pub bandwidth_radps: [f64; 2],
    /// RMS of the 60 s moving-average horizontal wind error (vector), kt.
    pub sustained_rms_kt: f64,
    /// Σ NIS / Σ dof.
    pub nis_per_dof: f64,
    /// NIS per row of each measurement group on its own rows (rates, accel, attitude, Pitot,
    /// velocity), NaN for a group never fused.
    pub group_nis_per_dof: [f64; 5],
    /// States of the filter that ran.
    pub states: usize,
    /// Re-initialisations after the first start.
    pub reinitialisations: u64,
    /// Estimates with a non-finite wind.
    pub non_finite: usize,
}

/// The estimator configuration: `HELIWIND_GUST_CONFIG` when set, else `name` of
/// `services/estimator/configs/` when given, else the shipped one.
fn config(name: Option<&str>) -> EstimatorConfig {
    match (std::env::var("HELIWIND_GUST_CONFIG"), name) {
        (Ok(path), _) => EstimatorConfig::load(std::path::Path::new(&path)).unwrap(),
        (Err(_), Some(name)) => EstimatorConfig::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("configs")
                .join(name),
        )
        .unwrap(),
        (Err(_), None) => EstimatorConfig::builtin().unwrap(),
    }
}

/// `name` whose truth is the vehicle file itself plus the paper's gust model (Table 3,
/// Eq. 63): no derivative, mass or actuator errors; the sensors (noise, accelerometer and gyro
/// biases, vibration) are the scenario's.
fn model_consistent_with_gust(name: &str) -> Scenario {
    let mut s = Scenario::by_name(name)
        .expect("scenario")
        .model_consistent();
    s.truth.gust_model = Some(Gust::PAPER_TABLE_3);
    s
}

/// Flies `scenario` with `seed` for `duration_s` and runs the estimator (`config`) with the
/// flight's vehicle file, its `[gust]` table set to `gust`.
pub fn fly(
    scenario: &Scenario,
    seed: u64,
    duration_s: f64,
    gust: Option<Gust>,
    config: &EstimatorConfig,
) -> GustRun {
    let base = Vehicle::default_r50().unwrap();
    let mut vehicle = scenario.vehicle_as_flown(&base);
    vehicle.gust = gust;
    let mut stage = Stage::new(&vehicle, config).unwrap();
    let mut notch = NotchStage::new(&NotchConfig::shipped_default().unwrap(), &vehicle).unwrap();
    // (t, wind N E D, euler) of the estimate; (t, wind N E D) of the truth.
    let mut est: Vec<(f64, [f64; 3], [f64; 3])> = Vec::new();
    let mut non_finite = 0;
    let mut truth: Vec<(f64, [f64; 3])> = Vec::new();
    let (mut nis, mut dof) = (0.0, 0.0);
    simulate(scenario, &base, seed, duration_s, &mut |s| match s {
        Sample::Imu(m) => {
            if let Some(e) = stage.on_imu(&notch.process(&m)).estimate {
                non_finite += usize::from(!e.wind_ned_mps.iter().all(|v| v.is_finite()));
                est.push((e.t_ns as f64 * 1e-9, e.wind_ned_mps, e.euler_rad));
                if e.nis_dof > 0 {
                    nis += e.nis;
                    dof += f64::from(e.nis_dof);
                }
            }
        }
        Sample::Ins(m) => stage.on_ins(&m),
        Sample::Air(m) => stage.on_air(&m),
        Sample::Controls(m) => stage.on_controls(&m),
        Sample::Rotor(m) => notch.on_rotor(&m),
        Sample::TruthWind(m) => truth.push((m.t_ns as f64 * 1e-9, m.wind_ned_mps)),
        _ => {}
    })
    .unwrap();
    assert!(est.len() > 1000 && truth.len() > 1000, "no flight");

    // Both on the truth's instants, the estimate the latest one at or before each.
    let t0 = est[0].0 + SETTLE_S;
    let mut k = 0;
    let mut body: [(Vec<f64>, Vec<f64>); 2] = Default::default();
    let mut pairs: Vec<Pair> = Vec::new();
    for &(t, w) in truth.iter().filter(|(t, _)| *t >= t0) {
        while k + 1 < est.len() && est[k + 1].0 <= t {
            k += 1;
        }
        let (_, e, euler) = est[k];
        let c = dcm_ned_to_body(euler);
        let (eb, tb) = (rotate(&c, e), rotate(&c, w));
        for axis in 0..2 {
            body[axis].0.push(tb[axis]);
            body[axis].1.push(eb[axis]);
        }
        pairs.push((t, e, w));
    }
    let welch = Welch::new(GRID_HZ, NPERSEG).unwrap();
    let freq: Vec<f64> = welch
        .frequencies_hz()
        .iter()
        .map(|f| f * std::f64::consts::TAU)
        .collect();
    let bandwidth_radps = std::array::from_fn(|axis| {
        let (reference, estimate) = &body[axis];
        let valid = vec![true; reference.len()];
        let c = welch.cross(reference, estimate, &valid).smoothed(1.0 / 6.0);
        spectral::tracking_bandwidth(&freq, &c.ratio_db(), &c.coherence())
            .radps
            .unwrap_or(0.0)
    });

    // 60 s trailing means of estimate and truth, compared every second.
    let window = (60.0 * GRID_HZ) as usize;
    let mut sq = 0.0;
    let mut count = 0.0;
    for end in (window..pairs.len()).step_by(GRID_HZ as usize) {
        let span = &pairs[end - window..end];
        let mean = |f: &dyn Fn(&Pair) -> f64| span.iter().map(f).sum::<f64>() / span.len() as f64;
        let dn = mean(&|p| p.1[0] - p.2[0]);
        let de = mean(&|p| p.1[1] - p.2[1]);
        sq += dn * dn + de * de;
        count += 1.0;
    }
    GustRun {
        bandwidth_radps,
        sustained_rms_kt: (sq / count).sqrt() / KT_MPS,
        nis_per_dof: nis / dof,
        group_nis_per_dof: stage
            .filter()
            .counters()
            .group_nis_per_dof()
            .map(|v| v.unwrap_or(f64::NAN)),
        states: stage.filter().states(),
        reinitialisations: stage.counters().reinitialisations,
        non_finite,
    }
}

#[test]
fn the_estimator_with_the_gust_model_holds_a_flight_whose_truth_has_one() {
    let scenario = Scenario::by_name("gust-closed").unwrap();
    let r = fly(
        &scenario,
        11,
        150.0,
        Some(Gust::PAPER_TABLE_3),
        &config(None),
    );
    assert_eq!(r.states, heliwind_estimator::model::N_GUST);
    assert_eq!((r.reinitialisations, r.non_finite), (0, 0), "{r:?}");
    assert!(r.sustained_rms_kt < 1.0, "{r:?}");
    // Body x is the Pitot's axis: tracked far beyond the lateral axis with or without the model.
    assert!(r.bandwidth_radps[0] > 10.0, "{r:?}");
}

/// The test of the model, on flights whose truth is the vehicle file and the paper's
/// gust model, with the default sensors (their accelerometer biases included), three seeds:
/// with the `[gust]` table and `configs/gust.toml` the lateral tracking bandwidth is above
/// 10 rad/s on every flight, where without the table (`configs/accel-bias.toml`, the same
/// tuning) it is below 1, and the 60 s sustained-wind error over the three flights is no larger
/// (single flights differ by a few hundredths of a knot either way).
#[test]
fn with_the_bias_states_the_gust_model_raises_the_lateral_bandwidth_and_keeps_the_sustained_wind() {
    let scenario = model_consistent_with_gust("gust-closed");
    let (with_config, without_config) =
        (config(Some("gust.toml")), config(Some("accel-bias.toml")));
    let (mut with_sq, mut without_sq) = (0.0, 0.0);
    for seed in 21..24 {
        let with = fly(
            &scenario,
            seed,
            240.0,
            Some(Gust::PAPER_TABLE_3),
            &with_config,
        );
        let without = fly(&scenario, seed, 240.0, None, &without_config);
        println!("seed {seed}: with {with:?}\n         without {without:?}");
        assert_eq!(
            with.states,
            heliwind_estimator::model::N_GUST + 3,
            "{with:?}"
        );
        assert_eq!(
            (with.reinitialisations, with.non_finite),
            (0, 0),
            "{with:?}"
        );
        assert!(without.bandwidth_radps[1] < 1.0, "{without:?}");
        assert!(with.bandwidth_radps[1] >= 10.0, "{with:?}");
        with_sq += with.sustained_rms_kt.powi(2);
        without_sq += without.sustained_rms_kt.powi(2);
    }
    assert!(
        with_sq <= without_sq,
        "RMS over the flights: with {with_sq} without {without_sq} (kt²)"
    );
}

#[test]
#[ignore = "minutes: prints the bandwidth with and without the gust model"]
fn bandwidth_with_and_without_the_gust_model() {
    let seeds: u64 = std::env::var("HELIWIND_GUST_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2);
    let scenarios = std::env::var("HELIWIND_GUST_SCENARIOS")
        .unwrap_or_else(|_| "gust-closed,gust-open,paper-closed".into());
    // HELIWIND_GUST_TRUTH=model-consistent: the truth is the vehicle file and the paper's gust
    // model only. HELIWIND_GUST_AIRFRAME=A: every flight flies airframe A.
    // HELIWIND_GUST_SENSORS=accel-bias-only: perfect sensors but for the default accelerometer
    // biases (docs/gust-model.md, "Why the bias states"); HELIWIND_GUST_TURBULENCE=off.
    let consistent = std::env::var("HELIWIND_GUST_TRUTH").is_ok_and(|t| t == "model-consistent");
    let bias_only = std::env::var("HELIWIND_GUST_SENSORS").is_ok_and(|s| s == "accel-bias-only");
    let calm = std::env::var("HELIWIND_GUST_TURBULENCE").is_ok_and(|t| t == "off");
    let airframe: Option<u64> = std::env::var("HELIWIND_GUST_AIRFRAME")
        .ok()
        .map(|a| a.parse().expect("HELIWIND_GUST_AIRFRAME: an integer"));
    for scenario in scenarios.split(',') {
        let mut flight = if consistent {
            model_consistent_with_gust(scenario)
        } else {
            Scenario::by_name(scenario).expect("scenario")
        };
        flight.truth.airframe_seed = airframe.or(flight.truth.airframe_seed);
        if bias_only {
            let bias = flight.sensors.imu.accel_bias_std_mps2;
            flight = flight.ideal_sensors();
            flight.sensors.imu.accel_bias_std_mps2 = bias;
        }
        flight.wind.turbulence.enabled &= !calm;
        for seed in 1..=seeds {
            // HELIWIND_GUST_VEHICLE=FILE: the `[gust]` table of that file (e.g. one that
            // `heliwind identify` wrote from another flight) as a third run.
            let mut runs = vec![("none", None), ("truth", Some(Gust::PAPER_TABLE_3))];
            if let Ok(path) = std::env::var("HELIWIND_GUST_VEHICLE") {
                let v = Vehicle::load(std::path::Path::new(&path)).unwrap();
                runs.push(("file", Some(v.gust.expect("the file has no [gust] table"))));
            }
            for (label, gust) in runs {
                let r = fly(&flight, seed, 360.0, gust, &config(None));
                println!(
                    "{scenario:<13} seed {seed} [gust] {label:<6} bandwidth x {:5.1} y {:5.1} rad/s  60 s error {:.3} kt  NIS/dof {:.2} (rates accel attitude Pitot velocity {:.2?})",
                    r.bandwidth_radps[0],
                    r.bandwidth_radps[1],
                    r.sustained_rms_kt,
                    r.nis_per_dof,
                    r.group_nis_per_dof
                );
            }
        }
    }
}
