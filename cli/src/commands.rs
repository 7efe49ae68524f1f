//! The subcommands.

use std::path::PathBuf;

use anyhow::{Context as _, bail};
use heliwind_shared::cli::BadInput;
use heliwind_shared::vehicle::Vehicle;

use crate::pipeline::{self, LivePlan, Pacing, ReplayPlan};

/// `heliwind demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Where to write the log (and the simulated capture next to it).
    #[arg(long, default_value = "heliwind-demo.mcap")]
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
    /// Where to write the log.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replay at R × real time.
    #[arg(long, conflicts_with = "max")]
    pub rate: Option<f64>,
    /// Replay as fast as the pipeline goes, with nothing dropped.
    #[arg(long)]
    pub max: bool,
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
    /// Vehicle-model file (built-in R-50 when absent).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Duration in minutes (the scenario's own when absent).
    #[arg(long)]
    pub minutes: Option<f64>,
    /// Where to write the capture.
    #[arg(long, required_unless_present = "list")]
    pub out: Option<PathBuf>,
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
}

/// `heliwind run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Pipeline configuration file (a table per service: notch-filter, estimator, wind-stats).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// sensor-bridge's source: a capture played at real time.
    #[arg(long)]
    pub capture: PathBuf,
    /// Where the logger writes.
    #[arg(long, default_value = "heliwind-log.mcap")]
    pub out: PathBuf,
    /// Vehicle-model file (built-in R-50 when absent).
    #[arg(long)]
    pub vehicle: Option<PathBuf>,
    /// Namespace of the live pipeline.
    #[arg(long, env = heliwind_shared::cli::NAMESPACE_ENV, default_value = heliwind_shared::ipc::DEFAULT_NAMESPACE)]
    pub namespace: String,
}

/// `heliwind vibe`.
#[derive(Debug, clap::Args)]
pub struct VibeArgs {
    /// The capture to survey.
    pub capture: PathBuf,
    /// Output directory for the plot and the notch config.
    #[arg(long, default_value = "vibe")]
    pub out: PathBuf,
}

pub fn demo(_a: DemoArgs) -> anyhow::Result<()> {
    bail!("`heliwind demo` is not built yet")
}
pub fn replay(a: ReplayArgs) -> anyhow::Result<()> {
    let out = a.out.unwrap_or_else(|| {
        let stem = a.capture.file_stem().and_then(|s| s.to_str()).unwrap_or("capture");
        a.capture.with_file_name(format!("{stem}.log.mcap"))
    });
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
    };
    let outcome = pipeline::replay(&plan)?;
    pipeline::print_summary(&plan, &outcome);
    Ok(())
}
pub fn sim(a: SimArgs) -> anyhow::Result<()> {
    if a.list {
        for s in heliwind_sim::scenarios() {
            println!("{:<16} {}\n{:<16} for: {}", s.name, s.description, "", s.purpose);
        }
        return Ok(());
    }
    let (Some(name), Some(out)) = (a.scenario, a.out) else {
        bail!(BadInput("heliwind sim needs SCENARIO and --out (or --list)".into()));
    };
    let scenario = heliwind_sim::Scenario::by_name(&name).ok_or_else(|| {
        let names: Vec<_> = heliwind_sim::scenarios().iter().map(|s| s.name).collect();
        BadInput(format!("unknown scenario `{name}` (known: {})", names.join(", ")))
    })?;
    let vehicle = Vehicle::load_or_default(a.vehicle.as_deref())?;
    let duration_s = match a.minutes {
        Some(m) if m.is_finite() && m > 0.0 => m * 60.0,
        Some(m) => bail!(BadInput(format!("--minutes must be positive, got {m}"))),
        None => scenario.duration_s,
    };
    let started = std::time::Instant::now();
    let summary = heliwind_sim::write_capture(&scenario, &vehicle, a.seed, duration_s, &out)
        .with_context(|| format!("simulating `{name}` into {}", out.display()))?;
    let total: u64 = summary.messages.values().sum();
    println!(
        "{}: {name}, seed {}, {:.0} s, {total} messages in {:.1} s; hover held within {:.2} m, heading within {:.2}°, sustained wind {:.2} kt",
        out.display(),
        a.seed,
        duration_s,
        started.elapsed().as_secs_f64(),
        summary.position_error_max_m,
        summary.heading_error_max_deg,
        summary.sustained_speed_mean_kt
    );
    Ok(())
}
pub fn report(_a: ReportArgs) -> anyhow::Result<()> {
    bail!("`heliwind report` is not built yet")
}
pub fn run(a: RunArgs) -> anyhow::Result<()> {
    pipeline::supervise(&LivePlan {
        config: a.config,
        namespace: a.namespace,
        capture: a.capture,
        out: a.out,
        vehicle: a.vehicle,
    })
}
pub fn vibe(_a: VibeArgs) -> anyhow::Result<()> {
    bail!("`heliwind vibe` is not built yet")
}
