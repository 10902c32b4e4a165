//! Gaits a quadruped's legs follow without an operator, generated rather than recorded; a
//! leaf: nothing else of telerun's is used here.
//!
//! - [`cpg`]: the Hopf-oscillator network and its six presets (trot, pace, bound, walk).
//! - [`creep`]: the creep gait's joint pattern, one leg swinging at a time.
//!
//! Legs are numbered in the CPG report's order throughout: FR = 0, FL = 1, RR = 2, RL = 3.

pub mod cpg;
pub mod creep;

/// Legs per robot, in the CPG report's order (§1.2.1: FR = 0, FL = 1, RR = 2, RL = 3).
pub const LEGS: usize = 4;
