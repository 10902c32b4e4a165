//! The fitter on synthetic recordings made here from known coefficients (noise, amplitude
//! jitter, a start-up transient), on a simulated demonstration it has never seen, and on bad
//! input.

use std::f64::consts::PI;

use telerun::fit::fourier::Series;
use telerun::fit::trajectory::{Bounds, Trajectory};
use telerun::fit::{fit, FitError};

/// Known gait: appendix B's joint-1 magnitudes, a made-up joint 2, ω = 2π · 2.04 Hz, φ = 0.06 s.
fn truth() -> (Series, Series, f64, f64) {
    let joint1 = Series {
        a0: 0.3905,
        a: vec![-0.1963, 0.0707, -0.0210, 0.0080],
        b: vec![0.0370, -0.0250, 0.0120, -0.0040],
    };
    let joint2 = Series {
        a0: 0.52,
        a: vec![0.1500, -0.0300, 0.0150, 0.0050],
        b: vec![-0.0800, 0.0400, -0.0100, 0.0030],
    };
    (joint1, joint2, 2.0 * PI * 2.04, 0.06)
}

/// A deterministic xorshift64* stream of uniform numbers in [0, 1).
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A standard normal sample (Box–Muller).
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.next().max(1e-300), self.next());
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}

/// 30 s at 1 kHz of [`truth`]'s gait (see [`synthetic_of`]).
fn synthetic() -> (Vec<f64>, [Vec<f64>; 2], [Vec<f64>; 2]) {
    synthetic_of(truth())
}

/// 30 s at 1 kHz: 3 s standing at a0, 2 s ramping in, then the gait with ±5 % amplitude jitter
/// per period and σ = 0.01 rad noise.
fn synthetic_of(
    (j1, j2, omega, phi): (Series, Series, f64, f64),
) -> (Vec<f64>, [Vec<f64>; 2], [Vec<f64>; 2]) {
    let period = 2.0 * PI / omega;
    let mut rng = Uniform(0x9e37_79b9_7f4a_7c15);
    let jitter: Vec<f64> = (0..100).map(|_| 1.0 + 0.1 * (rng.next() - 0.5)).collect();
    let t: Vec<f64> = (0..30_000).map(|i| i as f64 * 1e-3).collect();
    let mut clean = [Vec::new(), Vec::new()];
    let mut noisy = [Vec::new(), Vec::new()];
    for &ti in &t {
        let envelope = ((ti - 3.0) / 2.0).clamp(0.0, 1.0);
        let k = (ti / period) as usize;
        for (j, (series, shift)) in [(&j1, 0.0), (&j2, phi)].into_iter().enumerate() {
            let exact = series.eval(ti, omega, shift);
            clean[j].push(exact);
            let wobble = (exact - series.a0) * envelope * jitter[k];
            noisy[j].push(series.a0 + wobble + 0.01 * rng.normal());
        }
    }
    (t, clean, noisy)
}

