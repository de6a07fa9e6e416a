//! Deadline misses over a sliding window of periods (the safety budget
//! `safety.max_deadline_misses` per `safety.deadline_miss_window_s`).

/// Deadline misses counted over a sliding window of periods, in 16 buckets
/// (fixed size: no allocation). `window_periods == 0` counts over the run.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MissWindow {
    buckets: [u64; MissWindow::BUCKETS],
    /// Periods per bucket (0 = no window).
    width: u64,
    /// The absolute index of the newest bucket.
    newest: u64,
    /// Periods elapsed (cycles plus skipped periods).
    elapsed: u64,
    total: u64,
}

impl MissWindow {
    const BUCKETS: usize = 16;

    pub(crate) fn new(window_periods: u64) -> Self {
        MissWindow {
            buckets: [0; Self::BUCKETS],
            width: window_periods.div_ceil(Self::BUCKETS as u64),
            newest: 0,
            elapsed: 0,
            total: 0,
        }
    }

    /// One cycle after `missed` skipped periods; returns the misses in the
    /// window (or since the last reset without a window).
    pub(crate) fn cycle(&mut self, missed: u32) -> u64 {
        self.elapsed += 1 + u64::from(missed);
        self.total += u64::from(missed);
        if self.width == 0 {
            return self.total;
        }
        let b = self.elapsed / self.width;
        let n = Self::BUCKETS as u64;
        for i in 1..=(b.saturating_sub(self.newest)).min(n) {
            self.buckets[((self.newest + i) % n) as usize] = 0;
        }
        self.newest = self.newest.max(b);
        self.buckets[(b % n) as usize] += u64::from(missed);
        self.buckets.iter().sum()
    }

    pub(crate) fn reset(&mut self) {
        *self = MissWindow::new(self.width * Self::BUCKETS as u64);
    }
}
