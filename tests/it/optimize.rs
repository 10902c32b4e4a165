//! The optimiser: the objective against hand-computed values, bounds never left, a study that
//! follows from its seed whatever the number of threads, and one that ends the same when it
//! is interrupted and resumed; the CLI writes what it says.

use crate::common::{telerun, telerun_ok};
use std::path::PathBuf;

use std::sync::atomic::{AtomicBool, Ordering};

use rand::rngs::StdRng;
use rand::SeedableRng as _;

use telerun::config::RobotDescription;
use telerun::fit::trajectory::{Bounds, Theta, Trajectory};
use telerun::optimize::record::{read_trials, TrialWriter};
use telerun::optimize::sampler::{Kind, POPULATION};
use telerun::optimize::{self, tpe, Objective, Outcome, Player, Settings, State, Trial};
use telerun::replay::{Episode, Metrics, Targets};
use telerun::robot::sim::HopperSim;

fn metrics(cot: f64, v: f64, v0: f64) -> Metrics {
    Metrics {
        distance_m: 1.0,
        time_s: 1.0,
        v_m_s: v,
        energy_j: 1.0,
        cot,
        cot_v0: f64::NAN,
        v0_m_s: v0,
        clearance_m: 0.0,
        hops: 0,
        step_length_m: 0.0,
        cadence_per_min: 0.0,
        double_support: 0.0,
        slip_m: 0.0,
        ledger: None,
        footfalls: None,
    }
}

/// Eq. 3.10 by hand: CoT · max(k, ((v − v0)/(2 v0))²) / k with k = 0.01.
#[test]
fn the_objective_matches_hand_computed_values() {
    let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-12, "{a} vs {b}");
    // At v = v0 the deviation is 0 and saturates at k: the cost is the CoT itself.
    close(Objective::CotV0.cost(&metrics(0.3, 0.5, 0.5)), 0.3);
    // Within ±20 % of v0 ((Δv / 2v0)² = 0.1² = k) it still saturates.
    close(Objective::CotV0.cost(&metrics(0.3, 0.6, 0.5)), 0.3);
    // v = 0.7, v0 = 0.5: (0.2 / 1.0)² = 0.04 → 0.3 · 0.04 / 0.01 = 1.2.
    close(Objective::CotV0.cost(&metrics(0.3, 0.7, 0.5)), 1.2);
    // Backwards: CoT −0.1 is punished by −10 → 1.0; at v = −0.5, v0 = 0.5: (−1/1)² = 1 → 100.
    close(Objective::CotV0.cost(&metrics(-0.1, -0.5, 0.5)), 100.0);
    close(Objective::CotV0.cost(&metrics(-0.1, 0.5, 0.5)), 1.0);
    // CoT alone: as it is, negative punished the same way.
    close(Objective::Cot.cost(&metrics(0.25, 0.1, 0.5)), 0.25);
    close(Objective::Cot.cost(&metrics(-0.05, -0.1, 0.5)), 0.5);
}

fn settings(trials: usize, sampler: Kind, seed: u64) -> Settings {
    Settings {
        objective: Objective::CotV0,
        trials,
        startup: 5,
        sampler,
        seed,
        bounds: Bounds::table_3_3(),
        theta0: Trajectory::thesis().theta,
    }
}

/// A cheap stand-in for an episode: a smooth bowl with its minimum inside the bounds.
fn bowl(theta: &Theta) -> Outcome {
    let cot = 0.2
        + (theta.gain[0] - 1.1).powi(2)
        + (theta.gain[1] - 0.9).powi(2)
        + (theta.offset[0] - 0.05).powi(2)
        + theta.offset[1].powi(2)
        + 0.001 * (theta.omega - 12.0).powi(2)
        + (theta.phase[1] - 0.1).powi(2);
    Ok(metrics(cot, 0.5, 0.5))
}

fn within(theta: &Theta, b: &Bounds) -> bool {
    theta
        .values()
        .iter()
        .zip(b.free())
        .all(|(v, [lo, hi])| lo <= *v && *v <= hi)
}

/// Every proposed Θ lies within the bounds, for every sampler, over 200 trials (CMA-ES's
/// σ0 = 0.3 of each range draws outside them often: those are clipped); and TPE and CMA-ES
/// come closer to the bowl's minimum (0.2) than random sampling with the same seeds and budget,
/// summed over seeds 0–4 (one seed alone can be lucky for random sampling).
#[test]
fn bounds_are_never_left_and_tpe_and_cmaes_beat_random_on_a_bowl() {
    let stop = AtomicBool::new(false);
    let mut gap = [0.0; 3];
    for seed in 0..5 {
        for (k, kind) in [Kind::Tpe, Kind::Cmaes, Kind::Random]
            .into_iter()
            .enumerate()
        {
            let s = settings(200, kind, seed);
            let trials = optimize::run(
                &s,
                &[],
                Player::Parallel {
                    jobs: 2,
                    play: &bowl,
                },
                &stop,
                &mut |_| Ok(()),
            )
            .unwrap();
            assert_eq!(trials.len(), 200);
            for t in &trials {
                assert!(
                    within(&t.theta, &s.bounds),
                    "trial {} left the bounds: {:?}",
                    t.number,
                    t.theta
                );
            }
            gap[k] += optimize::best(&trials).unwrap().cost.unwrap() - 0.2;
        }
    }
    assert!(gap[0] < gap[2], "TPE {} vs random {}", gap[0], gap[2]);
    assert!(gap[1] < gap[2], "CMA-ES {} vs random {}", gap[1], gap[2]);
}

