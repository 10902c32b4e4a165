//! A study over a CPG gait's Θ on the simulated quadruped (`telerun optimize cpg:PRESET`):
//! the preset's frequencies and foot path ([`SEARCHED`]: ω_stance, ω_swing, d_step, g_c, g_p
//! of the CPG report's eqs. 2.2–2.4) searched by the samplers every study uses
//! (`optimize::sampler`: TPE, CMA-ES, random) for the lowest CoT_v0 (eq. 3.10) or CoT, each
//! trial one episode as `replay cpg:PRESET` plays it (`replay::Episode` on a
//! `QuadrupedRobot` with the preset's gains, driven by a `CpgSource`). A trial whose robot
//! falls (`QuadrupedState::fallen` at its end) or diverges is failed: the sampler learns that
//! region is infeasible.
//!
//! Trials run one after the other (ask, play, tell), so the study follows from its seed. The
//! coupling and the height h stay the preset's: the coupling only sets how fast the pattern
//! forms (r_j w_ij with every r at √μ), and h is the standing height the servo and the
//! robot's file are built around.

use std::collections::BTreeMap;
use std::time::Instant;

use serde::Serialize;

use crate::config::quadruped::QuadrupedDescription;
use crate::config::{LoadError, RobotDescription, Setting};
use crate::gait::cpg::{Gait, Preset, UnknownPreset};
use crate::optimize::sampler::{Kind, Sampler};
use crate::optimize::Objective;
use crate::replay::{Episode, Metrics};
use crate::robot::sim::quadruped::{CpgSource, QuadrupedRobot};

/// The parameters searched.
pub const SEARCHED: [&str; 5] = ["omega_stance", "omega_swing", "d_step", "g_c", "g_p"];

/// What to search, and how.
#[derive(Debug, Clone)]
pub struct CpgStudyRequest {
    /// The preset whose Θ is the baseline and the centre of the search.
    pub preset: String,
    /// Trials besides the baseline.
    pub trials: usize,
    /// Random trials before TPE.
    pub startup: usize,
    /// The sampler.
    pub sampler: Kind,
    /// Its seed.
    pub seed: u64,
    /// What is minimised.
    pub objective: Objective,
    /// v0 of eq. 3.10, m/s.
    pub v0: f64,
    /// Transient strides per episode.
    pub transient: u32,
    /// Measured strides per episode.
    pub periods: u32,
    /// The quadruped's description.
    pub robot: String,
    /// Keys of its file changed.
    pub set: Vec<Setting>,
}

/// One trial.
#[derive(Debug, Clone, Serialize)]
pub struct CpgTrial {
    /// Its number (the baseline is none).
    pub number: Option<usize>,
    /// Θ played.
    pub theta: BTreeMap<String, f64>,
    /// Its cost; none when it failed.
    pub cost: Option<f64>,
    /// v, m/s.
    pub v_m_s: Option<f64>,
    /// CoT.
    pub cot: Option<f64>,
    /// Why it failed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failed: Option<String>,
}

/// What a study found.
#[derive(Debug, Serialize)]
pub struct CpgStudyReport {
    /// The preset.
    pub preset: String,
    /// The objective.
    pub objective: Objective,
    /// The sampler.
    pub sampler: Kind,
    /// The bounds searched, per parameter of [`SEARCHED`].
    pub bounds: BTreeMap<String, [f64; 2]>,
    /// The preset's own Θ, played.
    pub baseline: CpgTrial,
    /// The lowest-cost trial, if any completed.
    pub best: Option<CpgTrial>,
    /// Every trial, in order.
    pub trials: Vec<CpgTrial>,
    /// Wall time of the study, s.
    pub wall_s: f64,
}

