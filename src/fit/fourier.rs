//! Step 4 and the meaning of the result: eq. 3.7's Fourier series,
//! f(t) = a0 + Σ_{i=1..n} a_i cos(i ω (t + s)) + b_i sin(i ω (t + s)),
//! on the recording's time axis, with s = 0 for channel 1 and s = φ for channel 2.

use nalgebra::{DMatrix, DVector};

/// A Fourier series of order `a.len()`.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// a0.
    pub a0: f64,
    /// a_1 … a_n.
    pub a: Vec<f64>,
    /// b_1 … b_n.
    pub b: Vec<f64>,
}

impl Series {
    /// Eq. 3.7: the series at time `t` for base frequency `omega` (rad/s) and shift `s` (s).
    pub fn eval(&self, t: f64, omega: f64, s: f64) -> f64 {
        value(self.a0, &self.a, &self.b, t, omega, s)
    }
}

/// Eq. 3.7 from its coefficients: a0 + Σ a_i cos(i ω (t + s)) + b_i sin(i ω (t + s)).
pub fn value(a0: f64, a: &[f64], b: &[f64], t: f64, omega: f64, s: f64) -> f64 {
    let u = omega * (t + s);
    a.iter().zip(b).enumerate().fold(a0, |acc, (i, (ai, bi))| {
        let (sin, cos) = ((i + 1) as f64 * u).sin_cos();
        acc + ai * cos + bi * sin
    })
}

/// Least squares of a series of `order` to a mean signal: `mean[m]` is the value at
/// t = first + m·period/len; the basis is evaluated at t + `shift`, ω = 2π/period.
pub fn fit_mean(mean: &[f64], first: f64, period: f64, shift: f64, order: usize) -> Series {
    let omega = 2.0 * std::f64::consts::PI / period;
    let columns = 2 * order + 1;
    let rows = mean.len();
    let basis = DMatrix::from_fn(rows, columns, |m, c| {
        let t = first + period * m as f64 / rows as f64;
        let u = omega * (t + shift);
        match c {
            0 => 1.0,
            c if c % 2 == 1 => ((c / 2 + 1) as f64 * u).cos(),
            c => ((c / 2) as f64 * u).sin(),
        }
    });
    let y = DVector::from_column_slice(mean);
    let normal = basis.transpose() * &basis;
    let rhs = basis.transpose() * y;
    let x = normal
        .cholesky()
        .map(|c| c.solve(&rhs))
        .unwrap_or_else(|| DVector::zeros(columns));
    Series {
        a0: x[0],
        a: (0..order).map(|i| x[2 * i + 1]).collect(),
        b: (0..order).map(|i| x[2 * i + 2]).collect(),
    }
}
