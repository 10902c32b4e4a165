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

/// Bounds of Θ: table 3.3 ([`Bounds::table_3_3`]) for the thesis's own trajectory, table 3.3's
/// widths about Θ0 for a fitted one ([`Bounds::around`]).
///
/// Why about Θ0: table 3.3 bounds φ absolutely, to [0, 0.24] s, which holds the thesis's
/// φ0 = 0.195 s; a fitted φ0 is the time offset of joint 2 in (−T/2, T/2], and no wrap by whole
/// periods brings every φ0 into a 0.24 s window of a ~0.5 s period. Likewise T ∈ [0.4, 0.6] s
/// would not hold a demonstration at 1.5 Hz. Around Θ0 every fitted trajectory's study can
/// revisit Θ0, and a demonstration at 2 Hz (T0 = 0.5 s) gets table 3.3's T bounds exactly.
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

impl Bounds {
    /// Table 3.3 as printed: A ∈ [0.8, 1.2], d ∈ [−0.1, 0.1] rad, T ∈ [0.4, 0.6] s,
    /// φ ∈ [0, 0.24] s.
    pub fn table_3_3() -> Self {
        Self {
            A1: [0.8, 1.2],
            A2: [0.8, 1.2],
            d1: [-0.1, 0.1],
            d2: [-0.1, 0.1],
            omega: [2.0 * PI / 0.6, 2.0 * PI / 0.4],
            phi: [0.0, 0.24],
        }
    }

    /// Table 3.3's widths centred on `theta0`: A0 ± 0.2, d0 ± 0.1 rad, T0 ± 0.1 s (at most
    /// down to T0 / 2) and φ0 ± 0.12 s.
    pub fn around(theta0: &Theta) -> Self {
        let period = 2.0 * PI / theta0.omega;
        let t = [(period - 0.1).max(period / 2.0), period + 0.1];
        let pm = |centre: f64, half: f64| [centre - half, centre + half];
        Self {
            A1: pm(theta0.A1, 0.2),
            A2: pm(theta0.A2, 0.2),
            d1: pm(theta0.d1, 0.1),
            d2: pm(theta0.d2, 0.1),
            omega: [2.0 * PI / t[1], 2.0 * PI / t[0]],
            phi: pm(theta0.phi, 0.12),
        }
    }

    /// The bounds as (name, [low, high]) in Θ's order.
    pub fn named(&self) -> [(&'static str, [f64; 2]); 6] {
        [
            ("A1", self.A1),
            ("A2", self.A2),
            ("d1", self.d1),
            ("d2", self.d2),
            ("omega", self.omega),
            ("phi", self.phi),
        ]
    }
}

impl Theta {
    /// Sets the parameter called `name` (A1, A2, d1, d2, omega, phi) to `value`; `None` for a
    /// name Θ does not have.
    pub fn set(&mut self, name: &str, value: f64) -> Option<()> {
        let slot = match name {
            "A1" => &mut self.A1,
            "A2" => &mut self.A2,
            "d1" => &mut self.d1,
            "d2" => &mut self.d2,
            "omega" => &mut self.omega,
            "phi" => &mut self.phi,
            _ => return None,
        };
        *slot = value;
        Some(())
    }

