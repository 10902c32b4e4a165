//! The trajectory file (`telerun.trajectory/2`, JSON; `/1` is still read) and the gait it
//! describes, eq. 3.8 generalised from the hopper's two joints to any number of channels:
//!
//! traj_j(t, Θ) = A_j · f_j(t; ω, s_j) + d_j, with f_j eq. 3.7's series, s_1 = 0 (channel 1 is
//! the time reference) and s_j = φ_j. Θ = {A_1…A_n, d_1…d_n, ω, φ_2…φ_n}: 3n parameters, the
//! thesis's six {A1, A2, d1, d2, ω, φ} for the hopper's n = 2 (φ is φ_2 and may be written so).
//! At Θ0 = {1…, 0…, ω0, φ0…} it reproduces the recording on the recording's own time axis.
//!
//! Each channel names the robot joint it drives (1-based, `joint`); a joint no channel drives
//! is the replay's to fill (a biped's ankles: eq. 4.1/4.2). A channel may also name
//! `mirrors`, `[{"joint": 10, "sign": -1}]`: joints that play its series (with its Θ) times
//! the sign, as a quadruped's leg pair does, one device driving both legs alike and the
//! abductions mirrored; the field is left out when there are none, so files without it read
//! as before.
//!
//! ```json
//! {"format": "telerun.trajectory/2", "omega0": 12.8, "order": 4,
//!  "channels": [{"channel": "q_da_1", "joint": 1, "a0": 0.39, "a": [..4], "b": [..4]}, {…}],
//!  "theta": {"omega": 12.8, "gain": [1, 1], "offset": [0, 0], "phase": [0, 0.06]},
//!  "bounds": {"omega": [10.47, 15.71], "gain": [[0.8, 1.2], [0.8, 1.2]],
//!             "offset": [[-0.1, 0.1], [-0.1, 0.1]], "phase": [[0, 0], [-0.06, 0.18]]},
//!  "fit": {"periods": 52, "window": [4.5, 30.0], "rmse_mean": [..], "rmse_raw": [..]},
//!  "source": {"recording": "…csv", "channels": ["q_da_1", "q_da_2"], "v0_m_s": 0.35}}
//! ```
//!
//! `phase[0]` is channel 1's and always 0 with bounds [0, 0]. Version 1 had two `joints`, Θ as
//! `{"A1", "A2", "d1", "d2", "omega", "phi"}`, bounds alike and a `phi0`; it is read as the
//! same gait (joints 1 and 2) and written as version 2.

use std::f64::consts::PI;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::fourier::value;
use super::Fit;

/// The format tag written.
pub const FORMAT: &str = "telerun.trajectory/2";

/// The first version's tag, still read.
pub const FORMAT_1: &str = "telerun.trajectory/1";

/// One channel's series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Channel {
    /// The recording's channel it was fitted to.
    pub channel: String,
    /// The robot joint it drives, from 1.
    pub joint: usize,
    /// a0.
    pub a0: f64,
    /// a_1 … a_n.
    pub a: Vec<f64>,
    /// b_1 … b_n.
    pub b: Vec<f64>,
    /// Other joints that play this channel's series too, each times its sign: a quadruped's
    /// leg pair, whose two legs a device drives alike (the abductions mirrored, −1). Absent
    /// from the file when there are none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mirrors: Vec<Mirror>,
}

/// A joint that plays another's series, times `sign`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mirror {
    /// The joint, from 1.
    pub joint: usize,
    /// +1, or −1 for a mirrored one.
    pub sign: f64,
}

/// Θ (eq. 3.8, per channel): a common ω, and a gain, an offset and a phase per channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Theta {
    /// Base frequency ω, rad/s.
    pub omega: f64,
    /// A_j, the gain of each channel.
    pub gain: Vec<f64>,
    /// d_j, the offset of each channel, rad.
    pub offset: Vec<f64>,
    /// s_j, the phase of each channel, s (the first is 0: the time reference).
    pub phase: Vec<f64>,
}

