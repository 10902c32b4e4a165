//! The Hopf network's gaits (`telerun::gait::cpg`) from random starts: every preset's footfall
//! pattern emerges within 2 s and holds, measured on the liftoffs (θ passing 2π → 0) as
//! fractions of the stride against FR's, and compared with what §2.2.1 of "Quadruped
//! Locomotion with Central Pattern Generators and Deep Reinforcement Learning" pairs: trot
//! FR+RL / FL+RR, pace FR+RR / FL+RL, bound FR+FL / RR+RL, the pairs half a cycle apart; the
//! walk one leg a quarter cycle after another, FR → RR → FL → RL (a diagonal sequence:
//! `gait::cpg`'s note).

use rand::rngs::StdRng;
use rand::{RngExt as _, SeedableRng as _};
use telerun::gait::cpg::{Network, Preset, DT, LEGS};

/// Liftoff lag of FL, RR and RL behind FR, fractions of a stride, per footfall pattern.
fn expected_lags(preset: Preset) -> [f64; LEGS] {
    match preset {
        Preset::TrotSlow | Preset::TrotFast => [0.0, 0.5, 0.5, 0.0],
        Preset::Pace => [0.0, 0.5, 0.0, 0.5],
        Preset::Bound => [0.0, 0.0, 0.5, 0.5],
        Preset::WalkFast | Preset::WalkSlow => [0.0, 0.5, 0.25, 0.75],
    }
}

/// How far apart two fractions of a cycle are, on the circle (0 ..= 0.5).
fn cycle_distance(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(1.0);
    d.min(1.0 - d)
}

/// What a run shows after `settle` s: each leg's worst lag error and the worst |r − 1|.
struct Settled {
    lag_error: [f64; LEGS],
    r_error: f64,
    strides: usize,
}

fn run(preset: Preset, seed: u64, seconds: f64, settle: f64) -> Settled {
    let mut rng = StdRng::seed_from_u64(seed);
    let theta = std::array::from_fn(|_| rng.random_range(0.0..std::f64::consts::TAU));
    // From near rest: the amplitudes grow to the limit cycle as the phases lock.
    let mut network = Network::new(&preset.gait(), [0.1; LEGS], theta);
    let mut liftoffs: [Vec<f64>; LEGS] = Default::default();
    let mut r_error = 0.0_f64;
    let ticks = (seconds / DT).round() as u64;
    for tick in 1..=ticks {
        let before = network.theta();
        network.step(DT);
        let t = tick as f64 * DT;
        for (leg, (now, was)) in network.theta().iter().zip(before).enumerate() {
            if *now < was {
                liftoffs[leg].push(t);
            }
        }
        if t >= settle {
            r_error = network
                .r()
                .iter()
                .fold(r_error, |m, r| m.max((r - 1.0).abs()));
        }
    }
    let fr: Vec<f64> = liftoffs[0]
        .iter()
        .copied()
        .filter(|t| *t >= settle)
        .collect();
    let expected = expected_lags(preset);
    let mut lag_error = [0.0_f64; LEGS];
    for stride in fr.windows(2) {
        let period = stride[1] - stride[0];
        for leg in 1..LEGS {
            let next = liftoffs[leg]
                .iter()
                .find(|t| **t >= stride[0])
                .expect("the leg lifts off within the stride");
            let lag = (next - stride[0]) / period;
            lag_error[leg] = lag_error[leg].max(cycle_distance(lag, expected[leg]));
        }
    }
    Settled {
        lag_error,
        r_error,
        strides: fr.len().saturating_sub(1),
    }
}

/// The earliest time, on a 0.1 s grid, after which a run of `seconds` from `seed` holds
/// its pattern (every leg within 0.02 of a cycle of its lag on every stride, at least
/// `min_strides` of them) and r stays within 1 % of √μ = 1.
fn settled_after(preset: Preset, seed: u64, seconds: f64, min_strides: usize) -> Option<f64> {
    (1..=30).map(|k| f64::from(k) * 0.1).find(|settle| {
        let s = run(preset, seed, seconds, *settle);
        s.strides >= min_strides && s.r_error < 0.01 && s.lag_error.iter().all(|e| *e < 0.02)
    })
}

/// Ten seeded random phases per preset, the amplitudes from 0.1: within 2 s the pattern
/// holds for the 10 s run's rest (at least 6 strides: the slow walk's is 1/4 + 1 s).
#[test]
fn every_preset_finds_its_footfall_pattern_within_two_seconds_and_keeps_it() {
    for preset in Preset::ALL {
        // Never settled in the run: infinitely late.
        let settled: Vec<f64> = (0..10)
            .map(|seed| settled_after(preset, seed, 10.0, 6).unwrap_or(f64::INFINITY))
            .collect();
        let worst = settled.iter().copied().fold(0.0, f64::max);
        println!("{preset}: the pattern holds after {settled:.1?} s (worst {worst:.1} s)");
        assert!(worst <= 2.0, "{preset}: {settled:?}");
    }
}
