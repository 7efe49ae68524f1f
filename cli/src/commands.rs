//! The subcommands.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use heliwind_shared::cli::{
    BadInput, check_output_file, prepare_output_folder, refuse_folder_over_inputs,
    refuse_output_over_inputs,
};
use heliwind_shared::vehicle::{DEFAULT_VEHICLE_TOML, Vehicle};

use crate::pipeline::{self, LivePlan, Pacing, ReplayPlan};

/// `heliwind demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// The folder for everything the demo writes: `capture.mcap` (the simulated flight),
    /// `vehicle.toml`, `log.mcap` (the pipeline's log) and `report/`.
    #[arg(long, default_value = "heliwind-demo")]
    pub out: PathBuf,
}

/// `heliwind replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The capture to replay.
    pub capture: PathBuf,
    /// Vehicle-model file (built-in R-50 when absent).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Pipeline configuration file.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where to write the log (default: CAPTURE's name with `.log.mcap`, beside it).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replay at R × real time (without --rate or --max: real time, R = 1).
    #[arg(long, conflicts_with = "max")]
    pub rate: Option<f64>,
    /// Replay as fast as the pipeline goes, with nothing dropped (paced by acknowledgement).
    #[arg(long)]
    pub max: bool,
    /// MCAP `log_time` of the log: `vehicle` (= `t_ns`, the contract's) or `utc` (the
    /// realtime clock, for viewers that show the date; `t_ns` stays the vehicle clock).
    #[arg(long, value_parser = ["vehicle", "utc"], default_value = "vehicle")]
    pub log_time: String,
    /// Print the summary as one JSON document on stdout instead of the lines for people (logs
    /// and errors stay on stderr).
    #[arg(long)]
    pub json: bool,
}

/// `heliwind sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Scenario name (`--list` names them).
    #[arg(required_unless_present = "list")]
    pub scenario: Option<String>,
    /// List the scenarios and what each is for.
    #[arg(long)]
    pub list: bool,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Which helicopter flies: the seed of the truth's derivative errors (`--seed` when
    /// absent). Flights with the same airframe seed fly the same helicopter through other
    /// noise and turbulence: calibrate on one, measure on another.
    #[arg(long)]
    pub airframe_seed: Option<u64>,
    /// Vehicle-model file (built-in R-50 when absent).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Duration in minutes (the scenario's own when absent).
    #[arg(long)]
    pub minutes: Option<f64>,
    /// Where to write the capture.
    #[arg(long, required_unless_present = "list")]
    pub out: Option<PathBuf>,
    /// Also write the vehicle file as flown: the vehicle file with the flight's take-off mass
    /// and installation (IMU lever arm, control delays), what its operator would know.
    #[arg(long)]
    pub vehicle_out: Option<PathBuf>,
}

/// `heliwind identify`.
#[derive(Debug, clap::Args)]
pub struct IdentifyArgs {
    /// The capture or log of an (open-loop) flight with `/truth/wind`.
    pub capture: PathBuf,
    /// The vehicle file of the flight (its linear model and installation).
    #[arg(long)]
    pub vehicle: PathBuf,
    /// Where to write the vehicle file with the identified `[gust]` table.
    #[arg(long)]
    pub out: PathBuf,
    /// Print the identification as one JSON document on stdout (parameters, Cramér–Rao
    /// bounds, costs and the test and model responses) instead of the lines for people.
    #[arg(long)]
    pub json: bool,
    /// Also draw the fitted responses, flight against identified model (the paper's
    /// Figs. 8–10), into this directory (made when absent): one PNG per wind component.
    #[arg(long, value_name = "DIR")]
    pub plots: Option<PathBuf>,
}

/// `heliwind calibrate`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// The capture of a flight whose heading turns through 360° in a steady wind of at least
    /// 5 kt.
    pub capture: PathBuf,
    /// The vehicle file of the flight (its linear model and installation).
    #[arg(long)]
    pub vehicle: PathBuf,
    /// Where to write the vehicle file with the calibrated `[linear]` table.
    #[arg(long)]
    pub out: PathBuf,
    /// Pipeline configuration file, as `heliwind replay --config` takes it: its
    /// `[notch-filter]` and `[estimator]` tables run the calibration's stages (the built-in
    /// configurations where it has none).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print the calibration as one JSON document on stdout instead of the lines for people.
    #[arg(long)]
    pub json: bool,
}