/// Bounds of Θ, [low, high] per parameter: table 3.3 ([`Bounds::table_3_3`]) for the thesis's
/// own trajectory, table 3.3's widths about Θ0 for a fitted one ([`Bounds::around`]).
///
/// Why about Θ0: table 3.3 bounds φ absolutely, to [0, 0.24] s, which holds the thesis's
/// φ0 = 0.195 s; a fitted φ0 is a time offset in (−T/2, T/2], and no wrap by whole periods
/// brings every φ0 into a 0.24 s window of a ~0.5 s period. Likewise T ∈ [0.4, 0.6] s would not
/// hold a demonstration at 1.5 Hz. Around Θ0 every fitted trajectory's study can revisit Θ0,
/// and a demonstration at 2 Hz (T0 = 0.5 s) gets table 3.3's T bounds exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    /// ω's, rad/s.
    pub omega: [f64; 2],
    /// Each gain's.
    pub gain: Vec<[f64; 2]>,
    /// Each offset's, rad.
    pub offset: Vec<[f64; 2]>,
    /// Each phase's, s (the first [0, 0]).
    pub phase: Vec<[f64; 2]>,
}

impl Bounds {
    /// Table 3.3 as printed for two channels: A ∈ [0.8, 1.2], d ∈ [−0.1, 0.1] rad,
    /// T ∈ [0.4, 0.6] s, φ ∈ [0, 0.24] s.
    pub fn table_3_3() -> Self {
        Self {
            omega: [2.0 * PI / 0.6, 2.0 * PI / 0.4],
            gain: vec![[0.8, 1.2]; 2],
            offset: vec![[-0.1, 0.1]; 2],
            phase: vec![[0.0, 0.0], [0.0, 0.24]],
        }
    }

    /// Table 3.3's widths centred on `theta0`, per channel: A0 ± 0.2, d0 ± 0.1 rad,
    /// T0 ± 0.1 s (at most down to T0 / 2) and φ0 ± 0.12 s (channel 1's phase stays 0).
    pub fn around(theta0: &Theta) -> Self {
        let period = 2.0 * PI / theta0.omega;
        let t = [(period - 0.1).max(period / 2.0), period + 0.1];
        let pm = |half: f64| move |centre: &f64| [centre - half, centre + half];
        Self {
            omega: [2.0 * PI / t[1], 2.0 * PI / t[0]],
            gain: theta0.gain.iter().map(pm(0.2)).collect(),
            offset: theta0.offset.iter().map(pm(0.1)).collect(),
            phase: theta0
                .phase
                .iter()
                .enumerate()
                .map(|(j, p)| if j == 0 { [0.0, 0.0] } else { pm(0.12)(p) })
                .collect(),
        }
    }

    /// The bounds of the free parameters, in [`Theta::names`]' order.
    pub fn free(&self) -> Vec<[f64; 2]> {
        in_order(&self.gain, &self.offset, self.omega, &self.phase)
    }

    /// The number of channels the bounds are for, when they agree on it (gains, offsets and
    /// phases alike).
    pub fn channels(&self) -> Option<usize> {
        let n = self.gain.len();
        (self.offset.len() == n && self.phase.len() == n).then_some(n)
    }
}

/// Θ's free parameters in their order, from per-channel lists (a phase each, channel 1's not
/// free) and ω: A1…An, d1…dn, ω, φ2…φn.
fn in_order<T: Clone>(gain: &[T], offset: &[T], omega: T, phase: &[T]) -> Vec<T> {
    let mut out = Vec::with_capacity(3 * gain.len());
    out.extend_from_slice(gain);
    out.extend_from_slice(offset);
    out.push(omega);
    out.extend_from_slice(phase.get(1..).unwrap_or_default());
    out
}

impl Theta {
    /// Θ0 at `omega` with the phases `phase`, one per channel (channel 1's first, 0): gains 1,
    /// offsets 0.
    pub fn nominal(omega: f64, phase: Vec<f64>) -> Self {
        let n = phase.len();
        Self {
            omega,
            gain: vec![1.0; n],
            offset: vec![0.0; n],
            phase,
        }
    }

    /// The number of channels.
    pub fn channels(&self) -> usize {
        self.gain.len()
    }

    /// The free parameters' names: A1…An, d1…dn, omega, phi2…phin.
    pub fn names(&self) -> Vec<String> {
        let n = self.channels();
        let numbered = |prefix: &str| (1..=n).map(|j| format!("{prefix}{j}")).collect::<Vec<_>>();
        in_order(
            &numbered("A"),
            &numbered("d"),
            "omega".into(),
            &numbered("phi"),
        )
    }

