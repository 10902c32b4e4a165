//! A study on disk, in its output folder:
//!
//! - `study.json` (format `telerun.study/2`): the settings (objective, sampler, seed, start-up
//!   trials, trials, episode lengths, bounds, v0, the trajectory's path, the robot), so that
//!   `--resume DIR` needs nothing else. (Version 1 held the two-channel bounds of
//!   `telerun.trajectory/1`; such a study is refused, to be started again.)
//! - `study.csv`: one row per finished trial, in trial order, in the spirit of Optuna's
//!   `trials_dataframe`: `trial,state`, Θ's parameters by name (`A1,A2,d1,d2,omega,phi2` for
//!   two channels, see `Theta::names`), then `cost,cot,cot_v0,v_m_s,distance_m,time_s,
//!   energy_j,clearance_m,hops,step_length_m,cadence_per_min,double_support,slip_m,error`
//!   (empty cells for a failed trial's metrics), written and read by column name with the
//!   `csv` crate (RFC 4180: a cell with a comma, a quote or a line break is quoted). Values
//!   are written with Rust's shortest round-trip formatting, so a resumed study reads back the
//!   very Θ and costs it wrote. Each row is flushed as its trial ends: an interrupted study
//!   keeps every finished trial.

use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Objective, State, Trial};
use crate::fit::trajectory::{Bounds, Theta};
use crate::replay::Metrics;

/// The settings file's format.
pub const FORMAT: &str = "telerun.study/2";

/// The metrics' columns after Θ's, before `hops`.
const METRICS: [&str; 8] = [
    "cost",
    "cot",
    "cot_v0",
    "v_m_s",
    "distance_m",
    "time_s",
    "energy_j",
    "clearance_m",
];

/// The metrics' columns after `hops`, before `error`.
const GAIT: [&str; 4] = [
    "step_length_m",
    "cadence_per_min",
    "double_support",
    "slip_m",
];

/// The CSV's columns for Θ of `channels` channels.
pub fn header(channels: usize) -> Vec<String> {
    let theta = Theta::nominal(1.0, vec![0.0; channels]);
    let mut cells: Vec<String> = vec!["trial".into(), "state".into()];
    cells.extend(theta.names());
    cells.extend(METRICS.iter().map(|c| c.to_string()));
    cells.push("hops".into());
    cells.extend(GAIT.iter().map(|c| c.to_string()));
    cells.push("error".into());
    cells
}

/// Why a study record could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum StudyFileError {
    /// A file could not be read or written.
    #[error("{path}: {error}", path = path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The error.
        error: std::io::Error,
    },
    /// A file is not what it should be.
    #[error("{path}: {message}", path = path.display())]
    Parse {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong, with the line.
        message: String,
    },
}

/// `study.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// [`FORMAT`].
    pub format: String,
    /// The trajectory optimised.
    pub trajectory: PathBuf,
    /// What is minimised.
    pub objective: Objective,
    /// The sampler.
    pub sampler: super::sampler::Kind,
    /// The seed.
    pub seed: u64,
    /// Random start-up trials.
    pub startup: usize,
    /// Trials in all.
    pub trials: usize,
    /// Transient periods per episode.
    pub transient: u32,
    /// Measured periods per episode.
    pub periods: u32,
    /// v0 of eq. 3.10, m/s.
    pub v0_m_s: f64,
    /// Θ's bounds.
    pub bounds: Bounds,
    /// Where the episodes ran (`sim` or `shm:NAME`).
    pub robot_backend: String,
    /// The robot description (studies before it was recorded: the hopper).
    #[serde(default = "hopper")]
    pub robot: String,
    /// Keys of the robot file changed for the study, `KEY=VALUE` (`--set`).
    #[serde(default)]
    pub set: Vec<String>,
}

fn hopper() -> String {
    "hopper".into()
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> StudyFileError + '_ {
    move |error| StudyFileError::Io {
        path: path.to_path_buf(),
        error,
    }
}

