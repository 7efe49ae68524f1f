//! How a consumer acknowledges what it has processed, whatever its inputs' gaps.
//!
//! A `--max` replay is paced by acknowledgement: sensor-bridge publishes a sample of time t only
//! when every consumer has acknowledged t − window (see sensor-bridge's `pacing`). A consumer
//! that acknowledged only the samples it processed would fall silent whenever its inputs do —
//! a hole in `/sensors/imu`, a stretch of rejected samples — and the bridge would take it for
//! dead. So the pipeline carries *watermarks*: after each batch the bridge publishes on
//! `/pipeline/watermark` the vehicle time up to which it has published everything (just before
//! its next sample), and every consumer acknowledges on `/pipeline/progress/<service>` the time up
//! to which it has processed everything: the later of the last sample it processed and its
//! *horizon*, the least watermark of its upstreams (the bridge's, and the progress of each
//! service it consumes from). An upstream's watermark is read *before* the input queues are
//! drained, so every sample it covers is already in hand when it is acknowledged.
//!
//! Without a bridge (a live pipeline fed by the integrator's own publisher) no watermark
//! arrives and the acknowledgements are the processed samples alone, as before.

use std::cell::Cell;

use crate::ipc::{Context, IpcError, Publisher, Subscriber, WakeListener};
use crate::messages::Progress;
use crate::topics::{self, Topic};

/// One upstream watermark and the furthest it has reached.
#[derive(Debug)]
struct Upstream {
    watermark: Subscriber<Progress>,
    reached: Cell<Option<u64>>,
}

/// A consumer's acknowledgement: its upstream watermarks and its own progress topic. Shared
/// (`&self`) like the subscribers it holds, so that its listeners can be waited on while the
/// event loop uses it.
#[derive(Debug)]
pub struct Acknowledger {
    upstream: Vec<Upstream>,
    progress: Publisher<Progress>,
    acknowledged: Cell<Option<u64>>,
}

impl Acknowledger {
    /// The acknowledgement of the consumer `ctx` was opened for: on its progress topic, from
    /// the watermarks of its upstreams ([`upstream_of`]). Each upstream subscriber has a
    /// listener: a watermark that advances wakes the service.
    pub fn open(ctx: &Context) -> Result<Self, IpcError> {
        let service = ctx.service();
        let own = topics::progress_topic(service).ok_or_else(|| IpcError::Open {
            what: "progress topic",
            name: service.to_owned(),
            reason: "only the four consumers acknowledge".into(),
        })?;
        let upstream = upstream_of(service)
            .iter()
            .map(|topic| {
                Ok(Upstream {
                    watermark: ctx.subscriber(*topic, true)?,
                    reached: Cell::new(None),
                })
            })
            .collect::<Result<Vec<_>, IpcError>>()?;
        Ok(Acknowledger {
            upstream,
            progress: ctx.publisher(own)?,
            acknowledged: Cell::new(None),
        })
    }

    /// The upstream listeners, to wait on beside the inputs'.
    pub fn listeners(&self) -> impl Iterator<Item = &WakeListener> {
        self.upstream.iter().filter_map(|u| u.watermark.listener())
    }

    /// Call on every wake-up *before* draining the inputs: the vehicle time up to which every
    /// upstream has published everything, once every upstream has said so at least once.
    /// Progress samples carry only a position, so one lost in a full queue loses nothing: the
    /// next one supersedes it.
    pub fn horizon(&self) -> Result<Option<u64>, IpcError> {
        for u in &self.upstream {
            while let Some(p) = u.watermark.receive()? {
                u.reached
                    .set(Some(u.reached.get().map_or(p.t_ns, |r| r.max(p.t_ns))));
            }
        }
        Ok(self
            .upstream
            .iter()
            .map(|u| u.reached.get())
            .min()
            .flatten())
    }

    /// After the batch: acknowledges the later of `horizon` (from [`Acknowledger::horizon`]) and
    /// `processed`, the latest input processed (its `t_ns` and `ingest_ns`), if that is further
    /// than before; `count` is the number of inputs processed since start.
    pub fn acknowledge(
        &self,
        horizon: Option<u64>,
        processed: Option<(u64, u64)>,
        count: u64,
    ) -> Result<(), IpcError> {
        // `Option`'s order puts `None` first: the later of the two that are known.
        let t = horizon.max(processed.map(|(t, _)| t));
        if let Some(t) = t
            && self.acknowledged.get().is_none_or(|a| t > a)
        {
            self.progress.publish(Progress {
                t_ns: t,
                ingest_ns: processed.map_or(0, |(_, ingest)| ingest),
                processed: count,
                ..Default::default()
            })?;
            self.acknowledged.set(Some(t));
        }
        Ok(())
    }
}

/// The upstream watermarks of each consumer: what it must have in hand before it may
/// acknowledge a time.
pub fn upstream_of(service: &str) -> &'static [Topic<Progress>] {
    match service {
        "notch-filter" => &[topics::PIPELINE_WATERMARK],
        "estimator" => &[topics::PIPELINE_WATERMARK, topics::PROGRESS_NOTCH_FILTER],
        "wind-stats" => &[topics::PROGRESS_ESTIMATOR],
        "logger" => &[
            topics::PIPELINE_WATERMARK,
            topics::PROGRESS_NOTCH_FILTER,
            topics::PROGRESS_ESTIMATOR,
            topics::PROGRESS_WIND_STATS,
        ],
        _ => &[],
    }
}
