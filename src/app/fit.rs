//! Fitting a recording: read it, fit the gait (`fit::fit`), write the trajectory file, and the
//! thesis's figures 3.8–3.12 if asked. `telerun fit`, `demo` and `serve` do it this way.

use std::path::{Path, PathBuf};

use crate::fit::periods::index_range;
use crate::fit::trajectory::{joint_of, Mirror, Trajectory, MAX_CHANNELS};
use crate::fit::{fit, Fit, FitError};
use crate::formats::Opened;
use crate::kinematics::{TwoLink, Vec2};
use crate::plot::{chart, Band, Line};
use crate::robot::GroundPose;
use crate::table::ReadError;

/// What to fit and where to write it.
#[derive(Debug, Clone, PartialEq)]
pub struct FitRequest {
    /// The recording (CSV with `t` and the channels, an MCAP file or a LeRobot dataset).
    pub recording: PathBuf,
    /// A LeRobot dataset's episode (default 0).
    pub episode: Option<usize>,
    /// The channels to fit, the first the time reference; empty: [`default_channels`].
    pub channels: Vec<String>,
    /// The window, s (clipped to the recording); found automatically when `None`.
    pub window: Option<(f64, f64)>,
    /// The order of the Fourier series, 1–12; `None`: [`default_order`].
    pub order: Option<usize>,
    /// The trajectory file (default: `<recording stem>-traj.json` beside the recording).
    pub out: Option<PathBuf>,
    /// Overwrite existing files.
    pub force: bool,
    /// Write the figures into this folder.
    pub plots: Option<PathBuf>,
    /// The leg whose foot path the figures draw.
    pub leg: Option<TwoLink>,
}

impl FitRequest {
    /// The defaults: the [`default_channels`], the automatic window, the [`default_order`],
    /// the file beside the recording, no figures.
    pub fn new(recording: PathBuf) -> Self {
        Self {
            recording,
            episode: None,
            channels: Vec::new(),
            window: None,
            order: None,
            out: None,
            force: false,
            plots: None,
            leg: None,
        }
    }
}

/// The order fitted when none is named, for a recording of `joints` joint targets: the
/// thesis's 4, and 8 for the quadruped's twelve. Its gaits stand 75–80 % of a stride and
/// swing briefly, which four harmonics smooth into a lift too low: a one-device CPG walk at
/// 0.047 m/s replayed at 0.019 m/s from order 4, at 0.049 m/s from order 8 (the scripted
/// two-device trot replays at 0.210 m/s from either).
pub fn default_order(joints: usize) -> usize {
    if joints == crate::robot::MAX_JOINTS {
        8
    } else {
        4
    }
}

/// The channels fitted when none are named: every joint target (`q_da_j`) of the recording,
/// but a biped's ankles (joints 3 and 6 of six), which a replay sets by eq. 4.1/4.2 to keep
/// the feet parallel to the ground, as teleoperation does. Naming all six fits the ankles too.
pub fn default_channels(columns: &[String]) -> Vec<String> {
    let targets: Vec<&String> = columns.iter().filter(|c| c.starts_with("q_da_")).collect();
    let biped = targets.len() == 6;
    targets
        .into_iter()
        .filter(|c| !(biped && (c.as_str() == "q_da_3" || c.as_str() == "q_da_6")))
        .cloned()
        .collect()
}

/// For each channel, the earlier channel it repeats exactly, or whose negative it is, and the
/// sign (within 1e-9 rad on every sample): a quadruped's leg pair, whose two legs one device
/// drives alike, the abductions mirrored. Only among channels named by their joint
/// (`q_da_j`), whose joints do not depend on which others are fitted; channels that hold
/// still are left to the fit (they repeat every other still one).
fn repeats(channels: &[String], q: &[&[f64]]) -> Vec<Option<(usize, f64)>> {
    let numbered = channels.iter().all(|c| {
        c.rsplit('_')
            .next()
            .is_some_and(|n| n.parse::<usize>().is_ok())
    });
    let same = |a: &[f64], b: &[f64], sign: f64| {
        a.iter().zip(b).all(|(x, y)| (y - sign * x).abs() <= 1e-9)
    };
    (0..q.len())
        .map(|k| {
            if !numbered || crate::fit::sine::is_still(q[k]) {
                return None;
            }
            (0..k)
                .filter(|&j| !crate::fit::sine::is_still(q[j]))
                .find_map(|j| {
                    [1.0, -1.0]
                        .into_iter()
                        .find(|&sign| same(q[j], q[k], sign))
                        .map(|sign| (j, sign))
                })
        })
        .collect()
}

