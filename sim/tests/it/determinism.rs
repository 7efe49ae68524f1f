//! Same scenario, seed and version → byte-identical captures; another seed → other turbulence;
//! switching one random source (faults) on leaves the others (turbulence) unchanged.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use heliwind_shared::capture::read_capture;
use heliwind_shared::messages::TruthWind;
use heliwind_shared::vehicle::Vehicle;
use heliwind_sim::{Scenario, write_capture};

fn capture(name: &str, seed: u64, dir: &std::path::Path, file: &str) -> std::path::PathBuf {
    let s = Scenario::by_name(name).unwrap();
    let v = Vehicle::default_r50().unwrap();
    let path = dir.join(file);
    write_capture(&s, &v, seed, 15.0, &path).unwrap();
    path
}

fn turbulence(path: &std::path::Path) -> Vec<[f64; 3]> {
    let c = read_capture(path).unwrap();
    c.messages::<TruthWind>("/truth/wind")
        .iter()
        .map(|m| {
            [
                m.wind_ned_mps[0] - m.sustained_ned_mps[0],
                m.wind_ned_mps[1] - m.sustained_ned_mps[1],
                m.wind_ned_mps[2] - m.sustained_ned_mps[2],
            ]
        })
        .collect()
}

#[test]
fn the_same_seed_gives_byte_identical_captures() {
    let dir = tempfile::tempdir().unwrap();
    let a = capture("faults", 5, dir.path(), "a.mcap");
    let b = capture("faults", 5, dir.path(), "b.mcap");
    let (a, b) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    assert!(a.len() > 100_000);
    assert!(a == b, "captures differ ({} vs {} bytes)", a.len(), b.len());
}

#[test]
fn a_different_seed_gives_different_turbulence() {
    let dir = tempfile::tempdir().unwrap();
    let a = turbulence(&capture("paper-closed", 5, dir.path(), "a.mcap"));
    let b = turbulence(&capture("paper-closed", 6, dir.path(), "b.mcap"));
    assert_eq!(a.len(), b.len());
    let diff: f64 = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x[0] - y[0]).abs() + (x[1] - y[1]).abs() + (x[2] - y[2]).abs())
        .sum::<f64>()
        / a.len() as f64;
    assert!(diff > 0.3, "mean |Δ turbulence| {diff} m/s");
}

#[test]
fn faults_do_not_change_the_turbulence_of_the_same_seed() {
    let dir = tempfile::tempdir().unwrap();
    let a = turbulence(&capture("paper-closed", 9, dir.path(), "a.mcap"));
    let b = turbulence(&capture("faults", 9, dir.path(), "b.mcap"));
    assert_eq!(a, b);
}
