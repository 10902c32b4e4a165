//! Fitting a periodic gait to a demonstration (thesis 3.3.3, eq. 3.7):
//!
//! 1. the power spectral density of each channel ([`psd`]); its peak seeds
//! 2. a least-squares sine fit per channel ([`sine`]): ω0 is the mean of the fitted
//!    frequencies weighted by the sines' squared amplitudes, the phase s_j0 of each channel
//!    its time offset against channel 1. Every fit starts from the gait's fundamental
//!    ([`sine::fundamental`]): the most prominent peak, or the lowest other one of which it is
//!    the 2nd–4th harmonic on a channel that moves at least a quarter as much (a joint may
//!    barely move with the gait, or move twice per step, like the hopper's hip when it hops).
//!    The thesis takes the plain mean of its two joints' frequencies, which "differed only
//!    slightly"; weighting by A² gives nearly that there, and it is the minimum-variance one
//!    (a sine's frequency estimate has variance ∝ σ²/A²), so a joint that barely moves, whose
//!    fitted ω is noise, no longer pulls ω0 (a page drag fitted 1.87 Hz for 2 Hz);
//! 3. the steady window (the start-up skipped) and the mean signal over its whole periods
//!    with its spread ([`periods`]);
//! 4. a Fourier series of order n per channel, fitted by least squares at ω0 to the mean
//!    signal ([`fourier`]), on the recording's own time axis, channel j in t + s_j0.
//!
//! The result ([`Fit`]) evaluated at ω0 and the phases reproduces the recording.
//!
//! A channel that holds still ([`sine::is_still`]: a quadruped's abduction when nothing moves
//! it sideways) has no rhythm: it is left out of the search for ω0 and the window, fitted as
//! its constant, and its phase is 0. The phases are then offsets against the first channel
//! that moves (channel 1 unless it holds still); at least one must move.

pub mod fourier;
pub mod periods;
pub mod psd;
pub mod sine;
pub mod trajectory;

use fourier::Series;

/// Why a recording could not be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// No channel to fit.
    #[error("no channel to fit")]
    NoChannels,
    /// Fewer samples than a fit needs.
    #[error("only {0} samples: a fit needs at least 64")]
    TooShort(usize),
    /// Time does not increase strictly.
    #[error("time does not increase at row {row}: t = {t} after {previous}")]
    NotIncreasing {
        /// 0-based data row.
        row: usize,
        /// The time there, s.
        t: f64,
        /// The time before it, s.
        previous: f64,
    },
    /// A value is NaN or infinite.
    #[error("channel `{channel}` is not finite at row {row}")]
    NonFinite {
        /// The channel.
        channel: String,
        /// 0-based data row.
        row: usize,
    },
    /// The signal has no periodic component in the searched band.
    #[error("no periodic component between {low_hz} and {high_hz} Hz in `{channel}`")]
    NoPeak {
        /// The channel.
        channel: String,
        /// Band start, Hz.
        low_hz: f64,
        /// Band end, Hz.
        high_hz: f64,
    },
    /// The window holds too few whole periods to average.
    #[error("the window holds {found} whole periods of {period_s:.3} s; at least 3 are needed")]
    TooFewPeriods {
        /// Whole periods found.
        found: usize,
        /// The period, s.
        period_s: f64,
    },
    /// The window asked for holds no samples: empty, or wholly outside the recording.
    #[error("window [{from}, {to}] s holds no samples of the recording [{start}, {end}] s")]
    BadWindow {
        /// Asked start, s.
        from: f64,
        /// Asked end, s.
        to: f64,
        /// Recording start, s.
        start: f64,
        /// Recording end, s.
        end: f64,
    },
}

/// One channel's part of a fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelFit {
    /// The channel's name.
    pub name: String,
    /// Step 2: the channel's own sine fit.
    pub sine: sine::Sine,
    /// Step 3: the mean over the window's whole periods (on `periods::PHASES` points per
    /// period) and its standard deviation.
    pub mean: Vec<f64>,
    /// The spread of `mean`.
    pub spread: Vec<f64>,
    /// Step 4: the Fourier series, in t + s_j0 (t for channel 1).
    pub series: Series,
    /// RMS of series − mean signal.
    pub rmse_mean: f64,
    /// RMS of series − recording over the window.
    pub rmse_raw: f64,
}

/// The fitted gait.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// ω0, rad/s.
    pub omega0: f64,
    /// s_j0, s: each channel's time offset against channel 1 (the first 0).
    pub phases: Vec<f64>,
    /// The window the fit used, s.
    pub window: (f64, f64),
    /// Whole periods in it.
    pub periods: usize,
    /// Per channel.
    pub channels: Vec<ChannelFit>,
    /// The PSD of channel 1 (frequency Hz, power) for plots.
    pub psd: Vec<(f64, f64)>,
}

/// Checks that there is a channel, `t` increases strictly and every value is finite.
pub fn validate(t: &[f64], channels: &[(&str, &[f64])]) -> Result<(), FitError> {
    if channels.is_empty() {
        return Err(FitError::NoChannels);
    }
    if t.len() < 64 {
        return Err(FitError::TooShort(t.len()));
    }
    for (name, y) in std::iter::once(("t", t)).chain(channels.iter().copied()) {
        if let Some(row) = y.iter().position(|v| !v.is_finite()) {
            return Err(FitError::NonFinite {
                channel: name.to_string(),
                row,
            });
        }
    }
    for (row, pair) in t.windows(2).enumerate() {
        if pair[1] <= pair[0] {
            return Err(FitError::NotIncreasing {
                row: row + 1,
                t: pair[1],
                previous: pair[0],
            });
        }
    }
    Ok(())
}

