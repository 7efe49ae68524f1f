//! The estimator on the simulator's scenarios (heliwind-sim: a truth vehicle that differs from
//! the file as a real helicopter does — 20 % heavier, ±15 % derivatives, actuator lag, a lagged
//! gust response, sensor noise, biases, rotor vibration): the sustained-wind accuracy of the
//! paper's test (the 60 s moving average within 0.3 kt and 4.2° RMS of truth), and sanity on
//! every scenario. The IMU goes through the shipped notch filter, as in the pipeline.
//!
//! `sustained_wind_accuracy_on_every_scenario` (ignored: minutes) prints the table used to tune
//! `estimator.toml`; `HELIWIND_TUNE_CONFIG=FILE` runs it with another configuration,
//! `HELIWIND_TUNE_SEEDS=N` with N seeds (from `HELIWIND_TUNE_FIRST_SEED`, default 1), `HELIWIND_TUNE_SCENARIOS=a,b` on some scenarios; `HELIWIND_TUNE_MODEL_CONSISTENT`,
//! `HELIWIND_TUNE_MISMATCH_OFF=mass,derivatives,lag,gust`, `HELIWIND_TUNE_IDEAL_SENSORS` switch the truth mismatch or the sensor errors off and
//! `HELIWIND_TUNE_TRACE=DIR` writes a CSV trace per run.

use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::stage::Stage;
use heliwind_notch_filter::config::NotchConfig;
use heliwind_notch_filter::stage::NotchStage;
use heliwind_shared::messages::{WindEstimate, status};
use heliwind_shared::vehicle::Vehicle;
use heliwind_sim::{Sample, Scenario, simulate};

const KT_MPS: f64 = 1852.0 / 3600.0;
const WINDOW_S: f64 = 60.0;

#[derive(Debug, Clone, Default)]
struct Accuracy {
    scenario: String,
    seed: u64,
    /// RMS error of the 60 s moving-average speed, kt.
    speed_rms_kt: f64,
    /// RMS error of the 60 s moving-average direction, degrees.
    direction_rms_deg: f64,
    speed_max_kt: f64,
    direction_max_deg: f64,
    /// Mean of the vector error of the 60 s average (N, E), m/s.
    bias_ne_mps: [f64; 2],
    /// RMS of the instantaneous horizontal error, m/s.
    instantaneous_rms_mps: f64,
    mean_truth_speed_kt: f64,
    reinitialisations: u64,
    rejected: u64,
    non_finite_outputs: usize,
    converged_share: f64,
    pitot_share: f64,
    rejections: [u64; 5],
    /// The mean N, E bias turned into body x, y at the mean heading, m/s.
    bias_body_mps: [f64; 2],
    /// Σ NIS / Σ dof over the flight's updates (a consistent filter: 1).
    nis_per_dof: f64,
    /// The same per measurement group on the group's own rows (rates, accel, attitude, Pitot,
    /// velocity; `FilterCounters::group_nis_per_dof`), NaN for a group never fused.
    group_nis_per_dof: [f64; 5],
    /// RMS over the flight of the instantaneous wind error over its stated 1σ, N and E
    /// (a consistent filter: 1).
    error_per_sigma: [f64; 2],
}

/// Trailing means by time of a uniformly sampled (t, n, e) series at the grid instants.
fn trailing_means(series: &[(f64, f64, f64)], grid: &[f64]) -> Vec<Option<(f64, f64)>> {
    let mut prefix = Vec::with_capacity(series.len() + 1);
    prefix.push((0.0, 0.0));
    for &(_, n, e) in series {
        let (pn, pe) = *prefix.last().unwrap();
        prefix.push((pn + n, pe + e));
    }
    grid.iter()
        .map(|&t| {
            let lo = series.partition_point(|s| s.0 <= t - WINDOW_S);
            let hi = series.partition_point(|s| s.0 <= t);
            (hi > lo + 10).then(|| {
                let k = (hi - lo) as f64;
                (
                    (prefix[hi].0 - prefix[lo].0) / k,
                    (prefix[hi].1 - prefix[lo].1) / k,
                )
            })
        })
        .collect()
}

