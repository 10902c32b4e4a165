//! Gait optimisation: a black-box search over Θ (the thesis's {A1, A2, d1, d2, ω, φ} for the
//! hopper; a gain, offset and phase per channel and a common ω for any trajectory, see
//! [`crate::fit::trajectory`]) for the lowest cost of transport (thesis 2.3.3, 3.4.2, 3.4.3,
//! appendix C).
//!
//! A study proposes Θ with a sampler ([`sampler`]: multivariate TPE ([`tpe`]), as the thesis's
//! Optuna study, CMA-ES, or uniform random; all search the period T uniformly, not ω), plays each as one episode (n0 transient periods, then n measured, see
//! [`crate::replay`]) and scores it with an [`Objective`]. Trials are proposed in rounds of
//! [`ROUND`] (fewer where CMA-ES ends its start-up or a generation) from everything finished
//! before the round, the round's episodes may run in parallel, and results are told to the
//! sampler in trial order: so the whole study follows from its seed, whatever the number of
//! threads. The record of a study is its CSV
//! ([`record`]); a study resumes from it by replaying the same asks and tells.

pub mod record;
pub mod sampler;
pub mod tpe;

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use crate::fit::trajectory::{Bounds, Theta};
use crate::replay::{cot_v0, Metrics};
use sampler::Sampler;

/// Trials proposed together (see the module docs); episodes of a round run on up to this
/// many threads.
pub const ROUND: usize = 4;

/// What a study minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// The cost of transport, eq. 2.1, a negative CoT punished by the factor −10 as in eq. 3.10.
    Cot,
    /// Eq. 3.10: CoT · k⁻¹ · max(k, ((v − v0)/(2 v0))²), k = 0.01.
    CotV0,
}

impl Objective {
    /// The cost of an episode's metrics (Eq. 3.10 for [`Objective::CotV0`]).
    pub fn cost(self, m: &Metrics) -> f64 {
        match self {
            Self::Cot => {
                if m.cot < 0.0 {
                    -10.0 * m.cot
                } else {
                    m.cot
                }
            }
            Self::CotV0 => cot_v0(m.cot, m.v_m_s, m.v0_m_s),
        }
    }
}

/// The space the samplers search: Θ's free parameters ([`Theta::names`]) with the period
/// T = 2π/ω in ω's place (appendix C samples T uniformly in [0.4, 0.6] s, table 3.3), as
/// [low, high] per parameter.
pub fn search_bounds(b: &Bounds) -> Vec<[f64; 2]> {
    let n = b.gain.len();
    let mut x = b.free();
    let [low, high] = b.omega;
    x[2 * n] = [TAU / high, TAU / low];
    x
}

/// Θ of `n` channels at a point of the search space ([`search_bounds`]); `None` unless the
/// point has Θ's 3n parameters.
pub fn from_search(n: usize, x: &[f64]) -> Option<Theta> {
    let mut values = x.to_vec();
    *values.get_mut(2 * n)? = TAU / x[2 * n];
    Theta::from_values(n, &values)
}

/// Θ as a point of the search space ([`search_bounds`]).
pub fn to_search(t: &Theta) -> Vec<f64> {
    let mut x = t.values();
    x[2 * t.channels()] = TAU / t.omega;
    x
}

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum State {
    /// The episode ran and was scored.
    Complete,
    /// The episode failed (the simulation diverged, the robot stopped answering); not told
    /// to TPE, like Optuna's failed trials; the worst value to CMA-ES.
    Fail,
}

/// One trial of a study.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// 0, 1, 2, …
    pub number: usize,
    /// The Θ played.
    pub theta: Theta,
    /// How it ended.
    pub state: State,
    /// The objective's value (complete trials).
    pub cost: Option<f64>,
    /// What the episode measured (complete trials).
    pub metrics: Option<Metrics>,
    /// Why it failed.
    pub error: Option<String>,
}

impl Trial {
    /// A scored trial, or a failed one.
    pub fn scored(
        number: usize,
        theta: Theta,
        objective: Objective,
        result: Result<Metrics, String>,
    ) -> Self {
        match result {
            Ok(m) => {
                let cost = objective.cost(&m);
                // A non-finite cost (no distance, no energy) cannot be told: it failed.
                if cost.is_finite() {
                    Self {
                        number,
                        theta,
                        state: State::Complete,
                        cost: Some(cost),
                        metrics: Some(m),
                        error: None,
                    }
                } else {
                    Self::failed(number, theta, format!("cost {cost}"))
                }
            }
            Err(e) => Self::failed(number, theta, e),
        }
    }

