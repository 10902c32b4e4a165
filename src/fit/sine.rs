//! Step 2: a least-squares sine fit, y ≈ offset + amplitude · sin(ω t + phase). For a given ω
//! the fit is linear in (sin, cos, 1); ω itself is found by a golden-section search of the
//! residual around the PSD peak.

use nalgebra::{Matrix3, Vector3};

use super::psd::{peak, spectrum, BAND_HZ};
use super::FitError;

/// A fitted sine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sine {
    /// ω, rad/s.
    pub omega: f64,
    /// Amplitude (≥ 0).
    pub amplitude: f64,
    /// Phase, rad, in (−π, π].
    pub phase: f64,
    /// Offset.
    pub offset: f64,
}

/// How sin(ω t) and cos(ω t) are produced along the samples: directly, or — for uniform
/// sampling — by rotating a unit phasor one sample at a time (a complex multiplication instead
/// of a sin_cos per sample, renormalised every 1024 steps).
#[derive(Debug, Clone, Copy)]
enum Sampling {
    Uniform { t0: f64, dt: f64 },
    Irregular,
}

impl Sampling {
    fn of(t: &[f64]) -> Self {
        let n = t.len();
        let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
        let uniform = t
            .iter()
            .enumerate()
            .all(|(i, ti)| (ti - (t[0] + i as f64 * dt)).abs() <= 1e-6 * dt);
        if uniform {
            Self::Uniform { t0: t[0], dt }
        } else {
            Self::Irregular
        }
    }

    /// Calls `f(i, sin ωt_i, cos ωt_i)` for every sample.
    fn for_each(self, t: &[f64], omega: f64, mut f: impl FnMut(usize, f64, f64)) {
        match self {
            Self::Irregular => {
                for (i, ti) in t.iter().enumerate() {
                    let (s, c) = (omega * ti).sin_cos();
                    f(i, s, c);
                }
            }
            Self::Uniform { t0, dt } => {
                let (step_s, step_c) = (omega * dt).sin_cos();
                let (mut s, mut c) = (omega * t0).sin_cos();
                for i in 0..t.len() {
                    f(i, s, c);
                    (s, c) = (s * step_c + c * step_s, c * step_c - s * step_s);
                    if i % 1024 == 1023 {
                        let exact = (omega * (t0 + (i + 1) as f64 * dt)).sin_cos();
                        (s, c) = exact;
                    }
                }
            }
        }
    }
}

/// The best sine at a fixed ω and its residual sum of squares, in one pass: for least squares
/// RSS = yᵀy − xᵀ(Aᵀy).
fn at(t: &[f64], y: &[f64], sampling: Sampling, omega: f64) -> (Sine, f64) {
    let mut normal = Matrix3::zeros();
    let mut rhs = Vector3::zeros();
    let mut yy = 0.0;
    sampling.for_each(t, omega, |i, s, c| {
        let basis = Vector3::new(s, c, 1.0);
        normal += basis * basis.transpose();
        rhs += basis * y[i];
        yy += y[i] * y[i];
    });
    let x = normal.lu().solve(&rhs).unwrap_or_else(Vector3::zeros);
    let rss = yy - x.dot(&rhs);
    // s·sin + c·cos = A sin(ωt + p) with A cos p = s, A sin p = c.
    let sine = Sine {
        omega,
        amplitude: x[0].hypot(x[1]),
        phase: x[1].atan2(x[0]),
        offset: x[2],
    };
    (sine, rss)
}

/// Fits one channel's sine: ω refined from `seed_hz` (a PSD peak, see [`dominant`]) within
/// ±1.5 frequency bins of the record, to 1e-6 relative (far below the 0.2 % the gait needs).
pub fn fit_channel(t: &[f64], y: &[f64], seed_hz: f64) -> Sine {
    refine(t, y, seed_hz)
}

/// A channel's highest PSD peak in [`BAND_HZ`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Its frequency, Hz.
    pub hz: f64,
    /// How far it stands out: its power over the mean power in the band.
    pub prominence: f64,
    /// Its power, per Hz, in the channel's unit² (∝ amplitude² for a sine): how much the
    /// channel moves at that frequency, comparable between channels of one unit.
    pub power: f64,
}