/// `heliwind report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The log to judge.
    pub log: PathBuf,
    /// Output directory for summary.json, report.md and the plots.
    #[arg(long, default_value = "report")]
    pub out: PathBuf,
    /// Reference: truth (simulated) or anemometer; the best available when absent.
    #[arg(long)]
    pub reference: Option<String>,
    /// The plots' format: `png` (raster, the default) or `svg` (vector; same names, `.svg`).
    #[arg(long, value_parser = ["png", "svg"], default_value = "png")]
    pub format: String,
    /// Another log of the same flight (another vehicle file, tuning or gust model) to put
    /// beside this one: accuracy, bandwidths and NIS/dof side by side, on stdout, in
    /// report.md and in comparison.json.
    #[arg(long)]
    pub compare: Option<PathBuf>,
    /// Print the summary as one JSON document on stdout (the content of summary.json) instead of the lines for people (logs
    /// and errors stay on stderr).
    #[arg(long)]
    pub json: bool,
}

/// `heliwind run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Pipeline configuration file (a table per service: notch-filter, estimator, wind-stats).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// sensor-bridge's source: a capture played at real time. Without it (and without
    /// `--mavlink`) no sensor-bridge is started and the raw topics are expected from another
    /// publisher in the namespace.
    #[arg(long, conflicts_with = "mavlink")]
    pub capture: Option<PathBuf>,
    /// sensor-bridge's source: the autopilot over MAVLink (`udpin:0.0.0.0:14550`,
    /// `udpout:HOST:PORT`, `tcp:HOST:PORT`, `serial:/dev/ttyS1:921600`, …); the vehicle file's
    /// `[mavlink]` table maps its outputs to the controls.
    #[arg(long)]
    pub mavlink: Option<String>,
    /// Send the wind to a ground station over MAVLink (service heliwind-downlink): `WIND_COV`
    /// at 5 Hz, `NAMED_VALUE_FLOAT`s with each report.
    #[arg(long)]
    pub downlink: Option<String>,
    /// With `--downlink`: also ArduPilot's `WIND` (168) with each report.
    #[arg(long, requires = "downlink")]
    pub ardupilot_wind: bool,
    /// Serve the pipeline live to Foxglove (service heliwind-foxglove) on this port of the
    /// loopback address (8765 when the port is not given): in the Foxglove app, Open
    /// connection, Foxglove WebSocket, `ws://localhost:PORT`.
    #[arg(long, num_args = 0..=1, default_missing_value = "8765", value_name = "PORT")]
    pub live: Option<u16>,
    /// Where the logger writes.
    #[arg(long, default_value = "heliwind-log.mcap")]
    pub out: PathBuf,
    /// MCAP `log_time` of the log: `vehicle` (= `t_ns`, the contract's) or `utc` (the
    /// realtime clock, for viewers that show the date; `t_ns` stays the vehicle clock).
    #[arg(long, value_parser = ["vehicle", "utc"], default_value = "vehicle")]
    pub log_time: String,
    /// Vehicle-model file (built-in R-50 when absent).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Namespace of the live pipeline.
    #[arg(long, env = heliwind_shared::cli::NAMESPACE_ENV, default_value = heliwind_shared::ipc::DEFAULT_NAMESPACE)]
    pub namespace: String,
}

/// `heliwind clean`.
#[derive(Debug, clap::Args)]
pub struct CleanArgs {
    /// The namespace to clean; without it, every namespace that has files in shared memory.
    #[arg(long)]
    pub namespace: Option<String>,
}