    fn failed(number: usize, theta: Theta, error: String) -> Self {
        Self {
            number,
            theta,
            state: State::Fail,
            cost: None,
            metrics: None,
            error: Some(error),
        }
    }
}

/// Why a study could not run or resume.
#[derive(Debug, thiserror::Error)]
pub enum OptimizeError {
    /// A bound is empty or not finite.
    #[error("bounds of {parameter}: [{low}, {high}] is not a finite, non-empty interval")]
    BadBounds {
        /// The parameter.
        parameter: String,
        /// Its lower bound.
        low: f64,
        /// Its upper bound.
        high: f64,
    },
    /// The bounds are for another number of channels than Θ0.
    #[error("the bounds hold {bounds} parameters; Θ0 of {channels} channels has {}", 3 * channels)]
    Channels {
        /// The parameters the bounds hold.
        bounds: usize,
        /// Θ0's channels.
        channels: usize,
    },
    /// A recorded trial is not what the seed proposes (edited, or another study).
    #[error("trial {number}: the recorded Θ is not the one this study's seed proposes (another seed, an edited file, or another telerun version)")]
    Diverged {
        /// The trial.
        number: usize,
    },
    /// The study record could not be read or written.
    #[error(transparent)]
    Record(#[from] record::StudyFileError),
}

/// What a study needs besides its episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// What to minimise.
    pub objective: Objective,
    /// Trials in all.
    pub trials: usize,
    /// Trials sampled at random before TPE takes over.
    pub startup: usize,
    /// The sampler.
    pub sampler: sampler::Kind,
    /// The seed everything follows from.
    pub seed: u64,
    /// Θ's bounds.
    pub bounds: Bounds,
    /// Θ0, where CMA-ES starts.
    pub theta0: Theta,
}

/// What an episode returns: its metrics, or why it failed.
pub type Outcome = Result<Metrics, String>;

/// How the episodes of a round are played.
pub enum Player<'a> {
    /// On up to `jobs` threads at once (simulation: each episode on its own robot).
    Parallel {
        /// Threads.
        jobs: usize,
        /// Plays one Θ.
        play: &'a (dyn Fn(&Theta) -> Outcome + Sync),
    },
    /// One after the other on the calling thread (one external robot).
    Sequential(&'a mut dyn FnMut(&Theta) -> Outcome),
}

/// Runs a study: `finished` holds trials already done (a resumed study; their Θ must be those
/// the seed proposes), `player` plays each Θ, `stop` ends the study after the running
/// episodes, and `on_trial` sees each new trial as it is recorded (in order). Returns every
/// trial, in order.
pub fn run(
    settings: &Settings,
    finished: &[Trial],
    mut player: Player,
    stop: &AtomicBool,
    on_trial: &mut dyn FnMut(&Trial) -> Result<(), OptimizeError>,
) -> Result<Vec<Trial>, OptimizeError> {
    let channels = settings.theta0.channels();
    let free = settings.bounds.free().len();
    if settings.bounds.channels() != Some(channels) || channels == 0 || free != 3 * channels {
        return Err(OptimizeError::Channels {
            bounds: free,
            channels,
        });
    }
    for (parameter, [low, high]) in settings
        .theta0
        .names()
        .into_iter()
        .zip(settings.bounds.free())
    {
        if !(low.is_finite()
            && high.is_finite()
            && low < high
            && (parameter != "omega" || low > 0.0))
        {
            return Err(OptimizeError::BadBounds {
                parameter,
                low,
                high,
            });
        }
    }
    let bounds = search_bounds(&settings.bounds);
    let mut sampler = Sampler::new(
        settings.sampler,
        settings.startup,
        bounds,
        &to_search(&settings.theta0),
        settings.seed,
    );
    let mut trials: Vec<Trial> = Vec::with_capacity(settings.trials);
    let mut first = 0;
    while first < settings.trials && !stop.load(Ordering::Relaxed) {
        let size = ROUND.min(sampler.available(first));
        let numbers = first..(first + size).min(settings.trials);
        let proposed: Vec<Vec<f64>> = numbers.clone().map(|_| sampler.ask()).collect();
        let mut round: Vec<Option<Trial>> = Vec::with_capacity(proposed.len());
        for (n, x) in numbers.clone().zip(&proposed) {
            round.push(match finished.get(n) {
                Some(done) if Some(&done.theta) == from_search(channels, x).as_ref() => {
                    Some(done.clone())
                }
                Some(_) => return Err(OptimizeError::Diverged { number: n }),
                None => None,
            });
        }
        let missing: Vec<usize> = (0..round.len()).filter(|&i| round[i].is_none()).collect();
        let new = play(
            &missing,
            channels,
            &proposed,
            settings.objective,
            &mut player,
            stop,
            numbers.start,
        );
        for (i, trial) in new {
            round[i] = Some(trial);
        }
        // A stop may leave holes: keep only the unbroken run of finished trials from the
        // round's start, so that the record stays in trial order.
        if let Some(hole) = round.iter().position(Option::is_none) {
            round[hole..].iter_mut().for_each(|t| *t = None);
        }
        // Tell in order, at the points asked; a round cut short by `stop` keeps its finished
        // trials.
        for (trial, x) in round.into_iter().flatten().zip(&proposed) {
            // A cost exactly when complete (Trial::scored, read_trials).
            sampler.tell(x, trial.cost);
            if trial.number >= finished.len() {
                on_trial(&trial)?;
            }
            trials.push(trial);
        }
        if trials.len() < numbers.end {
            break;
        }
        first = numbers.end;
    }
    Ok(trials)
}

