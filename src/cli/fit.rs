//! `telerun fit`: a recording → a trajectory (the four steps of `telerun::fit`). Prints a
//! summary and writes the trajectory JSON (`telerun.trajectory/1`).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use telerun::config::RobotDescription;
use telerun::fit::periods::index_range;
use telerun::fit::plot::{chart, Band, Line};
use telerun::fit::{fit, trajectory::Trajectory, Fit};
use telerun::kinematics::Vec2;
use telerun::record::csv::Columns;

/// Arguments of `telerun fit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The recording (CSV with a `t` column; from telerun or any other tool).
    pub(crate) recording: PathBuf,
    /// The two channels to fit, joint 1 then joint 2.
    #[arg(long, value_delimiter = ',', default_value = "q_da_1,q_da_2")]
    pub(crate) channels: Vec<String>,
    /// Start of the window, s (found automatically when neither --from nor --to is given).
    #[arg(long, requires = "to")]
    pub(crate) from: Option<f64>,
    /// End of the window, s.
    #[arg(long, requires = "from")]
    pub(crate) to: Option<f64>,
    /// Order of the Fourier series.
    #[arg(long, default_value_t = 4)]
    pub(crate) order: usize,
    /// Where to write the trajectory (default: beside the recording, `NAME-traj.json`).
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Overwrite an existing trajectory file.
    #[arg(long)]
    pub(crate) force: bool,
    /// Write the figures (SVG) into this folder: psd, mean, fit_vs_mean, fit_vs_recording,
    /// foot_path (thesis figures 3.8–3.12).
    #[arg(long)]
    pub(crate) plots: Option<PathBuf>,
}

/// What a fit produced.
pub(crate) struct Fitted {
    /// The fit.
    pub(crate) fit: Fit,
    /// Where the trajectory was written.
    pub(crate) out: PathBuf,
}

impl Args {
    /// The defaults of `telerun fit RECORDING` (q_da_1, q_da_2, the window found, order 4, no
    /// plots), for the commands that fit themselves (`demo`, `serve`).
    pub(crate) fn defaults(recording: PathBuf, out: Option<PathBuf>, force: bool) -> Self {
        Self {
            recording,
            channels: vec!["q_da_1".into(), "q_da_2".into()],
            from: None,
            to: None,
            order: 4,
            out,
            force,
            plots: None,
        }
    }
}

/// Runs `telerun fit`.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let Fitted { fit: f, out, .. } = execute(args)?;
    let hz = f.omega0 / (2.0 * std::f64::consts::PI);
    println!(
        "omega0 {:.4} rad/s ({hz:.4} Hz), phi0 {:.4} s",
        f.omega0, f.phi0
    );
    println!(
        "window {:.3}..{:.3} s, {} whole periods",
        f.window.0, f.window.1, f.periods
    );
    for c in &f.channels {
        println!(
            "{}: RMSE {:.4} rad against the mean period, {:.4} rad against the recording",
            c.name, c.rmse_mean, c.rmse_raw
        );
    }
    println!("wrote {}", out.display());
    Ok(())
}

