//! A fixed-bucket latency histogram (10 µs buckets up to 50 ms): constant memory for soak runs.

use std::time::Duration;

const BUCKET_US: u64 = 10;
const N_BUCKETS: usize = 5_000;

/// Counts of latencies in 10 µs buckets; anything at or above 50 ms goes to an overflow bucket.
#[derive(Clone, PartialEq, Eq)]
pub struct LatencyHistogram {
    buckets: Vec<u64>,
    overflow: u64,
    count: u64,
    max_us: u64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self {
            buckets: vec![0; N_BUCKETS],
            overflow: 0,
            count: 0,
            max_us: 0,
        }
    }
}

impl std::fmt::Debug for LatencyHistogram {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LatencyHistogram")
            .field("count", &self.count)
            .field("p50_us", &self.quantile_us(0.5))
            .field("p99_us", &self.quantile_us(0.99))
            .field("max_us", &self.max_us)
            .finish()
    }
}

impl LatencyHistogram {
    pub fn record(&mut self, latency: Duration) {
        let us = u64::try_from(latency.as_micros()).unwrap_or(u64::MAX);
        let index = (us / BUCKET_US) as usize;
        match self.buckets.get_mut(index) {
            Some(b) => *b += 1,
            None => self.overflow += 1,
        }
        self.count += 1;
        self.max_us = self.max_us.max(us);
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    pub fn max_us(&self) -> u64 {
        self.max_us
    }

    /// The upper edge (µs) of the bucket holding quantile `q` (0..=1), or the largest latency
    /// recorded if that is lower (no quantile exceeds the maximum); `None` when empty.
    pub fn quantile_us(&self, q: f64) -> Option<u64> {
        if self.count == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, &b) in self.buckets.iter().enumerate() {
            seen += b;
            if seen >= rank {
                return Some(((i as u64 + 1) * BUCKET_US).min(self.max_us));
            }
        }
        Some(self.max_us)
    }

    /// Share (0..=1) of recorded latencies below `limit`.
    pub fn share_within(&self, limit: Duration) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let limit_us = u64::try_from(limit.as_micros()).unwrap_or(u64::MAX);
        let full = (limit_us / BUCKET_US) as usize;
        let within: u64 = self.buckets.iter().take(full).sum();
        within as f64 / self.count as f64
    }

    pub fn merge(&mut self, other: &LatencyHistogram) {
        for (a, b) in self.buckets.iter_mut().zip(&other.buckets) {
            *a += b;
        }
        self.overflow += other.overflow;
        self.count += other.count;
        self.max_us = self.max_us.max(other.max_us);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_shares() {
        let mut h = LatencyHistogram::default();
        for us in 1..=100u64 {
            h.record(Duration::from_micros(us * 100));
        }
        assert_eq!(h.count(), 100);
        assert_eq!(h.quantile_us(0.99), Some(9_910));
        assert!((h.share_within(Duration::from_millis(4)) - 0.39).abs() < 1e-9);
        h.record(Duration::from_secs(1));
        assert_eq!(h.max_us(), 1_000_000);
        assert_eq!(h.quantile_us(1.0), Some(1_000_000));
    }

    #[test]
    fn no_quantile_exceeds_the_largest_latency() {
        let mut h = LatencyHistogram::default();
        for us in [31, 33, 34] {
            h.record(Duration::from_micros(us));
        }
        // all three share the 30–40 µs bucket, whose upper edge is above the maximum
        assert_eq!(h.quantile_us(0.5), Some(34));
        assert_eq!(h.quantile_us(0.99), Some(34));
    }
}
