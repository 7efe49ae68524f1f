//! Moving mean and covariance over trailing windows defined by time.
//!
//! This is the averaging operator of the paper's Eq. 1 (`W = W0 + δW`, with
//! `W0` "obtained from W(t) by averaging over a specific time") and the
//! "moving variance" applied to δW after it has been rotated into the
//! chosen axes (the text after Eq. 3). It knows nothing about wind: a sample
//! is a set of `B` three-vectors ("blocks"), and for every block it keeps the
//! weighted mean and the 3×3 covariance over each configured window.
//!
//! # Definitions (the contract every caller and test relies on)
//!
//! * **Time-weighted.** Each sample stands for the interval since the
//!   previous *observation* (a sample, or a [`MovingStats::mark`] of an
//!   instant that has no usable sample): its weight is that interval in
//!   nanoseconds when it is at most `gap_ns` long, and 0 when it is longer
//!   (the interval is a gap) or when there is no previous observation. A mean
//!   is therefore the time average of the sample-and-hold signal over the
//!   covered part of the window, and the sum of the weights is the covered
//!   time (the report's `fill`). Bursts of samples do not outweigh sparse
//!   stretches, and a mark ends coverage until the next sample.
//! * **Window.** At the current time `now` (the latest time passed to
//!   [`MovingStats::push`] or [`MovingStats::mark`]) a window of span `T`
//!   holds the samples with `t > now − T`. The oldest of them may stand for
//!   an interval that starts before `now − T`; only the part inside the
//!   window counts (the correction is applied at query time, so the stored
//!   sums never change because of it).
//! * **Moments.** `mean = Σ wᵢ xᵢ / Σ wᵢ` and the (population, weighted)
//!   covariance `Σ wᵢ (xᵢ − mean)(xᵢ − mean)ᵀ / Σ wᵢ`; none when the covered
//!   time is zero.
//!
//! # Cost and memory
//!
//! One ring buffer of samples is shared by all windows (each window keeps
//! its own tail index and sums), sized once at construction. A push is O(1)
//! per window plus the evictions, which are amortised O(1) because every
//! sample is evicted once per window. Nothing allocates after construction.
//! When the ring is full (input faster than the rate it was sized for), the
//! oldest sample is evicted from every window that still holds it, which
//! shortens those windows; the eviction is counted
//! ([`MovingStats::overflow_evictions`]) and reported by [`PushOutcome`].
//!
//! # Numerical stability
//!
//! Running sums that add a sample on entry and subtract it on exit drift
//! with plain floating point: after millions of add/remove pairs the sum
//! carries a random walk of rounding errors that never leaves the window.
//! Here every sum is a Neumaier-compensated sum ([`CompensatedSum`]) of
//! values that are recomputed bit-identically on removal, so its error stays
//! of the order of one rounding of the *current* window content, however
//! long the history. The sums are of shifted data `x − K`, with `K` the
//! first sample that entered an empty window, which keeps the
//! `E[xxᵀ] − E[x]E[x]ᵀ` form of the covariance from cancelling; when a
//! window empties, its sums are reset to exact zeros and a new `K` is taken.
//! Weights are whole nanoseconds held in `f64`, so their sum is exact.

/// A compensated running sum (Neumaier's improved Kahan–Babuška scheme).
///
/// The exact rounding error of every addition (Knuth's branch-free TwoSum,
/// which gives the same error term as Neumaier's comparison) is collected in
/// a second term, so adding a value and later subtracting the same value
/// leaves no residue beyond the rounding of the final `sum + compensation`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CompensatedSum {
    sum: f64,
    compensation: f64,
}

impl CompensatedSum {
    /// Adds `x` (subtract by adding `−x`).
    #[inline]
    pub fn add(&mut self, x: f64) {
        let t = self.sum + x;
        let x_part = t - self.sum;
        let error = (self.sum - (t - x_part)) + (x - x_part);
        self.compensation += error;
        self.sum = t;
    }

    /// The compensated value of the sum.
    #[inline]
    pub fn value(&self) -> f64 {
        self.sum + self.compensation
    }
}