    /// Θ as (name, value) in its order.
    pub fn named(&self) -> [(&'static str, f64); 6] {
        [
            ("A1", self.A1),
            ("A2", self.A2),
            ("d1", self.d1),
            ("d2", self.d2),
            ("omega", self.omega),
            ("phi", self.phi),
        ]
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
    /// A value that cannot be played: a bound that is no interval, Θ outside its bounds, a
    /// series of the wrong shape.
    #[error("{path}: {key}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// The key, e.g. `theta.phi` or `bounds.omega`.
        key: String,
        /// What is wrong.
        message: String,
    },
}

/// The built-in trajectories, by name (`telerun replay thesis`).
pub const BUILTIN: &[&str] = &["thesis"];

impl Trajectory {
    /// The trajectory of a fit, Θ at Θ0 within [`Bounds::around`] it; `v0` the
    /// demonstration's velocity, if known.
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
        let theta = Theta {
            A1: 1.0,
            A2: 1.0,
            d1: 0.0,
            d2: 0.0,
            omega: fit.omega0,
            phi: fit.phi0,
        };
        Self {
            format: FORMAT.into(),
            omega0: fit.omega0,
            phi0: fit.phi0,
            order: fit.channels.first().map_or(0, |c| c.series.a.len()),
            joints,
            theta,
            bounds: Bounds::around(&theta),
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
        let joint = |channel: &str, a0: f64, a: [f64; 4], b: [f64; 4]| Joint {
            channel: channel.into(),
            a0: -a0,
            a: a.iter().map(|v| -v).collect(),
            b: b.iter().map(|v| -v).collect(),
        };
        let omega0 = 2.0 * PI * 2.038;
        let phi0 = 0.195;
        Self {
            format: FORMAT.into(),
            omega0,
            phi0,
            order: 4,
            joints: vec![
                joint(
                    "q_da_1",
                    0.3905,
                    [-0.1963, -0.07066, -0.03269, -0.01268],
                    [0.03698, -0.005418, -0.004374, -0.003078],
                ),
                joint(
                    "q_da_2",
                    -0.1428,
                    [-0.3334, 0.07895, -0.02601, 0.006339],
                    [0.0117, -0.03212, 0.01959, -0.007807],
                ),
            ],
            theta: Theta {
                A1: 1.0,
                A2: 1.0,
                d1: 0.0,
                d2: 0.0,
                omega: omega0,
                phi: phi0,
            },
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
        let trajectory: Self =
            serde_json::from_value(value).map_err(|e| TrajectoryError::Parse {
                path: name.clone(),
                message: e.to_string(),
            })?;
        trajectory
            .validate()
            .map_err(|(key, message)| TrajectoryError::Invalid {
                path: name,
                key,
                message,
            })?;
        Ok(trajectory)
    }

    /// The checks a trajectory passes before it is played: two joints with series of the
    /// file's order, finite values, bounds that are intervals (ω's positive), Θ inside them.
    /// The error names the key.
    pub fn validate(&self) -> Result<(), (String, String)> {
        if self.joints.len() != 2 {
            return Err((
                "joints".into(),
                format!(
                    "{} series; two are played (joint 1, joint 2)",
                    self.joints.len()
                ),
            ));
        }
        for (j, joint) in self.joints.iter().enumerate() {
            let key = format!("joints[{j}]");
            if joint.a.len() != self.order || joint.b.len() != self.order {
                return Err((
                    key,
                    format!(
                        "{} and {} coefficients where the order is {}",
                        joint.a.len(),
                        joint.b.len(),
                        self.order
                    ),
                ));
            }
            let values = std::iter::once(joint.a0).chain(joint.a.iter().chain(&joint.b).copied());
            if values.clone().any(|v| !v.is_finite()) {
                return Err((key, "a coefficient is not finite".into()));
            }
        }
        for ((name, [low, high]), (_, value)) in self.bounds.named().iter().zip(self.theta.named())
        {
            let positive = *name != "omega" || *low > 0.0;
            if !(low.is_finite() && high.is_finite() && low < high && positive) {
                return Err((
                    format!("bounds.{name}"),
                    format!(
                        "[{low}, {high}] is not a finite, non-empty interval{}",
                        if *name == "omega" {
                            " of positive frequencies"
                        } else {
                            ""
                        }
                    ),
                ));
            }
            if !(value.is_finite() && (*low..=*high).contains(&value)) {
                return Err((
                    format!("theta.{name}"),
                    format!("{value} lies outside its bounds [{low}, {high}]"),
                ));
            }
        }
        Ok(())
    }

    /// Eq. 3.8: both joints' targets at time `t` for `theta`.
    pub fn eval(&self, t: f64, theta: &Theta) -> [f64; 2] {
        let at = |j: &Joint, s: f64| value(j.a0, &j.a, &j.b, t, theta.omega, s);
        let f1 = at(&self.joints[0], 0.0);
        let f2 = at(&self.joints[1], theta.phi);
        [theta.A1 * f1 + theta.d1, theta.A2 * f2 + theta.d2]
    }
}