/// `heliwind vibe`.
#[derive(Debug, clap::Args)]
pub struct VibeArgs {
    /// The capture to survey.
    pub capture: PathBuf,
    /// Output directory for the plot and the notch config.
    #[arg(long, default_value = "vibe")]
    pub out: PathBuf,
    /// The plot's format: `png` (raster, the default) or `svg` (vector; same name, `.svg`).
    #[arg(long, value_parser = ["png", "svg"], default_value = "png")]
    pub format: String,
    /// Print the summary as one JSON document on stdout (the content of vibe.json) instead of the lines for people (logs
    /// and errors stay on stderr).
    #[arg(long)]
    pub json: bool,
}

/// The input files a command was given, with their roles for messages.
fn given<'a>(inputs: &[(&'a str, Option<&'a PathBuf>)]) -> Vec<(&'a str, &'a Path)> {
    inputs
        .iter()
        .filter_map(|(role, path)| path.map(|p| (*role, p.as_path())))
        .collect()
}

/// The vehicle file of a flight whose mass is `ratio` × the base mass: the default vehicle with
/// its `current_kg` set, as a flight-test engineer enters the take-off weight.
fn vehicle_with_mass_ratio(ratio: f64) -> anyhow::Result<(String, Vehicle)> {
    let base = Vehicle::default_r50()?;
    let current = base.mass.base_kg * ratio;
    let key = format!("current_kg = {:.1}", base.mass.current_kg);
    let text = DEFAULT_VEHICLE_TOML.replacen(&key, &format!("current_kg = {current:.3}"), 1);
    let vehicle = Vehicle::from_toml_str(&text, "demo vehicle")?;
    if (vehicle.mass.current_kg - current).abs() > 1e-6 {
        bail!("the built-in vehicle file has no `{key}` line to set the flight's mass");
    }
    Ok((text, vehicle))
}

/// Writes `text` (a vehicle file) with the mass, IMU offset and control delays of `flown`.
fn write_vehicle_as_flown(text: &str, flown: &Vehicle, path: &Path) -> anyhow::Result<()> {
    use heliwind_shared::vehicle::with_table;
    let mass = format!(
        "[mass]\nbase_kg = {:?}\ncurrent_kg = {:?}   # the flight's take-off mass\n",
        flown.mass.base_kg, flown.mass.current_kg
    );
    let imu = format!(
        "[imu]\noffset_m = {:?}   # the flight's IMU position\n",
        flown.imu_offset_m
    );
    let note = ["delay_s: the flight's control delays".to_owned()];
    let out = with_table(text, "mass", &mass);
    let out = with_table(&out, "imu", &imu);
    let out = with_table(&out, "linear", &flown.linear_to_toml(&note));
    let written = Vehicle::from_toml_str(&out, &path.display().to_string())
        .context("the vehicle file as flown does not load")?;
    if &written != flown {
        bail!("the vehicle file as flown does not read back as the flight's vehicle");
    }
    std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))
}