fn direction_from_deg(n: f64, e: f64) -> f64 {
    (-e).atan2(-n).to_degrees().rem_euclid(360.0)
}

fn evaluate(
    scenario_name: &str,
    seed: u64,
    config: &EstimatorConfig,
    duration_s: Option<f64>,
) -> Accuracy {
    let mut scenario = Scenario::by_name(scenario_name).expect("scenario");
    if std::env::var("HELIWIND_TUNE_MODEL_CONSISTENT").is_ok() {
        scenario = scenario.model_consistent();
    }
    if let Ok(off) = std::env::var("HELIWIND_TUNE_MISMATCH_OFF") {
        for part in off.split(',') {
            match part {
                "mass" => scenario.truth.mass_ratio = None,
                "derivatives" => scenario.truth.derivative_spread = 0.0,
                "lag" => scenario.truth.actuator_lag_s = [0.0; 4],
                "gust" => {
                    scenario.truth.gust_gain = [1.0; 3];
                    scenario.truth.gust_lag_s = 0.0;
                }
                other => panic!("unknown mismatch part {other}"),
            }
        }
    }
    if std::env::var("HELIWIND_TUNE_IDEAL_SENSORS").is_ok() {
        scenario = scenario.ideal_sensors();
    }
    let base = Vehicle::default_r50().unwrap();
    // The estimator is told the current mass, as the paper's was, and the installation (IMU
    // lever arm, control delays) the flight's vehicle file carries.
    let vehicle = scenario.vehicle_as_flown(&base);
    let mut stage = Stage::new(&vehicle, config).unwrap();
    let mut notch = NotchStage::new(&NotchConfig::shipped_default().unwrap(), &vehicle).unwrap();
    let use_notch = config.inputs.imu.name() == "/filtered/imu";
    let mut estimates: Vec<WindEstimate> = Vec::new();
    let mut truth: Vec<(f64, f64, f64)> = Vec::new();
    let duration = duration_s.unwrap_or(scenario.duration_s);
    simulate(&scenario, &base, seed, duration, &mut |s| match s {
        Sample::Imu(m) => {
            let m = if use_notch { notch.process(&m) } else { m };
            if let Some(e) = stage.on_imu(&m).estimate {
                estimates.push(e);
            }
        }
        Sample::Ins(m) => stage.on_ins(&m),
        Sample::Air(m) => stage.on_air(&m),
        Sample::Controls(m) => stage.on_controls(&m),
        Sample::Rotor(m) => notch.on_rotor(&m),
        Sample::TruthWind(m) => {
            truth.push((m.t_ns as f64 * 1e-9, m.wind_ned_mps[0], m.wind_ned_mps[1]))
        }
        _ => {}
    })
    .unwrap();

    let mut acc = Accuracy {
        scenario: scenario_name.to_owned(),
        seed,
        reinitialisations: stage.counters().reinitialisations,
        rejected: stage.counters().rejected,
        rejections: stage.filter().counters().rejections,
        group_nis_per_dof: stage
            .filter()
            .counters()
            .group_nis_per_dof()
            .map(|v| v.unwrap_or(f64::NAN)),
        ..Accuracy::default()
    };
    acc.non_finite_outputs = estimates
        .iter()
        .filter(|e| {
            let v = [
                e.wind_ned_mps,
                e.wind_ned_std_mps,
                e.euler_rad,
                e.wind_body_mps,
                e.air_velocity_body_mps,
                e.aero_force_mps2,
                e.aero_moment_nm,
            ];
            !(v.iter().flatten().all(|x| x.is_finite()) && e.nis.is_finite())
        })
        .count();
    acc.converged_share = estimates
        .iter()
        .filter(|e| e.status & status::CONVERGED != 0)
        .count() as f64
        / estimates.len().max(1) as f64;
    acc.pitot_share = estimates
        .iter()
        .filter(|e| e.status & status::PITOT_FUSED != 0)
        .count() as f64
        / estimates.len().max(1) as f64;
    let (ms, mc) = estimates.iter().fold((0.0, 0.0), |(s, c), e| {
        (s + e.euler_rad[2].sin(), c + e.euler_rad[2].cos())
    });
    let heading = ms.atan2(mc);
    if let Ok(dir) = std::env::var("HELIWIND_TUNE_TRACE") {
        use std::io::Write as _;
        let path = format!("{dir}/{scenario_name}-{seed}.csv");
        let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
        let mut ti = 0;
        for e in estimates.iter().step_by(20) {
            let t = e.t_ns as f64 * 1e-9;
            while ti + 1 < truth.len() && truth[ti + 1].0 <= t {
                ti += 1;
            }
            let tr = truth.get(ti).copied().unwrap_or((t, f64::NAN, f64::NAN));
            writeln!(
                f,
                "{t},{},{},{},{},{},{},{}",
                e.wind_ned_mps[0],
                e.wind_ned_mps[1],
                tr.1,
                tr.2,
                e.euler_rad[2],
                e.air_velocity_body_mps[0],
                e.status
            )
            .unwrap();
        }
    }
    let est: Vec<(f64, f64, f64)> = estimates
        .iter()
        .map(|e| (e.t_ns as f64 * 1e-9, e.wind_ned_mps[0], e.wind_ned_mps[1]))
        .collect();
    // Instantaneous error against the truth at the same instant (truth at 50 Hz).
    let mut sq = 0.0;
    let mut n = 0usize;
    for &(t, tn, te) in &truth {
        let i = est.partition_point(|s| s.0 < t);
        if let Some(&(te_t, en, ee)) = est.get(i)
            && (te_t - t).abs() < 0.003
        {
            sq += (en - tn).powi(2) + (ee - te).powi(2);
            n += 1;
        }
    }
    acc.instantaneous_rms_mps = (sq / n.max(1) as f64).sqrt();
    let (nis, dof) = estimates
        .iter()
        .filter(|e| e.nis_dof > 0 && e.nis.is_finite())
        .fold((0.0, 0.0), |(s, d), e| {
            (s + e.nis, d + f64::from(e.nis_dof))
        });
    acc.nis_per_dof = nis / dof;
    // Error over the stated σ at the same instants, after the first 30 s (the start's P_w(0)).
    let mut norm = [0.0; 2];
    let mut nn = 0usize;
    for &(t, tn, te) in truth.iter().filter(|s| s.0 >= 30.0) {
        let i = estimates.partition_point(|e| (e.t_ns as f64 * 1e-9) < t);
        if let Some(e) = estimates.get(i)
            && (e.t_ns as f64 * 1e-9 - t).abs() < 0.003
            && e.wind_ned_std_mps[0] > 0.0
            && e.wind_ned_std_mps[1] > 0.0
        {
            norm[0] += ((e.wind_ned_mps[0] - tn) / e.wind_ned_std_mps[0]).powi(2);
            norm[1] += ((e.wind_ned_mps[1] - te) / e.wind_ned_std_mps[1]).powi(2);
            nn += 1;
        }
    }
    acc.error_per_sigma = norm.map(|v| (v / nn.max(1) as f64).sqrt());
    let (Some(first), Some(last)) = (est.first(), est.last()) else {
        return acc;
    };
    let start = first.0.max(truth.first().map_or(f64::INFINITY, |t| t.0)) + WINDOW_S;
    let grid: Vec<f64> = (0..)
        .map(|k| start + k as f64 * 0.1)
        .take_while(|t| *t <= last.0)
        .collect();
    let em = trailing_means(&est, &grid);
    let tm = trailing_means(&truth, &grid);
    let (mut s2, mut d2, mut k, mut bn, mut be, mut ts) = (0.0, 0.0, 0usize, 0.0, 0.0, 0.0);
    for (e, t) in em.iter().zip(&tm) {
        let (Some((en, ee)), Some((tn, te))) = (e, t) else {
            continue;
        };
        let ds = (en.hypot(*ee) - tn.hypot(*te)) / KT_MPS;
        let mut dd = direction_from_deg(*en, *ee) - direction_from_deg(*tn, *te);
        dd = (dd + 180.0).rem_euclid(360.0) - 180.0;
        if tn.hypot(*te) < KT_MPS {
            dd = 0.0;
        }
        s2 += ds * ds;
        d2 += dd * dd;
        acc.speed_max_kt = acc.speed_max_kt.max(ds.abs());
        acc.direction_max_deg = acc.direction_max_deg.max(dd.abs());
        bn += en - tn;
        be += ee - te;
        ts += tn.hypot(*te) / KT_MPS;
        k += 1;
    }
    let k = k.max(1) as f64;
    acc.speed_rms_kt = (s2 / k).sqrt();
    acc.direction_rms_deg = (d2 / k).sqrt();
    acc.bias_ne_mps = [bn / k, be / k];
    let (sh, ch) = heading.sin_cos();
    acc.bias_body_mps = [ch * bn / k + sh * be / k, -sh * bn / k + ch * be / k];
    acc.mean_truth_speed_kt = ts / k;
    acc
}