#[test]
fn fitting_a_synthetic_demonstration_recovers_the_gait() {
    let (t, clean, noisy) = synthetic();
    let (j1, j2, omega, phi) = truth();
    let f = fit(&t, &[("q_da_1", &noisy[0]), ("q_da_2", &noisy[1])], None, 4).unwrap();
    assert!(
        (f.omega0 / omega - 1.0).abs() < 0.002,
        "ω0 {} vs {omega}",
        f.omega0
    );
    // φ0 is the offset between the channels' fundamentals: a1 cos u + b1 sin u has the phase
    // atan2(a1, b1), and joint 2's runs φ ahead of its own coefficients' phase.
    let phase = |s: &Series| s.a[0].atan2(s.b[0]);
    let expected = telerun::kinematics::wrap_angle(phase(&j2) + omega * phi - phase(&j1)) / omega;
    assert!(
        (f.phases[1] - expected).abs() < 0.002,
        "φ0 {} vs {expected}",
        f.phases[1]
    );
    assert!(
        f.window.0 >= 4.0,
        "the window {:?} kept the start-up",
        f.window
    );
    assert!(f.periods >= 40, "{} periods", f.periods);
    // At θ0 the model reproduces the noise-free signal.
    for (k, shift) in [(0, 0.0), (1, f.phases[1])] {
        let series = &f.channels[k].series;
        let (sum, n) = t
            .iter()
            .zip(&clean[k])
            .filter(|(ti, _)| **ti >= f.window.0)
            .fold((0.0, 0), |(s, n), (ti, y)| {
                (s + (series.eval(*ti, f.omega0, shift) - y).powi(2), n + 1)
            });
        let rmse = (sum / n as f64).sqrt();
        assert!(rmse <= 0.005, "channel {}: RMSE {rmse} rad", k + 1);
    }
    // Joint 1's coefficients (its time axis is the recording's own).
    let got = &f.channels[0].series;
    assert!((got.a0 - j1.a0).abs() < 0.005, "a0 {} vs {}", got.a0, j1.a0);
    for i in 0..4 {
        assert!(
            (got.a[i] - j1.a[i]).abs() < 0.005,
            "a{} {} vs {}",
            i + 1,
            got.a[i],
            j1.a[i]
        );
        assert!(
            (got.b[i] - j1.b[i]).abs() < 0.005,
            "b{} {} vs {}",
            i + 1,
            got.b[i],
            j1.b[i]
        );
    }
}

/// Changing φ shifts joint 2 in time by exactly the change, and leaves joint 1 alone.
/// A joint that moves twice per step: joint 1's second harmonic carries four times the
/// amplitude of its fundamental, so its PSD peaks at 2ω. The fit still finds the gait's ω
/// (regression: ω0 was the mean of 2ω and ω, and the fit refused the page's drag recording).
#[test]
fn a_channel_peaking_at_a_harmonic_does_not_fool_the_fundamental() {
    let (_, j2, omega, phi) = truth();
    let j1 = Series {
        a0: -0.35,
        a: vec![0.04, 0.16, 0.01, 0.0],
        b: vec![0.02, -0.05, 0.0, 0.005],
    };
    let (t, clean, noisy) = synthetic_of((j1, j2, omega, phi));
    let f = fit(&t, &[("q_da_1", &noisy[0]), ("q_da_2", &noisy[1])], None, 4).unwrap();
    assert!(
        (f.omega0 / omega - 1.0).abs() < 0.002,
        "ω0 {} vs {omega}",
        f.omega0
    );
    for (k, c) in f.channels.iter().enumerate() {
        let shift = if k == 0 { 0.0 } else { f.phases[1] };
        let from = t.partition_point(|ti| *ti < 10.0);
        let rmse = (t[from..]
            .iter()
            .zip(&clean[k][from..])
            .map(|(ti, y)| (c.series.eval(*ti, f.omega0, shift) - y).powi(2))
            .sum::<f64>()
            / (t.len() - from) as f64)
            .sqrt();
        assert!(
            rmse <= 0.005,
            "{}: RMSE {rmse} against the clean signal",
            c.name
        );
    }
}

/// A joint that barely moves with the gait: the page's 2 Hz drag swings joint 2 by 0.27 rad
/// while joint 1 wanders by 0.02 rad, its highest PSD peak anywhere (here at 1 Hz, half the
/// drag's frequency, beside a 4 Hz wobble). That joint neither sets the fundamental nor pulls
/// ω0 off 2 Hz (regression: a loaded CI run fitted the drag at 0.97 Hz, loaded runs of the
/// page test 1.87 and 2.06 Hz).
#[test]
fn a_joint_that_barely_moves_neither_picks_nor_pulls_the_fundamental() {
    let mut rng = Uniform(0x2545_f491_4f6c_dd1d);
    let t: Vec<f64> = (0..12_000).map(|i| i as f64 * 1e-3).collect();
    let (mut wander, mut drag) = (Vec::new(), Vec::new());
    for &ti in &t {
        let u = 2.0 * PI * ti;
        wander.push(
            -0.38 + 0.015 * (u * 1.0).sin() + 0.008 * (u * 4.0 + 0.3).sin() + 0.004 * rng.normal(),
        );
        drag.push(0.39 + 0.27 * (u * 2.0).sin() + 0.004 * rng.normal());
    }
    let f = fit(&t, &[("q_da_1", &wander), ("q_da_2", &drag)], None, 4).unwrap();
    assert!(
        (f.omega0 / (4.0 * PI) - 1.0).abs() < 0.002,
        "ω0 = {} rad/s, {} Hz",
        f.omega0,
        f.omega0 / (2.0 * PI)
    );
}