/// CMA-ES through failing episodes (the bowl fails wherever A2 < 0.9, right at its minimum, so
/// that the search keeps meeting failures): each failure is told as the worst value, so the generations stay aligned with the
/// crate's draws (misaligned, a generation would be drawn twice and Θ repeat), and the search
/// still improves on its first generation.
#[test]
fn cmaes_goes_on_through_failed_trials() {
    let failing = |theta: &Theta| {
        if theta.gain[1] < 0.9 {
            Err("fell".to_string())
        } else {
            bowl(theta)
        }
    };
    let s = settings(5 + 4 * POPULATION, Kind::Cmaes, 2);
    let trials = optimize::run(
        &s,
        &[],
        Player::Parallel {
            jobs: 2,
            play: &failing,
        },
        &AtomicBool::new(false),
        &mut |_| Ok(()),
    )
    .unwrap();
    assert_eq!(trials.len(), s.trials);
    let failed = trials.iter().filter(|t| t.state == State::Fail).count();
    assert!(failed > 0, "the test needs failures");
    for (i, a) in trials.iter().enumerate() {
        for b in &trials[..i] {
            assert_ne!(
                a.theta, b.theta,
                "trials {} and {} repeat Θ",
                b.number, a.number
            );
        }
    }
    let best = |t: &[Trial]| optimize::best(t).unwrap().cost.unwrap();
    assert!(
        best(&trials) < best(&trials[..POPULATION]),
        "CMA-ES {} vs its first generation {}",
        best(&trials),
        best(&trials[..POPULATION])
    );
}

fn hopper_episode(name: &str) -> (Trajectory, impl Fn(&Theta) -> Outcome + Sync) {
    let trajectory = demo_trajectory(name);
    let RobotDescription::Hopper(hopper) = RobotDescription::load("hopper").unwrap() else {
        unreachable!("hopper.toml is a hopper")
    };
    let episode = Episode {
        transient: 1,
        periods: 3,
        ..Episode::thesis(hopper.body.mass_kg, 0.35)
    };
    let traj = trajectory.clone();
    let description = RobotDescription::Hopper(hopper.clone());
    let play = move |theta: &Theta| -> Outcome {
        let mut robot = HopperSim::new(&hopper);
        let mut targets = Targets::new(&traj, theta, &description).map_err(|e| e.to_string())?;
        episode
            .run(&mut robot, &mut targets, |_, _, _| {})
            .map_err(|e| e.to_string())
    };
    (trajectory, play)
}

