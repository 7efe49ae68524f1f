//! A latency histogram: the estimator's publication latency (IMU ingest → estimate published),
//! which the service writes at exit (`--latency-report`), and the replay summary's IMU ingest →
//! arrival at the logger. Allocated once (80 kB); recording allocates nothing, so its memory
//! does not grow with the flight.

use std::path::Path;

/// Latencies in 10 µs bins up to 100 ms; the last bin holds the rest.
#[derive(Debug, Clone)]
pub struct Latency {
    bins: Vec<u64>,
    max_ns: u64,
}

impl Default for Latency {
    fn default() -> Self {
        Self::new()
    }
}

impl Latency {
    /// The width of one bin, ns.
    pub const BIN_NS: u64 = 10_000;
    /// The number of bins (100 ms).
    pub const BINS: usize = 10_000;

    /// An empty histogram.
    pub fn new() -> Self {
        Self {
            bins: vec![0; Self::BINS],
            max_ns: 0,
        }
    }

    /// Records one latency, ns.
    pub fn record(&mut self, ns: u64) {
        let i = ((ns / Self::BIN_NS) as usize).min(Self::BINS - 1);
        self.bins[i] += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Latencies recorded.
    pub fn samples(&self) -> u64 {
        self.bins.iter().sum()
    }

    /// The upper edge of the bin that holds quantile `q`, ms (the largest latency for a `q`
    /// beyond the last bin's edge; 0 when nothing was recorded).
    pub fn quantile_ms(&self, q: f64) -> f64 {
        let total = self.samples();
        if total == 0 {
            return 0.0;
        }
        let target = ((q * total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, n) in self.bins.iter().enumerate().take(Self::BINS - 1) {
            seen += n;
            if seen >= target {
                return (i as u64 + 1) as f64 * Self::BIN_NS as f64 * 1e-6;
            }
        }
        self.max_ns as f64 * 1e-6
    }

    /// The histogram's summary as JSON: samples, p50_ms, p99_ms, max_ms.
    pub fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "samples": self.samples(),
            "p50_ms": self.quantile_ms(0.5),
            "p99_ms": self.quantile_ms(0.99),
            "max_ms": self.max_ns as f64 * 1e-6,
        })
    }

    /// Writes [`Latency::summary`] to `path`.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, self.summary().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_bin_edges_and_the_tail_is_the_maximum() {
        let mut l = Latency::new();
        assert_eq!(l.quantile_ms(0.5), 0.0);
        for _ in 0..99 {
            l.record(25_000); // bin 2: 20–30 µs
        }
        l.record(250_000_000); // beyond the last bin
        assert_eq!(l.samples(), 100);
        assert!((l.quantile_ms(0.5) - 0.03).abs() < 1e-12);
        assert!((l.quantile_ms(0.99) - 0.03).abs() < 1e-12);
        assert!((l.quantile_ms(1.0) - 250.0).abs() < 1e-9);
        assert_eq!(l.summary()["max_ms"], 250.0);
    }
}