/// Whether `y` is a constant to rounding (its largest deviation from its mean within 1e-12
/// of the mean's size): a joint that holds still, with no rhythm to find.
pub fn is_still(y: &[f64]) -> bool {
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let scale = y.iter().map(|v| (v - mean).abs()).fold(0.0, f64::max);
    scale <= 1e-12 * (1.0 + mean.abs())
}

/// The highest PSD peak of `y` in [`BAND_HZ`], and the PSD.
pub fn dominant(t: &[f64], y: &[f64], name: &str) -> Result<(Peak, Vec<(f64, f64)>), FitError> {
    let no_peak = || FitError::NoPeak {
        channel: name.to_string(),
        low_hz: BAND_HZ.0,
        high_hz: BAND_HZ.1,
    };
    // A constant (to rounding) has no rhythm, whatever its spectrum's noise floor says.
    if is_still(y) {
        return Err(no_peak());
    }
    let psd = spectrum(t, y);
    let hz = peak(&psd, BAND_HZ).ok_or_else(no_peak)?;
    let band = psd
        .iter()
        .filter(|(f, _)| (BAND_HZ.0..=BAND_HZ.1).contains(f));
    let (count, total, highest) = band.fold((0usize, 0.0, 0.0_f64), |(n, sum, top), (_, p)| {
        (n + 1, sum + p, top.max(*p))
    });
    let mean = total / count.max(1) as f64;
    let found = Peak {
        hz,
        prominence: if mean > 0.0 { highest / mean } else { 0.0 },
        power: highest,
    };
    Ok((found, psd))
}

/// The gait's fundamental from the channels' peaks, Hz, and the index of the channel that
/// shows it best. A gait has one rhythm, but one joint may barely move with it (its peak is
/// drift or noise) and another may move twice per step (the hopper's hip when it hops: its
/// peak sits on a harmonic). So the most prominent peak leads (the first on a tie); when
/// another peak is lower, the leading one lies within 5 % of 2, 3 or 4 times it, and its
/// channel moves at least a quarter as much as the leading one (power ≥ 1/16 of the lead's),
/// the lowest such is the fundamental. Without that last condition a joint that barely moves
/// would set the rhythm with whatever its highest wander is.
pub fn fundamental(peaks: &[Peak]) -> (f64, usize) {
    let lead = (0..peaks.len())
        .min_by(|&a, &b| peaks[b].prominence.total_cmp(&peaks[a].prominence))
        .unwrap_or(0);
    let main = peaks[lead];
    let harmonic_of = |other: &Peak| {
        other.hz < main.hz
            && 16.0 * other.power >= main.power
            && (2..=4).any(|n| (main.hz / (n as f64 * other.hz) - 1.0).abs() < 0.05)
    };
    (0..peaks.len())
        .filter(|&k| harmonic_of(&peaks[k]))
        .min_by(|&a, &b| peaks[a].hz.total_cmp(&peaks[b].hz))
        .map_or((main.hz, lead), |k| (peaks[k].hz, k))
}

/// The golden-section search of ω around the peak at `f` Hz.
fn refine(t: &[f64], y: &[f64], f: f64) -> Sine {
    let span = t[t.len() - 1] - t[0];
    let two_pi = 2.0 * std::f64::consts::PI;
    let (mut lo, mut hi) = (
        two_pi * (f - 1.5 / span).max(BAND_HZ.0 / 2.0),
        two_pi * (f + 1.5 / span),
    );
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let sampling = Sampling::of(t);
    let (mut f1, mut f2) = (at(t, y, sampling, x1).1, at(t, y, sampling, x2).1);
    while hi - lo > 1e-6 * hi {
        if f1 < f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - g * (hi - lo);
            f1 = at(t, y, sampling, x1).1;
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + g * (hi - lo);
            f2 = at(t, y, sampling, x2).1;
        }
    }
    at(t, y, sampling, (lo + hi) / 2.0).0
}

/// φ: the time by which channel 2 leads channel 1 at the common ω0, s, in (−T/2, T/2]:
/// y_2(t) has the shape of y_1 at t + φ.
pub fn time_offset(first: &Sine, second: &Sine, omega0: f64) -> f64 {
    crate::kinematics::wrap_angle(second.phase - first.phase) / omega0
}