/// A sample made of `B` three-vectors whose moments are kept per block.
///
/// `blocks` must be a pure function of the stored value: it is called again
/// when the sample leaves a window, and the subtraction is only exact if it
/// returns the same bits as on entry.
pub trait BlockSample<const B: usize>: Copy + Default {
    /// The sample's `B` three-vectors.
    fn blocks(&self) -> [[f64; 3]; B];
}

impl BlockSample<1> for [f64; 3] {
    #[inline]
    fn blocks(&self) -> [[f64; 3]; 1] {
        [*self]
    }
}

/// Index pairs `(i, j)`, `i ≤ j`, of the six distinct entries of a symmetric 3×3 matrix.
const PAIRS: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// Weighted first and second moments of shifted data, for one window.
#[derive(Clone, Copy, Debug)]
struct Accumulator<const B: usize> {
    /// Samples currently added (weight 0 included).
    count: usize,
    /// Σ w, in ns; exact because every weight is a whole number below 2^53.
    weight_ns: f64,
    /// The shift K per block (the first sample added to an empty window).
    shift: [[f64; 3]; B],
    /// Σ w (x − K) per block.
    first: [[CompensatedSum; 3]; B],
    /// Σ w (x − K)ᵢ (x − K)ⱼ per block, in the order of `PAIRS`.
    second: [[CompensatedSum; 6]; B],
}

impl<const B: usize> Accumulator<B> {
    fn new() -> Self {
        Self {
            count: 0,
            weight_ns: 0.0,
            shift: [[0.0; 3]; B],
            first: [[CompensatedSum::default(); 3]; B],
            second: [[CompensatedSum::default(); 6]; B],
        }
    }

    /// Adds (`sign = 1`) or removes (`sign = −1`) one weighted sample.
    fn apply(&mut self, sign: f64, weight_ns: f64, blocks: &[[f64; 3]; B]) {
        let w = sign * weight_ns;
        self.weight_ns += w;
        for (((x, k), first), second) in blocks
            .iter()
            .zip(&self.shift)
            .zip(&mut self.first)
            .zip(&mut self.second)
        {
            let d = [x[0] - k[0], x[1] - k[1], x[2] - k[2]];
            for (s, di) in first.iter_mut().zip(&d) {
                s.add(w * di);
            }
            for (s, &(i, j)) in second.iter_mut().zip(&PAIRS) {
                s.add(w * (pick(&d, i) * pick(&d, j)));
            }
        }
    }

    fn add(&mut self, weight_ns: f64, blocks: &[[f64; 3]; B]) {
        if self.count == 0 {
            *self = Self::new();
            self.shift = *blocks;
        }
        self.count += 1;
        self.apply(1.0, weight_ns, blocks);
    }

    fn remove(&mut self, weight_ns: f64, blocks: &[[f64; 3]; B]) {
        self.count = self.count.saturating_sub(1);
        if self.count == 0 {
            // Exact zeros rather than the residue of the last subtraction.
            *self = Self::new();
        } else {
            self.apply(-1.0, weight_ns, blocks);
        }
    }
}

#[inline]
fn pick(v: &[f64; 3], i: usize) -> f64 {
    v.get(i).copied().unwrap_or(0.0)
}

/// The moments of one window at the current time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Moments<const B: usize> {
    /// Covered time inside the window (sum of the in-window weights), s.
    pub covered_s: f64,
    /// Weighted mean per block.
    pub mean: [[f64; 3]; B],
    /// Weighted population covariance per block (symmetric).
    pub covariance: [[[f64; 3]; 3]; B],
}

/// What a push did to the ring.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PushOutcome {
    /// Stored; nothing was lost.
    Stored,
    /// Stored, but the ring was full and its oldest sample was evicted early
    /// from the windows that still held it.
    StoredEvictingOldest,
    /// Not stored: the time is earlier than the current time.
    OutOfOrder,
}

#[derive(Clone, Copy, Debug)]
struct Record<S> {
    t_ns: u64,
    weight_ns: u64,
    sample: S,
}

#[derive(Clone, Copy, Debug)]
struct Window<const B: usize> {
    span_ns: u64,
    /// Sequence number of the oldest sample in this window.
    tail: u64,
    acc: Accumulator<B>,
}

