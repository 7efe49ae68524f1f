//! The bridge's publishers: one per raw topic, and the watermark that tells the consumers how
//! far everything is published (see `heliwind_shared::pacing`).

use heliwind_shared::capture::AnyMessage;
use heliwind_shared::ipc::{Context, IpcError, Publisher, mono_ns};
use heliwind_shared::messages::*;
use heliwind_shared::topics;

use crate::source::Sample;

/// Vehicle time between two watermarks in real-time pacing (live or a timed replay), ns.
pub const WATERMARK_EVERY_NS: u64 = 20_000_000;

/// The raw topics' publishers and the watermark.
#[derive(Debug)]
pub struct Ports {
    imu: Publisher<Imu>,
    ins: Publisher<Ins>,
    air: Publisher<Air>,
    controls: Publisher<Controls>,
    rotor: Publisher<RotorSpeed>,
    anemometer: Publisher<Anemometer>,
    truth_wind: Publisher<TruthWind>,
    truth_state: Publisher<TruthState>,
    /// `/pipeline/watermark`.
    pub watermark: Watermark,
}

/// `/pipeline/watermark`: how far the bridge has published everything (see
/// `heliwind_shared::pacing`); published only when it moves.
#[derive(Debug)]
pub struct Watermark {
    port: Publisher<Progress>,
    last: Option<u64>,
}

impl Watermark {
    /// Says that every sample up to `t_ns` is published (a live source: what has arrived).
    pub fn announce_at(&mut self, t_ns: u64) -> Result<(), IpcError> {
        if self.last.is_some_and(|l| t_ns <= l) {
            return Ok(());
        }
        self.port.publish(Progress {
            t_ns,
            ..Default::default()
        })?;
        self.last = Some(t_ns);
        Ok(())
    }

    /// Says that every sample before `next` (the stream's next unpublished sample, `None` at
    /// the end) is published; `last_t` is the stream's last sample time.
    pub fn announce(&mut self, next: Option<&Sample>, last_t: u64) -> Result<(), IpcError> {
        let t = match next.map(|s| s.message.t_ns()) {
            None => last_t,
            // Nothing is published before a first sample at time 0: nothing to say yet.
            Some(0) => return Ok(()),
            Some(t) => t - 1,
        };
        if self.last.is_some_and(|l| t <= l) {
            return Ok(());
        }
        self.port.publish(Progress {
            t_ns: t,
            ..Default::default()
        })?;
        self.last = Some(t);
        Ok(())
    }
}

impl Ports {
    /// Opens every raw topic and the watermark.
    pub fn open(ctx: &Context) -> Result<Self, IpcError> {
        Ok(Ports {
            imu: ctx.publisher(topics::SENSORS_IMU)?,
            ins: ctx.publisher(topics::SENSORS_INS)?,
            air: ctx.publisher(topics::SENSORS_AIR)?,
            controls: ctx.publisher(topics::FCS_CONTROLS)?,
            rotor: ctx.publisher(topics::SENSORS_ROTOR)?,
            anemometer: ctx.publisher(topics::REFERENCE_ANEMOMETER)?,
            truth_wind: ctx.publisher(topics::TRUTH_WIND)?,
            truth_state: ctx.publisher(topics::TRUTH_STATE)?,
            watermark: Watermark {
                port: ctx.publisher(topics::PIPELINE_WATERMARK)?,
                last: None,
            },
        })
    }

    /// Stamps `ingest_ns` and publishes on the sample's topic (its message type's publisher).
    pub fn publish(&self, sample: &Sample) -> Result<(), IpcError> {
        let mut message = sample.message;
        message.set_ingest_ns(mono_ns());
        match message {
            AnyMessage::Imu(m) => self.imu.publish(m).map(drop),
            AnyMessage::Ins(m) => self.ins.publish(m).map(drop),
            AnyMessage::Air(m) => self.air.publish(m).map(drop),
            AnyMessage::Controls(m) => self.controls.publish(m).map(drop),
            AnyMessage::RotorSpeed(m) => self.rotor.publish(m).map(drop),
            AnyMessage::Anemometer(m) => self.anemometer.publish(m).map(drop),
            AnyMessage::TruthWind(m) => self.truth_wind.publish(m).map(drop),
            AnyMessage::TruthState(m) => self.truth_state.publish(m).map(drop),
            _ => Ok(()),
        }
    }

    /// Subscribers per raw topic: (topic, connected subscribers).
    pub fn subscribers(&self) -> [(&'static str, usize); 4] {
        [
            (self.imu.topic().name(), self.imu.subscribers()),
            (self.ins.topic().name(), self.ins.subscribers()),
            (self.air.topic().name(), self.air.subscribers()),
            (self.controls.topic().name(), self.controls.subscribers()),
        ]
    }
}

impl Watermark {
    /// The last time announced.
    pub fn last(&self) -> Option<u64> {
        self.last
    }

    /// Whether a sample at `t_ns` is [`WATERMARK_EVERY_NS`] past the last announcement (or
    /// nothing was announced yet): time to say how far the stream is.
    pub fn due(&self, t_ns: u64) -> bool {
        self.last
            .is_none_or(|w| t_ns >= w.saturating_add(WATERMARK_EVERY_NS))
    }
}
