//! Clocks that drive the control loop. The same loop code runs on each:
//!
//! - [`WallClock`]: real time, sleeping to absolute deadlines (so the rate does not drift);
//!   a tick that comes too late is not made up for: the missed deadlines are skipped and
//!   counted as overruns.
//! - [`SimClock`]: simulated time that advances instantly, for headless runs, replay, tests
//!   and optimisation.
//! - [`DeviceClock`]: one tick per pose a shared-memory device announces, as haptic SDKs drive
//!   their servo loop; if none comes within the device's timeout the loop ticks anyway (and
//!   the device's guard reports it stale).
//! - [`SteppedClock`]: ticks another thread grants through a [`StepGate`] and waits for, so
//!   that a loop on its own thread follows a mock time (`app::hub::HubClock::mock`): the test
//!   advances time, the loop ticks exactly that many times, and nothing sleeps. It takes a
//!   lock per tick, so it is for tests, never for real time.
//!
//! The wall and device clocks spin for the last [`SPIN_NS`] before a tick is due instead of
//! relying on the kernel to wake them on time.

use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use crate::shm::PoseEvent;
use crate::time::monotonic_ns;

/// One tick as a clock hands it out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// 0, 1, 2, … (skipped deadlines do not get an index).
    pub index: u64,
    /// Loop time, s: the nominal time of this tick since the first (which is at 0 on the wall
    /// and sim clocks).
    pub t: f64,
    /// When the loop woke for this tick, CLOCK_MONOTONIC ns.
    pub woke_ns: u64,
    /// Deadlines missed since the previous tick (wall clock), or waits that timed out
    /// (device clock).
    pub missed: u64,
}

/// A source of ticks.
pub trait Clock {
    /// The nominal tick period, s.
    fn period(&self) -> f64;
    /// Waits for the next tick.
    fn next(&mut self) -> Tick;
}

/// Real time at a fixed rate.
#[derive(Debug)]
pub struct WallClock {
    period_ns: u64,
    start_ns: u64,
    /// Deadline index of the next tick.
    slot: u64,
    index: u64,
}

/// How long before a deadline (or an expected device pose) the clocks stop sleeping and spin:
/// the margin that absorbs the kernel's wake-up latency. Measured on the 2-core VM with the
/// timer slack at 1 ns, at 1 kHz: 80 µs gave a period p99 of 1067 µs, 200 µs 1023 µs, 400 µs
/// 1005 µs but starved the rest at 4 kHz. The cost: a core spins for 20 % of each ms at 1 kHz.
pub const SPIN_NS: u64 = 200_000;

impl WallClock {
    /// A clock at `rate_hz`, its first tick one period from now.
    pub fn new(rate_hz: f64) -> Self {
        Self {
            period_ns: (1e9 / rate_hz).round() as u64,
            start_ns: monotonic_ns(),
            slot: 0,
            index: 0,
        }
    }
}

impl Clock for WallClock {
    fn period(&self) -> f64 {
        self.period_ns as f64 * 1e-9
    }

    fn next(&mut self) -> Tick {
        self.slot += 1;
        let mut deadline = self.start_ns + self.slot * self.period_ns;
        let mut now = monotonic_ns();
        let mut missed = 0;
        // Late by a whole period or more: skip those deadlines rather than burst through them.
        while now > deadline + self.period_ns {
            self.slot += 1;
            missed += 1;
            deadline += self.period_ns;
        }
        if deadline > now + SPIN_NS {
            std::thread::sleep(Duration::from_nanos(deadline - now - SPIN_NS));
        }
        while {
            now = monotonic_ns();
            now < deadline
        } {
            std::hint::spin_loop();
        }
        let tick = Tick {
            index: self.index,
            t: ((self.slot - 1) * self.period_ns) as f64 * 1e-9,
            woke_ns: now,
            missed,
        };
        self.index += 1;
        tick
    }
}

/// Simulated time: every tick is due at once.
#[derive(Debug)]
pub struct SimClock {
    period: f64,
    index: u64,
}

impl SimClock {
    /// A clock at `rate_hz`.
    pub fn new(rate_hz: f64) -> Self {
        Self {
            period: 1.0 / rate_hz,
            index: 0,
        }
    }
}

impl Clock for SimClock {
    fn period(&self) -> f64 {
        self.period
    }

    fn next(&mut self) -> Tick {
        self.index += 1;
        Tick {
            index: self.index - 1,
            t: (self.index - 1) as f64 * self.period,
            woke_ns: monotonic_ns(),
            missed: 0,
        }
    }
}

/// A tick per announced device pose.
///
/// Blocking on the event costs the kernel's wake-up latency on every pose (tens of µs), so the
/// clock sleeps only until shortly before the next pose is due (one nominal period after the
/// last) and then polls the event: the pose is seen within a microsecond of its announcement.
/// If none comes within the timeout, it ticks anyway.
pub struct DeviceClock {
    event: PoseEvent,
    timeout_ns: u64,
    period_ns: u64,
    start_ns: u64,
    last_ns: u64,
    index: u64,
}

impl DeviceClock {
    /// Ticks on `event`; `rate_hz` is the device's nominal rate, `timeout` how long to wait for
    /// a pose before ticking anyway.
    pub fn new(event: PoseEvent, rate_hz: f64, timeout: Duration) -> Self {
        let now = monotonic_ns();
        Self {
            event,
            timeout_ns: timeout.as_nanos() as u64,
            period_ns: (1e9 / rate_hz) as u64,
            start_ns: now,
            last_ns: now,
            index: 0,
        }
    }
}

