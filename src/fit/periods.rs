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

/// The steady periodic part: whole periods counted back from the end, kept while each one's
/// peak-to-peak amplitude stays within ±25 % of the median of the later half — so a start-up
/// (the robot standing, the operator finding the rhythm) is left out.
pub fn steady_window(t: &[f64], y: &[f64], period: f64) -> (f64, f64) {
    let end = t[t.len() - 1];
    let count = ((end - t[0]) / period).floor() as usize;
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
    let mut recent = amplitudes[..amplitudes.len().div_ceil(2)].to_vec();
    recent.sort_by(f64::total_cmp);
    let reference = recent[recent.len() / 2];
    let kept = amplitudes
        .iter()
        .take_while(|a| (**a - reference).abs() <= 0.25 * reference)
        .count()
        .max(1);
    (end - kept as f64 * period, end)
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
