//! The trajectory file (`telerun.trajectory/1`, JSON) and the gait it describes (eq. 3.8):
//!
//! traj_j(t, Θ) = A_j · f_j(t; ω, s_j) + d_j, with f_j eq. 3.7's series, s_1 = 0, s_2 = φ and
//! Θ = {A1, A2, d1, d2, ω, φ}. At Θ0 = {1, 1, 0, 0, ω0, φ0} it reproduces the recording on the
//! recording's own time axis.
//!
//! ```json
//! {"format": "telerun.trajectory/1", "omega0": 12.8, "phi0": 0.06, "order": 4,
//!  "joints": [{"channel": "q_da_1", "a0": 0.39, "a": [..4], "b": [..4]}, {…}],
//!  "theta": {"A1": 1, "A2": 1, "d1": 0, "d2": 0, "omega": 12.8, "phi": 0.06},
//!  "bounds": {"A1": [0.8, 1.2], …, "omega": [10.47, 15.71], "phi": [0, 0.24]},
//!  "fit": {"periods": 52, "window": [4.5, 30.0], "rmse_mean": [..], "rmse_raw": [..]},
//!  "source": {"recording": "…csv", "channels": ["q_da_1", "q_da_2"], "v0_m_s": 0.35}}
//! ```

use std::f64::consts::PI;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::fourier::value;
use super::Fit;

/// The format tag.
pub const FORMAT: &str = "telerun.trajectory/1";

/// One joint's series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joint {
    /// The recording's channel it was fitted to.
    pub channel: String,
    /// a0.
    pub a0: f64,
    /// a_1 … a_n.
    pub a: Vec<f64>,
    /// b_1 … b_n.
    pub b: Vec<f64>,
}

/// Θ = {A1, A2, d1, d2, ω, φ} (eq. 3.8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct Theta {
    /// Gain on joint 1.
    pub A1: f64,
    /// Gain on joint 2.
    pub A2: f64,
    /// Offset of joint 1, rad.
    pub d1: f64,
    /// Offset of joint 2, rad.
    pub d2: f64,
    /// Base frequency, rad/s.
    pub omega: f64,
    /// Phase of joint 2, s.
    pub phi: f64,
}

/// Bounds of Θ (table 3.3 by default; ω from the period bounds 0.4–0.6 s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct Bounds {
    /// [low, high] of A1.
    pub A1: [f64; 2],
    /// [low, high] of A2.
    pub A2: [f64; 2],
    /// [low, high] of d1, rad.
    pub d1: [f64; 2],
    /// [low, high] of d2, rad.
    pub d2: [f64; 2],
    /// [low, high] of ω, rad/s.
    pub omega: [f64; 2],
    /// [low, high] of φ, s.
    pub phi: [f64; 2],
}

impl Default for Bounds {
    /// Table 3.3.
    fn default() -> Self {
        Self {
            A1: [0.8, 1.2],
            A2: [0.8, 1.2],
            d1: [-0.1, 0.1],
            d2: [-0.1, 0.1],
            omega: [2.0 * PI / 0.6, 2.0 * PI / 0.4],
            phi: [0.0, 0.24],
        }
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
    /// φ0, s.
    pub phi0: f64,
    /// Order of the series.
    pub order: usize,
    /// Joint 1, joint 2.
    pub joints: Vec<Joint>,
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
    #[error("{path}: cannot read: {error}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        error: std::io::Error,
    },
    /// Not JSON, or not this schema.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// Another format or version.
    #[error("{path}: format `{found}` is not `{FORMAT}`")]
    Format {
        /// The file.
        path: String,
        /// What it says it is.
        found: String,
    },
}

impl Trajectory {
    /// The trajectory of a fit, Θ at Θ0; `v0` the demonstration's velocity, if known.
    pub fn from_fit(fit: &Fit, recording: &str, v0: Option<f64>) -> Self {
        let joints = fit
            .channels
            .iter()
            .map(|c| Joint {
                channel: c.name.clone(),
                a0: c.series.a0,
                a: c.series.a.clone(),
                b: c.series.b.clone(),
            })
            .collect();
        Self {
            format: FORMAT.into(),
            omega0: fit.omega0,
            phi0: fit.phi0,
            order: fit.channels.first().map_or(0, |c| c.series.a.len()),
            joints,
            theta: Theta {
                A1: 1.0,
                A2: 1.0,
                d1: 0.0,
                d2: 0.0,
                omega: fit.omega0,
                phi: fit.phi0,
            },
            bounds: Bounds::default(),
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

    /// Reads and checks a trajectory file.
    pub fn load(path: &Path) -> Result<Self, TrajectoryError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| TrajectoryError::Io {
            path: name.clone(),
            error,
        })?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| TrajectoryError::Parse {
                path: name.clone(),
                message: e.to_string(),
            })?;
        let found = value["format"].as_str().unwrap_or("(none)");
        if found != FORMAT {
            return Err(TrajectoryError::Format {
                path: name,
                found: found.to_string(),
            });
        }
        serde_json::from_value(value).map_err(|e| TrajectoryError::Parse {
            path: name,
            message: e.to_string(),
        })
    }

    /// Eq. 3.8: both joints' targets at time `t` for `theta`.
    pub fn eval(&self, t: f64, theta: &Theta) -> [f64; 2] {
        let at = |j: &Joint, s: f64| value(j.a0, &j.a, &j.b, t, theta.omega, s);
        let f1 = at(&self.joints[0], 0.0);
        let f2 = at(&self.joints[1], theta.phi);
        [theta.A1 * f1 + theta.d1, theta.A2 * f2 + theta.d2]
    }
}