/// Plays the round's `missing` trials (indices into `proposed`; trial numbers from `first`);
/// returns (index, trial) for those played before a stop.
fn play(
    missing: &[usize],
    channels: usize,
    proposed: &[Vec<f64>],
    objective: Objective,
    player: &mut Player,
    stop: &AtomicBool,
    first: usize,
) -> Vec<(usize, Trial)> {
    // `run` checked that the bounds, and so every proposal, hold Θ's 3n parameters.
    let theta = |i: usize| from_search(channels, &proposed[i]).expect("3n parameters");
    let trial =
        |i: usize, outcome: Outcome| (i, Trial::scored(first + i, theta(i), objective, outcome));
    match player {
        Player::Sequential(play) => {
            let mut done = Vec::with_capacity(missing.len());
            for &i in missing {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                done.push(trial(i, play(&theta(i))));
            }
            done
        }
        Player::Parallel { jobs, play } => {
            let next = AtomicUsize::new(0);
            let results = Mutex::new(Vec::with_capacity(missing.len()));
            let worker = || loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= missing.len() || stop.load(Ordering::Relaxed) {
                    break;
                }
                let i = missing[k];
                let done = trial(i, play(&theta(i)));
                if let Ok(mut r) = results.lock() {
                    r.push(done);
                }
            };
            std::thread::scope(|scope| {
                for _ in 1..(*jobs).clamp(1, missing.len().max(1)) {
                    scope.spawn(worker);
                }
                worker();
            });
            results.into_inner().unwrap_or_default()
        }
    }
}

/// The best complete trial: the lowest cost, the earliest on a tie.
pub fn best(trials: &[Trial]) -> Option<&Trial> {
    trials
        .iter()
        .filter(|t| t.state == State::Complete)
        .min_by(|a, b| {
            a.cost
                .unwrap_or(f64::INFINITY)
                .total_cmp(&b.cost.unwrap_or(f64::INFINITY))
                .then(a.number.cmp(&b.number))
        })
}

/// Parameter importance, the estimate: for each parameter, the share of the cost's variance
/// that its quartile explains (the correlation ratio η² of the cost over four equally full
/// bins of the parameter), normalised to sum to 1. A first-order, model-free stand-in for
/// Optuna's fANOVA, fair for the 50 trials of a study. Zeros when fewer than 8 trials are
/// complete or the cost does not vary.
pub fn importance(trials: &[Trial]) -> Vec<f64> {
    let done: Vec<(Vec<f64>, f64)> = trials
        .iter()
        .filter_map(|t| t.cost.map(|c| (t.theta.values(), c)))
        .collect();
    let n = done.len();
    let mut eta = vec![0.0; trials.first().map_or(0, |t| t.theta.values().len())];
    if n < 8 {
        return eta;
    }
    let mean = done.iter().map(|(_, c)| c).sum::<f64>() / n as f64;
    let total: f64 = done.iter().map(|(_, c)| (c - mean).powi(2)).sum();
    if total <= 0.0 {
        return eta;
    }
    for (p, e) in eta.iter_mut().enumerate() {
        let mut order: Vec<(f64, f64)> = done.iter().map(|(x, c)| (x[p], *c)).collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let between: f64 = order
            .chunks(n.div_ceil(4))
            .map(|bin| {
                let m = bin.iter().map(|(_, c)| c).sum::<f64>() / bin.len() as f64;
                bin.len() as f64 * (m - mean).powi(2)
            })
            .sum();
        *e = between / total;
    }
    let sum: f64 = eta.iter().sum();
    if sum > 0.0 {
        eta.iter_mut().for_each(|e| *e /= sum);
    }
    eta
}