fn config() -> EstimatorConfig {
    match std::env::var("HELIWIND_TUNE_CONFIG") {
        Ok(path) => EstimatorConfig::load(std::path::Path::new(&path)).unwrap(),
        Err(_) => EstimatorConfig::builtin().unwrap(),
    }
}

fn print(a: &Accuracy) {
    eprintln!(
        "{:16} seed {:2}: speed {:5.2} kt rms ({:5.2} max)  dir {:5.2}° rms ({:5.2} max)  NIS/dof {:.2} (rates accel attitude Pitot velocity {:.2?})  err/σ N {:.2} E {:.2}  bias N {:+.2} E {:+.2} m/s  inst {:.2} m/s  truth {:5.2} kt  body x {:+.2} y {:+.2}  pitot {:.2}  reinit {} rejected {} {:?} nan {} conv {:.2}",
        a.scenario,
        a.seed,
        a.speed_rms_kt,
        a.speed_max_kt,
        a.direction_rms_deg,
        a.direction_max_deg,
        a.nis_per_dof,
        a.group_nis_per_dof,
        a.error_per_sigma[0],
        a.error_per_sigma[1],
        a.bias_ne_mps[0],
        a.bias_ne_mps[1],
        a.instantaneous_rms_mps,
        a.mean_truth_speed_kt,
        a.bias_body_mps[0],
        a.bias_body_mps[1],
        a.pitot_share,
        a.reinitialisations,
        a.rejected,
        a.rejections,
        a.non_finite_outputs,
        a.converged_share
    );
}

