//! sensor-bridge's command line, and the options of its two sources it gives.

use std::path::PathBuf;
use std::time::Duration;

use clap::Parser;
use heliwind_shared::cli::{BadInput, ServiceArgs};

use crate::live::LiveOptions;
use crate::replay::{Pacing, ReplayOptions};

/// Publishes validated raw samples into the heliwind pipeline.
#[derive(Debug, Parser)]
#[command(version)]
pub struct Args {
    #[command(flatten)]
    pub service: ServiceArgs,
    /// The MCAP capture to publish.
    #[arg(long, required_unless_present = "mavlink")]
    pub capture: Option<PathBuf>,
    /// Live input from the autopilot over MAVLink instead of a capture: `udpin:ADDR:PORT`,
    /// `udpout:HOST:PORT`, `tcp:HOST:PORT` (or `tcpout:`), `tcpin:ADDR:PORT`,
    /// `serial:DEVICE:BAUD`.
    #[arg(long, conflicts_with_all = ["capture", "max", "rate", "follow_clock"])]
    pub mavlink: Option<String>,
    /// Vehicle-model file: its `[mavlink]` table maps the autopilot's outputs to the controls,
    /// its air density stands in where the autopilot sends no static pressure (`--mavlink`
    /// only; built-in R-50 when absent).
    #[arg(long, requires = "mavlink")]
    pub vehicle: Option<PathBuf>,
    /// The link is reported silent after this long without a packet, ms (`--mavlink` only).
    #[arg(long, default_value_t = 500)]
    pub silence_ms: u64,
    /// Each MAVLink sample is held this long (vehicle time, behind the newest IMU sample) so
    /// that samples that arrive out of order go out in time order, ms (0: as they come).
    #[arg(long, default_value_t = 25)]
    pub reorder_ms: u64,
    /// Publish at R × real time (default 1).
    #[arg(long, conflicts_with = "max")]
    pub rate: Option<f64>,
    /// Publish as fast as the pipeline absorbs it, paced by acknowledgement: nothing dropped.
    #[arg(long)]
    pub max: bool,
    /// Consumers to pace on (and to wait for before starting and at the end).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "notch-filter,estimator,wind-stats,logger"
    )]
    pub pace_on: Vec<String>,
    /// How far (vehicle time) the bridge may run ahead of the slowest consumer in `--max`, ms.
    #[arg(long, default_value_t = 250)]
    pub window_ms: u64,
    /// A consumer that has not acknowledged anything for this long (host time) while the bridge
    /// waits on it is taken as dead and no longer waited for (the replay then reports data
    /// lost), ms. A live consumer echoes each watermark within milliseconds, whatever the gaps
    /// of its inputs, so this only ever fires on a process that is gone or hung.
    #[arg(long, default_value_t = 10_000)]
    pub stall_ms: u64,
    /// How long to wait for every consumer to connect, s.
    #[arg(long, default_value_t = 30.0)]
    pub connect_timeout_s: f64,
    /// Position of the INS velocity reference point relative to the CG, body FRD, m.
    #[arg(long, value_delimiter = ',', num_args = 3, default_value = "0,0,0")]
    pub ins_offset_m: Vec<f64>,
    /// Live mode under a supervisor: the capture started at this host CLOCK_MONOTONIC instant
    /// (ns); a restarted bridge skips what is already past instead of starting over.
    #[arg(long, requires = "rate")]
    pub follow_clock: Option<u64>,
    /// Write the run summary (JSON) here instead of stdout.
    #[arg(long)]
    pub summary: Option<PathBuf>,
}

impl Args {
    /// `--ins-offset-m` as a vector.
    fn ins_offset_m(&self) -> Result<[f64; 3], BadInput> {
        self.ins_offset_m
            .as_slice()
            .try_into()
            .map_err(|_| BadInput("--ins-offset-m needs three numbers".into()))
    }

    /// The replay of `--capture`, if one is given.
    pub fn replay(&self) -> Result<Option<ReplayOptions>, BadInput> {
        let Some(capture) = &self.capture else {
            return Ok(None);
        };
        let timeout = self.connect_timeout_s;
        let connect_timeout = Duration::try_from_secs_f64(timeout).map_err(|_| {
            BadInput(format!(
                "--connect-timeout-s must be a number of seconds ≥ 0, got {timeout}"
            ))
        })?;
        Ok(Some(ReplayOptions {
            capture: capture.clone(),
            pacing: match self.max {
                true => Pacing::Max,
                false => Pacing::RealTime {
                    rate: self.rate.unwrap_or(1.0),
                    follow_clock: self.follow_clock,
                },
            },
            pace_on: self.pace_on.clone(),
            window_ns: self.window_ms.saturating_mul(1_000_000),
            stall_ns: self.stall_ms.saturating_mul(1_000_000),
            connect_timeout,
            ins_offset_m: self.ins_offset_m()?,
        }))
    }

    /// The live source of `--mavlink`.
    pub fn live(&self) -> Result<LiveOptions, BadInput> {
        Ok(LiveOptions {
            connection: self.mavlink.clone().unwrap_or_default(),
            vehicle: self.vehicle.clone(),
            silence: Duration::from_millis(self.silence_ms),
            reorder_ns: self.reorder_ms.saturating_mul(1_000_000),
            ins_offset_m: self.ins_offset_m()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_options_come_from_the_command_line_and_bad_ones_are_named() {
        let args = Args::parse_from(["b", "--capture", "c.mcap", "--max", "--window-ms", "100"]);
        let replay = args.replay().unwrap().unwrap();
        assert_eq!(replay.pacing, Pacing::Max);
        assert_eq!(replay.window_ns, 100_000_000);
        assert_eq!(
            replay.pace_on,
            ["notch-filter", "estimator", "wind-stats", "logger"]
        );
        let live = Args::parse_from(["b", "--mavlink", "udpin:0.0.0.0:14550"]);
        assert!(live.replay().unwrap().is_none());
        assert_eq!(live.live().unwrap().reorder_ns, 25_000_000);
        let bad = Args::parse_from(["b", "--capture", "c", "--connect-timeout-s=-1"]);
        assert!(bad.replay().unwrap_err().0.contains("--connect-timeout-s"));
    }
}