pub fn demo(a: DemoArgs) -> anyhow::Result<()> {
    const SCENARIO: &str = "paper-closed";
    const SEED: u64 = 1;
    let scenario = heliwind_sim::Scenario::by_name(SCENARIO)
        .ok_or_else(|| anyhow::anyhow!("the built-in scenario `{SCENARIO}` is missing"))?;
    prepare_output_folder(&a.out)?;
    let capture = a.out.join("capture.mcap");
    let vehicle_path = a.out.join("vehicle.toml");
    let log = a.out.join("log.mcap");
    let report_dir = a.out.join("report");

    println!("heliwind demo: the paper's hover test, simulated, through the five services");
    let ratio = scenario.truth.mass_ratio.unwrap_or(1.0);
    let (vehicle_text, vehicle) = vehicle_with_mass_ratio(ratio)?;
    std::fs::write(&vehicle_path, &vehicle_text)
        .with_context(|| format!("writing {}", vehicle_path.display()))?;
    println!(
        "  vehicle: {} at {:.0} kg take-off mass (model identified at {:.0} kg) → {}",
        vehicle.name,
        vehicle.mass.current_kg,
        vehicle.mass.base_kg,
        vehicle_path.display()
    );
    let sim_vehicle = Vehicle::default_r50()?;
    let summary =
        heliwind_sim::write_capture(&scenario, &sim_vehicle, SEED, scenario.duration_s, &capture)
            .with_context(|| format!("simulating `{SCENARIO}` into {}", capture.display()))?;
    println!(
        "  simulated `{SCENARIO}` (seed {SEED}): {:.0} s, {} messages → {}",
        scenario.duration_s,
        summary.messages.values().sum::<u64>(),
        capture.display()
    );
    let plan = ReplayPlan {
        capture: capture.clone(),
        vehicle: Some(vehicle_path),
        config: None,
        out: log.clone(),
        pacing: Pacing::Max,
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
        log_time: "vehicle".into(),
    };
    let outcome = pipeline::replay(&plan)?;
    pipeline::print_summary(&plan, &outcome);
    pipeline::require_nothing_lost(&outcome)?;
    let report = heliwind_report::run_report(
        &log,
        &report_dir,
        heliwind_report::ReferenceChoice::Auto,
        heliwind_report::PlotFormat::Png,
    )
    .with_context(|| format!("reporting on {}", log.display()))?;
    println!("  accuracy against truth ({}):", report_dir.display());
    for line in report.headline() {
        println!("    {line}");
    }
    Ok(())
}
pub fn replay(a: ReplayArgs) -> anyhow::Result<()> {
    let out = a.out.unwrap_or_else(|| {
        let stem = a
            .capture
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("capture");
        a.capture.with_file_name(format!("{stem}.log.mcap"))
    });
    // Before anything is read or started: the log must not replace an input, and it must be
    // writable (the logger would otherwise fail after every other service has started).
    let inputs = given(&[
        ("capture", Some(&a.capture)),
        ("vehicle file", a.vehicle.as_ref()),
        ("configuration", a.config.as_ref()),
    ]);
    refuse_output_over_inputs(&out, &inputs)?;
    check_output_file(&out)?;
    // A vehicle file outside the physical limits is bad input (exit 2) before any service
    // starts, not a service that exits early in the middle of the replay.
    if let Some(vehicle) = &a.vehicle {
        Vehicle::load(vehicle)?;
    }
    let plan = ReplayPlan {
        capture: a.capture,
        vehicle: a.vehicle,
        config: a.config,
        out,
        pacing: match a.rate {
            Some(r) => Pacing::Rate(r),
            None if a.max => Pacing::Max,
            None => Pacing::Rate(1.0),
        },
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
        log_time: a.log_time,
    };
    let outcome = pipeline::replay(&plan)?;
    if a.json {
        println!("{}", pipeline::summary_json(&plan, &outcome));
    } else {
        pipeline::print_summary(&plan, &outcome);
    }
    pipeline::require_nothing_lost(&outcome)?;
    Ok(())
}
pub fn sim(a: SimArgs) -> anyhow::Result<()> {
    if a.list {
        for s in heliwind_sim::scenarios() {
            println!(
                "{:<16} {}\n{:<16} for: {}",
                s.name, s.description, "", s.purpose
            );
        }
        return Ok(());
    }
    let (Some(name), Some(out)) = (a.scenario, a.out) else {
        bail!(BadInput(
            "heliwind sim needs SCENARIO and --out (or --list)".into()
        ));
    };
    let mut scenario = heliwind_sim::Scenario::by_name(&name).ok_or_else(|| {
        let names: Vec<_> = heliwind_sim::scenarios().iter().map(|s| s.name).collect();
        BadInput(format!(
            "unknown scenario `{name}` (known: {})",
            names.join(", ")
        ))
    })?;
    scenario.truth.airframe_seed = a.airframe_seed;
    refuse_output_over_inputs(&out, &given(&[("vehicle file", a.vehicle.as_ref())]))?;
    check_output_file(&out)?;
    let vehicle_text = match &a.vehicle {
        Some(path) => std::fs::read_to_string(path)
            .map_err(|e| BadInput(format!("{}: {e}", path.display())))?,
        None => DEFAULT_VEHICLE_TOML.to_owned(),
    };
    let vehicle = Vehicle::load_or_default(a.vehicle.as_deref())?;
    if let Some(path) = &a.vehicle_out {
        refuse_output_over_inputs(path, &given(&[("vehicle file", a.vehicle.as_ref())]))?;
        check_output_file(path)?;
        if path == &out {
            bail!(BadInput(format!(
                "--vehicle-out {} is also the capture's --out",
                path.display()
            )));
        }
    }
    let duration_s = match a.minutes {
        Some(m) if m.is_finite() && m > 0.0 => m * 60.0,
        Some(m) => bail!(BadInput(format!("--minutes must be positive, got {m}"))),
        None => scenario.duration_s,
    };
    let started = std::time::Instant::now();
    let summary = heliwind_sim::write_capture(&scenario, &vehicle, a.seed, duration_s, &out)
        .with_context(|| format!("simulating `{name}` into {}", out.display()))?;
    if let Some(path) = &a.vehicle_out {
        write_vehicle_as_flown(&vehicle_text, &scenario.vehicle_as_flown(&vehicle), path)?;
        println!("{}: the vehicle file as flown", path.display());
    }
    let total: u64 = summary.messages.values().sum();
    println!(
        "{}: {name}, seed {}{}, {:.0} s, {total} messages in {:.1} s; hover held within {:.2} m, heading within {:.2}°, sustained wind {:.2} kt",
        out.display(),
        a.seed,
        a.airframe_seed
            .map_or_else(String::new, |s| format!(" (airframe {s})")),
        duration_s,
        started.elapsed().as_secs_f64(),
        summary.position_error_max_m,
        summary.heading_error_max_deg,
        summary.sustained_speed_mean_kt
    );
    // What an estimator of this flight must be told (installation facts and the take-off
    // mass, measured on a real aircraft), when it differs from the vehicle file it was flown on.
    let flown = scenario.vehicle_as_flown(&vehicle);
    let mut differs = Vec::new();
    if flown.mass.current_kg != vehicle.mass.current_kg {
        differs.push(format!(
            "[mass] current_kg = {:.1} (the file: {:.1})",
            flown.mass.current_kg, vehicle.mass.current_kg
        ));
    }
    if flown.imu_offset_m != vehicle.imu_offset_m {
        differs.push(format!(
            "[imu] offset_m = {:?} (the file: {:?})",
            flown.imu_offset_m, vehicle.imu_offset_m
        ));
    }
    if flown.delay_s != vehicle.delay_s {
        differs.push(format!(
            "[linear] delay_s = {:?} (the file: {:?})",
            flown.delay_s, vehicle.delay_s
        ));
    }
    if !differs.is_empty() {
        println!(
            "  replay it with a vehicle file as flown: {}",
            differs.join("; ")
        );
    }
    if let Some(gust) = &scenario.truth.gust_model {
        // Not an installation fact: what an identification from this flight should find.
        println!(
            "  the truth answers gusts through this dynamic gust model (a vehicle file with it \
             gives the estimator the truth's):\n{}",
            gust.to_toml()
        );
    }
    Ok(())
}
/// A report error caused by the input (an unreadable log, a missing topic) is the user's: exit 2.
fn report_error(e: heliwind_report::ReportError) -> anyhow::Error {
    match e {
        heliwind_report::ReportError::Capture(_)
        | heliwind_report::ReportError::Analysis { .. } => BadInput(e.to_string()).into(),
        other => other.into(),
    }
}