/// Fits the recording `args` name and writes the trajectory.
pub(crate) fn execute(args: &Args) -> anyhow::Result<Fitted> {
    let [first, second] = args.channels.as_slice() else {
        bail!(
            "--channels: give two channels, joint 1 then joint 2 (got {:?})",
            args.channels
        );
    };
    if !(1..=12).contains(&args.order) {
        bail!("--order {}: must lie in 1..=12", args.order);
    }
    let read = Columns::read(&args.recording, &["t", first, second])?;
    if read.truncated {
        eprintln!(
            "{}: the last row was cut short and is left out",
            args.recording.display()
        );
    }
    let [t, q1, q2] = [&read.columns[0], &read.columns[1], &read.columns[2]];
    let window = args.from.zip(args.to);
    if let (Some((from, to)), Some(first), Some(last)) = (window, t.first(), t.last()) {
        if from < *first || to > *last {
            eprintln!(
                "note: window [{from}, {to}] s reaches past the recording [{first}, {last}] s: clipped to it"
            );
        }
    }
    let f = fit(t, [(first, q1), (second, q2)], window, args.order)
        .with_context(|| format!("fitting {}", args.recording.display()))?;
    let out = args.out.clone().unwrap_or_else(|| {
        let stem = args
            .recording
            .file_stem()
            .map_or("recording".into(), |s| s.to_string_lossy());
        args.recording.with_file_name(format!("{stem}-traj.json"))
    });
    if out.exists() && !args.force {
        bail!("{}: exists (use --force to overwrite)", out.display());
    }
    // v0: the demonstration's speed over the fit window, if the recording has the base.
    let v0 = Columns::read(&args.recording, &["t", "base_x"])
        .ok()
        .and_then(|c| {
            let (t, x) = (&c.columns[0], &c.columns[1]);
            let rows = index_range(t, f.window.0, f.window.1);
            let (from, to) = (rows.start, rows.end.checked_sub(1)?);
            (to > from).then(|| (x[to] - x[from]) / (t[to] - t[from]))
        });
    let trajectory = Trajectory::from_fit(&f, &args.recording.display().to_string(), v0);
    std::fs::write(&out, serde_json::to_string_pretty(&trajectory)? + "\n")
        .with_context(|| format!("writing {}", out.display()))?;
    if let Some(dir) = &args.plots {
        write_plots(dir, &f, t, [q1, q2], args.force)?;
    }
    Ok(Fitted { fit: f, out })
}

/// Thesis figures 3.8–3.12 as SVG files in `dir`.
fn write_plots(
    dir: &Path,
    f: &Fit,
    t: &[f64],
    q: [&Vec<f64>; 2],
    force: bool,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let period = 2.0 * std::f64::consts::PI / f.omega0;
    let phases = f.channels[0].mean.len();
    let tau = |m: usize| period * m as f64 / phases as f64;
    let shift = |k: usize| if k == 0 { 0.0 } else { f.phi0 };
    let colours = ["#1f77b4", "#d62728"];
    let mut figures: Vec<(&str, String)> = Vec::new();
    let psd: Vec<(f64, f64)> = f
        .psd
        .iter()
        .copied()
        .filter(|(hz, _)| *hz <= 10.0)
        .collect();
    figures.push((
        "psd",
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
        let name = if k == 0 { "mean_1" } else { "mean_2" };
        figures.push((
            name,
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
    let lines: Vec<Line> = (0..2)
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
        "fit_vs_mean",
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
    let recorded: Vec<Vec<(f64, f64)>> = (0..2)
        .map(|k| {
            t[from..]
                .iter()
                .zip(&q[k][from..])
                .map(|(a, b)| (*a, *b))
                .collect()
        })
        .collect();
    let modelled: Vec<Vec<(f64, f64)>> = (0..2)
        .map(|k| {
            t[from..]
                .iter()
                .map(|ti| (*ti, f.channels[k].series.eval(*ti, f.omega0, shift(k))))
                .collect()
        })
        .collect();
    let lines: Vec<Line> = (0..2)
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
        "fit_vs_recording",
        chart(
            "Fourier series against the recording (last 3 periods)",
            "t [s]",
            "rad",
            &lines,
            None,
            false,
        ),
    ));
    // The foot path the series commands: forward kinematics of the two angles as absolute link
    // angles of the built-in hopper's leg (motor targets equal link angles for unloaded springs).
    if let RobotDescription::Hopper(hopper) = RobotDescription::load("hopper")? {
        let leg = hopper.leg.two_link();
        let path: Vec<(f64, f64)> = (0..=phases)
            .map(|m| {
                let tm = f.window.0 + tau(m);
                let q = Vec2::new(
                    f.channels[0].series.eval(tm, f.omega0, 0.0),
                    f.channels[1].series.eval(tm, f.omega0, f.phi0),
                );
                let x = leg.foot(q);
                (x[0], x[1])
            })
            .collect();
        figures.push((
            "foot_path",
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
        if file.exists() && !force {
            bail!("{}: exists (use --force to overwrite)", file.display());
        }
        std::fs::write(&file, svg).with_context(|| format!("writing {}", file.display()))?;
    }
    Ok(())
}
