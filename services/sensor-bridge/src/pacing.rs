//! When the next sample may be published.
//!
//! **Real time × rate**: sample k goes out at `start + (t_k − t_0) / rate` of host time.
//!
//! **`--max`, by acknowledgement**: every consumer publishes on `/pipeline/progress/<service>`
//! the vehicle time up to which it has processed everything — carried across the holes of its
//! inputs by the bridge's watermark (`heliwind_shared::pacing`). A sample of time t goes out only
//! when every live consumer has reached t − `window`. The subscriber queues hold at least five
//! seconds of every topic (see `topics.rs`), the window is a fraction of a second, so no queue can
//! overflow and nothing is dropped anywhere. A consumer that has not acknowledged anything for
//! `stall` of host time while the bridge waits on it is taken as dead and no longer waited for
//! (counted, and the replay then reports data lost), until it reports again: a crashed service
//! never hangs the replay, and a restarted one is paced again as soon as it speaks.

/// The acknowledgement window over the consumers.
#[derive(Debug, Clone, PartialEq)]
pub struct AckWindow {
    window_ns: u64,
    stall_ns: u64,
    consumers: Vec<Consumer>,
    stalls: u64,
}

#[derive(Debug, Clone, PartialEq)]
struct Consumer {
    name: String,
    reached_t_ns: Option<u64>,
    heard_at_ns: u64,
    stalled: bool,
}

impl AckWindow {
    /// A window of `window_ns` vehicle time over `consumers`; `now_ns` is host time.
    pub fn new(consumers: &[&str], window_ns: u64, stall_ns: u64, now_ns: u64) -> Self {
        AckWindow {
            window_ns,
            stall_ns,
            consumers: consumers
                .iter()
                .map(|name| Consumer {
                    name: (*name).to_owned(),
                    reached_t_ns: None,
                    heard_at_ns: now_ns,
                    stalled: false,
                })
                .collect(),
            stalls: 0,
        }
    }

    /// Consumer `index` reports that it has processed everything up to `t_ns`.
    pub fn heard(&mut self, index: usize, t_ns: u64, now_ns: u64) {
        if let Some(c) = self.consumers.get_mut(index) {
            c.reached_t_ns = Some(c.reached_t_ns.map_or(t_ns, |r| r.max(t_ns)));
            c.heard_at_ns = now_ns;
            c.stalled = false;
        }
    }

    /// Whether a sample of time `t_ns` may go out now; `first_t_ns` is the stream's start.
    /// Marks consumers that have been silent too long as stalled.
    pub fn may_publish(&mut self, t_ns: u64, first_t_ns: u64, now_ns: u64) -> bool {
        let floor = t_ns.saturating_sub(self.window_ns);
        let mut ok = true;
        for c in &mut self.consumers {
            if c.stalled {
                continue;
            }
            let reached = c.reached_t_ns.unwrap_or(first_t_ns);
            if reached >= floor {
                continue;
            }
            if now_ns.saturating_sub(c.heard_at_ns) > self.stall_ns {
                tracing::warn!(consumer = %c.name, "no progress from it: not waiting for it any more");
                c.stalled = true;
                self.stalls += 1;
                continue;
            }
            ok = false;
        }
        ok
    }

    /// Whether every consumer that is not stalled has reached `t_ns`; marks silent ones.
    pub fn all_reached(&mut self, t_ns: u64, now_ns: u64) -> bool {
        let mut ok = true;
        for c in &mut self.consumers {
            if c.stalled || c.reached_t_ns.is_some_and(|r| r >= t_ns) {
                continue;
            }
            if now_ns.saturating_sub(c.heard_at_ns) > self.stall_ns {
                c.stalled = true;
                self.stalls += 1;
                continue;
            }
            ok = false;
        }
        ok
    }

    /// How often a consumer was given up on.
    pub fn stalls(&self) -> u64 {
        self.stalls
    }

    /// Names of the consumers currently given up on.
    pub fn stalled(&self) -> Vec<&str> {
        self.consumers
            .iter()
            .filter(|c| c.stalled)
            .map(|c| c.name.as_str())
            .collect()
    }
}

/// Host time at which a sample of vehicle time `t_ns` is due when replaying at `rate` × real
/// time from `start_ns` (host) and `first_t_ns` (vehicle).
pub fn due_at(t_ns: u64, first_t_ns: u64, start_ns: u64, rate: f64) -> u64 {
    let dt = t_ns.saturating_sub(first_t_ns) as f64 / rate.max(1e-9);
    start_ns.saturating_add(dt as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn the_bridge_waits_for_the_slowest_consumer() {
        let mut w = AckWindow::new(&["a", "b"], 100 * MS, 2_000 * MS, 0);
        assert!(w.may_publish(50 * MS, 0, 0), "inside the first window");
        assert!(
            !w.may_publish(150 * MS, 0, 1),
            "nobody has reached 50 ms yet"
        );
        w.heard(0, 60 * MS, 2);
        assert!(!w.may_publish(150 * MS, 0, 3), "b is still at the start");
        w.heard(1, 55 * MS, 4);
        assert!(w.may_publish(150 * MS, 0, 5));
    }

    #[test]
    fn a_silent_consumer_is_given_up_on_and_picked_up_again() {
        let mut w = AckWindow::new(&["a", "b"], 100 * MS, 2_000 * MS, 0);
        w.heard(0, 1_000 * MS, 10 * MS);
        assert!(!w.may_publish(1_000 * MS, 0, 100 * MS));
        assert!(
            w.may_publish(1_000 * MS, 0, 3_000 * MS),
            "b has been silent for 3 s"
        );
        assert_eq!(w.stalls(), 1);
        assert_eq!(w.stalled(), vec!["b"]);
        w.heard(1, 1_500 * MS, 3_100 * MS);
        assert!(w.stalled().is_empty());
    }

    #[test]
    fn real_time_pacing_scales_with_the_rate() {
        assert_eq!(due_at(2_000 * MS, 1_000 * MS, 10 * MS, 1.0), 1_010 * MS);
        assert_eq!(due_at(2_000 * MS, 1_000 * MS, 10 * MS, 2.0), 510 * MS);
    }
}
