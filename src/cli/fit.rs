//! `telerun fit`: a recording → a trajectory (the four steps of `telerun::fit`). Prints a
//! summary and writes the trajectory JSON (`telerun.trajectory/1`).

use std::path::PathBuf;

use anyhow::{bail, Context};
use telerun::fit::{fit, trajectory::Trajectory, Fit};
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
}

/// What a fit produced.
pub(crate) struct Fitted {
    /// The fit.
    pub(crate) fit: Fit,
    /// Where the trajectory was written.
    pub(crate) out: PathBuf,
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
            let from = t.partition_point(|ti| *ti < f.window.0).min(t.len() - 1);
            let to = t.len() - 1;
            (t[to] > t[from]).then(|| (x[to] - x[from]) / (t[to] - t[from]))
        });
    let trajectory = Trajectory::from_fit(&f, &args.recording.display().to_string(), v0);
    std::fs::write(&out, serde_json::to_string_pretty(&trajectory)? + "\n")
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(Fitted { fit: f, out })
}