    /// Where each free parameter stands in the trajectory file, in [`Theta::names`]' order:
    /// `gain[0]`, …, `offset[0]`, …, `omega`, `phase[1]`, …
    pub fn keys(&self) -> Vec<String> {
        let n = self.channels();
        let indexed = |list: &str| (0..n).map(|j| format!("{list}[{j}]")).collect::<Vec<_>>();
        in_order(
            &indexed("gain"),
            &indexed("offset"),
            "omega".into(),
            &indexed("phase"),
        )
    }

    /// The free parameters' values, in [`Theta::names`]' order.
    pub fn values(&self) -> Vec<f64> {
        in_order(&self.gain, &self.offset, self.omega, &self.phase)
    }

    /// Θ of `n` channels from its free parameters in [`Theta::names`]' order; `None` unless
    /// `values` holds 3n of them, n ≥ 1.
    pub fn from_values(n: usize, values: &[f64]) -> Option<Self> {
        if n == 0 || values.len() != 3 * n {
            return None;
        }
        Some(Self {
            gain: values[..n].to_vec(),
            offset: values[n..2 * n].to_vec(),
            omega: values[2 * n],
            phase: std::iter::once(0.0)
                .chain(values[2 * n + 1..].iter().copied())
                .collect(),
        })
    }

    /// Sets the parameter called `name` ([`Theta::names`]; `phi` is `phi2`) to `value`;
    /// `None` for a name Θ does not have.
    pub fn set(&mut self, name: &str, value: f64) -> Option<()> {
        // "A3" → index 2; phases start at 2 (channel 1's is no parameter).
        let index = |digits: &str, first: usize| {
            digits
                .parse::<usize>()
                .ok()
                .filter(|j| *j >= first)
                .map(|j| j - 1)
        };
        let slot = if name == "omega" {
            &mut self.omega
        } else if name == "phi" {
            self.phase.get_mut(1)?
        } else if let Some(d) = name.strip_prefix("phi") {
            self.phase.get_mut(index(d, 2)?)?
        } else if let Some(d) = name.strip_prefix('A') {
            self.gain.get_mut(index(d, 1)?)?
        } else if let Some(d) = name.strip_prefix('d') {
            self.offset.get_mut(index(d, 1)?)?
        } else {
            return None;
        };
        *slot = value;
        Some(())
    }
}

/// How well the series fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quality {
    /// Whole periods averaged.
    pub periods: usize,
    /// The window used, s.
    pub window: [f64; 2],
    /// RMS of series − mean signal per joint, rad.
    pub rmse_mean: Vec<f64>,
    /// RMS of series − recording per joint, rad.
    pub rmse_raw: Vec<f64>,
}

/// Where the trajectory came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Source {
    /// The recording's path.
    pub recording: String,
    /// The channels fitted.
    pub channels: Vec<String>,
    /// The demonstration's mean forward velocity over the fit window, m/s (v0 of eq. 3.10),
    /// when the recording has `base_x`.
    pub v0_m_s: Option<f64>,
}

/// A trajectory file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    /// [`FORMAT`].
    pub format: String,
    /// ω0, rad/s.
    pub omega0: f64,
    /// The fitted phases s_j0, s (channel 1's 0).
    pub phase0: Vec<f64>,
    /// Order of the series.
    pub order: usize,
    /// The channels, channel 1 the time reference.
    pub channels: Vec<Channel>,
    /// Θ to play.
    pub theta: Theta,
    /// Θ's bounds.
    pub bounds: Bounds,
    /// Fit quality.
    pub fit: Quality,
    /// Provenance.
    pub source: Source,
}

/// Why a trajectory file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// Unreadable file.
    #[error("{path}: cannot read: {error}", path = path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The error.
        error: std::io::Error,
    },
    /// Not JSON, or not this schema.
    #[error("{path}: {message}", path = path.display())]
    Parse {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Another format or version.
    #[error("{path}: format `{found}` is neither `{FORMAT}` nor `{FORMAT_1}`", path = path.display())]
    Format {
        /// The file.
        path: std::path::PathBuf,
        /// What it says it is.
        found: String,
    },
    /// A value that cannot be played: a bound that is no interval, Θ outside its bounds, a
    /// series of the wrong shape, a joint driven twice.
    #[error("{path}: {key}: {message}", path = path.display())]
    Invalid {
        /// The file.
        path: std::path::PathBuf,
        /// The key, e.g. `theta.phase[1]` or `bounds.omega`.
        key: String,
        /// What is wrong.
        message: String,
    },
}