/// The operator lets go before the recording stops: the last second holds still. The steady
/// window skips that ragged end as it skips the start-up (regression: the window was counted
/// back from the end and held one period, and the fit refused a browser demonstration).
#[test]
fn a_ragged_end_does_not_hide_the_steady_part() {
    let (t, _, mut noisy) = synthetic();
    let (j1, j2, omega, _) = truth();
    let cut = t.partition_point(|ti| *ti < 29.0);
    for (channel, a0) in noisy.iter_mut().zip([j1.a0, j2.a0]) {
        channel[cut..]
            .iter_mut()
            .for_each(|v| *v = a0 + 0.2 * (*v - a0));
    }
    let f = fit(&t, &[("q_da_1", &noisy[0]), ("q_da_2", &noisy[1])], None, 4).unwrap();
    assert!(
        (f.omega0 / omega - 1.0).abs() < 0.002,
        "ω0 {} vs {omega}",
        f.omega0
    );
    assert!(
        f.window.1 <= 29.0 + 2.0 * PI / omega,
        "window {:?}",
        f.window
    );
    assert!(f.periods >= 40, "{} periods", f.periods);
}

#[test]
fn phi_shifts_joint_2_by_exactly_its_change() {
    let (t, _, noisy) = synthetic();
    let f = fit(&t, &[("q_da_1", &noisy[0]), ("q_da_2", &noisy[1])], None, 4).unwrap();
    let joint2 = &f.channels[1].series;
    for dphi in [0.013, -0.05, 0.1] {
        for ti in [4.0, 7.3, 12.25] {
            let shifted = joint2.eval(ti, f.omega0, f.phases[1] + dphi);
            let moved = joint2.eval(ti + dphi, f.omega0, f.phases[1]);
            assert!((shifted - moved).abs() < 1e-12);
        }
    }
}

/// A demonstration from the simulator, which the fitter was not written against: the scripted
/// operator's 2 Hz comes back as ω0 = 4π rad/s, and the series follows the mean period closely.
#[test]
fn fitting_a_simulated_demonstration() {
    let path = std::env::temp_dir().join(format!("telerun-fit-{}.csv", std::process::id()));
    crate::common::telerun_ok(&[
        "record",
        "--seconds",
        "20",
        "--force",
        "--out",
        path.to_str().unwrap(),
    ]);
    let read = telerun::table::Columns::read(&path, &["t", "q_da_1", "q_da_2"]).unwrap();
    let [t, q1, q2] = [&read.columns[0], &read.columns[1], &read.columns[2]];
    let f = fit(t, &[("q_da_1", q1), ("q_da_2", q2)], None, 4).unwrap();
    assert!(
        (f.omega0 / (4.0 * PI) - 1.0).abs() < 0.005,
        "ω0 = {}",
        f.omega0
    );
    for c in &f.channels {
        let range = c.mean.iter().copied().fold(f64::MIN, f64::max)
            - c.mean.iter().copied().fold(f64::MAX, f64::min);
        assert!(
            c.rmse_mean < 0.1 * range,
            "{}: RMSE {} of a {range} rad swing",
            c.name,
            c.rmse_mean
        );
    }
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(path.with_extension("json")).ok();
}