/// The channels make a trajectory: 1 to 6 different ones, each on its own joint
/// (`trajectory::joint_of`).
fn check_channels(channels: &[String]) -> Result<(), String> {
    if channels.is_empty() {
        return Err("none to fit (the recording has no `q_da_j`: name them)".into());
    }
    if channels.len() > MAX_CHANNELS {
        return Err(format!("{} given, at most {MAX_CHANNELS}", channels.len()));
    }
    for (k, channel) in channels.iter().enumerate() {
        if channels[..k].contains(channel) {
            return Err(format!("`{channel}` given twice"));
        }
        let joint = joint_of(channel, k);
        if let Some(other) = channels[..k]
            .iter()
            .enumerate()
            .find(|(i, c)| joint_of(c, *i) == joint)
        {
            return Err(format!(
                "`{}` and `{channel}` would both drive joint {joint}",
                other.1
            ));
        }
    }
    Ok(())
}

/// What a fit wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Fitted {
    /// The fit.
    pub fit: Fit,
    /// The trajectory written.
    pub trajectory: Trajectory,
    /// Where.
    pub out: PathBuf,
    /// What the user should know (a cut last row dropped, a window clipped).
    pub notes: Vec<String>,
    /// The demonstration over the fitted window, when the recording has the base's track.
    pub demonstration: Option<Demonstration>,
}

/// A demonstration measured over the fitted window from its recording's first row in the
/// window to its last.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Demonstration {
    /// The base's travel forwards, m (`robot::GroundPose::forward_to`).
    pub distance_m: f64,
    /// The time it took, s.
    pub seconds: f64,
    /// The robot's motor energy counter's increase (eq. 3.11), J, when the recording has it.
    pub energy_j: Option<f64>,
}

impl Demonstration {
    /// Its speed, m/s: v0 of eq. 3.10.
    pub fn v_m_s(&self) -> f64 {
        self.distance_m / self.seconds
    }

    /// Measures `recording` over `window`; `None` without a `base_x` column or with fewer
    /// than two rows in the window.
    pub fn measure(recording: &Opened, window: (f64, f64)) -> Option<Self> {
        let c = recording.select(&["t", "base_x"]).ok()?.columns;
        let (t, x) = (&c[0], &c[1]);
        let rows = index_range(t, window.0, window.1);
        let (from, to) = (rows.start, rows.end.checked_sub(1)?);
        if to <= from {
            return None;
        }
        // A base in 3-D also has y and a heading (`robot::GroundPose`); a planar one neither.
        let lateral = recording.select(&["base_y", "yaw"]).ok();
        let pose = |row: usize| GroundPose {
            x: x[row],
            y: lateral.as_ref().map_or(0.0, |c| c.columns[0][row]),
            yaw: lateral.as_ref().map_or(0.0, |c| c.columns[1][row]),
        };
        let energy = recording
            .select(&["energy"])
            .ok()
            .and_then(|e| Some(e.columns[0].get(to)? - e.columns[0].get(from)?));
        Some(Self {
            distance_m: pose(from).forward_to(&pose(to)),
            seconds: t[to] - t[from],
            energy_j: energy,
        })
    }
}

