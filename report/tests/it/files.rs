use std::path::Path;

use heliwind_report::{PlotFormat, ReferenceChoice, ReportError, run_report, run_vibe};

/// The notch filter's own loader, as `heliwind vibe` passes it.
use heliwind_shared::capture::CaptureWriter;

use crate::common::*;

/// Checks the PNG signature and returns the IHDR width and height.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    assert!(
        bytes.len() > 5_000,
        "{} is suspiciously small",
        path.display()
    );
    (be(16), be(20))
}

fn write_log(path: &Path, seconds: f64, with_truth: bool) {
    write_rotated_log(path, seconds, with_truth, 4.0);
}

/// A log whose estimate is the truth turned by `rotate_deg`.
fn write_rotated_log(path: &Path, seconds: f64, with_truth: bool, rotate_deg: f64) {
    let truth = turbulent_wind(seconds, 51, wind_from(10.0, 135.0), [0.8, 0.8, 0.4], 1.0);
    let est: Vec<[f64; 3]> = truth
        .iter()
        .map(|w| rotate_horizontal(*w, rotate_deg))
        .collect();
    let c = capture(&est, with_truth.then_some(truth.as_slice()), 0.3);
    let mut w = CaptureWriter::create(path).unwrap();
    for r in &c.records {
        r.message
            .write_to(&mut w, &r.topic, r.publish_time)
            .unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn run_report_on_a_written_log_produces_the_summary_the_report_and_the_plots() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("flight.mcap");
    write_log(&log, 150.0, true);
    let out = dir.path().join("report");
    let r = run_report(&log, &out, ReferenceChoice::Auto, PlotFormat::Png).unwrap();
    for name in ["summary.json", "report.md", "spectra.json"] {
        assert!(out.join(name).is_file(), "{name}");
    }
    let expected = [
        ("wind_time.png", (1000, 750)),
        ("spectra_ned.png", (1000, 750)),
        ("spectra_body.png", (1000, 750)),
        ("sustained.png", (1000, 600)),
        ("turbulence.png", (1000, 750)),
        ("filter.png", (1000, 600)),
        ("dial.png", (600, 640)),
    ];
    for (name, size) in expected {
        assert_eq!(png_size(&out.join(name)), size, "{name}");
        assert!(r.summary.plots.iter().any(|p| p == name), "{name}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["reference"]["kind"], "truth");
    assert_eq!(json["schema"], "heliwind.report.v1");
    let rms = json["sustained"][1]["direction_error_deg"]["rms"]
        .as_f64()
        .unwrap();
    assert!((rms - 4.0).abs() < 0.3, "{rms}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for name in ["dial.png", "spectra_ned.png", "sustained.png"] {
        assert!(md.contains(&format!("]({name})")), "{name} not embedded");
    }
    let h = r.headline();
    assert!((2..=4).contains(&h.len()), "{h:?}");
    assert!(h.iter().any(|l| l.contains("direction RMS 4.")), "{h:?}");
    assert_eq!(r.files.len(), 10);
}

#[test]
fn a_compared_log_is_put_beside_the_report_against_the_same_reference() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, bare) = (
        dir.path().join("a.mcap"),
        dir.path().join("b.mcap"),
        dir.path().join("bare.mcap"),
    );
    write_rotated_log(&a, 150.0, true, 4.0);
    write_rotated_log(&b, 150.0, true, 8.0);
    write_rotated_log(&bare, 150.0, false, 8.0);
    let out = dir.path().join("report");
    let r = run_report(&a, &out, ReferenceChoice::Auto, PlotFormat::Png).unwrap();
    let c = heliwind_report::compare_with(&r, &b).unwrap();
    let row = |what: &str| {
        c.rows
            .iter()
            .find(|r| r.what.contains(what))
            .unwrap_or_else(|| panic!("{what} in {c:?}"))
            .values
    };
    let [da, db] = row("direction RMS").map(Option::unwrap);
    assert!(
        (da - 4.0).abs() < 0.3 && (db - 8.0).abs() < 0.3,
        "{da} {db}"
    );
    let [ba, bb] = row("bandwidth, body x");
    assert_eq!(ba, r.summary.bandwidth_radps("body", "x"));
    assert!(bb.is_some(), "{c:?}");
    assert_eq!(
        c.references,
        [
            Some("/truth/wind".to_owned()),
            Some("/truth/wind".to_owned())
        ]
    );
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("## Side by side") && md.contains("b.mcap"),
        "{md}"
    );
    assert!(
        md.contains("]({})".replace("{}", "dial.png").as_str()),
        "the report is kept"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("comparison.json")).unwrap())
            .unwrap();
    assert_eq!(json["rows"].as_array().unwrap().len(), c.rows.len());
    assert_eq!(c.lines().len(), c.rows.len() + 1);
    // The same reference or none: a log without the truth the first was judged against.
    let e = heliwind_report::compare_with(&r, &bare)
        .unwrap_err()
        .to_string();
    assert!(e.contains("bare.mcap") && e.contains("/truth/wind"), "{e}");
}

#[test]
fn run_report_without_a_reference_writes_the_estimate_alone() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("alone.mcap");
    write_log(&log, 80.0, false);
    let out = dir.path().join("out");
    let r = run_report(&log, &out, ReferenceChoice::Auto, PlotFormat::Png).unwrap();
    assert!(r.summary.reference.is_none());
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(text.contains("\"reference\": null"), "{text}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("No reference"));
    assert_eq!(png_size(&out.join("spectra_ned.png")), (1000, 750));
    assert_eq!(png_size(&out.join("dial.png")), (600, 640));
}

