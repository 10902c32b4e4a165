//! The samplers that propose Θ: TPE (the `tpe` crate, by an Optuna author: one univariate
//! Parzen-estimator TPE per parameter, as Optuna's default `TPESampler`) or CMA-ES (the `cmaes`
//! crate) after a number of uniform random start-up trials, or uniform random throughout. Every
//! draw comes from the seed, in trial order, so a study is a function of its seed.
//!
//! The TPE crate's defaults are kept (γ = 0.1, 24 candidates): on the demo's trajectory, 5 seeds
//! of 50 trials, they gave the lowest best CoT_v0 (mean 0.187) of the settings tried (γ = 0.25:
//! 0.213, γ = 0.5: 0.233, 64 candidates: 0.207). Over seeds 0–9 it reaches 0.195, CMA-ES 0.175
//! and Optuna 5.1's TPESampler 0.170 (`scripts/optuna_compare.py`): Optuna's Parzen estimator
//! (prior weight, bandwidth rule) is not the crate's.
//!
//! CMA-ES searches Θ normalised to [0, 1] per parameter, starting at the best start-up trial
//! (the centre if none completed) with σ0 = 0.3 of each range ([`SIGMA0`]), in generations of
//! [`POPULATION`]. A proposal outside the bounds is played clipped to them and its cost told
//! for the point the crate drew (the Python `cmaes` library behind Optuna's CmaEsSampler clips
//! too, after resampling). A failed trial is told as the worst value: CMA-ES uses only the
//! ranks of the values. The crate evaluates a generation through a callback rather than asking
//! and being told, so each generation is found by running the crate afresh with the same seed
//! over the values already told (it is deterministic) and recording the points of the next
//! one; the crate's own termination rules do not end a study, its trial count does.

use cmaes::{CMAESOptions, DVector};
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
    /// CMA-ES after the start-up trials.
    Cmaes,
    /// Uniform random sampling within the bounds.
    Random,
}

/// A seeded sampler over six bounded parameters.
pub struct Sampler {
    kind: Kind,
    startup: usize,
    bounds: [[f64; 2]; 6],
    seed: u64,
    rng: StdRng,
    tpe: Vec<TpeOptimizer<DefaultEstimatorBuilder>>,
    cmaes: Cmaes,
    /// Trials told so far (start-up ones included).
    told: usize,
}

/// CMA-ES's generation size: two rounds of [`super::ROUND`], so that a generation never ends in
/// a round of one (the crate's default for six parameters is 9).
pub const POPULATION: usize = 2 * super::ROUND;

/// σ0 in the normalised space. On the demo's trajectory, 50 trials, the mean best CoT_v0 over
/// seeds 0–9 was 0.175 with 0.3 and 0.190 with 1/6 (Optuna's `CmaEsSampler` default, a sixth
/// of the range); over seeds 0–4, 0.1: 0.182, 0.25: 0.179, 0.3: 0.165, 0.4: 0.178. Our TPE:
/// 0.195 (seeds 0–9), Optuna 5.1's TPE 0.170 (`scripts/optuna_compare.py`).
pub const SIGMA0: f64 = 0.3;

/// The CMA-ES sampler's record: what it was told and the generation being asked.
#[derive(Default)]
struct Cmaes {
    /// The best start-up trial, normalised, and its cost.
    best_startup: Option<(f64, [f64; 6])>,
    /// The values told for the crate's points, in the order it drew them.
    values: Vec<f64>,
    /// The current generation's points, normalised (possibly outside [0, 1]).
    generation: Vec<[f64; 6]>,
    /// How many of them have been asked.
    asked: usize,
}

impl Cmaes {
    /// The points of the generation after the `values.len() / POPULATION` told ones.
    fn next_generation(&self, seed: u64) -> Vec<[f64; 6]> {
        let done = self.values.len() / POPULATION;
        let mean = self.best_startup.map_or([0.5; 6], |(_, x)| x);
        let mut points = Vec::with_capacity(POPULATION);
        let mut evaluated = 0;
        let objective = |x: &DVector<f64>| {
            let value = self.values.get(evaluated).copied().unwrap_or_else(|| {
                points.push(std::array::from_fn(|i| x[i]));
                0.0
            });
            evaluated += 1;
            value
        };
        let mut es = CMAESOptions::new(mean.to_vec(), SIGMA0)
            .population_size(POPULATION)
            .seed(seed)
            .build(objective)
            .expect("six dimensions, σ0 > 0 and a population of 8 are valid options");
        for _ in 0..=done {
            // Termination data is the crate's advice; the study's trial count decides.
            let _ = es.next();
        }
        drop(es);
        points
    }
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
            seed,
            rng: StdRng::seed_from_u64(seed),
            tpe,
            cmaes: Cmaes::default(),
            told: 0,
        }
    }

    /// How many trials from `number` on may be asked before the next tell: for CMA-ES the rest
    /// of the start-up trials (its mean starts at their best), then the rest of the generation
    /// (the next one needs the whole of this one told); TPE and random sampling take any number.
    pub fn available(&self, number: usize) -> usize {
        let c = &self.cmaes;
        match self.kind {
            Kind::Cmaes if number < self.startup => self.startup - number,
            Kind::Cmaes if c.asked == c.generation.len() => POPULATION,
            Kind::Cmaes => c.generation.len() - c.asked,
            Kind::Tpe | Kind::Random => usize::MAX,
        }
    }

    /// Θ (as an array) for trial `number`, within the bounds; at most
    /// [`available`](Self::available) before the next tell.
    pub fn ask(&mut self, number: usize) -> [f64; 6] {
        if self.kind == Kind::Cmaes && number >= self.startup {
            return self.ask_cmaes();
        }
        let mut x = [0.0; 6];
        for (p, slot) in x.iter_mut().enumerate() {
            let [low, high] = self.bounds[p];
            let uniform = |rng: &mut StdRng| rng.random_range(low..high);
            *slot = if self.kind != Kind::Tpe || number < self.startup {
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

    fn ask_cmaes(&mut self) -> [f64; 6] {
        let c = &mut self.cmaes;
        if c.asked == c.generation.len() {
            c.generation = c.next_generation(self.seed);
            c.asked = 0;
        }
        let u = c.generation[c.asked];
        c.asked += 1;
        std::array::from_fn(|p| {
            let [low, high] = self.bounds[p];
            low + u[p].clamp(0.0, 1.0) * (high - low)
        })
    }

    /// The outcome of the next trial in order, at `x`: its cost, or `None` if it failed.
    pub fn tell(&mut self, x: &[f64; 6], cost: Option<f64>) {
        let startup = self.told < self.startup;
        self.told += 1;
        match (self.kind, cost) {
            (Kind::Tpe, Some(cost)) => {
                for (optimizer, v) in self.tpe.iter_mut().zip(x) {
                    // In range by construction (ask), and the cost is finite (Trial::scored).
                    let _ = optimizer.tell(*v, cost);
                }
            }
            (Kind::Cmaes, Some(cost))
                if startup && self.cmaes.best_startup.is_none_or(|(best, _)| cost < best) =>
            {
                let u = std::array::from_fn(|p| {
                    let [low, high] = self.bounds[p];
                    (x[p] - low) / (high - low)
                });
                self.cmaes.best_startup = Some((cost, u));
            }
            (Kind::Cmaes, _) if !startup => {
                self.cmaes.values.push(cost.unwrap_or(f64::MAX));
            }
            _ => {}
        }
    }
}