/// Why a recording could not be fitted.
#[derive(Debug, thiserror::Error)]
pub enum FitRecordingError {
    /// The order is out of range.
    #[error("order {0}: must lie in 1..=12")]
    Order(usize),
    /// The channels cannot make a trajectory: none, too many, or two driving one joint.
    #[error("{}: channels: {message}", recording.display())]
    Channels {
        /// The recording.
        recording: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The recording could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The fit failed.
    #[error("fitting {}", recording.display())]
    Fit {
        /// The recording.
        recording: PathBuf,
        /// Why.
        #[source]
        source: FitError,
    },
    /// A trajectory or a figure would be overwritten.
    #[error("fit output")]
    Exists(#[from] crate::overwrite::Exists),
    /// A file could not be written.
    #[error("writing {}: {error}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
}

/// Fits `request.recording` and writes the trajectory (with v0, the demonstration's speed
/// over the fitted window, when the recording has `base_x`).
pub fn fit_recording(request: &FitRequest) -> Result<Fitted, FitRecordingError> {
    if let Some(order) = request.order.filter(|o| !(1..=12).contains(o)) {
        return Err(FitRecordingError::Order(order));
    }
    // Opened and decoded once: the channels, the demonstration's travel and energy all come
    // from it.
    let recording = crate::formats::open(&request.recording, request.episode)?;
    let order = request
        .order
        .unwrap_or_else(|| default_order(crate::recording::shape(&recording.columns()).joints));
    let channels = if request.channels.is_empty() {
        default_channels(&recording.columns())
    } else {
        request.channels.clone()
    };
    check_channels(&channels).map_err(|message| FitRecordingError::Channels {
        recording: request.recording.clone(),
        message,
    })?;
    let mut names: Vec<&str> = vec!["t"];
    names.extend(channels.iter().map(String::as_str));
    let read = recording.select(&names)?;
    let mut notes = Vec::new();
    if read.truncated {
        notes.push(format!(
            "{}: the last row was cut short and is left out",
            request.recording.display()
        ));
    }
    let t = &read.columns[0];
    let q: Vec<&[f64]> = read.columns[1..].iter().map(Vec::as_slice).collect();
    if let (Some((from, to)), Some(start), Some(end)) = (request.window, t.first(), t.last()) {
        if from < *start || to > *end {
            notes.push(format!(
                "window [{from}, {to}] s reaches past the recording [{start}, {end}] s: clipped to it"
            ));
        }
    }
    // A channel that repeats an earlier one (or its negative) shares its series: a quadruped's
    // leg pair, which one device drives alike (the abductions mirrored).
    let repeats = repeats(&channels, &q);
    let leaders: Vec<usize> = (0..q.len()).filter(|&k| repeats[k].is_none()).collect();
    let named: Vec<(&str, &[f64])> = leaders
        .iter()
        .map(|&k| (channels[k].as_str(), q[k]))
        .collect();
    let q: Vec<&[f64]> = leaders.iter().map(|&k| q[k]).collect();
    let f = fit(t, &named, request.window, order).map_err(|source| FitRecordingError::Fit {
        recording: request.recording.clone(),
        source,
    })?;
    let out = request.out.clone().unwrap_or_else(|| {
        let stem = request
            .recording
            .file_stem()
            .map_or("recording".into(), |s| s.to_string_lossy());
        request
            .recording
            .with_file_name(format!("{stem}-traj.json"))
    });
    crate::overwrite::refuse(&out, request.force)?;
    let demonstration = Demonstration::measure(&recording, f.window);
    let mut trajectory = Trajectory::from_fit(
        &f,
        &request.recording.display().to_string(),
        demonstration.map(|d| d.v_m_s()),
    );
    for (k, repeat) in repeats.iter().enumerate() {
        if let Some((leader, sign)) = *repeat {
            let place = leaders.iter().position(|&l| l == leader).unwrap_or(0);
            trajectory.channels[place].mirrors.push(Mirror {
                joint: joint_of(&channels[k], k),
                sign,
            });
            notes.push(format!(
                "{} repeats {}{}: one series for both",
                channels[k],
                if sign < 0.0 { "−" } else { "" },
                channels[leader]
            ));
        }
    }
    let json = serde_json::to_string_pretty(&trajectory).map_err(|e| FitRecordingError::Write {
        path: out.clone(),
        error: std::io::Error::other(e),
    })?;
    std::fs::write(&out, json + "\n").map_err(|error| FitRecordingError::Write {
        path: out.clone(),
        error,
    })?;
    if let Some(dir) = &request.plots {
        write_plots(dir, &f, t, &q, request.leg, request.force)?;
    }
    Ok(Fitted {
        fit: f,
        trajectory,
        out,
        notes,
        demonstration,
    })
}

/// Thesis figures 3.8–3.12 as SVG files in `dir`: the PSD, each channel's mean period with
/// its spread, the series against the mean and against the recording, and, for two channels,
/// the foot path the series commands on `leg` (forward kinematics of the two angles as absolute
/// link angles: motor targets equal link angles for unloaded springs).
pub fn write_plots(
    dir: &Path,
    f: &Fit,
    t: &[f64],
    q: &[&[f64]],
    leg: Option<TwoLink>,
    force: bool,
) -> Result<(), FitRecordingError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |error| FitRecordingError::Write { path, error }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let period = 2.0 * std::f64::consts::PI / f.omega0;
    let phases = f.channels[0].mean.len();
    let tau = |m: usize| period * m as f64 / phases as f64;
    let shift = |k: usize| f.phases[k];
    const COLOURS: [&str; 6] = [
        "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
    ];
    let colours: Vec<&str> = (0..f.channels.len()).map(|k| COLOURS[k % 6]).collect();
    let mut figures: Vec<(String, String)> = Vec::new();
    let psd: Vec<(f64, f64)> = f
        .psd
        .iter()
        .copied()
        .filter(|(hz, _)| *hz <= 10.0)
        .collect();
    figures.push((
        "psd".into(),
        chart(
            &format!(
                "PSD of {} (peak {:.3} Hz)",
                f.channels[0].name,
                f.omega0 / (2.0 * std::f64::consts::PI)
            ),
            "frequency [Hz]",
            "power [rad²/Hz]",
            &[Line {
                name: &f.channels[0].name,
                points: &psd,
                colour: colours[0],
                dashed: false,
            }],
            None,
            false,
        ),
    ));
    let means: Vec<Vec<(f64, f64)>> = f
        .channels
        .iter()
        .map(|c| {
            c.mean
                .iter()
                .enumerate()
                .map(|(m, v)| (tau(m), *v))
                .collect()
        })
        .collect();
    let series: Vec<Vec<(f64, f64)>> = f
        .channels
        .iter()
        .enumerate()
        .map(|(k, c)| {
            (0..phases)
                .map(|m| {
                    (
                        tau(m),
                        c.series.eval(f.window.0 + tau(m), f.omega0, shift(k)),
                    )
                })
                .collect()
        })
        .collect();
    for (k, c) in f.channels.iter().enumerate() {
        let band: Vec<(f64, f64, f64)> = c
            .mean
            .iter()
            .zip(&c.spread)
            .enumerate()
            .map(|(m, (v, s))| (tau(m), v - s, v + s))
            .collect();
        figures.push((
            format!("mean_{}", k + 1),
            chart(
                &format!(
                    "{}: mean of {} periods ± one standard deviation",
                    c.name, f.periods
                ),
                "time in period [s]",
                "rad",
                &[Line {
                    name: "mean",
                    points: &means[k],
                    colour: colours[k],
                    dashed: false,
                }],
                Some(&Band {
                    points: &band,
                    colour: colours[k],
                }),
                false,
            ),
        ));
    }
    let lines: Vec<Line> = (0..f.channels.len())
        .flat_map(|k| {
            [
                Line {
                    name: &f.channels[k].name,
                    points: &means[k],
                    colour: colours[k],
                    dashed: false,
                },
                Line {
                    name: "Fourier series",
                    points: &series[k],
                    colour: colours[k],
                    dashed: true,
                },
            ]
        })
        .collect();
    figures.push((
        "fit_vs_mean".into(),
        chart(
            "Fourier series against the mean period",
            "time in period [s]",
            "rad",
            &lines,
            None,
            false,
        ),
    ));
    let from = t.partition_point(|ti| *ti < f.window.1 - 3.0 * period);
    let recorded: Vec<Vec<(f64, f64)>> = (0..f.channels.len())
        .map(|k| {
            t[from..]
                .iter()
                .zip(&q[k][from..])
                .map(|(a, b)| (*a, *b))
                .collect()
        })
        .collect();
    let modelled: Vec<Vec<(f64, f64)>> = (0..f.channels.len())
        .map(|k| {
            t[from..]
                .iter()
                .map(|ti| (*ti, f.channels[k].series.eval(*ti, f.omega0, shift(k))))
                .collect()
        })
        .collect();
    let lines: Vec<Line> = (0..f.channels.len())
        .flat_map(|k| {
            [
                Line {
                    name: &f.channels[k].name,
                    points: &recorded[k],
                    colour: colours[k],
                    dashed: false,
                },
                Line {
                    name: "Fourier series at θ0",
                    points: &modelled[k],
                    colour: colours[k],
                    dashed: true,
                },
            ]
        })
        .collect();
    figures.push((
        "fit_vs_recording".into(),
        chart(
            "Fourier series against the recording (last 3 periods)",
            "t [s]",
            "rad",
            &lines,
            None,
            false,
        ),
    ));
    if let (Some(leg), 2) = (leg, f.channels.len()) {
        let path: Vec<(f64, f64)> = (0..=phases)
            .map(|m| {
                let tm = f.window.0 + tau(m);
                let q = Vec2::new(
                    f.channels[0].series.eval(tm, f.omega0, 0.0),
                    f.channels[1].series.eval(tm, f.omega0, f.phases[1]),
                );
                let x = leg.foot(q);
                (x[0], x[1])
            })
            .collect();
        figures.push((
            "foot_path".into(),
            chart(
                "Foot path commanded over one period, base frame",
                "x_B [m]",
                "z_B [m]",
                &[Line {
                    name: "foot",
                    points: &path,
                    colour: colours[0],
                    dashed: false,
                }],
                None,
                true,
            ),
        ));
    }
    for (name, svg) in figures {
        let file = dir.join(format!("{name}.svg"));
        crate::overwrite::refuse(&file, force)?;
        std::fs::write(&file, svg).map_err(io(&file))?;
    }
    Ok(())
}
