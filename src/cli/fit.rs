//! `telerun fit`: a recording → a trajectory (`telerun::app::fit`). Prints a summary and
//! writes the trajectory JSON (`telerun.trajectory/1`).

use std::path::PathBuf;

use anyhow::bail;
use telerun::app::fit::{fit_recording, FitRecordingError, FitRequest, Fitted};
use telerun::config::RobotDescription;

/// Arguments of `telerun fit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The recording (CSV with `t` and the channels).
    recording: PathBuf,
    /// Joint 1's channel, then joint 2's.
    #[arg(long, value_delimiter = ',', default_value = "q_da_1,q_da_2")]
    channels: Vec<String>,
    /// Start of the window, s (clipped to the recording; with --to).
    #[arg(long, requires = "to")]
    from: Option<f64>,
    /// End of the window, s (with --from).
    #[arg(long, requires = "from")]
    to: Option<f64>,
    /// Order of the Fourier series.
    #[arg(long, default_value_t = 4)]
    order: usize,
    /// The trajectory file (default: RECORDING-traj.json).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overwrite existing files.
    #[arg(long)]
    force: bool,
    /// Write figures like the thesis's 3.8–3.12 (SVG) into this folder.
    #[arg(long)]
    plots: Option<PathBuf>,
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

/// Fits the recording `args` name; notes go to stderr.
fn execute(args: &Args) -> anyhow::Result<Fitted> {
    let [first, second] = args.channels.as_slice() else {
        bail!(
            "--channels: give two channels, joint 1 then joint 2 (got {:?})",
            args.channels
        );
    };
    // The foot path of the plots is drawn with the hopper's leg.
    let leg = match args
        .plots
        .as_ref()
        .map(|_| RobotDescription::load("hopper"))
        .transpose()?
    {
        Some(RobotDescription::Hopper(d)) => Some(d.leg.two_link()),
        _ => None,
    };
    let request = FitRequest {
        channels: [first.clone(), second.clone()],
        window: args.from.zip(args.to),
        order: args.order,
        out: args.out.clone(),
        force: args.force,
        plots: args.plots.clone(),
        leg,
        ..FitRequest::new(args.recording.clone())
    };
    let fitted = fit_recording(&request).map_err(|e| match e {
        FitRecordingError::Order(order) => anyhow::anyhow!("--order {order}: must lie in 1..=12"),
        other => other.into(),
    })?;
    for note in &fitted.notes {
        eprintln!("note: {note}");
    }
    Ok(fitted)
}