#[test]
fn errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.mcap");
    let e = run_report(&missing, dir.path(), ReferenceChoice::Auto, PlotFormat::Png).unwrap_err();
    assert!(e.to_string().contains("nope.mcap"), "{e}");
    // A capture without an estimate.
    let raw = dir.path().join("raw.mcap");
    let mut w = CaptureWriter::create(&raw).unwrap();
    for imu in vibrating_imu(1.0, 1, 14.0, false) {
        w.write("/sensors/imu", &imu).unwrap();
    }
    w.finish().unwrap();
    let e = run_report(&raw, dir.path(), ReferenceChoice::Auto, PlotFormat::Png).unwrap_err();
    assert!(matches!(e, ReportError::Analysis { .. }), "{e}");
    assert!(
        e.to_string().contains("raw.mcap") && e.to_string().contains("/estimate/wind"),
        "{e}"
    );
    // Too short for the survey.
    let e = run_vibe(&raw, dir.path(), &write_notch, PlotFormat::Png).unwrap_err();
    assert!(e.to_string().contains("raw.mcap"), "{e}");
}

#[test]
fn run_vibe_writes_the_spectra_plot_and_a_notch_config_that_loads() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ground-run.mcap");
    let mut w = CaptureWriter::create(&path).unwrap();
    for imu in vibrating_imu(60.0, 61, 850.0 / 60.0, true) {
        w.write("/sensors/imu", &imu).unwrap();
    }
    w.finish().unwrap();
    let out = dir.path().join("vibe");
    let s = run_vibe(&path, &out, &write_notch, PlotFormat::Png).unwrap();
    assert_eq!(png_size(&out.join("vibe_spectra.png")), (1000, 750));
    let config = heliwind_notch_filter::NotchConfig::load(&out.join("notch.toml")).unwrap();
    assert_eq!(config.notches().len(), 2);
    assert_eq!(config.nominal_rate_hz(), 200.0);
    assert!(out.join("vibe.json").is_file());
    assert_eq!(s.files, ["vibe_spectra.png", "notch.toml", "vibe.json"]);
    let h = s.headline();
    assert!((2..=4).contains(&h.len()), "{h:?}");
    assert!(h.iter().any(|l| l.contains("14.17 Hz")), "{h:?}");
}

#[test]
fn run_vibe_on_a_quiet_capture_writes_no_notch_config() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("quiet.mcap");
    let mut w = CaptureWriter::create(&path).unwrap();
    for imu in vibrating_imu(30.0, 62, 850.0 / 60.0, false) {
        w.write("/sensors/imu", &imu).unwrap();
    }
    w.finish().unwrap();
    let out = dir.path().join("vibe");
    let s = run_vibe(&path, &out, &write_notch, PlotFormat::Png).unwrap();
    assert!(s.notches.is_empty());
    assert!(s.notch_toml.is_none());
    assert!(!out.join("notch.toml").exists());
    assert!(out.join("vibe_spectra.png").is_file());
    assert!(s.headline().iter().any(|l| l.contains("no notch")));
}

#[test]
fn the_published_summary_schema_is_the_one_the_code_generates() {
    use heliwind_report::summary::{SUMMARY_SCHEMA_FILE, summary_schema};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(SUMMARY_SCHEMA_FILE);
    let generated = serde_json::to_string_pretty(&summary_schema()).unwrap() + "\n";
    if std::env::var_os("UPDATE_SCHEMAS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &generated).unwrap();
        return;
    }
    let published = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}; UPDATE_SCHEMAS=1 writes it", path.display()));
    assert!(
        published == generated,
        "{SUMMARY_SCHEMA_FILE} is not what Summary generates: UPDATE_SCHEMAS=1 rewrites it"
    );
    assert!(generated.contains("\"schema\"") && generated.contains("\"sustained\""));
}

#[test]
fn with_svg_the_plots_are_vector_files_of_the_same_names_and_the_report_embeds_them() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("flight.mcap");
    write_log(&log, 150.0, true);
    let out = dir.path().join("report");
    let r = run_report(&log, &out, ReferenceChoice::Auto, PlotFormat::Svg).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let expected = [
        ("wind_time.svg", 1000, 750),
        ("spectra_ned.svg", 1000, 750),
        ("spectra_body.svg", 1000, 750),
        ("sustained.svg", 1000, 600),
        ("turbulence.svg", 1000, 750),
        ("filter.svg", 1000, 600),
        ("dial.svg", 600, 640),
    ];
    for (name, w, h) in expected {
        let svg = std::fs::read_to_string(out.join(name)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains(&format!("width=\"{w}\" height=\"{h}\"")),
            "{name}: {}",
            &svg[..svg.len().min(200)]
        );
        // Vector: lines are paths and polylines, the text is text.
        assert!(svg.contains("<polyline") || svg.contains("<path"), "{name}");
        assert!(svg.contains("<text"), "{name}");
        assert!(r.summary.plots.iter().any(|p| p == name), "{name}");
        assert!(md.contains(&format!("]({name})")), "{name} not embedded");
    }
    let pngs: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "png"))
        .collect();
    assert!(pngs.is_empty(), "{pngs:?}");
}
