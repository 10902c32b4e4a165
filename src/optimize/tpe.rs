//! The multivariate tree-structured Parzen estimator of the thesis's study (appendix C:
//! Optuna's `TPESampler(multivariate=True)`), written after Optuna 5.1's `TPESampler` and
//! `_ParzenEstimator`, since the `tpe` crate only has the univariate form.
//!
//! For each proposal, the complete trials are split by cost: the best γ(n) = min(⌈0.1 n⌉, 25)
//! are "good", the rest (and the trials of the same round still being played, Optuna's
//! "constant liar") "bad". Each group is a mixture of product kernels, one per trial (the same
//! kernel in every parameter: that is what "multivariate" means) plus a prior kernel at the
//! centre of the bounds with the bounds' width as its spread and weight 1: truncated normals
//! within the bounds, each parameter's bandwidth the larger distance to its neighbouring
//! observations (the bounds counting as neighbours, except beside the outermost
//! observations), clipped to [width / min(100, n + 2), width]. Trials get weight 1, the
//! oldest beyond the newest 25 a ramp down to 1/n. From 24 points drawn from the good mixture
//! the one with the highest log l(x) − log g(x) is proposed.

use rand::rngs::StdRng;
use rand::RngExt as _;
use statrs::distribution::{ContinuousCDF, Normal};

/// Points drawn from the good mixture per proposal (Optuna's `n_ei_candidates`).
pub const CANDIDATES: usize = 24;

/// The largest number of good trials (Optuna's default γ caps at 25).
const GOOD_CAP: usize = 25;

/// How many of `n` complete trials are good: min(⌈0.1 n⌉, 25).
pub fn good_count(n: usize) -> usize {
    n.div_ceil(10).min(GOOD_CAP)
}

/// Optuna's default weights of `n` observations in trial order: 1 for the newest 25, a ramp
/// from 1/n for the older ones.
pub fn weights(n: usize) -> Vec<f64> {
    if n < 25 {
        return vec![1.0; n];
    }
    let ramp = n - 25;
    (0..ramp)
        .map(|i| {
            if ramp == 1 {
                1.0 / n as f64
            } else {
                1.0 / n as f64 + (1.0 - 1.0 / n as f64) * i as f64 / (ramp - 1) as f64
            }
        })
        .chain(std::iter::repeat_n(1.0, 25))
        .collect()
}

/// A mixture of product truncated-normal kernels over bounded parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Parzen {
    bounds: Vec<[f64; 2]>,
    /// Normalised kernel weights, the prior's last.
    weights: Vec<f64>,
    /// Kernel centres.
    mus: Vec<Vec<f64>>,
    /// Kernel spreads.
    sigmas: Vec<Vec<f64>>,
}

impl Parzen {
    /// The estimator of `observations` (in trial order) within `bounds`.
    pub fn new(observations: &[Vec<f64>], bounds: &[[f64; 2]]) -> Self {
        let n = observations.len();
        let mut weights = weights(n);
        weights.push(1.0);
        let total: f64 = weights.iter().sum();
        weights.iter_mut().for_each(|w| *w /= total);
        let mut mus = observations.to_vec();
        let mut sigmas = vec![vec![0.0; bounds.len()]; n];
        for (d, [low, high]) in bounds.iter().copied().enumerate() {
            let width = high - low;
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by(|&a, &b| observations[a][d].total_cmp(&observations[b][d]));
            // Sorted centres with the bounds at both ends.
            let sorted: Vec<f64> = std::iter::once(low)
                .chain(order.iter().map(|&i| observations[i][d]))
                .chain(std::iter::once(high))
                .collect();
            let min_sigma = width / (1.0 + (n + 1) as f64).min(100.0);
            for (rank, &i) in order.iter().enumerate() {
                let k = rank + 1;
                let mut sigma = (sorted[k] - sorted[k - 1]).max(sorted[k + 1] - sorted[k]);
                // Beside the outermost observations the bounds do not count (Optuna's
                // consider_endpoints = False).
                if n >= 2 && rank == 0 {
                    sigma = sorted[2] - sorted[1];
                }
                if n >= 2 && rank == n - 1 {
                    sigma = sorted[n] - sorted[n - 1];
                }
                sigmas[i][d] = sigma.clamp(min_sigma, width);
            }
        }
        mus.push(
            bounds
                .iter()
                .map(|[low, high]| 0.5 * (low + high))
                .collect(),
        );
        sigmas.push(bounds.iter().map(|[low, high]| high - low).collect());
        Self {
            bounds: bounds.to_vec(),
            weights,
            mus,
            sigmas,
        }
    }

