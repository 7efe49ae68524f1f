//! `heliwind`: the umbrella command. `demo` and `replay` run the five services as separate
//! processes; `sim` writes simulated captures; `report` judges a log; `run` supervises the live
//! service set; `vibe` surveys a capture's vibration and proposes notch filters.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod commands;
mod pipeline;
mod record;

/// heliwind: wind and turbulence estimation for unmanned helicopters.
#[derive(Debug, Parser)]
#[command(name = "heliwind", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// The main job on the built-in defaults: simulate the paper's hover, run the whole
    /// pipeline on it as separate processes, write a log and print the accuracy against truth.
    Demo(commands::DemoArgs),
    /// Run the whole service set as separate processes on a capture and write the log.
    Replay(commands::ReplayArgs),
    /// Write a simulated capture with reference and truth topics.
    Sim(commands::SimArgs),
    /// Accuracy against truth or anemometer, spectra, plots and a summary of a log.
    Report(commands::ReportArgs),
    /// The live service set under a small supervisor (for machines without systemd).
    Run(commands::RunArgs),
    /// The paper's dynamic gust model identified from a flight with a wind reference; writes
    /// the vehicle file with a `[gust]` table.
    Identify(commands::IdentifyArgs),
    /// The scale of the vehicle file's air-velocity derivatives calibrated on a heading sweep
    /// in a steady wind; writes the vehicle file with the calibrated `[linear]` table.
    Calibrate(commands::CalibrateArgs),
    /// Vibration survey of a capture: IMU spectra, peaks and a ready-to-use notch config.
    Vibe(commands::VibeArgs),
    /// Record a live view (`heliwind run --live`) from the watching side into a log that
    /// `heliwind report` reads.
    Record(record::RecordArgs),
    /// Remove the shared-memory files that dead pipelines left (one namespace, or every one).
    Clean(commands::CleanArgs),
}

fn main() -> ExitCode {
    // Output into a pipe that closes (`heliwind sim … | head -1`) ends the command quietly, as
    // for any Unix tool, instead of a panic in `println!` (Rust ignores SIGPIPE by default).
    // SAFETY: setting a signal's disposition to its default, before any thread starts.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    heliwind_shared::cli::init_telemetry("info");
    heliwind_shared::cli::main_with(|| match cli.command {
        Command::Demo(a) => commands::demo(a),
        Command::Replay(a) => commands::replay(a),
        Command::Sim(a) => commands::sim(a),
        Command::Report(a) => commands::report(a),
        Command::Run(a) => commands::run(a),
        Command::Vibe(a) => commands::vibe(a),
        Command::Identify(a) => commands::identify(a),
        Command::Calibrate(a) => commands::calibrate(a),
        Command::Record(a) => record::record(a),
        Command::Clean(a) => commands::clean(a),
    })
}

/// Where `heliwind` finds the service binaries: next to itself.
pub(crate) fn service_binary(service: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    exe.parent()
        .map(|d| d.join(format!("heliwind-{service}")))
        .unwrap_or_else(|| PathBuf::from(format!("heliwind-{service}")))
}