/// Moving mean and covariance of a block sample over several trailing time windows.
#[derive(Clone, Debug)]
pub struct MovingStats<S, const B: usize> {
    /// Ring storage; sample `seq` lives at `seq % capacity`.
    records: Vec<Record<S>>,
    capacity: usize,
    /// Sequence number of the next sample.
    head: u64,
    windows: Vec<Window<B>>,
    gap_ns: u64,
    last_observation_ns: Option<u64>,
    now_ns: u64,
    overflow_evictions: u64,
}

impl<S: BlockSample<B>, const B: usize> MovingStats<S, B> {
    /// Windows of the given spans (ns, each at least 1), a ring of `capacity`
    /// samples (at least 1) shared by all, and the gap rule `gap_ns`.
    ///
    /// This is the only allocation, and every byte of it is written here: the
    /// memory is what the capacity says from the first sample on, and filling
    /// the ring takes no page faults. [`ring_capacity`] gives the capacity
    /// that holds the longest window at a given maximum sample rate.
    pub fn new(spans_ns: &[u64], capacity: usize, gap_ns: u64) -> Self {
        let capacity = capacity.max(1);
        let unused = Record {
            t_ns: 0,
            weight_ns: 0,
            sample: S::default(),
        };
        let mut records = Vec::with_capacity(capacity);
        records.resize(capacity, unused);
        // Slots at or past `head` are not samples: the length says how far the ring is filled.
        records.clear();
        Self {
            records,
            capacity,
            head: 0,
            windows: spans_ns
                .iter()
                .map(|&span_ns| Window {
                    span_ns: span_ns.max(1),
                    tail: 0,
                    acc: Accumulator::new(),
                })
                .collect(),
            gap_ns,
            last_observation_ns: None,
            now_ns: 0,
            overflow_evictions: 0,
        }
    }

    /// Adds a sample observed at `t_ns` (not earlier than the current time)
    /// and slides every window to `t_ns`.
    pub fn push(&mut self, t_ns: u64, sample: S) -> PushOutcome {
        if !self.advance(t_ns) {
            return PushOutcome::OutOfOrder;
        }
        let weight_ns = match self.last_observation_ns {
            Some(last) if t_ns - last <= self.gap_ns => t_ns - last,
            _ => 0,
        };
        self.last_observation_ns = Some(t_ns);

        let mut outcome = PushOutcome::Stored;
        let oldest_kept = self
            .windows
            .iter()
            .map(|w| w.tail)
            .min()
            .unwrap_or(self.head);
        if self.head - oldest_kept >= self.capacity as u64 {
            self.evict_for_capacity();
            outcome = PushOutcome::StoredEvictingOldest;
        }

        let record = Record {
            t_ns,
            weight_ns,
            sample,
        };
        let slot = self.slot(self.head);
        if let Some(r) = self.records.get_mut(slot) {
            *r = record;
        } else {
            // Filling the ring for the first time: `slot == len < capacity`,
            // so this never reallocates.
            self.records.push(record);
        }
        self.head += 1;

        let blocks = sample.blocks();
        for w in &mut self.windows {
            w.acc.add(weight_ns as f64, &blocks);
        }
        outcome
    }

    /// Notes an observation at `t_ns` that has no usable sample: the windows
    /// slide to `t_ns`, and the interval up to it counts as uncovered.
    /// Returns false (and does nothing) if `t_ns` is earlier than the current time.
    pub fn mark(&mut self, t_ns: u64) -> bool {
        if !self.advance(t_ns) {
            return false;
        }
        self.last_observation_ns = Some(t_ns);
        true
    }

    /// Empties every window and forgets the last observation (the next
    /// sample starts a new coverage); the current time is kept.
    pub fn clear(&mut self) {
        self.records.clear();
        self.head = 0;
        for w in &mut self.windows {
            w.tail = 0;
            w.acc = Accumulator::new();
        }
        self.last_observation_ns = None;
    }

    /// Like [`clear`](Self::clear), and also lets time start again from zero.
    pub fn reset(&mut self) {
        self.clear();
        self.now_ns = 0;
    }