#[test]
fn bad_input_is_refused_with_the_reason() {
    let t: Vec<f64> = (0..5000).map(|i| i as f64 * 1e-3).collect();
    let wave: Vec<f64> = t.iter().map(|x| (2.0 * PI * 2.0 * x).sin()).collect();
    let mut repeated = t.clone();
    repeated[100] = repeated[99];
    assert!(matches!(
        fit(&repeated, &[("a", &wave), ("b", &wave)], None, 4),
        Err(FitError::NotIncreasing { row: 100, .. })
    ));
    let mut backwards = t.clone();
    backwards[200] = 0.1;
    assert!(matches!(
        fit(&backwards, &[("a", &wave), ("b", &wave)], None, 4),
        Err(FitError::NotIncreasing { row: 200, .. })
    ));
    let mut nan = wave.clone();
    nan[7] = f64::NAN;
    let err = fit(&t, &[("a", &wave), ("b", &nan)], None, 4).unwrap_err();
    assert_eq!(
        err,
        FitError::NonFinite {
            channel: "b".into(),
            row: 7
        }
    );
    // Nothing that moves (a still channel beside a moving one is its constant:
    // `a_still_channel_is_its_constant`).
    let flat = vec![0.3; t.len()];
    assert!(matches!(
        fit(&t, &[("flat", &flat)], None, 4),
        Err(FitError::NoPeak { .. })
    ));
    // 1.2 s of a 2 Hz wave: two whole periods.
    let short_t = &t[..1200];
    let short = &wave[..1200];
    assert!(matches!(
        fit(short_t, &[("a", short), ("b", short)], None, 4),
        Err(FitError::TooFewPeriods { found: 2, .. })
    ));
    assert!(matches!(
        fit(&t[..10], &[("a", &wave[..10]), ("b", &wave[..10])], None, 4),
        Err(FitError::TooShort(10))
    ));
    // A window with no samples is refused: past the end (the recording is 0–4.999 s), or empty.
    for window in [(6.0, 9.0), (3.0, 2.0)] {
        assert!(matches!(
            fit(&t, &[("a", &wave), ("b", &wave)], Some(window), 4),
            Err(FitError::BadWindow { .. })
        ));
    }
}

/// A window that reaches past an end of the recording is clipped to it (the case:
/// `--to 33` on a recording that ends at 32.999 s): the same fit as the window that ends there.
#[test]
fn a_window_past_the_end_is_clipped_to_the_recording() {
    let t: Vec<f64> = (0..5000).map(|i| i as f64 * 1e-3).collect();
    let wave: Vec<f64> = t.iter().map(|x| (2.0 * PI * 2.0 * x).sin()).collect();
    let clipped = fit(&t, &[("a", &wave), ("b", &wave)], Some((-1.0, 9.0)), 4).unwrap();
    let exact = fit(&t, &[("a", &wave), ("b", &wave)], Some((0.0, 4.999)), 4).unwrap();
    assert_eq!(clipped, exact);
    assert!((clipped.omega0 - 2.0 * PI * 2.0).abs() < 1e-6);
}