pub fn report(a: ReportArgs) -> anyhow::Result<()> {
    let reference = match a.reference.as_deref() {
        None => heliwind_report::ReferenceChoice::Auto,
        Some(r) => r.parse().map_err(BadInput)?,
    };
    let format = heliwind_report::PlotFormat::parse(&a.format).map_err(BadInput)?;
    let inputs = given(&[("log", Some(&a.log)), ("compared log", a.compare.as_ref())]);
    refuse_output_over_inputs(&a.out, &inputs)?;
    refuse_folder_over_inputs(&a.out, &heliwind_report::files::report(format), &inputs)?;
    prepare_output_folder(&a.out)?;
    let summary =
        heliwind_report::run_report(&a.log, &a.out, reference, format).map_err(report_error)?;
    let comparison = match &a.compare {
        Some(other) => Some(heliwind_report::compare_with(&summary, other).map_err(report_error)?),
        None => None,
    };
    if a.json {
        println!("{}", serde_json::to_string(&summary.summary)?);
        return Ok(());
    }
    for line in summary.headline() {
        println!("{line}");
    }
    for line in comparison.iter().flat_map(|c| c.lines()) {
        println!("{line}");
    }
    println!(
        "report: {}",
        a.out.join(heliwind_report::files::REPORT_MD).display()
    );
    Ok(())
}
pub fn run(a: RunArgs) -> anyhow::Result<()> {
    let inputs = given(&[
        ("capture", a.capture.as_ref()),
        ("vehicle file", a.vehicle.as_ref()),
        ("configuration", a.config.as_ref()),
    ]);
    refuse_output_over_inputs(&a.out, &inputs)?;
    check_output_file(&a.out)?;
    pipeline::supervise(&LivePlan {
        config: a.config,
        namespace: a.namespace,
        capture: a.capture,
        mavlink: a.mavlink,
        downlink: a.downlink,
        ardupilot_wind: a.ardupilot_wind,
        live: a.live,
        out: a.out,
        vehicle: a.vehicle,
        log_time: a.log_time,
    })
}
pub fn calibrate(a: CalibrateArgs) -> anyhow::Result<()> {
    use heliwind_cli::calibrate::{self, CalibrateError};
    refuse_output_over_inputs(
        &a.out,
        &given(&[
            ("capture", Some(&a.capture)),
            ("vehicle file", Some(&a.vehicle)),
            ("configuration", a.config.as_ref()),
        ]),
    )?;
    check_output_file(&a.out)?;
    let (text, vehicle) = read_vehicle_file(&a.vehicle)?;
    let (notch, estimator) = pipeline::stage_configs(a.config.as_deref())?;
    let file = a.capture.display().to_string();
    let capture =
        heliwind_shared::capture::read_capture(&a.capture).map_err(|e| BadInput(e.to_string()))?;
    let stream = heliwind_sensor_bridge::source::from_capture(&capture, &file, [0.0; 3])
        .map_err(|e| BadInput(e.to_string()))?;
    drop(capture);
    let samples: Vec<_> = stream.samples.iter().map(|s| s.message).collect();
    let cal =
        calibrate::calibrate(&samples, &vehicle, &notch, &estimator, &file).map_err(
            |e| match e {
                CalibrateError::Data { .. } => anyhow::Error::from(BadInput(e.to_string())),
                other => other.into(),
            },
        )?;
    let name = a
        .capture
        .file_name()
        .map_or_else(|| file.clone(), |n| n.to_string_lossy().into_owned());
    let calibrated = calibrate::scaled(&vehicle, cal.gains);
    let out_text = heliwind_shared::vehicle::with_table(
        &text,
        "linear",
        &calibrated.linear_to_toml(&cal.note(&name)),
    );
    write_vehicle_result(&a.out, &out_text, "[linear]", "calibrated", |written| {
        written == &calibrated
    })?;
    if let Some(warning) = cal.warning() {
        eprintln!("warning: {warning}");
    }
    print_result(&cal, cal.lines(), a.json)?;
    if !a.json {
        println!(
            "{}: the vehicle file with the calibrated [linear] table",
            a.out.display()
        );
    }
    Ok(())
}

