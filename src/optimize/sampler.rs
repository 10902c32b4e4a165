//! The samplers that propose Θ: multivariate TPE ([`super::tpe`], the thesis's Optuna study
//! of appendix C) or CMA-ES (the `cmaes` crate) after a number of uniform random start-up
//! trials, or uniform random throughout. They search Θ with the period T = 2π/ω in place of
//! ω, uniform in T as appendix C samples it ([`super::search_bounds`]). Every draw comes from
//! the seed, in trial order, so a study is a function of its seed.
//!
//! TPE starts once `startup` trials are complete (failed ones do not count, as in Optuna),
//! and counts the proposals of its round that are not told yet as bad trials (Optuna's
//! constant liar, on by default in 5.1), so a round of parallel trials spreads out.
//!
//! CMA-ES searches Θ normalised to [0, 1] per parameter from the first trial on (it has no
//! random start-up), its mean starting at Θ0, the demonstrated gait (as one gives CMA-ES its
//! x0), with σ0 = 0.15 of each range ([`SIGMA0`]), in generations of [`POPULATION`]. (It once
//! started from the best of the random start-up trials; with table 3.3's widths centred on
//! Θ0 those were all worse than Θ0 on the demo's trajectory, and 45 trials from there never
//! caught up.) A proposal outside the bounds is played clipped to them and its cost told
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

use super::tpe;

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

/// A seeded sampler over bounded parameters (Θ's 3n for n channels).
pub struct Sampler {
    kind: Kind,
    startup: usize,
    bounds: Vec<[f64; 2]>,
    seed: u64,
    rng: StdRng,
    /// The complete trials told, (point, cost), in trial order.
    complete: Vec<(Vec<f64>, f64)>,
    /// Every point asked, in trial order.
    asked: Vec<Vec<f64>>,
    cmaes: Cmaes,
    /// Trials told so far (start-up ones included).
    told: usize,
}

/// CMA-ES's generation size: two rounds of [`super::ROUND`], so that a generation never ends in
/// a round of one (the crate's default for six parameters is 9).
pub const POPULATION: usize = 2 * super::ROUND;

/// σ0 in the normalised space. On the demo's trajectory, 50 trials from Θ0, the mean best
/// CoT_v0 over seeds 0–9 was 0.209 with 0.1 and 0.203 with 0.15, every seed better than Θ0's
/// 0.242; with 0.3 (seeds 0–3) 0.206, but two of the four seeds never got below Θ0.
pub const SIGMA0: f64 = 0.15;

/// The CMA-ES sampler's record: what it was told and the generation being asked.
struct Cmaes {
    /// The mean it starts at, normalised.
    start: Vec<f64>,
    /// The values told for the crate's points, in the order it drew them.
    values: Vec<f64>,
    /// The current generation's points, normalised (possibly outside [0, 1]).
    generation: Vec<Vec<f64>>,
    /// How many of them have been asked.
    asked: usize,
}

impl Cmaes {
    /// The points of the generation after the `values.len() / POPULATION` told ones.
    fn next_generation(&self, seed: u64) -> Vec<Vec<f64>> {
        let done = self.values.len() / POPULATION;
        let mean = &self.start;
        let mut points = Vec::with_capacity(POPULATION);
        let mut evaluated = 0;
        let objective = |x: &DVector<f64>| {
            let value = self.values.get(evaluated).copied().unwrap_or_else(|| {
                points.push(x.iter().copied().collect());
                0.0
            });
            evaluated += 1;
            value
        };
        let mut es = CMAESOptions::new(mean.to_vec(), SIGMA0)
            .population_size(POPULATION)
            .seed(seed)
            .build(objective)
            .expect("3 to 18 dimensions, σ0 > 0 and a population of 8 are valid options");
        for _ in 0..=done {
            // Termination data is the crate's advice; the study's trial count decides.
            let _ = es.next();
        }
        drop(es);
        points
    }
}

impl Sampler {
    /// A sampler over `bounds` (finite, low < high: checked by the caller); CMA-ES starts at
    /// `start` (a point of the bounds: Θ0).
    pub fn new(
        kind: Kind,
        startup: usize,
        bounds: Vec<[f64; 2]>,
        start: &[f64],
        seed: u64,
    ) -> Self {
        let normalised = bounds
            .iter()
            .zip(start)
            .map(|([low, high], x)| ((x - low) / (high - low)).clamp(0.0, 1.0))
            .collect();
        Self {
            kind,
            startup,
            bounds,
            seed,
            rng: StdRng::seed_from_u64(seed),
            complete: Vec::new(),
            asked: Vec::new(),
            cmaes: Cmaes {
                start: normalised,
                values: Vec::new(),
                generation: Vec::new(),
                asked: 0,
            },
            told: 0,
        }
    }

    /// How many trials from `number` on may be asked before the next tell: for TPE the rest of
    /// the start-up trials (it starts from them), for CMA-ES the rest of the generation (the
    /// next one needs the whole of this one told); otherwise any number.
    pub fn available(&self, number: usize) -> usize {
        let c = &self.cmaes;
        match self.kind {
            Kind::Tpe if number < self.startup => self.startup - number,
            Kind::Cmaes if c.asked == c.generation.len() => POPULATION,
            Kind::Cmaes => c.generation.len() - c.asked,
            Kind::Tpe | Kind::Random => usize::MAX,
        }
    }

    /// The point for the next trial, within the bounds; at most
    /// [`available`](Self::available) before the next tell.
    pub fn ask(&mut self) -> Vec<f64> {
        let x = match self.kind {
            Kind::Cmaes => self.ask_cmaes(),
            Kind::Tpe if self.complete.len() >= self.startup && !self.complete.is_empty() => {
                let pending = &self.asked[self.told..];
                tpe::propose(&self.complete, pending, &self.bounds, &mut self.rng)
            }
            _ => {
                let rng = &mut self.rng;
                self.bounds
                    .iter()
                    .map(|&[low, high]| rng.random_range(low..high))
                    .collect()
            }
        };
        self.asked.push(x.clone());
        x
    }

    fn ask_cmaes(&mut self) -> Vec<f64> {
        let c = &mut self.cmaes;
        if c.asked == c.generation.len() {
            c.generation = c.next_generation(self.seed);
            c.asked = 0;
        }
        let u = &c.generation[c.asked];
        c.asked += 1;
        self.bounds
            .iter()
            .zip(u)
            .map(|([low, high], u)| low + u.clamp(0.0, 1.0) * (high - low))
            .collect()
    }

    /// The outcome of the next trial in order, at the point asked for it `x`: its cost, or
    /// `None` if it failed.
    pub fn tell(&mut self, x: &[f64], cost: Option<f64>) {
        self.told += 1;
        if let Some(cost) = cost {
            self.complete.push((x.to_vec(), cost));
        }
        if self.kind == Kind::Cmaes {
            self.cmaes.values.push(cost.unwrap_or(f64::MAX));
        }
    }
}
