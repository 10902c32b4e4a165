//! The balance task of thesis 3.5 (`telerun::app::balance`): eq. 3.15 by hand, the
//! observation's layout, and the feedforward gait alone tipping the hopper over as the thesis
//! reports (2–3 jumps).

use telerun::app::balance::{reward, BalanceEnv, BalanceTask, MAX_GAMMA_RAD, OBSERVATION};
use telerun::config::RobotDescription;

fn task() -> BalanceTask {
    let RobotDescription::Hopper(hopper) = RobotDescription::load("hopper").unwrap() else {
        unreachable!("hopper.toml is a hopper")
    };
    BalanceTask::thesis(hopper)
}

/// Eq. 3.15 with σ = 0.4: 1/(0.4 √(2π)) = 0.997356 upright, and e^(−½) of it at γ = σ.
#[test]
fn the_reward_is_eq_3_15() {
    let top = 1.0 / (0.4 * (2.0 * std::f64::consts::PI).sqrt());
    assert!((reward(0.0) - top).abs() < 1e-15 && (top - 0.997_356).abs() < 1e-6);
    assert!((reward(0.4) - top * (-0.5_f64).exp()).abs() < 1e-15);
    assert_eq!(reward(-0.3), reward(0.3));
}

/// The first observation: the feedforward targets at t = 0.75 s, the hopper at rest at its
/// start pose (links at their motor targets, no velocities), upright.
#[test]
fn the_first_observation_is_the_hopper_at_rest() {
    let t = task();
    let mut env = BalanceEnv::new(t.clone()).unwrap();
    let o = env.reset();
    assert_eq!(o.len(), OBSERVATION);
    let mut q = [0.0; 2];
    t.trajectory.targets(0.75, &t.theta, &mut q);
    assert_eq!([o[0], o[1]], q);
    let s = env.state();
    assert_eq!(
        [o[2], o[3], o[6], o[7]],
        [s.q_u[0], s.q_u[1], s.q_a[0], s.q_a[1]]
    );
    assert_eq!([o[4], o[5], o[8], o[9]], [0.0; 4]);
    assert_eq!(o[10], s.base.position[1]);
    assert_eq!([o[15], o[16]], [0.0, 0.0]);
}

/// Without the agent (zero actions) the feedforward gait of 3.5.2 tips the free hopper over
/// within a few seconds (thesis: 2–3 jumps), and an episode ends on the fall, not on time.
#[test]
fn without_the_agent_the_hopper_tips_over() {
    let mut env = BalanceEnv::new(task()).unwrap();
    env.reset();
    let mut seconds = 0.0;
    loop {
        let step = env.step([0.0, 0.0]).unwrap();
        seconds += 0.015;
        if step.terminated || step.truncated {
            println!(
                "fell after {seconds:.2} s: γ {:.2} rad, base at {:.3} m",
                env.state().base.gamma,
                env.state().base.position[1]
            );
            assert!(step.terminated, "still upright after {seconds} s");
            assert!(seconds < 5.0, "fell only after {seconds} s");
            let s = env.state();
            assert!(s.base.gamma.abs() >= MAX_GAMMA_RAD || s.base.position[1] <= 0.05);
            break;
        }
    }
}