/// The trajectory of a short scripted demonstration, fitted (as `telerun demo` makes it).
fn demo_trajectory(name: &str) -> Trajectory {
    let dir = temp(&format!("traj-{name}"));
    let csv = dir.join("demo.csv");
    telerun_ok(&["record", "--seconds", "12", "--out", csv.to_str().unwrap()]);
    // Not demo.json: that is the recording's sidecar.
    let traj = dir.join("demo-traj.json");
    telerun_ok(&[
        "fit",
        csv.to_str().unwrap(),
        "--out",
        traj.to_str().unwrap(),
    ]);
    Trajectory::load(&traj).unwrap()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("telerun-opt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The same seed gives the same study, trial for trial, on 1 and on 2 threads, on the
/// simulated hopper: TPE over its start-up and into its proposals, CMA-ES into its second
/// generation.
#[test]
fn the_same_seed_gives_the_same_study_with_one_and_two_jobs() {
    let (_, play) = hopper_episode("jobs");
    let stop = AtomicBool::new(false);
    for (kind, trials) in [(Kind::Tpe, 12), (Kind::Cmaes, 5 + POPULATION + 3)] {
        let study = |jobs| {
            optimize::run(
                &settings(trials, kind, 3),
                &[],
                Player::Parallel { jobs, play: &play },
                &stop,
                &mut |_| Ok(()),
            )
            .unwrap()
        };
        let (one, two) = (study(1), study(2));
        assert_eq!(one, two, "{kind:?}");
        assert!(one.iter().all(|t| t.state == State::Complete));
        assert_eq!(optimize::best(&one), optimize::best(&two));
    }
}

/// A study stopped mid-round and resumed from its CSV ends with the same trials as one run
/// through: TPE stopped after 6 of 10 trials; CMA-ES after 11 of 16, in its second generation,
/// and resumed into its second.
#[test]
fn an_interrupted_and_resumed_study_ends_like_one_run_through() {
    let (_, play) = hopper_episode("resume");
    for (kind, trials, stop_after) in [(Kind::Tpe, 10, 6), (Kind::Cmaes, 16, 11)] {
        interrupt_and_resume(&play, settings(trials, kind, 11), stop_after);
    }
}

fn interrupt_and_resume(play: &(dyn Fn(&Theta) -> Outcome + Sync), s: Settings, stop_after: usize) {
    let never = AtomicBool::new(false);
    let through = optimize::run(
        &s,
        &[],
        Player::Parallel { jobs: 2, play },
        &never,
        &mut |_| Ok(()),
    )
    .unwrap();

    let dir = temp(&format!("resume-{:?}", s.sampler));
    let mut writer = TrialWriter::open(&dir, 2, false).unwrap();
    // As SIGINT would: the stop comes while an episode that is not its round's last plays.
    let stop = AtomicBool::new(false);
    let mut played = 0;
    let mut interrupted = |t: &Theta| {
        played += 1;
        if played == stop_after {
            stop.store(true, Ordering::Relaxed);
        }
        play(t)
    };
    let first = optimize::run(
        &s,
        &[],
        Player::Sequential(&mut interrupted),
        &stop,
        &mut |t| Ok(writer.write(t)?),
    )
    .unwrap();
    assert_eq!(
        first.len(),
        stop_after,
        "the stop takes effect after trial {stop_after}"
    );
    let finished = read_trials(&dir, 2, 0.35).unwrap();
    assert_eq!(finished.len(), stop_after);
    let resumed = optimize::run(
        &s,
        &finished,
        Player::Parallel { jobs: 2, play },
        &never,
        &mut |t| Ok(writer.write(t)?),
    )
    .unwrap();
    assert_eq!(resumed.len(), s.trials);
    for (a, b) in through.iter().zip(&resumed) {
        assert_eq!(a.theta, b.theta, "{:?} trial {}", s.sampler, a.number);
        assert_eq!(a.cost, b.cost, "{:?} trial {}", s.sampler, a.number);
    }
    // The CSV holds them all, in order, as read back.
    let all: Vec<Trial> = read_trials(&dir, 2, 0.35).unwrap();
    assert_eq!(
        all.iter().map(|t| t.number).collect::<Vec<_>>(),
        (0..s.trials).collect::<Vec<_>>()
    );
    assert_eq!(
        all.iter().map(|t| t.cost).collect::<Vec<_>>(),
        through.iter().map(|t| t.cost).collect::<Vec<_>>()
    );
}

/// `telerun optimize` writes the study, the best trajectory and the figures; refuses to
/// overwrite a study; resumes to a larger total.
#[test]
fn the_cli_writes_the_study_and_resumes_it() {
    let dir = temp("cli");
    let traj = dir.join("demo.json");
    std::fs::write(
        &traj,
        serde_json::to_string(&demo_trajectory("cli")).unwrap(),
    )
    .unwrap();
    let out_dir = dir.join("study");
    let args = |trials: &str| {
        vec![
            "optimize".to_string(),
            traj.display().to_string(),
            "--trials".into(),
            trials.into(),
            "--transient".into(),
            "1".into(),
            "--periods".into(),
            "3".into(),
            "--out".into(),
            out_dir.display().to_string(),
        ]
    };
    let run = |a: Vec<String>| telerun(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let out = run(args("6"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["trials"], 6);
    assert!(report["best"]["cost"].as_f64().unwrap() > 0.0);
    for f in [
        "study.json",
        "study.csv",
        "best.json",
        "history.svg",
        "parameters.svg",
        "importance.svg",
    ] {
        assert!(out_dir.join(f).is_file(), "no {f}");
    }
    let best = Trajectory::load(&out_dir.join("best.json")).unwrap();
    assert!(within(&best.theta, &best.bounds));
    let again = run(args("6"));
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));
    telerun_ok(&[
        "optimize",
        "--resume",
        out_dir.to_str().unwrap(),
        "--trials",
        "8",
    ]);
    assert_eq!(read_trials(&out_dir, 2, 0.35).unwrap().len(), 8);
}

/// Optuna 5.1's split and weights: γ(n) = min(⌈0.1 n⌉, 25) good trials; weight 1 for the
/// newest 25 observations, a ramp from 1/n for the older ones.
#[test]
fn tpe_split_and_weights_are_optunas() {
    let counts: Vec<usize> = [1, 10, 11, 50, 250, 300].map(tpe::good_count).to_vec();
    assert_eq!(counts, [1, 1, 2, 5, 25, 25]);
    assert_eq!(tpe::weights(3), [1.0; 3]);
    let w = tpe::weights(30);
    assert_eq!(w.len(), 30);
    // linspace(1/30, 1, 5): 1/30, 0.275, 0.5167, 0.7583, 1.
    for (got, expected) in w[..5]
        .iter()
        .zip([1.0 / 30.0, 0.275, 0.516_667, 0.758_333, 1.0])
    {
        assert!((got - expected).abs() < 1e-6, "{w:?}");
    }
    assert!(w[5..].iter().all(|v| *v == 1.0));
}

/// The Parzen estimator of observations 0.2, 0.5, 0.6 in [0, 1], by hand: bandwidths are the
/// larger neighbour distance, the outermost observations ignoring the bounds (0.3, 0.3, 0.1),
/// clipped below at 1 / (n + 2) = 0.2, so (0.3, 0.3, 0.2); the prior kernel sits at 0.5 with
/// spread 1; all four weigh 1/4. The mixture of truncated normals then has log density
/// ln Σ_k ¼ φ((x − μ_k)/σ_k) / (σ_k (Φ((1 − μ_k)/σ_k) − Φ(−μ_k/σ_k))): 0.300205 at x = 0.5
/// and −0.273290 at x = 0.05 (evaluated with erf).
#[test]
fn the_parzen_estimator_matches_hand_computed_densities() {
    let p = tpe::Parzen::new(&[vec![0.2], vec![0.5], vec![0.6]], &[[0.0, 1.0]]);
    assert!((p.log_pdf(&[0.5]) - 0.300_204_642).abs() < 1e-8);
    assert!((p.log_pdf(&[0.05]) + 0.273_290_053).abs() < 1e-8);
    // Draws stay in the bounds and follow the density: the mixture's mass below 0.35 by the
    // same formula is 0.3324 (the four kernels' truncated CDFs).
    let mut rng = StdRng::seed_from_u64(1);
    let draws: Vec<f64> = (0..20_000).map(|_| p.sample(&mut rng)[0]).collect();
    assert!(draws.iter().all(|x| (0.0..=1.0).contains(x)));
    let below = draws.iter().filter(|x| **x < 0.35).count() as f64 / draws.len() as f64;
    assert!((below - 0.3324).abs() < 0.015, "{below}");
}

/// Bounds for another number of channels than Θ0 are refused before any trial (a study
/// resumed after its trajectory was fitted again over other channels).
#[test]
fn bounds_of_other_channels_are_refused() {
    let mut s = settings(8, Kind::Tpe, 0);
    s.bounds.gain.push([0.8, 1.2]);
    let stop = AtomicBool::new(false);
    let e = optimize::run(
        &s,
        &[],
        Player::Parallel {
            jobs: 1,
            play: &bowl,
        },
        &stop,
        &mut |_| Ok(()),
    )
    .unwrap_err();
    assert!(
        matches!(e, optimize::OptimizeError::Channels { channels: 2, .. }),
        "{e}"
    );
}

/// Regression: a failed trial's error text went into `study.csv` with its commas and line
/// breaks replaced by hand; now it is quoted (RFC 4180, the `csv` crate) and reads back as it
/// was. A row cut short by a kill, the file's last, is dropped on reading.
#[test]
fn a_trials_error_text_survives_the_study_file_verbatim() {
    let dir = temp("error-text");
    let mut writer = TrialWriter::open(&dir, 2, false).unwrap();
    let error = "robot failed at tick 12, \"q_u_1\" non-finite\nsecond line";
    let theta = Theta::nominal(12.5, vec![0.0, 0.25]);
    writer
        .write(&Trial {
            number: 0,
            theta: theta.clone(),
            state: State::Fail,
            cost: None,
            metrics: None,
            error: Some(error.to_string()),
        })
        .unwrap();
    writer
        .write(&Trial {
            number: 1,
            theta: theta.clone(),
            state: State::Complete,
            cost: Some(0.5),
            metrics: Some(metrics(0.5, 0.3, 0.35)),
            error: None,
        })
        .unwrap();
    drop(writer);
    let path = dir.join("study.csv");
    let mut text = std::fs::read_to_string(&path).unwrap();
    // A third row, killed half-way through.
    text.push_str("2,complete,1.0,1.0");
    std::fs::write(&path, text).unwrap();
    let trials = read_trials(&dir, 2, 0.35).unwrap();
    assert_eq!(trials.len(), 2);
    assert_eq!(trials[0].error.as_deref(), Some(error));
    assert_eq!(trials[0].theta, theta);
    assert_eq!(trials[1].cost, Some(0.5));
    assert_eq!(trials[1].metrics.as_ref().unwrap().v_m_s, 0.3);
    let _ = std::fs::remove_dir_all(&dir);
}