#[test]
#[ignore = "minutes: the tuning table over every scenario and several seeds"]
fn sustained_wind_accuracy_on_every_scenario() {
    let config = config();
    let seeds: u64 = std::env::var("HELIWIND_TUNE_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let first: u64 = std::env::var("HELIWIND_TUNE_FIRST_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let names = std::env::var("HELIWIND_TUNE_SCENARIOS").unwrap_or_else(|_| {
        "paper-closed,paper-open,model-consistent,calm,strong,gusty,heading-sweep,faults,harsh,sweep-harsh"
            .into()
    });
    let mut all = Vec::new();
    for name in names.split(',') {
        for seed in first..first + seeds {
            let a = evaluate(name, seed, &config, None);
            print(&a);
            all.push(a);
        }
    }
    for name in names.split(',') {
        let sel: Vec<_> = all.iter().filter(|a| a.scenario == name).collect();
        let n = sel.len() as f64;
        let s = (sel.iter().map(|a| a.speed_rms_kt.powi(2)).sum::<f64>() / n).sqrt();
        let d = (sel.iter().map(|a| a.direction_rms_deg.powi(2)).sum::<f64>() / n).sqrt();
        let nis = sel.iter().map(|a| a.nis_per_dof).sum::<f64>() / n;
        let ratio = sel
            .iter()
            .map(|a| 0.5 * (a.error_per_sigma[0] + a.error_per_sigma[1]))
            .sum::<f64>()
            / n;
        let groups: [f64; 5] =
            std::array::from_fn(|g| sel.iter().map(|a| a.group_nis_per_dof[g]).sum::<f64>() / n);
        eprintln!(
            "{name:16} over {n} seeds: speed {s:.3} kt rms, direction {d:.2}° rms, NIS/dof {nis:.2} (rates accel attitude Pitot velocity {groups:.2?}), error/σ {ratio:.2}"
        );
        // The README's table row.
        println!("| {name} | {s:.2} | {d:.1} | {nis:.2} | {ratio:.2} |");
    }
    assert!(all.iter().all(|a| a.non_finite_outputs == 0));
}

/// RMS over the seeds of the per-seed RMS errors: (speed kt, direction degrees).
fn over_seeds(runs: &[Accuracy]) -> (f64, f64) {
    let n = runs.len() as f64;
    (
        (runs.iter().map(|a| a.speed_rms_kt.powi(2)).sum::<f64>() / n).sqrt(),
        (runs
            .iter()
            .map(|a| a.direction_rms_deg.powi(2))
            .sum::<f64>()
            / n)
            .sqrt(),
    )
}

#[test]
fn the_papers_test_is_within_the_papers_accuracy() {
    // Hover at 4.5 m, 10 kt, 40° off the wind, 20 % heavier, turbulence, the sim's mismatched
    // truth; the 60 s moving average against the truth at the CG. The paper: 0.3 kt, 4.2° RMS.
    let config = EstimatorConfig::builtin().unwrap();
    let runs: Vec<Accuracy> = (1..=3)
        .map(|seed| evaluate("paper-closed", seed, &config, None))
        .collect();
    for a in &runs {
        print(a);
        assert_eq!(a.non_finite_outputs, 0);
        assert_eq!(a.reinitialisations, 0);
        assert!(a.converged_share > 0.99);
        assert!(a.pitot_share > 0.2, "the Pitot is fused in this test");
    }
    let (speed, direction) = over_seeds(&runs);
    assert!(speed <= 0.3, "speed error {speed:.3} kt RMS");
    assert!(direction <= 4.2, "direction error {direction:.2}° RMS");
}

#[test]
fn the_filter_alone_is_almost_exact_on_the_model_consistent_scenario() {
    let config = EstimatorConfig::builtin().unwrap();
    let a = evaluate("model-consistent", 1, &config, Some(150.0));
    print(&a);
    // Sensor noise and biases only (the truth is the vehicle file).
    assert!(a.speed_rms_kt < 0.15 && a.direction_rms_deg < 1.0);
}

#[test]
fn every_scenario_runs_without_a_nan_or_a_restart_and_stays_near_the_truth() {
    let config = EstimatorConfig::builtin().unwrap();
    // Loose bounds: these scenarios are harder than the paper's test (measured over 5 seeds:
    // strong 0.6 kt / 1.7°, gusty 0.45 kt / 2.1°, heading-sweep 1.0 kt / 3.9°, calm 0.2 kt).
    for (name, speed_kt, direction_deg) in [
        ("calm", 0.6, 0.0),
        ("strong", 1.5, 5.0),
        ("gusty", 1.5, 6.0),
        ("heading-sweep", 2.5, 10.0),
        ("faults", 1.0, 5.0),
        ("paper-open", 1.0, 5.0),
    ] {
        let a = evaluate(name, 2, &config, Some(150.0));
        print(&a);
        assert_eq!(a.non_finite_outputs, 0, "{name}");
        assert_eq!(a.reinitialisations, 0, "{name}");
        assert!(
            a.speed_rms_kt <= speed_kt,
            "{name}: {:.2} kt",
            a.speed_rms_kt
        );
        assert!(
            a.direction_rms_deg <= direction_deg,
            "{name}: {:.2}°",
            a.direction_rms_deg
        );
        if name == "faults" {
            assert!(a.rejected > 100, "the faults are seen: {}", a.rejected);
        }
    }
}