impl Clock for DeviceClock {
    fn period(&self) -> f64 {
        self.period_ns as f64 * 1e-9
    }

    fn next(&mut self) -> Tick {
        let expected = self.last_ns + self.period_ns;
        let now = monotonic_ns();
        if expected > now + SPIN_NS {
            std::thread::sleep(Duration::from_nanos(expected - now - SPIN_NS));
        }
        let give_up = expected.max(now) + self.timeout_ns;
        let (arrived, now) = loop {
            let arrived = self.event.try_wait();
            let now = monotonic_ns();
            if arrived || now >= give_up {
                break (arrived, now);
            }
            std::hint::spin_loop();
        };
        self.last_ns = now;
        self.index += 1;
        Tick {
            index: self.index - 1,
            t: (now - self.start_ns) as f64 * 1e-9,
            woke_ns: now,
            missed: u64::from(!arrived),
        }
    }
}

/// The ticks granted to a [`SteppedClock`] and those it has finished, shared with whoever
/// grants them.
#[derive(Debug, Default)]
pub struct StepGate {
    state: Mutex<Gate>,
    changed: Condvar,
}

#[derive(Debug, Default)]
struct Gate {
    /// Ticks the loop may run, in all.
    granted: u64,
    /// Ticks it has finished (it came back for the next).
    done: u64,
    /// Opened for good: the loop ticks freely until its stop flag ends it.
    open: bool,
    /// The clock is gone (the loop ended): nobody will finish another tick.
    gone: bool,
}

impl StepGate {
    /// A gate with nothing granted.
    pub fn new() -> Arc<Self> {
        Arc::default()
    }

    fn lock(&self) -> MutexGuard<'_, Gate> {
        // The gate's counters stay consistent whatever panicked while holding it.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Lets the loop run until it has finished `ticks` ticks in all and waits for it to finish
    /// them (or to end). Returns the ticks finished.
    pub fn run_to(&self, ticks: u64) -> u64 {
        let mut gate = self.lock();
        gate.granted = gate.granted.max(ticks);
        self.changed.notify_all();
        while gate.done < ticks && !gate.gone && !gate.open {
            gate = self
                .changed
                .wait(gate)
                .unwrap_or_else(PoisonError::into_inner);
        }
        gate.done
    }

    /// Opens the gate for good, so that a loop told to stop is not held waiting for a tick:
    /// set its stop flag first, then open, then join it.
    pub fn open(&self) {
        self.lock().open = true;
        self.changed.notify_all();
    }
}

/// Ticks as a [`StepGate`] grants them: the sim clock's ticks, each waited for.
#[derive(Debug)]
pub struct SteppedClock {
    gate: Arc<StepGate>,
    ticks: SimClock,
    index: u64,
}

impl SteppedClock {
    /// A clock at `rate_hz` whose ticks `gate` grants.
    pub fn new(gate: Arc<StepGate>, rate_hz: f64) -> Self {
        Self {
            gate,
            ticks: SimClock::new(rate_hz),
            index: 0,
        }
    }
}

impl Clock for SteppedClock {
    fn period(&self) -> f64 {
        self.ticks.period()
    }

    fn next(&mut self) -> Tick {
        {
            let mut gate = self.gate.lock();
            gate.done = self.index;
            self.gate.changed.notify_all();
            while gate.granted <= self.index && !gate.open {
                gate = self
                    .gate
                    .changed
                    .wait(gate)
                    .unwrap_or_else(PoisonError::into_inner);
            }
        }
        self.index += 1;
        self.ticks.next()
    }
}

impl Drop for SteppedClock {
    fn drop(&mut self) {
        self.gate.lock().gone = true;
        self.gate.changed.notify_all();
    }
}

/// Makes the calling thread fit for a real-time loop, as far as the system allows: a 1 ns timer
/// slack (default 50 µs) so that sleeps end on time, and SCHED_FIFO when permitted. Returns
/// whether the real-time scheduler was granted.
pub fn prepare_realtime_thread() -> bool {
    // SAFETY: prctl(PR_SET_TIMERSLACK) and sched_setscheduler on the calling thread take plain
    // integers and a pointer to a sched_param we own; failure is reported, not undefined.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong);
        let param = libc::sched_param { sched_priority: 80 };
        libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A loop on its own thread runs exactly the ticks granted, each finished before
    /// `run_to` returns, and ends once the gate opens and its stop flag is set.
    #[test]
    fn a_stepped_clock_ticks_exactly_as_granted() {
        let gate = StepGate::new();
        let ticks = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let thread = {
            let (gate, ticks, stop) = (Arc::clone(&gate), Arc::clone(&ticks), Arc::clone(&stop));
            std::thread::spawn(move || {
                let mut clock = SteppedClock::new(gate, 1000.0);
                let mut last = None;
                loop {
                    let tick = clock.next();
                    if stop.load(std::sync::atomic::Ordering::Relaxed) {
                        return last;
                    }
                    last = Some(tick);
                    ticks.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
            })
        };
        let count = || ticks.load(std::sync::atomic::Ordering::Relaxed);
        assert_eq!(gate.run_to(3), 3);
        assert_eq!(count(), 3);
        // Granting what is done already runs nothing more.
        assert_eq!(gate.run_to(2), 3);
        assert_eq!(count(), 3);
        assert_eq!(gate.run_to(10), 10);
        assert_eq!(count(), 10);
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        gate.open();
        let last = thread.join().unwrap().unwrap();
        assert_eq!((last.index, last.missed), (9, 0));
        assert!((last.t - 0.009).abs() < 1e-12, "{}", last.t);
        assert_eq!(count(), 10);
    }
}