    /// A point drawn from the mixture.
    pub fn sample(&self, rng: &mut StdRng) -> Vec<f64> {
        let u: f64 = rng.random();
        let mut k = 0;
        let mut cumulative = self.weights[0];
        while u >= cumulative && k + 1 < self.weights.len() {
            k += 1;
            cumulative += self.weights[k];
        }
        let normal = standard();
        (0..self.bounds.len())
            .map(|d| {
                let [low, high] = self.bounds[d];
                let (mu, sigma) = (self.mus[k][d], self.sigmas[k][d]);
                let (a, b) = (
                    normal.cdf((low - mu) / sigma),
                    normal.cdf((high - mu) / sigma),
                );
                let q = a + rng.random::<f64>() * (b - a);
                (mu + sigma * normal.inverse_cdf(q)).clamp(low, high)
            })
            .collect()
    }

    /// The mixture's log density at `x`.
    pub fn log_pdf(&self, x: &[f64]) -> f64 {
        let normal = standard();
        let logs: Vec<f64> = (0..self.weights.len())
            .map(|k| {
                let mut log = self.weights[k].ln();
                for (d, [low, high]) in self.bounds.iter().copied().enumerate() {
                    let (mu, sigma) = (self.mus[k][d], self.sigmas[k][d]);
                    let z = (x[d] - mu) / sigma;
                    let mass = normal.cdf((high - mu) / sigma) - normal.cdf((low - mu) / sigma);
                    log += -0.5 * z * z
                        - (sigma * (2.0 * std::f64::consts::PI).sqrt()).ln()
                        - mass.ln();
                }
                log
            })
            .collect();
        let top = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        top + logs.iter().map(|l| (l - top).exp()).sum::<f64>().ln()
    }
}

fn standard() -> Normal {
    Normal::standard()
}

/// One TPE proposal within `bounds` from the complete trials (`(point, cost)` in trial order)
/// and the points proposed but not yet told (`pending`, counted as bad).
pub fn propose(
    complete: &[(Vec<f64>, f64)],
    pending: &[Vec<f64>],
    bounds: &[[f64; 2]],
    rng: &mut StdRng,
) -> Vec<f64> {
    let mut ranked: Vec<usize> = (0..complete.len()).collect();
    // Stable: equal costs keep trial order, as Python's sort.
    ranked.sort_by(|&a, &b| complete[a].1.total_cmp(&complete[b].1));
    let mut good: Vec<usize> = ranked[..good_count(complete.len())].to_vec();
    let mut bad: Vec<usize> = ranked[good.len()..].to_vec();
    good.sort_unstable();
    bad.sort_unstable();
    let good: Vec<Vec<f64>> = good.iter().map(|&i| complete[i].0.clone()).collect();
    let bad: Vec<Vec<f64>> = bad
        .iter()
        .map(|&i| complete[i].0.clone())
        .chain(pending.iter().cloned())
        .collect();
    let l = Parzen::new(&good, bounds);
    let g = Parzen::new(&bad, bounds);
    let mut best = (f64::NEG_INFINITY, l.mus[l.mus.len() - 1].clone());
    for _ in 0..CANDIDATES {
        let x = l.sample(rng);
        let score = l.log_pdf(&x) - g.log_pdf(&x);
        if score > best.0 {
            best = (score, x);
        }
    }
    best.1
}