impl StudyFile {
    /// Reads `dir/study.json`.
    pub fn load(dir: &Path) -> Result<Self, StudyFileError> {
        let path = dir.join("study.json");
        let text = std::fs::read_to_string(&path).map_err(io(&path))?;
        let study: Self = serde_json::from_str(&text).map_err(|e| StudyFileError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        if study.format != FORMAT {
            return Err(StudyFileError::Parse {
                path: path.to_path_buf(),
                message: format!("format `{}` is not `{FORMAT}`", study.format),
            });
        }
        if !matches!(
            study.bounds.channels(),
            Some(1..=crate::fit::trajectory::MAX_CHANNELS)
        ) {
            return Err(StudyFileError::Parse {
                path: path.to_path_buf(),
                message: "bounds: gain, offset and phase must have one bound per channel, 1 to 6"
                    .into(),
            });
        }
        Ok(study)
    }

    /// Writes `dir/study.json`.
    pub fn save(&self, dir: &Path) -> Result<(), StudyFileError> {
        let path = dir.join("study.json");
        let text = serde_json::to_string_pretty(self).map_err(|e| StudyFileError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        std::fs::write(&path, text + "\n").map_err(io(&path))
    }
}

/// Appends trials to `study.csv` (the `csv` crate: a free-text error is quoted, not mangled).
pub struct TrialWriter {
    path: PathBuf,
    out: csv::Writer<File>,
}

impl TrialWriter {
    /// Opens `dir/study.csv` for Θ of `channels` channels: a new file with its header, or
    /// (`append`) the existing one.
    pub fn open(dir: &Path, channels: usize, append: bool) -> Result<Self, StudyFileError> {
        let path = dir.join("study.csv");
        let file = if append {
            OpenOptions::new().append(true).open(&path)
        } else {
            File::create(&path)
        }
        .map_err(io(&path))?;
        let mut writer = Self {
            out: csv::Writer::from_writer(file),
            path,
        };
        if !append {
            writer.row(header(channels))?;
        }
        Ok(writer)
    }

    /// Writes one row and flushes it: an interrupted study keeps every finished trial.
    fn row(&mut self, cells: Vec<String>) -> Result<(), StudyFileError> {
        let path = self.path.clone();
        self.out
            .write_record(&cells)
            .map_err(std::io::Error::from)
            .and_then(|()| self.out.flush())
            .map_err(|error| StudyFileError::Io { path, error })
    }

    /// Writes one trial as a row.
    pub fn write(&mut self, t: &Trial) -> Result<(), StudyFileError> {
        let mut cells: Vec<String> = vec![
            t.number.to_string(),
            match t.state {
                State::Complete => "complete".into(),
                State::Fail => "fail".into(),
            },
        ];
        cells.extend(t.theta.values().iter().map(|v| v.to_string()));
        cells.push(t.cost.map(|c| c.to_string()).unwrap_or_default());
        match &t.metrics {
            Some(m) => {
                let before_hops = [
                    m.cot,
                    m.cot_v0,
                    m.v_m_s,
                    m.distance_m,
                    m.time_s,
                    m.energy_j,
                    m.clearance_m,
                ];
                let gait = [
                    m.step_length_m,
                    m.cadence_per_min,
                    m.double_support,
                    m.slip_m,
                ];
                cells.extend(before_hops.iter().map(|v| v.to_string()));
                cells.push(m.hops.to_string());
                cells.extend(gait.iter().map(|v| v.to_string()));
            }
            None => cells.extend(std::iter::repeat_n(
                String::new(),
                METRICS.len() + GAIT.len(),
            )),
        }
        cells.push(t.error.clone().unwrap_or_default());
        self.row(cells)
    }
}

/// Reads the trials of `dir/study.csv` for Θ of `channels` channels (with `v0` for their
/// metrics) by column name, checking that they are numbered 0, 1, 2, … A last row cut short
/// by a kill is dropped.
pub fn read_trials(dir: &Path, channels: usize, v0: f64) -> Result<Vec<Trial>, StudyFileError> {
    let path = dir.join("study.csv");
    let file = File::open(&path).map_err(io(&path))?;
    let bad = |line: u64, message: String| StudyFileError::Parse {
        path: path.to_path_buf(),
        message: format!("line {line}: {message}"),
    };
    let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(file);
    let expected = header(channels);
    let found = reader.headers().map_err(|e| bad(1, e.to_string()))?.clone();
    if found.iter().ne(expected.iter().map(String::as_str)) {
        return Err(bad(
            1,
            format!("the header is not `{}`", expected.join(",")),
        ));
    }
    let column = |name: &str| found.iter().position(|h| h == name);
    let names = Theta::nominal(1.0, vec![0.0; channels]).names();
    let rows: Vec<csv::StringRecord> = reader
        .records()
        .collect::<Result<_, _>>()
        .map_err(|e| bad(e.position().map_or(0, |p| p.line()), e.to_string()))?;
    let mut trials = Vec::new();
    for (i, row) in rows.iter().enumerate() {
        let line = row.position().map_or(0, |p| p.line());
        if row.len() != expected.len() {
            // Only the last row may be cut short (a killed study).
            if i + 1 == rows.len() {
                break;
            }
            let message = format!("{} cells, {} expected", row.len(), expected.len());
            return Err(bad(line, message));
        }
        // Every name is a column: the header was checked against them.
        let cell = |name: &str| column(name).and_then(|k| row.get(k)).unwrap_or_default();
        let number = |name: &str| -> Result<f64, StudyFileError> {
            let text = cell(name);
            text.parse::<f64>()
                .map_err(|_| bad(line, format!("{name} `{text}` is not a number")))
        };
        let trial_number: usize = cell("trial")
            .parse()
            .map_err(|_| bad(line, format!("trial `{}`", cell("trial"))))?;
        if trial_number != trials.len() {
            return Err(bad(
                line,
                format!("trial {trial_number} where {} was expected", trials.len()),
            ));
        }
        let x = names
            .iter()
            .map(|n| number(n))
            .collect::<Result<Vec<f64>, _>>()?;
        let theta = Theta::from_values(channels, &x)
            .ok_or_else(|| bad(line, format!("Θ of {channels} channels")))?;
        let trial = match cell("state") {
            "complete" => Trial {
                number: trial_number,
                theta,
                state: State::Complete,
                cost: Some(number("cost")?),
                metrics: Some(Metrics {
                    cot: number("cot")?,
                    cot_v0: number("cot_v0")?,
                    v_m_s: number("v_m_s")?,
                    distance_m: number("distance_m")?,
                    time_s: number("time_s")?,
                    energy_j: number("energy_j")?,
                    clearance_m: number("clearance_m")?,
                    hops: cell("hops")
                        .parse()
                        .map_err(|_| bad(line, format!("hops `{}`", cell("hops"))))?,
                    step_length_m: number("step_length_m")?,
                    cadence_per_min: number("cadence_per_min")?,
                    double_support: number("double_support")?,
                    slip_m: number("slip_m")?,
                    v0_m_s: v0,
                    ledger: None,
                    footfalls: None,
                }),
                error: None,
            },
            "fail" => Trial {
                number: trial_number,
                theta,
                state: State::Fail,
                cost: None,
                metrics: None,
                error: Some(cell("error").to_string()),
            },
            other => return Err(bad(line, format!("state `{other}`"))),
        };
        trials.push(trial);
    }
    Ok(trials)
}
