//! Time as telerun measures it: the monotonic clock every stamp, deadline and latency is
//! taken on, and histograms of durations. A leaf: it depends on nothing else in telerun.

use serde::{Deserialize, Serialize};

/// CLOCK_MONOTONIC now, ns: the time base of the wire protocol's stamps.
pub fn monotonic_ns() -> u64 {
    clock_ns(libc::CLOCK_MONOTONIC)
}

/// CLOCK_REALTIME now, ns since the Unix epoch: the network's send times, which only a
/// clock the machines share (NTP, PTP) can compare across them.
pub fn realtime_ns() -> u64 {
    clock_ns(libc::CLOCK_REALTIME)
}

fn clock_ns(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; both clocks always exist on
    // Linux, so it cannot fail.
    unsafe {
        libc::clock_gettime(clock, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// A histogram of durations with 1 µs buckets up to a limit and exact maximum; allocated once,
/// recording allocates nothing.
#[derive(Debug, Clone)]
pub struct Histogram {
    buckets: Box<[u64]>,
    overflow: u64,
    count: u64,
    max_ns: u64,
}

impl Histogram {
    /// 1 µs buckets up to `limit_us`; longer durations are counted above it.
    pub fn new(limit_us: usize) -> Self {
        Self {
            buckets: vec![0; limit_us].into_boxed_slice(),
            overflow: 0,
            count: 0,
            max_ns: 0,
        }
    }

    /// Records one duration, ns.
    pub fn record(&mut self, ns: u64) {
        let us = (ns / 1000) as usize;
        match self.buckets.get_mut(us) {
            Some(b) => *b += 1,
            None => self.overflow += 1,
        }
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Number of durations recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `p`-quantile (0…1), µs: the upper edge of its bucket; the maximum if it lies above
    /// the buckets.
    pub fn quantile_us(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((p * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (us, n) in self.buckets.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return (us + 1) as f64;
            }
        }
        self.max_ns as f64 / 1000.0
    }

    /// The longest duration recorded, µs.
    pub fn max_us(&self) -> f64 {
        self.max_ns as f64 / 1000.0
    }
}

/// Quantiles of one histogram, µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

impl From<&Histogram> for Quantiles {
    fn from(h: &Histogram) -> Self {
        Self {
            p50: h.quantile_us(0.5),
            p99: h.quantile_us(0.99),
            max: h.max_us(),
        }
    }
}
