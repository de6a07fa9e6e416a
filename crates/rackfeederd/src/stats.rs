//! Lock-free latency histograms (100 ns bins up to 20 ms, plus overflow and
//! the exact maximum), written by the real-time thread with relaxed atomic
//! adds and read by anyone (status, the exit summary).

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering::Relaxed};

/// Bin width \[ns\].
pub const BIN_NS: u64 = 100;
/// Number of bins (20 ms range).
pub const BINS: usize = 200_000;

/// A histogram of non-negative durations in ns.
pub struct Histogram {
    bins: Box<[AtomicU32]>,
    overflow: AtomicU64,
    count: AtomicU64,
    max: AtomicU64,
    sum: AtomicU64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl Histogram {
    /// Allocates the bins (once, before the loop).
    pub fn new() -> Self {
        Histogram {
            bins: (0..BINS).map(|_| AtomicU32::new(0)).collect(),
            overflow: AtomicU64::new(0),
            count: AtomicU64::new(0),
            max: AtomicU64::new(0),
            sum: AtomicU64::new(0),
        }
    }

    /// Records one value (negative values count as 0). Allocation-free.
    pub fn record(&self, ns: i64) {
        let v = ns.max(0) as u64;
        let i = (v / BIN_NS) as usize;
        if i < BINS {
            self.bins[i].fetch_add(1, Relaxed);
        } else {
            self.overflow.fetch_add(1, Relaxed);
        }
        self.count.fetch_add(1, Relaxed);
        self.sum.fetch_add(v, Relaxed);
        self.max.fetch_max(v, Relaxed);
    }

    pub fn count(&self) -> u64 {
        self.count.load(Relaxed)
    }

    pub fn max(&self) -> u64 {
        self.max.load(Relaxed)
    }

    pub fn mean(&self) -> f64 {
        let n = self.count();
        if n == 0 {
            0.0
        } else {
            self.sum.load(Relaxed) as f64 / n as f64
        }
    }

    /// The `q` quantile (0..=1) in ns: the upper edge of its bin (the
    /// maximum if it falls in the overflow).
    pub fn quantile(&self, q: f64) -> u64 {
        let n = self.count();
        if n == 0 {
            return 0;
        }
        let target = ((q * n as f64).ceil() as u64).clamp(1, n);
        let mut acc = 0u64;
        for (i, b) in self.bins.iter().enumerate() {
            acc += u64::from(b.load(Relaxed));
            if acc >= target {
                return ((i as u64 + 1) * BIN_NS).min(self.max());
            }
        }
        self.max()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn quantiles() {
        let h = Histogram::new();
        for i in 0..1000 {
            h.record(i * 1000);
        }
        assert_eq!(h.count(), 1000);
        assert_eq!(h.max(), 999_000);
        let p50 = h.quantile(0.5);
        assert!((499_000..=500_100).contains(&p50), "{p50}");
        h.record(1_000_000_000);
        assert_eq!(h.quantile(1.0), 1_000_000_000);
    }
}
