//! The subcommands.

use std::path::PathBuf;

use anyhow::bail;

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
    /// Pipeline configuration file.
    #[arg(long)]
    pub config: Option<PathBuf>,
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
pub fn replay(_a: ReplayArgs) -> anyhow::Result<()> {
    bail!("`heliwind replay` is not built yet")
}
pub fn sim(_a: SimArgs) -> anyhow::Result<()> {
    bail!("`heliwind sim` is not built yet")
}
pub fn report(_a: ReportArgs) -> anyhow::Result<()> {
    bail!("`heliwind report` is not built yet")
}
pub fn run(_a: RunArgs) -> anyhow::Result<()> {
    bail!("`heliwind run` is not built yet")
}
pub fn vibe(_a: VibeArgs) -> anyhow::Result<()> {
    bail!("`heliwind vibe` is not built yet")
}
