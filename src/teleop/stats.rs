//! Loop statistics: counters kept live in atomics (readable from any thread while the loop
//! runs) and the report of a run (the quantiles of `crate::time::Histogram`s of the tick
//! period and compute time, which the loop thread owns).

use std::sync::atomic::{AtomicU64, Ordering};

use serde::Serialize;

use crate::device::LinkReport;
use crate::time::Quantiles;

/// Counters the loop updates every tick and any thread may read.
#[derive(Debug, Default)]
pub struct LiveStats {
    /// Ticks run.
    pub ticks: AtomicU64,
    /// Deadlines missed (wall clock) or device waits that timed out (device clock).
    pub overruns: AtomicU64,
    /// Device-ticks spent without a fresh sample.
    pub stale: AtomicU64,
    /// Device poses rejected (non-finite, outside the workspace, unmappable).
    pub rejected: AtomicU64,
    /// Samples dropped because the sample queue was full.
    pub dropped: AtomicU64,
    /// The latest tick period, ns.
    pub last_period_ns: AtomicU64,
    /// The latest tick's compute time, ns.
    pub last_compute_ns: AtomicU64,
}

impl LiveStats {
    pub(crate) fn add(counter: &AtomicU64, n: u64) {
        if n > 0 {
            counter.fetch_add(n, Ordering::Relaxed);
        }
    }
}

/// The statistics of a finished run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopReport {
    /// Ticks run.
    pub ticks: u64,
    /// Wall time of the run, s.
    pub wall_seconds: f64,
    /// Loop time at the end, s.
    pub loop_seconds: f64,
    /// ticks / wall time, Hz.
    pub achieved_rate_hz: f64,
    /// The nominal rate, Hz.
    pub nominal_rate_hz: f64,
    /// Time between consecutive ticks' wake-ups, µs.
    pub period_us: Quantiles,
    /// Time from wake-up to the end of the tick's work, µs.
    pub compute_us: Quantiles,
    /// Missed deadlines (wall) or timed-out device waits (device clock).
    pub overruns: u64,
    /// Device-ticks without a fresh sample.
    pub stale_samples: u64,
    /// Poses rejected.
    pub rejected_samples: u64,
    /// Samples dropped at the full sample queue.
    pub dropped_samples: u64,
    /// Ticks an external robot did not answer in time.
    pub robot_timeouts: u64,
    /// The devices' transport errors (poses not received, forces not sent).
    pub device_errors: u64,
    /// Each device's channel, in device order (`None`: no channel, e.g. shared memory).
    pub links: Vec<Option<LinkReport>>,
}

impl std::fmt::Display for LoopReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "loop: {} ticks in {:.3} s wall ({:.3} s loop time), {:.1} Hz achieved of {:.1} Hz",
            self.ticks,
            self.wall_seconds,
            self.loop_seconds,
            self.achieved_rate_hz,
            self.nominal_rate_hz
        )?;
        writeln!(
            f,
            "  period  µs: p50 {:.0}  p99 {:.0}  max {:.0}",
            self.period_us.p50, self.period_us.p99, self.period_us.max
        )?;
        writeln!(
            f,
            "  compute µs: p50 {:.0}  p99 {:.0}  max {:.0}",
            self.compute_us.p50, self.compute_us.p99, self.compute_us.max
        )?;
        write!(
            f,
            "  overruns {}  stale samples {}  rejected samples {}  dropped samples {}  robot timeouts {}  device errors {}",
            self.overruns,
            self.stale_samples,
            self.rejected_samples,
            self.dropped_samples,
            self.robot_timeouts,
            self.device_errors
        )?;
        for (i, link) in self.links.iter().enumerate() {
            let Some(link) = link else { continue };
            write!(f, "\n  device {i} link:")?;
            if let Some(d) = link.delay_us {
                write!(
                    f,
                    " delay µs p50 {:.0} p99 {:.0} max {:.0}, jitter {:.0} µs, lost {}, reordered {};",
                    d.p50, d.p99, d.max, link.jitter_us, link.lost, link.reordered
                )?;
            }
            if let Some(op) = link.operator {
                write!(
                    f,
                    " operator port in {:.4} J out {:.4} J dissipated {:.4} J;",
                    op.e_in, op.e_out, op.dissipated
                )?;
            }
            write!(
                f,
                " robot port in {:.4} J out {:.4} J dissipated {:.4} J",
                link.robot.e_in, link.robot.e_out, link.robot.dissipated
            )?;
        }
        Ok(())
    }
}