pub fn identify(a: IdentifyArgs) -> anyhow::Result<()> {
    use heliwind_report::identify::{self, IdentifyError};
    refuse_output_over_inputs(
        &a.out,
        &given(&[
            ("capture", Some(&a.capture)),
            ("vehicle file", Some(&a.vehicle)),
        ]),
    )?;
    check_output_file(&a.out)?;
    let (text, vehicle) = read_vehicle_file(&a.vehicle)?;
    if let Some(dir) = &a.plots {
        std::fs::create_dir_all(dir)
            .map_err(|e| BadInput(format!("--plots {}: {e}", dir.display())))?;
    }
    let id = identify::identify(&a.capture, &vehicle).map_err(|e| match e {
        IdentifyError::Fit(_) => anyhow::Error::from(e),
        other => BadInput(other.to_string()).into(),
    })?;
    let out_text = identify::with_gust_table(&text, &id.gust);
    write_vehicle_result(&a.out, &out_text, "[gust]", "identified", |written| {
        written.gust == Some(id.gust)
    })?;
    let plots = match &a.plots {
        Some(dir) => {
            heliwind_report::plot::draw_identification(&id, dir, heliwind_report::PlotFormat::Png)?
                .into_iter()
                .map(|name| dir.join(name))
                .collect()
        }
        None => Vec::new(),
    };
    print_result(&id, id.lines(), a.json)?;
    if !a.json {
        println!(
            "{}: the vehicle file with the identified [gust] table",
            a.out.display()
        );
        for plot in plots {
            println!(
                "{}: the responses, flight against identified model",
                plot.display()
            );
        }
    }
    Ok(())
}

