//! Step 3: the steady window, and the mean signal over whole periods with its spread.

use std::ops::Range;

/// Points per period of the mean signal.
pub const PHASES: usize = 200;

/// The indices of `t` within [from, to].
pub fn index_range(t: &[f64], from: f64, to: f64) -> Range<usize> {
    t.partition_point(|x| *x < from)..t.partition_point(|x| *x <= to)
}

/// `y` at time `x` by linear interpolation (held at the ends).
pub fn interpolate(t: &[f64], y: &[f64], x: f64) -> f64 {
    let i = t.partition_point(|ti| *ti < x);
    if i == 0 {
        return y[0];
    }
    if i >= t.len() {
        return y[t.len() - 1];
    }
    let a = (x - t[i - 1]) / (t[i] - t[i - 1]);
    y[i - 1] + a * (y[i] - y[i - 1])
}

/// The steady periodic part: on a grid of whole periods laid back from the end, the longest
/// run of consecutive periods whose peak-to-peak amplitude stays within ±25 % of the median
/// over all periods (the later run on a tie) — so a start-up (the robot standing, the
/// operator finding the rhythm) and a ragged end (the operator letting go) are left out.
pub fn steady_window(t: &[f64], y: &[f64], period: f64) -> (f64, f64) {
    let end = t[t.len() - 1];
    let count = ((end - t[0]) / period).floor() as usize;
    // amplitudes[k]: the k-th period counted back from the end.
    let amplitudes: Vec<f64> = (1..=count)
        .map(|k| {
            let r = index_range(t, end - k as f64 * period, end - (k - 1) as f64 * period);
            let w = &y[r];
            w.iter().copied().fold(f64::MIN, f64::max) - w.iter().copied().fold(f64::MAX, f64::min)
        })
        .collect();
    if amplitudes.len() < 3 {
        return (t[0], end);
    }
    let mut sorted = amplitudes.clone();
    sorted.sort_by(f64::total_cmp);
    let reference = sorted[sorted.len() / 2];
    let steady = |a: f64| (a - reference).abs() <= 0.25 * reference;
    // (length, first index from the end) of the longest run; scanning from the end keeps the
    // later run on a tie.
    let (mut best, mut run) = ((0, 0), (0, 0));
    for (k, a) in amplitudes.iter().enumerate() {
        run = if steady(*a) {
            (run.0 + 1, if run.0 == 0 { k } else { run.1 })
        } else {
            (0, 0)
        };
        if run.0 > best.0 {
            best = run;
        }
    }
    let (length, from_end) = if best.0 == 0 { (1, 0) } else { best };
    let stop = end - from_end as f64 * period;
    (stop - length as f64 * period, stop)
}

/// The mean of `y` over `n` whole periods starting at `first`, on [`PHASES`] points per
/// period, and its standard deviation.
pub fn mean_over_periods(
    t: &[f64],
    y: &[f64],
    first: f64,
    period: f64,
    n: usize,
) -> (Vec<f64>, Vec<f64>) {
    (0..PHASES)
        .map(|m| {
            let tau = period * m as f64 / PHASES as f64;
            let values: Vec<f64> = (0..n)
                .map(|k| interpolate(t, y, first + k as f64 * period + tau))
                .collect();
            let mean = values.iter().sum::<f64>() / n as f64;
            let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
            (mean, var.sqrt())
        })
        .unzip()
}

/// Root mean square of the values.
pub fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 {
        0.0
    } else {
        (sum / n as f64).sqrt()
    }
}
