//! `--json` on `replay`, `report` and `vibe`: stdout is one JSON document and nothing else (the
//! lines for people are not printed), and it holds what the files hold; the log carries its
//! provenance as MCAP metadata, and the report shows it.

use std::time::Duration;

use heliwind_tests::{bin, project_root, python, replay_max_args, run_bounded};

fn json_of(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("stdout is not one JSON document ({e}): {stdout}"))
}

fn file_json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn replay_report_and_vibe_print_one_json_document_with_what_their_files_hold() {
    let dir = tempfile::tempdir().unwrap();
    let capture = project_root().join("tests/data/paper-closed-30s.mcap");
    let vehicle = project_root().join("tests/data/r50-60kg.toml");
    let log = dir.path().join("log.mcap");
    let mut args = replay_max_args(&capture, &vehicle, &log);
    args.push("--json".into());
    let ran = run_bounded(&bin("heliwind"), &args, Duration::from_secs(120));
    assert_eq!(ran.code, Some(0), "{}", ran.output());
    let replay = json_of(&ran.stdout);
    assert_eq!(replay["schema"], "heliwind.replay-summary.v1");
    assert_eq!(replay["lost"], serde_json::json!([]));
    let imu = replay["bridge"]["published"]["/sensors/imu"]
        .as_u64()
        .unwrap();
    assert!(imu > 5000, "{imu} IMU samples");
    assert_eq!(replay["messages"]["/sensors/imu"], imu);
    assert_eq!(replay["messages"]["/filtered/imu"], imu);
    assert_eq!(replay["health"]["estimator"]["dropped"], 0);

    // The log says where it came from: MCAP metadata, each value a JSON document.
    let metadata = heliwind_shared::capture::read_capture(&log)
        .unwrap()
        .metadata;
    let value = |record: &str, key: &str| -> serde_json::Value {
        let (_, entries) = metadata
            .iter()
            .find(|(name, _)| name == record)
            .unwrap_or_else(|| panic!("no {record} in {metadata:?}"));
        serde_json::from_str(&entries[key]).unwrap()
    };
    assert_eq!(
        value("heliwind.version", "version"),
        env!("CARGO_PKG_VERSION")
    );
    assert!(
        value("heliwind.version", "git")
            .as_str()
            .is_some_and(|g| !g.is_empty())
    );
    let argv = value("heliwind.command", "argv");
    assert_eq!(argv[1], "replay", "{argv}");
    assert_eq!(
        value("heliwind.capture", "path"),
        capture.display().to_string()
    );
    assert_eq!(
        value("heliwind.capture", "metadata.heliwind.sim")["scenario"],
        "paper-closed"
    );
    assert_eq!(
        value("heliwind.vehicle", "toml"),
        std::fs::read_to_string(&vehicle).unwrap()
    );
    assert!(value("heliwind.config", "estimator.defaults").is_string());
    assert_eq!(
        value("heliwind.config", "wind-stats.defaults"),
        heliwind_wind_stats::config::DEFAULT_CONFIG_TOML
    );
    for (_, entries) in &metadata {
        for v in entries.values() {
            serde_json::from_str::<serde_json::Value>(v).unwrap();
        }
    }

    let report_dir = dir.path().join("report");
    let ran = run_bounded(
        &bin("heliwind"),
        &[
            "report".as_ref(),
            log.as_os_str(),
            "--out".as_ref(),
            report_dir.as_os_str(),
            "--json".as_ref(),
        ],
        Duration::from_secs(120),
    );
    assert_eq!(ran.code, Some(0), "{}", ran.output());
    assert_eq!(
        json_of(&ran.stdout),
        file_json(&report_dir.join("summary.json"))
    );
    // The summary validates against its published schema, in an independent validator.
    let checked = run_bounded(
        &python(),
        &[
            project_root()
                .join("tests/data/validate_json.py")
                .as_os_str(),
            project_root()
                .join(heliwind_report::summary::SUMMARY_SCHEMA_FILE)
                .as_os_str(),
            report_dir.join("summary.json").as_os_str(),
        ],
        Duration::from_secs(60),
    );
    assert_eq!(checked.code, Some(0), "{}", checked.output());

    let vibe_dir = dir.path().join("vibe");
    let ran = run_bounded(
        &bin("heliwind"),
        &[
            "vibe".as_ref(),
            capture.as_os_str(),
            "--out".as_ref(),
            vibe_dir.as_os_str(),
            "--json".as_ref(),
        ],
        Duration::from_secs(120),
    );
    assert_eq!(ran.code, Some(0), "{}", ran.output());
    assert_eq!(json_of(&ran.stdout), file_json(&vibe_dir.join("vibe.json")));
}