/// The text of the vehicle file at `path` and the vehicle it describes.
fn read_vehicle_file(path: &Path) -> anyhow::Result<(String, Vehicle)> {
    let text =
        std::fs::read_to_string(path).map_err(|e| BadInput(format!("{}: {e}", path.display())))?;
    let vehicle = Vehicle::from_toml_str(&text, &path.display().to_string())?;
    Ok((text, vehicle))
}

/// Writes `text`, a vehicle file whose `table` holds what was `made` (identified,
/// calibrated), once it loads and `reads_back` accepts what it loads as.
fn write_vehicle_result(
    out: &Path,
    text: &str,
    table: &str,
    made: &str,
    reads_back: impl FnOnce(&Vehicle) -> bool,
) -> anyhow::Result<()> {
    let written = Vehicle::from_toml_str(text, &out.display().to_string())
        .with_context(|| format!("the vehicle file with the {made} {table} table does not load"))?;
    if !reads_back(&written) {
        bail!("the {table} table written does not read back as {made}");
    }
    std::fs::write(out, text).with_context(|| format!("writing {}", out.display()))
}

/// `result` as one JSON document (`json`) or as its `lines` for people, on stdout.
fn print_result(
    result: &impl serde::Serialize,
    lines: Vec<String>,
    json: bool,
) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string(result)?);
    } else {
        for line in lines {
            println!("{line}");
        }
    }
    Ok(())
}

pub fn vibe(a: VibeArgs) -> anyhow::Result<()> {
    let format = heliwind_report::PlotFormat::parse(&a.format).map_err(BadInput)?;
    let inputs = given(&[("capture", Some(&a.capture))]);
    refuse_output_over_inputs(&a.out, &inputs)?;
    refuse_folder_over_inputs(&a.out, &heliwind_report::files::vibe(format), &inputs)?;
    prepare_output_folder(&a.out)?;
    let write = |rate_hz: f64, notches: &[(f64, f64)]| {
        heliwind_notch_filter::NotchConfig::recommended_toml(rate_hz, notches)
            .map_err(|e| e.to_string())
    };
    let summary =
        heliwind_report::run_vibe(&a.capture, &a.out, &write, format).map_err(report_error)?;
    if a.json {
        println!("{}", serde_json::to_string(&summary)?);
        return Ok(());
    }
    for line in summary.headline() {
        println!("{line}");
    }
    Ok(())
}
pub fn clean(a: CleanArgs) -> anyhow::Result<()> {
    let namespaces = match a.namespace {
        Some(ns) => vec![ns],
        None => heliwind_shared::namespace::known_namespaces(),
    };
    if namespaces.is_empty() {
        println!("no namespace has files in shared memory");
    }
    for ns in namespaces {
        let c = heliwind_shared::namespace::remove_namespace_files(&ns, None).map_err(|e| {
            if e.is_usage() {
                BadInput(e.to_string()).into()
            } else {
                anyhow::Error::from(e)
            }
        })?;
        match &c.in_use {
            Some(why) => println!(
                "{ns}: in use ({why}); removed the resources of {} dead processes, kept the rest",
                c.dead_nodes
            ),
            None => println!(
                "{ns}: removed {} files ({} dead processes)",
                c.files, c.dead_nodes
            ),
        }
    }
    Ok(())
}
