//! The samplers that propose Θ: TPE (the `tpe` crate, by an Optuna author: one univariate
//! Parzen-estimator TPE per parameter, as Optuna's default `TPESampler`) after a number of
//! uniform random start-up trials, or uniform random throughout. Every draw comes from one
//! seeded generator, in trial order, so a study is a function of its seed.
//!
//! The crate's defaults are kept (γ = 0.1, 24 candidates): on the demo's trajectory, 5 seeds
//! of 50 trials, they gave the lowest best CoT_v0 (mean 0.187) of the settings tried (γ = 0.25:
//! 0.213, γ = 0.5: 0.233, 64 candidates: 0.207); Optuna 5.1's TPESampler reached 0.158 (3
//! seeds, `scripts/optuna_compare.py`): its Parzen estimator (prior weight, bandwidth rule) is
//! not the crate's.

use rand::rngs::StdRng;
use rand::{RngExt as _, SeedableRng as _};
use serde::{Deserialize, Serialize};
use tpe::density_estimation::DefaultEstimatorBuilder;
use tpe::TpeOptimizer;

/// Which sampler.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Tree-structured Parzen estimator after the start-up trials.
    Tpe,
    /// Uniform random sampling within the bounds.
    Random,
}

/// A seeded sampler over six bounded parameters.
pub struct Sampler {
    kind: Kind,
    startup: usize,
    bounds: [[f64; 2]; 6],
    rng: StdRng,
    tpe: Vec<TpeOptimizer<DefaultEstimatorBuilder>>,
}

impl Sampler {
    /// A sampler over `bounds` (finite, low < high: checked by the caller).
    pub fn new(kind: Kind, startup: usize, bounds: [[f64; 2]; 6], seed: u64) -> Self {
        let tpe = bounds
            .iter()
            .filter_map(|[low, high]| tpe::range(*low, *high).ok())
            .map(|range| TpeOptimizer::new(tpe::parzen_estimator(), range))
            .collect();
        Self {
            kind,
            startup,
            bounds,
            rng: StdRng::seed_from_u64(seed),
            tpe,
        }
    }

    /// Θ (as an array) for trial `number`, within the bounds.
    pub fn ask(&mut self, number: usize) -> [f64; 6] {
        let mut x = [0.0; 6];
        for (p, slot) in x.iter_mut().enumerate() {
            let [low, high] = self.bounds[p];
            let uniform = |rng: &mut StdRng| rng.random_range(low..high);
            *slot = if self.kind == Kind::Random || number < self.startup {
                uniform(&mut self.rng)
            } else {
                // The estimator samples inside its range; should it ever fail, fall back to a
                // uniform draw rather than stop the study.
                match self.tpe[p].ask(&mut self.rng) {
                    Ok(v) if (low..=high).contains(&v) => v,
                    _ => uniform(&mut self.rng),
                }
            };
        }
        x
    }

    /// The cost of a complete trial at `x`.
    pub fn tell(&mut self, x: &[f64; 6], cost: f64) {
        for (optimizer, v) in self.tpe.iter_mut().zip(x) {
            // In range by construction (ask), and the cost is finite (Trial::scored).
            let _ = optimizer.tell(*v, cost);
        }
    }
}
