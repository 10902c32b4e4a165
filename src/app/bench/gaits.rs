//! The quadruped's CPG gaits from seeded starts: each preset (trot slow and fast, pace, walk
//! fast and slow, bound), rigid and elastic, from `seeds` random starts (the network's phases uniform
//! in [0, 2π), its amplitudes 0.1: the robot standing while the pattern forms), walked for
//! `seconds` of sim time on flat ground ([`CpgWalker`]); a run ends when the robot falls
//! (`QuadrupedState::fallen`).

use rand::rngs::StdRng;
use rand::{RngExt as _, SeedableRng as _};
use serde::Serialize;

use super::{median, BenchError};
use crate::config::quadruped::{QuadrupedDescription, LEGS};
use crate::gait::cpg::Preset;
use crate::replay::cost_of_transport;
use crate::robot::sim::quadruped::CpgWalker;

/// Every preset: the four the CPG report made walk on the ground (table 2.5), and the pace
/// and the bound it did not.
const GAITS: [Preset; 6] = Preset::ALL;

/// One seeded run.
#[derive(Debug, Serialize)]
pub struct GaitRun {
    /// Its seed.
    pub seed: u64,
    /// When it fell, s (none: it did not).
    pub fell_at_s: Option<f64>,
    /// Its mean forward speed, m/s.
    pub v_m_s: f64,
    /// E / (m g d) with E the motors' net work (none unless it moved 1 cm forward).
    pub cot: Option<f64>,
}

/// One gait on one setting.
#[derive(Debug, Serialize)]
pub struct GaitFigure {
    /// The preset.
    pub gait: &'static str,
    /// `rigid` (every joint a stiff servo) or `elastic`.
    pub setting: &'static str,
    /// Sim time per run, s.
    pub seconds: f64,
    /// Runs that fell.
    pub falls: usize,
    /// The median speed, m/s.
    pub v_median_m_s: f64,
    /// Each run.
    pub runs: Vec<GaitRun>,
}

/// Every gait, rigid and elastic, from `seeds` seeded starts of `seconds` each.
pub fn gait_figures(seconds: f64, seeds: usize) -> Result<Vec<GaitFigure>, BenchError> {
    let elastic = QuadrupedDescription::load("quadruped")?;
    let mut rigid = elastic.clone();
    rigid.actuators.rigid = [true; 3];
    let ticks = (seconds * elastic.control_rate_hz).round() as u64;
    let mut figures = Vec::new();
    for (setting, d) in [("rigid", &rigid), ("elastic", &elastic)] {
        for preset in GAITS {
            let runs = (0..seeds as u64)
                .map(|seed| {
                    let mut rng = StdRng::seed_from_u64(seed);
                    let theta =
                        std::array::from_fn(|_| rng.random_range(0.0..std::f64::consts::TAU));
                    let mut walker = CpgWalker::starting(d, preset, [0.1; LEGS], theta);
                    let x0 = walker.sim().state().position[0];
                    let start = walker.sim().ledger();
                    let mut fell_at_s = None;
                    for _ in 0..ticks {
                        walker.step().map_err(BenchError::Robot)?;
                        let s = walker.sim().state();
                        if s.fallen() {
                            fell_at_s = Some(s.t);
                            break;
                        }
                    }
                    let s = walker.sim().state();
                    let distance = s.position[0] - x0;
                    let work = walker.sim().ledger().since(&start).motor_work;
                    Ok(GaitRun {
                        seed,
                        fell_at_s,
                        v_m_s: distance / s.t,
                        cot: (distance >= 0.01)
                            .then(|| cost_of_transport(work, d.mass_kg(), distance)),
                    })
                })
                .collect::<Result<Vec<_>, BenchError>>()?;
            let speeds: Vec<f64> = runs.iter().map(|r| r.v_m_s).collect();
            figures.push(GaitFigure {
                gait: preset.name(),
                setting,
                seconds,
                falls: runs.iter().filter(|r| r.fell_at_s.is_some()).count(),
                v_median_m_s: median(&speeds),
                runs,
            });
        }
    }
    Ok(figures)
}
