//! The loop itself: a clock, the devices, the robot and the [`Teleop`] state, run tick after
//! tick on the calling thread (`app::teleop::LoopSpec::start` gives it an OS thread of its
//! own) until a stop is requested, its loop time is up or the robot fails. Statistics are kept live in
//! [`LiveStats`]; the run ends with a [`LoopReport`] and zero force on every device.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use super::clock::Clock;
use super::sample::{Sample, SampleQueue};
use super::stats::{LiveStats, LoopReport};
use super::tick::{release, Teleop};
use crate::device::Device;
use crate::robot::{Robot, RobotError};
use crate::time::monotonic_ns;
use crate::time::Histogram;

/// Histogram range for periods and compute times, µs (longer ones count as overflow).
const HISTOGRAM_US: usize = 20_000;

/// A loop ready to run.
pub struct Loop {
    /// The mapping, feedback and guards.
    pub teleop: Teleop,
    /// The devices, in the robot's leg order.
    pub devices: Vec<Box<dyn Device>>,
    /// The robot.
    pub robot: Box<dyn Robot>,
    /// What drives the ticks.
    pub clock: Box<dyn Clock>,
    /// Where samples go, if anyone listens.
    pub queue: Option<Arc<SampleQueue>>,
    /// Set to stop the loop after the current tick.
    pub stop: Arc<AtomicBool>,
    /// Counters readable while the loop runs.
    pub live: Arc<LiveStats>,
    /// Stop at the first tick whose loop time reaches this, s. Loop time is the clock's: on
    /// the wall and device clocks real time since the start (a silent device's clock ticks
    /// once per timeout, so the run still ends on time), on the sim clock ticks × period.
    pub duration: Option<f64>,
}

/// How a run ended.
#[derive(Debug)]
pub struct RunOutcome {
    /// The statistics.
    pub report: LoopReport,
    /// `Some` if the robot failed and ended the run.
    pub error: Option<RobotError>,
}

impl Loop {
    /// Runs until stopped; the devices get zero force at the end, however it ends.
    pub fn run(mut self) -> RunOutcome {
        let dt = self.clock.period();
        let mut periods = Histogram::new(HISTOGRAM_US);
        let mut compute = Histogram::new(HISTOGRAM_US);
        let start_ns = monotonic_ns();
        let mut previous_wake: Option<u64> = None;
        let mut ticks = 0;
        let mut last_t = 0.0;
        let mut error = None;
        let mut overruns = 0;
        let mut robot_timeouts = 0;
        // Half a period of tolerance: `duration × rate` ticks on the sim clock, not one more.
        let end = self.duration.map(|d| d - dt / 2.0);
        while !self.stop.load(Ordering::Relaxed) {
            let tick = self.clock.next();
            // A stop asked for while the clock waited ends the run before another tick.
            if self.stop.load(Ordering::Relaxed) || end.is_some_and(|end| tick.t >= end) {
                break;
            }
            let outcome = self
                .teleop
                .tick(tick.t, dt, &mut self.devices, self.robot.as_mut())
                .copied();
            let done_ns = monotonic_ns();
            ticks += 1;
            last_t = tick.t;
            overruns += tick.missed;
            if let Some(prev) = previous_wake {
                let period = tick.woke_ns.saturating_sub(prev);
                periods.record(period);
                self.live.last_period_ns.store(period, Ordering::Relaxed);
            }
            previous_wake = Some(tick.woke_ns);
            let busy = done_ns.saturating_sub(tick.woke_ns);
            compute.record(busy);
            self.live.last_compute_ns.store(busy, Ordering::Relaxed);
            self.live.ticks.store(ticks, Ordering::Relaxed);
            LiveStats::add(&self.live.overruns, tick.missed);
            match outcome {
                Ok(sample) => {
                    if let Some(queue) = &self.queue {
                        queue.push(Sample {
                            woke_ns: tick.woke_ns,
                            ..sample
                        });
                    }
                }
                Err(RobotError::Unresponsive { .. }) => robot_timeouts += 1,
                Err(e) => {
                    error = Some(e);
                    break;
                }
            }
            let (stale, rejected) = self.teleop.totals();
            self.live.stale.store(stale, Ordering::Relaxed);
            self.live.rejected.store(rejected, Ordering::Relaxed);
        }
        release(&mut self.devices);
        let wall = (monotonic_ns() - start_ns) as f64 * 1e-9;
        let (stale, rejected) = self.teleop.totals();
        let dropped = self.queue.as_ref().map_or(0, |q| q.dropped());
        self.live.dropped.store(dropped, Ordering::Relaxed);
        RunOutcome {
            report: LoopReport {
                ticks,
                wall_seconds: wall,
                loop_seconds: last_t,
                achieved_rate_hz: if wall > 0.0 { ticks as f64 / wall } else { 0.0 },
                nominal_rate_hz: 1.0 / dt,
                period_us: (&periods).into(),
                compute_us: (&compute).into(),
                overruns,
                stale_samples: stale,
                rejected_samples: rejected,
                dropped_samples: dropped,
                robot_timeouts,
                device_errors: self.devices.iter().map(|d| d.transport_errors()).sum(),
                links: self.devices.iter().map(|d| d.link()).collect(),
            },
            error,
        }
    }
}
