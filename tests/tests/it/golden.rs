//! The golden replay: the committed 30 s capture through the pipeline's stages in process — the
//! bridge's validation, the notch filter, the estimator (through its inbox) and wind-stats, no
//! IPC — gives `tests/data/golden/paper-closed-30s.csv` to the digit, so that every numerical
//! change shows in review (`UPDATE_GOLDEN=1` rewrites it, to be committed with the change that
//! moved it). The five real processes reproduce the in-process outputs exactly.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::inbox::Inbox;
use heliwind_estimator::stage::Stage;
use heliwind_notch_filter::{NotchConfig, NotchStage};
use heliwind_sensor_bridge::source;
use heliwind_shared::capture::{AnyMessage, read_capture};
use heliwind_shared::messages::{WindEstimate, WindReport};
use heliwind_shared::topics;
use heliwind_shared::vehicle::Vehicle;
use heliwind_tests::{bin, project_root, replay_max_args, run_bounded};
use heliwind_wind_stats::{WindStatsConfig, WindStatsStage};

fn data(name: &str) -> PathBuf {
    project_root().join("tests/data").join(name)
}

const CAPTURE: &str = "paper-closed-30s.mcap";
const VEHICLE: &str = "r50-60kg.toml";

/// What the pipeline publishes from the capture: every estimate and every primary report.
struct Outputs {
    estimates: Vec<WindEstimate>,
    reports: Vec<WindReport>,
}

/// The capture through the stages in the order the services apply them.
fn in_process() -> Outputs {
    let capture = read_capture(&data(CAPTURE)).unwrap();
    let stream = source::from_capture(&capture, CAPTURE, [0.0; 3]).unwrap();
    let vehicle = Vehicle::load(&data(VEHICLE)).unwrap();
    let mut notch = NotchStage::new(&NotchConfig::shipped_default().unwrap(), &vehicle).unwrap();
    let mut estimator = Stage::new(&vehicle, &EstimatorConfig::builtin().unwrap()).unwrap();
    let mut inbox = Inbox::new();
    let mut stats = WindStatsStage::new(&WindStatsConfig::default());
    let mut out = Outputs {
        estimates: Vec::new(),
        reports: Vec::new(),
    };
    for sample in &stream.samples {
        match sample.message {
            AnyMessage::Imu(imu) => {
                let filtered = notch.process(&imu);
                if let Some(status) = notch.take_status(&imu) {
                    inbox.notch_status(status);
                }
                inbox.imu(filtered);
                inbox.release(&mut estimator, None, |_, o| {
                    if let Some(e) = o.estimate {
                        out.estimates.push(e);
                        if let Some(round) = stats.push(&e) {
                            out.reports.extend(round.first());
                        }
                    }
                });
            }
            AnyMessage::RotorSpeed(r) => notch.on_rotor(&r),
            AnyMessage::Ins(m) => inbox.ins(m),
            AnyMessage::Air(m) => inbox.air(m),
            AnyMessage::Controls(m) => inbox.controls(m),
            _ => {}
        }
    }
    assert_eq!(inbox.refused(), 0);
    out
}

/// The golden table: every 20th estimate (10 Hz) and every primary report, fixed precision.
fn table(out: &Outputs) -> String {
    let mut t = String::from(
        "kind,t_ns,n_mps,e_mps,d_mps,std_n,std_e,std_d,nis,status | speed_kt,from_deg,turb_u,turb_v,turb_w,fill,flags\n",
    );
    for e in out.estimates.iter().step_by(20) {
        let [n, ea, d] = e.wind_ned_mps;
        let [sn, se, sd] = e.wind_ned_std_mps;
        writeln!(
            t,
            "estimate,{},{n:.6},{ea:.6},{d:.6},{sn:.6},{se:.6},{sd:.6},{:.4},{}",
            e.t_ns, e.nis, e.status
        )
        .unwrap();
    }
    for r in &out.reports {
        let [u, v, w] = r.turbulence_std_wind_mps;
        writeln!(
            t,
            "report,{},{:.5},{:.4},{u:.5},{v:.5},{w:.5},{:.4},{}",
            r.t_ns, r.speed_kt, r.direction_from_deg, r.fill, r.flags
        )
        .unwrap();
    }
    t
}

#[test]
fn the_stages_in_process_give_the_golden_table() {
    let out = in_process();
    assert!(
        out.estimates.len() > 5000,
        "{} estimates",
        out.estimates.len()
    );
    assert!(out.reports.len() >= 20, "{} reports", out.reports.len());
    let table = table(&out);
    let path = project_root().join("tests/data/golden/paper-closed-30s.csv");
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &table).unwrap();
        return;
    }
    let golden = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; UPDATE_GOLDEN=1 writes it", path.display()));
    if let Some((i, (want, got))) = golden
        .lines()
        .zip(table.lines())
        .enumerate()
        .find(|(_, (a, b))| a != b)
    {
        panic!(
            "{} line {}: the pipeline's numbers changed (UPDATE_GOLDEN=1 rewrites the table, commit it with the change):\n golden: {want}\n    now: {got}",
            path.display(),
            i + 1
        );
    }
    assert_eq!(golden.lines().count(), table.lines().count(), "rows");
}

/// The fields of an estimate that the pipeline computes (not its sequence or ingest stamp).
fn computed(e: &WindEstimate) -> WindEstimate {
    WindEstimate {
        seq: 0,
        ingest_ns: 0,
        ..*e
    }
}

fn computed_report(r: &WindReport) -> WindReport {
    WindReport {
        seq: 0,
        ingest_ns: 0,
        ..*r
    }
}

#[test]
fn the_five_processes_reproduce_the_stages_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("log.mcap");
    let args = replay_max_args(&data(CAPTURE), &data(VEHICLE), &log);
    let ran = run_bounded(&bin("heliwind"), &args, Duration::from_secs(240));
    assert_eq!(ran.code, Some(0), "{}", ran.output());
    let log = read_capture(&log).unwrap();
    let replayed: Vec<WindEstimate> = log.messages(topics::ESTIMATE_WIND.name());
    let reports: Vec<WindReport> = log.messages(topics::WIND_REPORT.name());
    let out = in_process();
    assert!(!out.estimates.is_empty() && !out.reports.is_empty());
    assert_eq!(replayed.len(), out.estimates.len(), "estimates");
    for (i, (a, b)) in replayed.iter().zip(&out.estimates).enumerate() {
        assert_eq!(computed(a), computed(b), "estimate {i}");
    }
    assert_eq!(reports.len(), out.reports.len(), "reports");
    for (i, (a, b)) in reports.iter().zip(&out.reports).enumerate() {
        assert_eq!(computed_report(a), computed_report(b), "report {i}");
    }
}
