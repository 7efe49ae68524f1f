//! The estimator service's ports and one pass of its loop: drain the inputs into the
//! [`Inbox`], release what the watermark allows through the [`Stage`], publish.
//!
//! The filter steps on IMU samples, so only the IMU wakes the loop; the other inputs are
//! drained on each wake-up, after the IMU (see [`crate::inbox`]).

use heliwind_shared::ipc::{Context, IpcError, Publisher, Subscriber, WakeListener, mono_ns};
use heliwind_shared::messages::{
    Air, Controls, EstimatorState, Imu, Ins, NotchStatus, WindEstimate,
};
use heliwind_shared::service::Pass;
use heliwind_shared::topics::{self, Topic};

use crate::inbox::Inbox;
use crate::stage::Stage;
use heliwind_shared::latency::Latency;

/// The estimator's subscribers and publishers.
#[derive(Debug)]
pub struct Ports {
    imu: Subscriber<Imu>,
    ins: Subscriber<Ins>,
    air: Subscriber<Air>,
    controls: Subscriber<Controls>,
    notch_status: Subscriber<NotchStatus>,
    wind: Publisher<WindEstimate>,
    state: Publisher<EstimatorState>,
}

impl Ports {
    /// Opens the ports; the IMU (`imu`, from the configuration) wakes the loop unless `poll`.
    pub fn open(ctx: &Context, imu: Topic<Imu>, poll: bool) -> Result<Self, IpcError> {
        Ok(Ports {
            imu: ctx.subscriber(imu, !poll)?,
            ins: ctx.subscriber(topics::SENSORS_INS, false)?,
            air: ctx.subscriber(topics::SENSORS_AIR, false)?,
            controls: ctx.subscriber(topics::FCS_CONTROLS, false)?,
            notch_status: ctx.subscriber(topics::FILTERED_IMU_STATUS, false)?,
            wind: ctx.publisher(topics::ESTIMATE_WIND)?,
            state: ctx.publisher(topics::ESTIMATE_STATE)?,
        })
    }

    /// What wakes the loop (nothing when polling).
    pub fn wakers(&self) -> [Option<&WakeListener>; 1] {
        [self.imu.listener()]
    }

    /// One pass: every input queued goes into `inbox`, what the horizon releases is filtered
    /// and published (each publication's latency into `latency`), and the counters are set.
    pub fn pass(
        &self,
        inbox: &mut Inbox,
        stage: &mut Stage,
        latency: &mut Latency,
        pass: &mut Pass<'_>,
    ) -> Result<(), IpcError> {
        while let Some(m) = self.imu.receive()? {
            inbox.imu(m);
        }
        while let Some(m) = self.controls.receive()? {
            inbox.controls(m);
        }
        while let Some(m) = self.ins.receive()? {
            inbox.ins(m);
        }
        while let Some(m) = self.air.receive()? {
            inbox.air(m);
        }
        while let Some(m) = self.notch_status.receive()? {
            inbox.notch_status(m);
        }
        let mut failed = None;
        inbox.release(stage, pass.horizon(), |sample, out| {
            if let Some(e) = out.estimate {
                failed = self.wind.publish(e).err().or(failed.take());
            }
            if let Some(s) = out.state {
                failed = self.state.publish(s).err().or(failed.take());
            }
            if sample.ingest_ns > 0 {
                latency.record(mono_ns().saturating_sub(sample.ingest_ns));
            }
            pass.processed(sample.t_ns, sample.ingest_ns);
        });
        if let Some(err) = failed {
            return Err(err);
        }
        let c = stage.counters();
        let counters = pass.counters();
        counters.received = c.received;
        counters.rejected = c.rejected;
        counters.published = self.wind.published() + self.state.published();
        counters.dropped = self.imu.dropped()
            + self.ins.dropped()
            + self.air.dropped()
            + self.controls.dropped()
            + self.notch_status.dropped()
            + inbox.refused();
        Ok(())
    }
}