    /// The current time: the latest `t_ns` pushed or marked, ns.
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// Number of windows.
    pub fn window_count(&self) -> usize {
        self.windows.len()
    }

    /// Span of window `window`, ns (0 if there is no such window).
    pub fn span_ns(&self, window: usize) -> u64 {
        self.windows.get(window).map_or(0, |w| w.span_ns)
    }

    /// Samples in window `window` (including those of weight 0).
    pub fn count(&self, window: usize) -> usize {
        self.windows.get(window).map_or(0, |w| w.acc.count)
    }

    /// Ring capacity, samples.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Samples evicted early because the ring was full, since construction.
    pub fn overflow_evictions(&self) -> u64 {
        self.overflow_evictions
    }

    /// Covered time inside window `window`, ns (exact).
    pub fn covered_ns(&self, window: usize) -> u64 {
        let Some(w) = self.windows.get(window) else {
            return 0;
        };
        let overhang = self.overhang(w).map_or(0, |(o, _)| o);
        (w.acc.weight_ns as u64).saturating_sub(overhang)
    }

    /// Mean and covariance of window `window` at the current time; `None`
    /// when the window has no covered time.
    pub fn moments(&self, window: usize) -> Option<Moments<B>> {
        let w = self.windows.get(window)?;
        let acc = &w.acc;
        let mut weight = acc.weight_ns;
        let mut first = acc.first.map(|b| b.map(|s| s.value()));
        let mut second = acc.second.map(|b| b.map(|s| s.value()));
        if let Some((overhang_ns, oldest)) = self.overhang(w) {
            // Only the part of the oldest sample's interval inside the window counts.
            let o = overhang_ns as f64;
            weight -= o;
            let blocks = oldest.sample.blocks();
            for (((x, k), f), s2) in blocks
                .iter()
                .zip(&acc.shift)
                .zip(&mut first)
                .zip(&mut second)
            {
                let d = [x[0] - k[0], x[1] - k[1], x[2] - k[2]];
                for (fi, di) in f.iter_mut().zip(&d) {
                    *fi -= o * di;
                }
                for (sij, &(i, j)) in s2.iter_mut().zip(&PAIRS) {
                    *sij -= o * (pick(&d, i) * pick(&d, j));
                }
            }
        }
        if weight <= 0.0 {
            return None;
        }
        let mut mean = [[0.0; 3]; B];
        let mut covariance = [[[0.0; 3]; 3]; B];
        for ((((m, c), k), f), s2) in mean
            .iter_mut()
            .zip(&mut covariance)
            .zip(&acc.shift)
            .zip(&first)
            .zip(&second)
        {
            let d = f.map(|fi| fi / weight);
            for (mi, (ki, di)) in m.iter_mut().zip(k.iter().zip(&d)) {
                *mi = ki + di;
            }
            for (&(i, j), sij) in PAIRS.iter().zip(s2) {
                let v = sij / weight - pick(&d, i) * pick(&d, j);
                set(c, i, j, v);
                set(c, j, i, v);
            }
        }
        Some(Moments {
            covered_s: weight * 1e-9,
            mean,
            covariance,
        })
    }

    /// The part of the oldest in-window sample's interval that lies before
    /// the window start, ns, with that sample.
    fn overhang(&self, w: &Window<B>) -> Option<(u64, &Record<S>)> {
        if w.acc.count == 0 {
            return None;
        }
        let start = self.now_ns.checked_sub(w.span_ns)?;
        let oldest = self.records.get(self.slot(w.tail))?;
        let interval_start = oldest.t_ns.saturating_sub(oldest.weight_ns);
        (interval_start < start).then(|| (start - interval_start, oldest))
    }

    /// Slides every window to `t_ns`; false if `t_ns` is in the past.
    fn advance(&mut self, t_ns: u64) -> bool {
        if t_ns < self.now_ns {
            return false;
        }
        self.now_ns = t_ns;
        let capacity = self.capacity as u64;
        for w in &mut self.windows {
            while w.tail < self.head {
                let slot = (w.tail % capacity) as usize;
                let Some(r) = self.records.get(slot) else {
                    break;
                };
                if r.t_ns.saturating_add(w.span_ns) > t_ns {
                    break;
                }
                w.acc.remove(r.weight_ns as f64, &r.sample.blocks());
                w.tail += 1;
            }
        }
        true
    }