/// Why a study could not run.
#[derive(Debug, thiserror::Error)]
pub enum CpgStudyError {
    /// No preset of that name.
    #[error(transparent)]
    Preset(#[from] UnknownPreset),
    /// The robot could not be loaded.
    #[error(transparent)]
    Robot(#[from] LoadError),
    /// The robot is not a quadruped.
    #[error("robot `{0}`: a CPG gait walks a quadruped")]
    NotQuadruped(String),
    /// v0 or the periods cannot be used.
    #[error("{0}")]
    Bad(String),
}

/// The search's bounds around `gait`: each frequency from half to twice the preset's, the
/// step length and the swing's clearance 1–8 cm, the stance's push 0–2 cm.
pub fn bounds(gait: &Gait) -> Vec<[f64; 2]> {
    let (stance, swing) = (gait.hopf.omega_stance, gait.hopf.omega_swing);
    vec![
        [0.5 * stance, 2.0 * stance],
        [0.5 * swing, 2.0 * swing],
        [0.01, 0.08],
        [0.01, 0.08],
        [0.0, 0.02],
    ]
}

/// Runs the study `request` describes.
pub fn cpg_study(request: &CpgStudyRequest) -> Result<CpgStudyReport, CpgStudyError> {
    let preset: Preset = request.preset.parse()?;
    let source = RobotDescription::source(&request.robot, &request.set)?;
    let RobotDescription::Quadruped(d) = RobotDescription::from_source(&source)? else {
        return Err(CpgStudyError::NotQuadruped(request.robot.clone()));
    };
    if !(request.v0.is_finite() && request.v0 != 0.0) || request.periods == 0 {
        return Err(CpgStudyError::Bad(format!(
            "v0 = {} and {} measured periods: v0 must be finite and non-zero, the periods at \
             least 1",
            request.v0, request.periods
        )));
    }
    let started = Instant::now();
    let base = preset.gait();
    let bounds = bounds(&base);
    let start: Vec<f64> = SEARCHED.iter().filter_map(|n| base.get(n)).collect();
    let mut sampler = Sampler::new(
        request.sampler,
        request.startup,
        bounds.clone(),
        &start,
        request.seed,
    );
    let baseline = trial(request, &d, base, None);
    let mut trials = Vec::with_capacity(request.trials);
    for number in 0..request.trials {
        let x = sampler.ask();
        let mut gait = base;
        for (name, value) in SEARCHED.iter().zip(&x) {
            gait.set(name, *value);
        }
        let t = trial(request, &d, gait, Some(number));
        sampler.tell(&x, t.cost);
        trials.push(t);
    }
    let best = trials
        .iter()
        .filter(|t| t.cost.is_some())
        .min_by(|a, b| {
            a.cost
                .partial_cmp(&b.cost)
                .unwrap_or(std::cmp::Ordering::Equal)
        })
        .cloned();
    Ok(CpgStudyReport {
        preset: preset.name().to_string(),
        objective: request.objective,
        sampler: request.sampler,
        bounds: SEARCHED
            .iter()
            .zip(&bounds)
            .map(|(n, b)| (n.to_string(), *b))
            .collect(),
        baseline,
        best,
        trials,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// One episode of `gait`, scored.
fn trial(
    request: &CpgStudyRequest,
    d: &QuadrupedDescription,
    gait: Gait,
    number: Option<usize>,
) -> CpgTrial {
    let theta = Gait::THETA
        .iter()
        .filter_map(|n| gait.get(n).map(|v| (n.to_string(), v)))
        .collect();
    let played = play(request, d, gait);
    let (cost, failed) = match &played {
        Ok(m) => (Some(request.objective.cost(m)), None),
        Err(why) => (None, Some(why.clone())),
    };
    let metrics = played.ok();
    CpgTrial {
        number,
        theta,
        cost,
        v_m_s: metrics.as_ref().map(|m| m.v_m_s),
        cot: metrics.as_ref().map(|m| m.cot),
        failed,
    }
}

fn play(
    request: &CpgStudyRequest,
    d: &QuadrupedDescription,
    gait: Gait,
) -> Result<Metrics, String> {
    let mut robot = QuadrupedRobot::with_gains(d, gait.gains.into());
    let mut cpg = CpgSource::new(gait, d);
    let episode = Episode {
        transient: request.transient,
        periods: request.periods,
        ..Episode::thesis(d.mass_kg(), request.v0)
    };
    let metrics = episode
        .run(&mut robot, &mut cpg, |_, _, _| {})
        .map_err(|e| e.to_string())?;
    let end = robot.sim().state();
    if end.fallen() {
        return Err(format!("fell (trunk at {:.3} m)", end.position[2]));
    }
    Ok(metrics)
}
