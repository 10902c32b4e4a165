//! The control loop: a clock drives ticks; each tick reads the devices, maps their
//! poses to joint targets, commands and steps the robot, computes the force feedback, sends it
//! and hands a sample to the recorder and the viewers.
//!
//! - [`clock`]: wall, simulated and device clocks.
//! - [`tick`]: one tick as a plain function of the loop's state.
//! - [`runner`]: ticks in a loop, statistics, the clean stop.
//! - [`sample`]: the per-tick record and its bounded lock-free queue.
//! - [`stats`]: live counters and the report of a run.

pub mod clock;
pub mod runner;
pub mod sample;
pub mod stats;
pub mod tick;