    /// Evicts the oldest stored sample from every window that holds it.
    fn evict_for_capacity(&mut self) {
        let oldest = self.head - self.capacity as u64;
        let slot = self.slot(oldest);
        let Some(r) = self.records.get(slot).copied() else {
            return;
        };
        let blocks = r.sample.blocks();
        for w in &mut self.windows {
            if w.tail <= oldest && w.tail < self.head {
                w.acc.remove(r.weight_ns as f64, &blocks);
                w.tail = oldest + 1;
            }
        }
        self.overflow_evictions += 1;
    }

    #[inline]
    fn slot(&self, seq: u64) -> usize {
        (seq % self.capacity as u64) as usize
    }
}

#[inline]
fn set(m: &mut [[f64; 3]; 3], i: usize, j: usize, v: f64) {
    if let Some(e) = m.get_mut(i).and_then(|row| row.get_mut(j)) {
        *e = v;
    }
}

/// Ring capacity that holds a window of `span_s` at up to `max_rate_hz`
/// samples per second: `⌈span·rate⌉ + 1` (both ends of the window).
pub fn ring_capacity(span_s: f64, max_rate_hz: f64) -> usize {
    let n = (span_s * max_rate_hz).ceil();
    if n.is_finite() && n >= 0.0 {
        n as usize + 1
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compensated_sum_cancels_what_it_added() {
        let mut s = CompensatedSum::default();
        s.add(1e16);
        s.add(1.0);
        s.add(-1e16);
        assert_eq!(s.value(), 1.0);
    }

    #[test]
    fn a_huge_transient_leaves_no_residue_once_it_has_left_the_window() {
        // 1 s window, 100 Hz: a burst of 1e6-sized samples, then small ones.
        // Plain running sums keep ~1e-16 of the burst's sums (1e21 for the
        // second moments) as a residue that never leaves.
        let mut m = MovingStats::<[f64; 3], 1>::new(&[1_000_000_000], 128, 100_000_000);
        let mut t = 0;
        for i in 0..5_000u64 {
            let x = if (1_000..2_000).contains(&i) {
                [1e6 * (1.0 + (i % 13) as f64), -3e5 * (i % 7) as f64, 7e5]
            } else {
                [0.5 + 0.1 * (i % 3) as f64, -0.2, 0.01 * (i % 11) as f64]
            };
            m.push(t, x);
            t += 10_000_000;
        }
        let mo = m.moments(0).unwrap();
        // The last 100 samples exactly (the oldest in-window one stands for its full 10 ms).
        let xs: Vec<[f64; 3]> = (4_900..5_000u64)
            .map(|i| [0.5 + 0.1 * (i % 3) as f64, -0.2, 0.01 * (i % 11) as f64])
            .collect();
        for k in 0..3 {
            let mean = xs.iter().map(|x| x[k]).sum::<f64>() / 100.0;
            let var = xs.iter().map(|x| (x[k] - mean).powi(2)).sum::<f64>() / 100.0;
            assert!(
                (mo.mean[0][k] - mean).abs() < 1e-12,
                "{k}: {} vs {mean}",
                mo.mean[0][k]
            );
            assert!(
                (mo.covariance[0][k][k] - var).abs() < 1e-12,
                "{k}: {} vs {var}",
                mo.covariance[0][k][k]
            );
        }
    }

    #[test]
    fn weight_is_the_interval_since_the_previous_observation() {
        let mut m = MovingStats::<[f64; 3], 1>::new(&[1_000_000_000], 16, 100_000_000);
        m.push(0, [1.0, 0.0, 0.0]);
        m.push(50_000_000, [3.0, 0.0, 0.0]);
        assert_eq!(m.covered_ns(0), 50_000_000);
        let mo = m.moments(0).unwrap();
        // The first sample has no predecessor and so no weight.
        assert_eq!(mo.mean[0][0], 3.0);
    }
}
