//! `telerun fit`: a recording → a trajectory (`telerun::app::fit`). Prints a summary and
//! writes the trajectory JSON (`telerun.trajectory/2`).

use std::path::PathBuf;

use telerun::app::fit::{fit_recording, FitRecordingError, FitRequest, Fitted};
use telerun::config::RobotDescription;

/// Arguments of `telerun fit`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The recording: a CSV with `t` and the channels, an MCAP recording, or a LeRobot v3
    /// dataset's folder (with --episode).
    recording: PathBuf,
    /// The LeRobot dataset's episode.
    #[arg(long)]
    episode: Option<usize>,
    /// The channels to fit, the first the time reference (default: every `q_da_j`, a biped's
    /// ankles left to eq. 4.1/4.2; name all six to fit them too).
    #[arg(long, value_delimiter = ',')]
    channels: Vec<String>,
    /// Start of the window, s (clipped to the recording; with --to).
    #[arg(long, requires = "to")]
    from: Option<f64>,
    /// End of the window, s (with --from).
    #[arg(long, requires = "from")]
    to: Option<f64>,
    /// Order of the Fourier series (1–12); 4, the thesis's, when not given, and 8 for a
    /// quadruped's recording (its gaits' short swings).
    #[arg(long)]
    order: Option<usize>,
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
    let phases: Vec<String> = f.phases.iter().map(|p| format!("{p:.4}")).collect();
    println!(
        "omega0 {:.4} rad/s ({hz:.4} Hz), phases [{}] s",
        f.omega0,
        phases.join(", ")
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
    // The foot path of the plots (two channels) is drawn with the hopper's leg.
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
        channels: args.channels.clone(),
        window: args.from.zip(args.to),
        order: args.order,
        out: args.out.clone(),
        force: args.force,
        plots: args.plots.clone(),
        leg,
        episode: args.episode,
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