/// Θ0 always lies within its bounds: a demonstration whose joint 2 leads (φ0 < 0, which table
/// 3.3's absolute φ ∈ [0, 0.24] s would exclude) gets bounds centred on Θ0 with table 3.3's
/// widths: A 1 ± 0.2, d 0 ± 0.1 rad, T0 ± 0.1 s, φ0 ± 0.12 s.
#[test]
fn a_leading_joint_2_gets_bounds_that_hold_theta0() {
    let (j1, j2, omega, _) = truth();
    // With these series the fit reports φ0 = φ − 0.22 s: φ = 0.12 s gives φ0 ≈ −0.1 s.
    let (t, _, noisy) = synthetic_of((j1, j2, omega, 0.12));
    let f = fit(&t, &[("q_da_1", &noisy[0]), ("q_da_2", &noisy[1])], None, 4).unwrap();
    assert!(f.phases[1] < 0.0, "φ0 = {}", f.phases[1]);
    let trajectory = Trajectory::from_fit(&f, "synthetic", Some(0.3));
    assert_eq!(trajectory.validate(), Ok(()));
    let b = trajectory.bounds;
    assert_eq!(
        (b.gain.clone(), b.offset.clone(), b.phase[0]),
        (vec![[0.8, 1.2]; 2], vec![[-0.1, 0.1]; 2], [0.0, 0.0])
    );
    let phi = b.phase[1];
    assert!(
        (phi[0] - (f.phases[1] - 0.12)).abs() < 1e-15
            && (phi[1] - (f.phases[1] + 0.12)).abs() < 1e-15
    );
    let period = 2.0 * PI / f.omega0;
    let t_bounds = [2.0 * PI / b.omega[1], 2.0 * PI / b.omega[0]];
    assert!(
        (t_bounds[0] - (period - 0.1)).abs() < 1e-12
            && (t_bounds[1] - (period + 0.1)).abs() < 1e-12
    );
    // The thesis's own gait keeps table 3.3 as printed.
    assert_eq!(Trajectory::thesis().bounds, Bounds::table_3_3());
    assert_eq!(Trajectory::thesis().validate(), Ok(()));
}

/// A trajectory file whose Θ lies outside its bounds, or whose bounds are no interval, is
/// refused at load, the message naming the key.
#[test]
fn a_trajectory_outside_its_bounds_is_refused_by_key() {
    let path = std::env::temp_dir().join(format!("telerun-bounds-{}.json", std::process::id()));
    let write = |t: &Trajectory| std::fs::write(&path, serde_json::to_string(t).unwrap()).unwrap();
    let mut t = Trajectory::thesis();
    t.theta.phase[1] = 0.3;
    write(&t);
    let e = Trajectory::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("theta.phase[1]") && e.contains("(phi2) lies outside its bounds [0, 0.24]"),
        "{e}"
    );
    let mut t = Trajectory::thesis();
    t.bounds.omega = [12.0, 11.0];
    write(&t);
    let e = Trajectory::load(&path).unwrap_err().to_string();
    assert!(e.contains("bounds.omega"), "{e}");
    let mut t = Trajectory::thesis();
    t.channels[1].b.pop();
    write(&t);
    let e = Trajectory::load(&path).unwrap_err().to_string();
    assert!(e.contains("channels[1]") && e.contains("order is 4"), "{e}");
    let mut t = Trajectory::thesis();
    t.channels[1].joint = 1;
    write(&t);
    let e = Trajectory::load(&path).unwrap_err().to_string();
    assert!(
        e.contains("channels[1].joint") && e.contains("two channels"),
        "{e}"
    );
    write(&Trajectory::thesis());
    assert_eq!(Trajectory::load(&path).unwrap(), Trajectory::thesis());
    std::fs::remove_file(&path).ok();
}

/// A `telerun.trajectory/1` file (two `joints`, Θ and bounds by name, `phi0`) reads as the same
/// gait as version 2: the thesis's trajectory written in version 1 by hand loads equal to it.
#[test]
fn a_version_1_trajectory_reads_as_the_same_gait() {
    let t = Trajectory::thesis();
    let joint = |k: usize| {
        let c = &t.channels[k];
        serde_json::json!({"channel": c.channel, "a0": c.a0, "a": c.a, "b": c.b})
    };
    let b = Bounds::table_3_3();
    let v1 = serde_json::json!({
        "format": "telerun.trajectory/1",
        "omega0": t.omega0,
        "phi0": 0.195,
        "order": 4,
        "joints": [joint(0), joint(1)],
        "theta": {"A1": 1.0, "A2": 1.0, "d1": 0.0, "d2": 0.0, "omega": t.omega0, "phi": 0.195},
        "bounds": {"A1": b.gain[0], "A2": b.gain[1], "d1": b.offset[0], "d2": b.offset[1],
                   "omega": b.omega, "phi": b.phase[1]},
        "fit": t.fit,
        "source": t.source,
    });
    let path = std::env::temp_dir().join(format!("telerun-v1-{}.json", std::process::id()));
    std::fs::write(&path, v1.to_string()).unwrap();
    assert_eq!(Trajectory::load(&path).unwrap(), t);
    std::fs::remove_file(&path).ok();
}