/// The four steps on one or more channels; `window` as given (clipped to the recording), or
/// found automatically; `order` of the Fourier series.
pub fn fit(
    t: &[f64],
    channels: &[(&str, &[f64])],
    window: Option<(f64, f64)>,
    order: usize,
) -> Result<Fit, FitError> {
    validate(t, channels)?;
    let (start, end) = (t[0], t[t.len() - 1]);
    let still: Vec<bool> = channels.iter().map(|(_, y)| sine::is_still(y)).collect();
    // The phases' reference: the first channel that moves (none moving: channel 1's error).
    let reference = still.iter().position(|s| !s).unwrap_or(0);
    let moving: Vec<usize> = (0..channels.len()).filter(|&k| !still[k]).collect();
    let moving = if moving.is_empty() { vec![0] } else { moving };
    // The spectra's peaks over everything give the period the window search needs, on the
    // channel that shows the rhythm best.
    let overall = moving
        .iter()
        .map(|&k| Ok(sine::dominant(t, channels[k].1, channels[k].0)?.0))
        .collect::<Result<Vec<_>, FitError>>()?;
    let (rough, lead) = sine::fundamental(&overall);
    let lead = moving[lead];
    let (from, to) = match window {
        // A window reaching past an end of the recording is clipped to it; one holding no
        // samples is an error.
        Some((from, to)) => {
            let (from_c, to_c) = (from.max(start), to.min(end));
            if !(from < to && from_c < to_c) {
                return Err(FitError::BadWindow {
                    from,
                    to,
                    start,
                    end,
                });
            }
            (from_c, to_c)
        }
        None => periods::steady_window(t, channels[lead].1, 1.0 / rough),
    };
    let range = periods::index_range(t, from, to);
    let tw = &t[range.clone()];
    let mut peaks = vec![None; channels.len()];
    let mut psd = Vec::new();
    for &k in &moving {
        let (name, y) = channels[k];
        let (peak, spectrum) = sine::dominant(tw, &y[range.clone()], name)?;
        if k == reference {
            psd = spectrum;
        }
        peaks[k] = Some(peak);
    }
    let (base, _) = sine::fundamental(&peaks.iter().flatten().copied().collect::<Vec<_>>());
    // A channel whose own peak is not the fundamental starts from the fundamental; a still
    // one is its constant.
    let sines: Vec<sine::Sine> = channels
        .iter()
        .zip(&peaks)
        .map(|((_, y), peak)| match peak {
            Some(peak) => {
                let seed = if (peak.hz / base - 1.0).abs() <= 0.05 {
                    peak.hz
                } else {
                    base
                };
                sine::fit_channel(tw, &y[range.clone()], seed)
            }
            None => sine::Sine {
                omega: 2.0 * std::f64::consts::PI * base,
                amplitude: 0.0,
                phase: 0.0,
                offset: y[range.start],
            },
        })
        .collect();
    let omega0 = weighted_frequency(&sines);
    let phases: Vec<f64> = sines
        .iter()
        .enumerate()
        .map(|(k, s)| {
            if k == reference || still[k] {
                0.0
            } else {
                sine::time_offset(&sines[reference], s, omega0)
            }
        })
        .collect();
    let period = 2.0 * std::f64::consts::PI / omega0;
    let whole = ((to - from) / period + 1e-9).floor() as usize;
    if whole < 3 {
        return Err(FitError::TooFewPeriods {
            found: whole,
            period_s: period,
        });
    }
    // Whole periods ending at the window's end.
    let first = to - whole as f64 * period;
    let mut fitted = Vec::new();
    for (((name, y), sine), shift) in channels.iter().zip(sines).zip(phases.iter().copied()) {
        let (mean, spread) = periods::mean_over_periods(t, y, first, period, whole);
        let series = fourier::fit_mean(&mean, first, period, shift, order);
        let rmse_mean = periods::rms(mean.iter().enumerate().map(|(i, m)| {
            let tau = first + period * i as f64 / mean.len() as f64;
            series.eval(tau, omega0, shift) - m
        }));
        let rmse_raw = periods::rms(
            t[range.clone()]
                .iter()
                .zip(&y[range.clone()])
                .filter(|(ti, _)| **ti >= first)
                .map(|(ti, yi)| series.eval(*ti, omega0, shift) - yi),
        );
        fitted.push(ChannelFit {
            name: (*name).to_string(),
            sine,
            mean,
            spread,
            series,
            rmse_mean,
            rmse_raw,
        });
    }
    Ok(Fit {
        omega0,
        phases,
        window: (first, to),
        periods: whole,
        channels: fitted,
        psd,
    })
}

/// ω0 from the channels' sines: the mean of their ω weighted by A² (see the module doc),
/// the plain mean if none moves at all.
fn weighted_frequency(sines: &[sine::Sine]) -> f64 {
    let weight: f64 = sines.iter().map(|s| s.amplitude * s.amplitude).sum();
    if weight > 0.0 {
        sines
            .iter()
            .map(|s| s.amplitude * s.amplitude * s.omega)
            .sum::<f64>()
            / weight
    } else {
        sines.iter().map(|s| s.omega).sum::<f64>() / sines.len() as f64
    }
}
