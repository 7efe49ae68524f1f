//! `heliwind-notch-filter`: `/sensors/imu` → `/filtered/imu`, rotor lines removed.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use heliwind_notch_filter::{NotchConfig, NotchStage, TimeMerge, log_status};
use heliwind_shared::cli::ServiceArgs;
use heliwind_shared::service::{self, Service};
use heliwind_shared::topics;
use heliwind_shared::vehicle::Vehicle;

/// Removes rotor vibration from the IMU samples.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// Vehicle-model file (its `[rotor]` sets the notches with `source = "vehicle"`; without
    /// one the tracker finds the lines).
    #[arg(long)]
    vehicle: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    service::main(&args.service, || run(&args))
}

fn run(args: &Args) -> anyhow::Result<()> {
    let config = NotchConfig::load_or_default(args.service.config.as_deref())?;
    let vehicle = Vehicle::load_or_default(args.vehicle.as_deref())?;
    let mut stage = NotchStage::new(&config, &vehicle)?;

    let mut service = Service::open("notch-filter", &args.service)?;
    let raw = service.ctx().subscriber(topics::SENSORS_IMU, true)?;
    let rotor = service.ctx().subscriber(topics::SENSORS_ROTOR, true)?;
    let filtered = service.ctx().publisher(topics::FILTERED_IMU)?;
    let status = service.ctx().publisher(topics::FILTERED_IMU_STATUS)?;
    let mut merge = TimeMerge::new();
    let mut last_flags = None;
    service.run([raw.listener(), rotor.listener()], |pass| {
        while let Some(imu) = raw.receive()? {
            merge.imu(imu);
        }
        while let Some(r) = rotor.receive()? {
            merge.rotor(r);
        }
        let mut failed = None;
        merge.release(&mut stage, |imu, out, s| {
            // The status goes first: the estimator has it when this sample arrives.
            if let Some(s) = s {
                if last_flags != Some(s.flags) {
                    log_status(&s);
                    last_flags = Some(s.flags);
                }
                failed = status.publish(s).err().or(failed.take());
            }
            failed = filtered.publish(out).err().or(failed.take());
            pass.processed(imu.t_ns, imu.ingest_ns);
        });
        if let Some(e) = failed {
            return Err(e.into());
        }
        let c = stage.counters();
        let counters = pass.counters();
        counters.received = raw.received() + rotor.received();
        counters.published = filtered.published() + status.published();
        counters.dropped = raw.dropped() + rotor.dropped() + merge.refused();
        counters.rejected = c.nan_resets + c.timestamp_faults + c.rotor_rejected;
        counters.status = stage.health_status();
        Ok(())
    })
}