/// The built-in trajectories, by name (`telerun replay thesis`).
pub const BUILTIN: &[&str] = &["thesis"];

/// The most channels a trajectory has: one per joint of the largest robot.
pub const MAX_CHANNELS: usize = crate::robot::MAX_JOINTS;

/// The joint a recording's channel drives: the number ending its name (`q_da_4` → 4), else
/// its place among the channels fitted (from 1).
pub fn joint_of(channel: &str, place: usize) -> usize {
    channel
        .rsplit('_')
        .next()
        .and_then(|n| n.parse().ok())
        .filter(|j| (1..=MAX_CHANNELS).contains(j))
        .unwrap_or(place + 1)
}

impl Trajectory {
    /// The trajectory of a fit, Θ at Θ0 within [`Bounds::around`] it; `v0` the
    /// demonstration's velocity, if known.
    pub fn from_fit(fit: &Fit, recording: &str, v0: Option<f64>) -> Self {
        let channels = fit
            .channels
            .iter()
            .enumerate()
            .map(|(k, c)| Channel {
                channel: c.name.clone(),
                joint: joint_of(&c.name, k),
                a0: c.series.a0,
                a: c.series.a.clone(),
                b: c.series.b.clone(),
                mirrors: Vec::new(),
            })
            .collect();
        let theta = Theta::nominal(fit.omega0, fit.phases.clone());
        Self {
            format: FORMAT.into(),
            omega0: fit.omega0,
            phase0: fit.phases.clone(),
            order: fit.channels.first().map_or(0, |c| c.series.a.len()),
            channels,
            bounds: Bounds::around(&theta),
            theta,
            fit: Quality {
                periods: fit.periods,
                window: [fit.window.0, fit.window.1],
                rmse_mean: fit.channels.iter().map(|c| c.rmse_mean).collect(),
                rmse_raw: fit.channels.iter().map(|c| c.rmse_raw).collect(),
            },
            source: Source {
                recording: recording.into(),
                channels: fit.channels.iter().map(|c| c.name.clone()).collect(),
                v0_m_s: v0,
            },
        }
    }

    /// The thesis's own demonstrated gait: appendix B's fourth-order series of q_da,1 and
    /// q_da,2 (MATLAB's `fourier4`, in our convention: every coefficient negated, see
    /// [`crate::kinematics::thesis`]) at table 3.4's Θ0 (ω0 = 2π · 2.038 rad/s, φ0 = 0.195 s),
    /// within table 3.3's bounds, v0 = 0.6268 m/s (table 3.5, Θ0 with the old foot tip).
    pub fn thesis() -> Self {
        let channel = |channel: &str, joint: usize, a0: f64, a: [f64; 4], b: [f64; 4]| Channel {
            channel: channel.into(),
            joint,
            a0: -a0,
            a: a.iter().map(|v| -v).collect(),
            b: b.iter().map(|v| -v).collect(),
            mirrors: Vec::new(),
        };
        let omega0 = 2.0 * PI * 2.038;
        let phase0 = vec![0.0, 0.195];
        Self {
            format: FORMAT.into(),
            omega0,
            phase0: phase0.clone(),
            order: 4,
            channels: vec![
                channel(
                    "q_da_1",
                    1,
                    0.3905,
                    [-0.1963, -0.07066, -0.03269, -0.01268],
                    [0.03698, -0.005418, -0.004374, -0.003078],
                ),
                channel(
                    "q_da_2",
                    2,
                    -0.1428,
                    [-0.3334, 0.07895, -0.02601, 0.006339],
                    [0.0117, -0.03212, 0.01959, -0.007807],
                ),
            ],
            theta: Theta::nominal(omega0, phase0),
            bounds: Bounds::table_3_3(),
            fit: Quality {
                periods: 23,
                window: [0.0, 0.0],
                rmse_mean: Vec::new(),
                rmse_raw: Vec::new(),
            },
            source: Source {
                recording: "thesis appendix B".into(),
                channels: vec!["q_da_1".into(), "q_da_2".into()],
                v0_m_s: Some(0.6268),
            },
        }
    }

    /// A trajectory file, or a built-in trajectory by name ([`BUILTIN`]) where no such file
    /// exists.
    pub fn open(name_or_path: &Path) -> Result<Self, TrajectoryError> {
        if !name_or_path.exists() && name_or_path.as_os_str() == "thesis" {
            return Ok(Self::thesis());
        }
        Self::load(name_or_path)
    }

