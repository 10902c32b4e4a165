//! The hub's time, injected as copper-rs injects its `RobotClock`: the wall clock in `serve`,
//! a mock in tests whose clones share one time that only the test moves. Under the mock the
//! hub steps its loop too (`teleop::clock::SteppedClock`), so a test that advances 500 ms gets
//! exactly 500 ticks of a 1 kHz loop, however loaded the machine is.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Time since the clock's origin.
#[derive(Debug, Clone)]
pub struct HubClock(Source);

#[derive(Debug, Clone)]
enum Source {
    Wall(Instant),
    Mock(Arc<AtomicU64>),
}

/// The hand that moves a mock [`HubClock`] (and every clone of it).
#[derive(Debug, Clone)]
pub struct MockTime(Arc<AtomicU64>);

impl HubClock {
    /// Real time, its origin now.
    pub fn wall() -> Self {
        Self(Source::Wall(Instant::now()))
    }

    /// A mock clock at 0 and the hand that moves it.
    pub fn mock() -> (Self, MockTime) {
        let ns = Arc::new(AtomicU64::new(0));
        (Self(Source::Mock(Arc::clone(&ns))), MockTime(ns))
    }

    /// Time since the origin.
    pub fn now(&self) -> Duration {
        match &self.0 {
            Source::Wall(origin) => origin.elapsed(),
            Source::Mock(ns) => Duration::from_nanos(ns.load(Ordering::Relaxed)),
        }
    }

    /// Whether the test moves this clock (the hub then steps its loop by it).
    pub fn is_mock(&self) -> bool {
        matches!(self.0, Source::Mock(_))
    }
}

impl MockTime {
    /// Moves the time on by `by`.
    pub fn advance(&self, by: Duration) {
        let ns = u64::try_from(by.as_nanos()).unwrap_or(u64::MAX);
        self.0.fetch_add(ns, Ordering::Relaxed);
    }
}
