//! `heliwind-sensor-bridge`: validates raw samples and publishes them into the pipeline — from
//! a capture, at real time × rate or as fast as the pipeline absorbs them (`--max`), or live
//! from the autopilot over MAVLink (`--mavlink`). The options: `options.rs` of the library.

use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use heliwind_sensor_bridge::options::Args;
use heliwind_sensor_bridge::{live, replay};
use heliwind_shared::service::{self, Service};

fn main() -> ExitCode {
    let args = Args::parse();
    service::main(&args.service, || run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    let summary = match args.replay()? {
        Some(opts) => {
            // The capture is read first: a bad one is refused before the bridge joins anything.
            let loaded = replay::load(&opts)?;
            let mut service = Service::open("sensor-bridge", &args.service)?;
            replay::publish(loaded, &opts, &mut service)?
        }
        None => live::run(&args.live()?, &args.service)?,
    };
    match &args.summary {
        Some(path) => std::fs::write(path, summary.to_string())
            .with_context(|| format!("writing {}", path.display()))?,
        None => println!("{summary}"),
    }
    Ok(())
}