/// Four channels (a biped's hips and knees, the right leg half a period behind the left):
/// the fit finds the common ω and each channel's phase against channel 1, and the trajectory
/// drives the joints the channel names give (1, 2, 4, 5) with Θ of 3 · 4 parameters.
#[test]
fn four_channels_fit_with_a_phase_each() {
    let (t, _, noisy) = synthetic_of(truth());
    let period = 2.0 * PI / truth().2;
    // The right leg: the left's signals half a period later.
    let shift = (period / 2.0 / (t[1] - t[0])).round() as usize;
    let n = t.len() - shift;
    let (left1, left2) = (&noisy[0][shift..], &noisy[1][shift..]);
    let (right1, right2) = (&noisy[0][..n], &noisy[1][..n]);
    let f = fit(
        &t[..n],
        &[
            ("q_da_1", left1),
            ("q_da_2", left2),
            ("q_da_4", right1),
            ("q_da_5", right2),
        ],
        None,
        4,
    )
    .unwrap();
    assert!((f.omega0 - truth().2).abs() < 0.01, "ω0 {}", f.omega0);
    let wrap = |x: f64| x - period * (x / period).round();
    let half = period / 2.0;
    let dt = t[1] - t[0];
    assert!(
        (wrap(f.phases[2] - half)).abs() < 2.0 * dt,
        "{:?}",
        f.phases
    );
    assert!(
        (wrap(f.phases[3] - f.phases[1] - half)).abs() < 2.0 * dt,
        "{:?}",
        f.phases
    );
    let trajectory = Trajectory::from_fit(&f, "synthetic", None);
    assert_eq!(trajectory.joints().collect::<Vec<_>>(), [0, 1, 3, 4]);
    assert_eq!(trajectory.theta.names().len(), 12);
    assert_eq!(trajectory.validate(), Ok(()));
}

/// A channel that holds still (a quadruped's abduction when nothing moves it sideways) is
/// fitted as its constant with phase 0, even as channel 1: the rhythm and the phases come
/// from the channels that move, the phases against the first of them. Two sines at 1.5 Hz,
/// the second a quarter period (1/6 s) ahead of the first, beside a constant 0.05 rad.
#[test]
fn a_still_channel_is_its_constant() {
    let (f, lead) = (1.5, 1.0 / 6.0);
    let t: Vec<f64> = (0..12_000).map(|i| i as f64 * 0.001).collect();
    let still = vec![0.05; t.len()];
    let first: Vec<f64> = t.iter().map(|t| 0.2 * (2.0 * PI * f * t).sin()).collect();
    let second: Vec<f64> = t
        .iter()
        .map(|t| 0.1 + 0.3 * (2.0 * PI * f * (t + lead)).sin())
        .collect();
    let result = fit(
        &t,
        &[("q_da_1", &still), ("q_da_2", &first), ("q_da_3", &second)],
        None,
        4,
    )
    .unwrap();
    assert!(
        (result.omega0 / (2.0 * PI) - f).abs() < 1e-3,
        "{}",
        result.omega0
    );
    let constant = &result.channels[0].series;
    assert!((constant.a0 - 0.05).abs() < 1e-12, "{constant:?}");
    assert!(constant.a.iter().chain(&constant.b).all(|c| c.abs() < 1e-9));
    assert_eq!(result.phases[0], 0.0);
    assert!(result.phases[1].abs() < 1e-9, "{:?}", result.phases);
    assert!(
        (result.phases[2] - lead).abs() < 1e-3,
        "{:?}",
        result.phases
    );
    // Nothing moves: no rhythm, named by channel 1.
    let error = fit(&t, &[("q_da_1", &still)], None, 4).unwrap_err();
    assert!(matches!(error, FitError::NoPeak { ref channel, .. } if channel == "q_da_1"));
}
