//! Step 1: the power spectral density of a channel (a Hann-windowed periodogram, zero-padded
//! fourfold for a finer grid) and its peak.

use rustfft::num_complex::Complex;
use rustfft::FftPlanner;

/// The band the gait's base frequency is looked for in, Hz.
pub const BAND_HZ: (f64, f64) = (0.2, 20.0);

/// One-sided PSD of `y` sampled at `t` (uniform sampling assumed: dt from the span), as
/// (frequency Hz, power per Hz) up to 50 Hz.
pub fn spectrum(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let n = y.len();
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    let mean = y.iter().sum::<f64>() / n as f64;
    let size = (2 * n).next_power_of_two().min(1 << 21);
    let mut buffer = vec![Complex::new(0.0, 0.0); size];
    let mut window_power = 0.0;
    for (i, (b, v)) in buffer.iter_mut().zip(y).enumerate() {
        let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos();
        window_power += w * w;
        *b = Complex::new((v - mean) * w, 0.0);
    }
    FftPlanner::new()
        .plan_fft_forward(size)
        .process(&mut buffer);
    let df = 1.0 / (size as f64 * dt);
    let scale = 2.0 * dt / window_power;
    buffer
        .iter()
        .take(size / 2)
        .enumerate()
        .map(|(k, c)| (k as f64 * df, c.norm_sqr() * scale))
        .take_while(|(f, _)| *f <= 50.0)
        .collect()
}

/// The frequency of the highest PSD value inside `band`, Hz, refined by a parabola through
/// the peak and its neighbours; `None` if the band holds no power.
pub fn peak(spectrum: &[(f64, f64)], band: (f64, f64)) -> Option<f64> {
    let (k, &(f, p)) = spectrum
        .iter()
        .enumerate()
        .filter(|(_, (f, _))| (band.0..=band.1).contains(f))
        .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))?;
    if p <= 0.0 || p.is_nan() {
        return None;
    }
    match (spectrum.get(k.wrapping_sub(1)), spectrum.get(k + 1)) {
        (Some(&(_, left)), Some(&(f_right, right))) => {
            let df = f_right - f;
            let curvature = left - 2.0 * p + right;
            let offset = if curvature < 0.0 {
                0.5 * (left - right) / curvature
            } else {
                0.0
            };
            Some(f + offset.clamp(-0.5, 0.5) * df)
        }
        _ => Some(f),
    }
}