    /// Reads and checks a trajectory file of either version.
    pub fn load(path: &Path) -> Result<Self, TrajectoryError> {
        let name = path.to_path_buf();
        let text = std::fs::read_to_string(path).map_err(|error| TrajectoryError::Io {
            path: name.clone(),
            error,
        })?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| TrajectoryError::Parse {
                path: name.clone(),
                message: e.to_string(),
            })?;
        let parse = |e: serde_json::Error| TrajectoryError::Parse {
            path: name.clone(),
            message: e.to_string(),
        };
        let trajectory: Self = match value["format"].as_str().unwrap_or("(none)") {
            FORMAT => serde_json::from_value(value).map_err(parse)?,
            FORMAT_1 => {
                // Its tag read, the rest is version 1's schema.
                let mut fields = value;
                if let Some(object) = fields.as_object_mut() {
                    object.remove("format");
                }
                serde_json::from_value::<version1::Trajectory>(fields)
                    .map_err(parse)?
                    .into()
            }
            found => {
                return Err(TrajectoryError::Format {
                    path: name,
                    found: found.to_string(),
                })
            }
        };
        trajectory
            .validate()
            .map_err(|(key, message)| TrajectoryError::Invalid {
                path: name,
                key,
                message,
            })?;
        Ok(trajectory)
    }

    /// The joints the channels drive, 0-based, in channel order.
    pub fn joints(&self) -> impl Iterator<Item = usize> + '_ {
        self.channels.iter().map(|c| c.joint - 1)
    }

    /// The checks a trajectory passes before it is played: 1 to [`MAX_CHANNELS`] channels
    /// on distinct joints with series of the file's order, finite values, Θ and bounds with a
    /// value per channel, bounds that are intervals (ω's positive), channel 1's phase 0, Θ
    /// inside the bounds. The error names the key.
    pub fn validate(&self) -> Result<(), (String, String)> {
        let n = self.channels.len();
        if !(1..=MAX_CHANNELS).contains(&n) {
            return Err((
                "channels".into(),
                format!("{n} series; 1 to {MAX_CHANNELS} are played"),
            ));
        }
        for (j, channel) in self.channels.iter().enumerate() {
            let key = format!("channels[{j}]");
            if !(1..=MAX_CHANNELS).contains(&channel.joint) {
                return Err((
                    format!("{key}.joint"),
                    format!("{}: joints are numbered 1 to {MAX_CHANNELS}", channel.joint),
                ));
            }
            if self.channels[..j].iter().any(|c| c.joint == channel.joint) {
                return Err((
                    format!("{key}.joint"),
                    format!("joint {} is driven by two channels", channel.joint),
                ));
            }
            for (k, m) in channel.mirrors.iter().enumerate() {
                let key = format!("{key}.mirrors[{k}]");
                if !(1..=MAX_CHANNELS).contains(&m.joint) || !(m.sign == 1.0 || m.sign == -1.0) {
                    return Err((
                        key,
                        format!(
                            "joint {} times {}: joints are numbered 1 to {MAX_CHANNELS}, signs are 1 or -1",
                            m.joint, m.sign
                        ),
                    ));
                }
            }
            if channel.a.len() != self.order || channel.b.len() != self.order {
                return Err((
                    key,
                    format!(
                        "{} and {} coefficients where the order is {}",
                        channel.a.len(),
                        channel.b.len(),
                        self.order
                    ),
                ));
            }
            let values =
                std::iter::once(channel.a0).chain(channel.a.iter().chain(&channel.b).copied());
            if values.clone().any(|v| !v.is_finite()) {
                return Err((key, "a coefficient is not finite".into()));
            }
        }
        let driven: Vec<usize> = self.driven().collect();
        if let Some(k) = (0..driven.len()).find(|&k| driven[..k].contains(&driven[k])) {
            return Err((
                "channels".into(),
                format!(
                    "joint {} is driven twice (by a channel and a mirror)",
                    driven[k] + 1
                ),
            ));
        }
        let (t, b) = (&self.theta, &self.bounds);
        let lists = [
            ("gain", t.gain.len(), b.gain.len()),
            ("offset", t.offset.len(), b.offset.len()),
            ("phase", t.phase.len(), b.phase.len()),
        ];
        for (name, values, bounds) in lists {
            if values != n {
                return Err((
                    format!("theta.{name}"),
                    format!("{values} values for {n} channels"),
                ));
            }
            if bounds != n {
                return Err((
                    format!("bounds.{name}"),
                    format!("{bounds} bounds for {n} channels"),
                ));
            }
        }
        if t.phase[0] != 0.0 || b.phase[0] != [0.0, 0.0] {
            return Err((
                "theta.phase[0]".into(),
                "channel 1 is the time reference: its phase is 0, bounds [0, 0]".into(),
            ));
        }
        let names = t.names();
        for ((key, name), ([low, high], value)) in t
            .keys()
            .iter()
            .zip(&names)
            .zip(b.free().into_iter().zip(t.values()))
        {
            let positive = name != "omega" || low > 0.0;
            if !(low.is_finite() && high.is_finite() && low < high && positive) {
                return Err((
                    format!("bounds.{key}"),
                    format!(
                        "[{low}, {high}] ({name}) is not a finite, non-empty interval{}",
                        if name == "omega" {
                            " of positive frequencies"
                        } else {
                            ""
                        }
                    ),
                ));
            }
            if !(value.is_finite() && (low..=high).contains(&value)) {
                return Err((
                    format!("theta.{key}"),
                    format!("{value} ({name}) lies outside its bounds [{low}, {high}]"),
                ));
            }
        }
        Ok(())
    }

    /// Eq. 3.8: channel `j`'s target at time `t` for `theta`.
    pub fn value(&self, j: usize, t: f64, theta: &Theta) -> f64 {
        let c = &self.channels[j];
        theta.gain[j] * value(c.a0, &c.a, &c.b, t, theta.omega, theta.phase[j]) + theta.offset[j]
    }

    /// Eq. 3.8 for every channel at time `t`: each written into `targets` at its joint and
    /// its mirrors' (times their signs), the other joints left as they are.
    pub fn targets(&self, t: f64, theta: &Theta, targets: &mut [f64]) {
        for (j, channel) in self.channels.iter().enumerate() {
            let value = self.value(j, t, theta);
            targets[channel.joint - 1] = value;
            for m in &channel.mirrors {
                targets[m.joint - 1] = m.sign * value;
            }
        }
    }

    /// Every joint the trajectory drives, from 0: the channels' and their mirrors'.
    pub fn driven(&self) -> impl Iterator<Item = usize> + '_ {
        self.channels
            .iter()
            .flat_map(|c| std::iter::once(c.joint - 1).chain(c.mirrors.iter().map(|m| m.joint - 1)))
    }
}

