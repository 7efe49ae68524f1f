//! The inbox, on which a replay's determinism rests: however the event loop happens to batch
//! the samples — the IMU arriving one hop later than the INS, Pitot and control samples, the
//! watermark present or not, a hole in the IMU stream — the stage sees the same samples in the
//! same order, so the outputs are identical to feeding the flight in time order.

use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::inbox::Inbox;
use heliwind_estimator::stage::Stage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::flight::{FlightSpec, Msg, Run, fly, run};
use crate::common::r50;

fn stage() -> Stage {
    Stage::new(&r50(), &EstimatorConfig::builtin().unwrap()).unwrap()
}

/// Feeds `messages` through an inbox in random wake-ups: each publishes a random number of
/// further samples, of which the IMU samples reach the inbox only up to a random point (the
/// notch filter's hop), with the watermark of what every input has in hand — or none.
fn through_inbox(messages: &[Msg], seed: u64, with_watermark: bool) -> Run {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut stage = stage();
    let mut inbox = Inbox::new();
    let mut out = Run::default();
    // Published by the bridge (non-IMU samples are in the inbox up to here), and forwarded by
    // the notch filter (IMU samples are in the inbox up to here).
    let (mut published, mut forwarded) = (0usize, 0usize);
    let mut wake_ups = 0;
    while forwarded < messages.len() {
        wake_ups += 1;
        let now_published = (published + rng.random_range(0..40)).min(messages.len());
        let now_forwarded = if now_published == messages.len() && rng.random_bool(0.3) {
            now_published
        } else {
            rng.random_range(forwarded..=now_published)
        };
        for m in &messages[published..now_published] {
            match m {
                Msg::Ins(x) => inbox.ins(*x),
                Msg::Air(x) => inbox.air(*x),
                Msg::Controls(x) => inbox.controls(*x),
                Msg::Imu(_) => {}
            }
        }
        for m in &messages[forwarded..now_forwarded] {
            if let Msg::Imu(imu) = m {
                inbox.imu(*imu);
            }
        }
        (published, forwarded) = (now_published, now_forwarded);
        // The pipeline's watermark: just before the first sample not yet in hand on either
        // path (the bridge's next sample, the notch filter's next IMU sample).
        let next_imu = messages[forwarded..]
            .iter()
            .find(|m| matches!(m, Msg::Imu(_)));
        let next = [messages.get(published), next_imu]
            .into_iter()
            .flatten()
            .map(Msg::t_ns)
            .min();
        let watermark = match next {
            _ if !with_watermark => None,
            // Nothing can be said before a first sample at time 0.
            Some(0) => None,
            Some(t) => Some(t - 1),
            None => messages.last().map(Msg::t_ns),
        };
        inbox.release(&mut stage, watermark, |_, o| {
            out.estimates.extend(o.estimate);
            out.states.extend(o.state);
        });
    }
    assert!(wake_ups > 50, "{wake_ups} wake-ups only");
    assert_eq!(inbox.refused(), 0);
    out
}

fn assert_same(reference: &Run, batched: &Run, what: &str) {
    assert!(
        reference.estimates.len() > 100 && !reference.states.is_empty(),
        "the flight gives estimates"
    );
    assert_eq!(batched.estimates, reference.estimates, "{what}: estimates");
    assert_eq!(batched.states, reference.states, "{what}: states");
}

#[test]
fn random_wake_up_batches_give_the_outputs_of_time_order() {
    let flight = fly(&FlightSpec::hover(r50(), 4.0, [2.0, -1.0, 0.3], 0.3, 71));
    let reference = run(&mut stage(), &flight.messages);
    for seed in 0..4 {
        for with_watermark in [false, true] {
            let batched = through_inbox(&flight.messages, seed, with_watermark);
            assert_same(
                &reference,
                &batched,
                &format!("seed {seed}, watermark {with_watermark}"),
            );
        }
    }
}

#[test]
fn across_a_hole_in_the_imu_the_watermark_changes_nothing_but_when() {
    let flight = fly(&FlightSpec::hover(r50(), 4.0, [2.0, -1.0, 0.3], 0.3, 72));
    let start = flight.messages[0].t_ns();
    // No IMU sample from 1.5 s to 2.5 s: INS, Pitot and controls go on.
    let messages: Vec<Msg> = flight
        .messages
        .iter()
        .copied()
        .filter(|m| {
            let t = (m.t_ns() - start) as f64 * 1e-9;
            !(matches!(m, Msg::Imu(_)) && (1.5..2.5).contains(&t))
        })
        .collect();
    let reference = run(&mut stage(), &messages);
    for seed in 10..13 {
        let batched = through_inbox(&messages, seed, true);
        assert_same(&reference, &batched, &format!("seed {seed}"));
    }
}