/// Version 1 of the file: the hopper's two joints, Θ by name.
mod version1 {
    use serde::Deserialize;

    use super::{Bounds, Channel, Quality, Source, Theta, FORMAT};

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Joint {
        channel: String,
        a0: f64,
        a: Vec<f64>,
        b: Vec<f64>,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(non_snake_case)]
    pub struct Parameters<T> {
        A1: T,
        A2: T,
        d1: T,
        d2: T,
        omega: T,
        phi: T,
    }

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Trajectory {
        omega0: f64,
        phi0: f64,
        order: usize,
        joints: Vec<Joint>,
        theta: Parameters<f64>,
        bounds: Parameters<[f64; 2]>,
        fit: Quality,
        source: Source,
    }

    impl From<Trajectory> for super::Trajectory {
        fn from(v: Trajectory) -> Self {
            let (t, b) = (v.theta, v.bounds);
            Self {
                format: FORMAT.into(),
                omega0: v.omega0,
                phase0: vec![0.0, v.phi0],
                order: v.order,
                channels: v
                    .joints
                    .into_iter()
                    .enumerate()
                    .map(|(k, j)| Channel {
                        channel: j.channel,
                        joint: k + 1,
                        a0: j.a0,
                        a: j.a,
                        b: j.b,
                        mirrors: Vec::new(),
                    })
                    .collect(),
                theta: Theta {
                    omega: t.omega,
                    gain: vec![t.A1, t.A2],
                    offset: vec![t.d1, t.d2],
                    phase: vec![0.0, t.phi],
                },
                bounds: Bounds {
                    omega: b.omega,
                    gain: vec![b.A1, b.A2],
                    offset: vec![b.d1, b.d2],
                    phase: vec![[0.0, 0.0], b.phi],
                },
                fit: v.fit,
                source: v.source,
            }
        }
    }
}
