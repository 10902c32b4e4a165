//! The balance task of thesis 3.5 (`telerun::app::balance`): eq. 3.15 by hand, the
//! observation's layout, the feedforward gait alone tipping the hopper over as the thesis
//! reports (2–3 jumps), the action modes, the vector form's autoreset, and the policy's MLP
//! (`telerun::policy`) against a forward pass by hand; the committed policy balancing.

use std::collections::HashMap;
use std::path::Path;

use telerun::app::balance::{
    play_policy, reward, roll_out, ActionMode, BalanceEnv, BalanceTask, BalanceVec, PolicyRequest,
    TaskSpec, VecStepOut, MAX_GAMMA_RAD, OBSERVATION,
};
use telerun::config::RobotDescription;
use telerun::policy::{Policy, PolicyError};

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
/// start pose (links at their motor targets, no velocities), balanced on its foot.
#[test]
fn the_first_observation_is_the_hopper_at_rest() {
    let t = task();
    let mut env = BalanceEnv::new(t.clone()).unwrap();
    let o = env.reset(None);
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
    // It stands at the trajectory's pose: the motors start at the first targets.
    assert!((o[6] - q[0]).abs() < 1e-12 && (o[7] - q[1]).abs() < 1e-12);
    assert_eq!(o[10], s.base.position[1]);
    // Balanced on its foot: the centre of mass straight above the round foot's centre (the
    // contact), the base pitched for it (≈ −0.1 rad: the gait's foot is ahead of the hip), at rest.
    let foot = s.foot[0].in_world;
    assert!(
        (s.com[0] - foot[0]).abs() < 1e-9,
        "com {:?}, foot {foot:?}",
        s.com
    );
    assert!(
        o[15] < -0.05 && o[15] > -0.2 && o[15] == s.base.gamma,
        "γ {}",
        o[15]
    );
    assert_eq!(o[16], 0.0);
}

/// Without the agent (zero actions) the feedforward gait of 3.5.2 tips the free hopper over
/// within a few seconds (thesis: 2–3 jumps), and an episode ends on the fall, not on time.
#[test]
fn without_the_agent_the_hopper_tips_over() {
    let mut env = BalanceEnv::new(task()).unwrap();
    env.reset(None);
    let mut seconds = 0.0;
    loop {
        let step = env.step(&[0.0, 0.0]).unwrap();
        seconds += 0.015;
        if step.terminated || step.truncated {
            println!(
                "fell after {seconds:.2} s: γ {:.2} rad, base at {:.3} m",
                env.state().base.gamma,
                env.state().base.position[1]
            );
            assert!(step.terminated, "still upright after {seconds} s");
            assert!(seconds < 3.0, "fell only after {seconds} s");
            let s = env.state();
            assert!(s.base.gamma.abs() >= MAX_GAMMA_RAD || s.base.position[1] <= 0.05);
            break;
        }
    }
}

/// Eq. 3.13/3.14's offsets are the action times 0.2 rad, clipped to ±0.2; the polar variant
/// turns both absolute link angles by the same angle (the whole leg about the hip).
#[test]
fn actions_scale_clip_and_turn_the_leg() {
    assert_eq!(ActionMode::Joints.offsets(&[2.0, -0.5]), Some([0.2, -0.1]));
    assert_eq!(ActionMode::Polar.offsets(&[0.5]), Some([0.1, 0.1]));
    assert_eq!(ActionMode::Polar.offsets(&[0.5, 0.5]), None);
    let mut env = BalanceEnv::new(task()).unwrap();
    env.reset(None);
    let e = env.step(&[0.0]).unwrap_err().to_string();
    assert!(e.contains("1 values") && e.contains("have 2"), "{e}");
    let e = env.step(&[f64::NAN, 0.0]).unwrap_err().to_string();
    assert!(e.contains("action[0] = NaN"), "{e}");
}

/// Without the agent the episode is the same however it is played: a `BalanceVec` of two steps
/// both as `roll_out` does, and the step after one's end resets it (Gymnasium's next-step
/// autoreset): its first observation again, reward 0, neither flag.
#[test]
fn the_vector_form_autoresets_on_the_next_step() {
    let t = task();
    let mut alone = BalanceEnv::new(t.clone()).unwrap();
    let rollout = roll_out(&mut alone, None, None).unwrap();
    assert!(rollout.fell);
    let first = BalanceEnv::new(t.clone()).unwrap().reset(None);
    let mut envs = BalanceVec::new(&t, 2).unwrap();
    let mut o = vec![0.0; 2 * OBSERVATION];
    envs.reset(Some(0), &mut o);
    assert_eq!(&o[..OBSERVATION], &first[..]);
    let (mut r, mut term, mut trunc) = ([0.0; 2], [false; 2], [false; 2]);
    let mut steps = 0;
    let mut total = 0.0;
    loop {
        let out = VecStepOut {
            observations: &mut o,
            rewards: &mut r,
            terminated: &mut term,
            truncated: &mut trunc,
        };
        envs.step(&[0.0; 4], out).unwrap();
        steps += 1;
        total += r[0];
        if term[0] {
            break;
        }
        assert!(steps < 10_000, "never fell");
    }
    assert_eq!(steps, rollout.steps);
    assert!((total - rollout.return_).abs() < 1e-9);
    let out = VecStepOut {
        observations: &mut o,
        rewards: &mut r,
        terminated: &mut term,
        truncated: &mut trunc,
    };
    envs.step(&[1.0; 4], out).unwrap();
    assert_eq!(&o[..OBSERVATION], &first[..]);
    assert_eq!((r[0], term[0], trunc[0]), (0.0, false, false));
}

/// Writes a `telerun.policy/1` file of `layers` ((weight rows, bias)) with `format`.
pub fn policy_file(path: &Path, layers: &[(Vec<Vec<f32>>, Vec<f32>)], format: &str) {
    let mut data: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for (i, (w, b)) in layers.iter().enumerate() {
        let bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let flat: Vec<f32> = w.iter().flatten().copied().collect();
        data.push((
            format!("layers.{i}.weight"),
            vec![w.len(), w[0].len()],
            bytes(&flat),
        ));
        data.push((format!("layers.{i}.bias"), vec![b.len()], bytes(b)));
    }
    let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = data
        .iter()
        .map(|(name, shape, bytes)| {
            let view =
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), bytes)
                    .unwrap();
            (name.clone(), view)
        })
        .collect();
    let metadata = HashMap::from([("format".to_string(), format.to_string())]);
    safetensors::serialize_to_file(views, Some(metadata), path).unwrap();
}

/// A two-layer MLP by hand: W1 = [[1, −1], [0.5, 2]], b1 = [0, −1], W2 = [[1, 1]], b2 = [0.1];
/// at o = (0.3, 0.2): h = ReLU(0.1, −0.45) = (0.1, 0), a = tanh(0.2).
#[test]
fn a_policy_is_its_mlp() {
    let dir = std::env::temp_dir().join(format!("telerun-policy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("p.safetensors");
    let layers = [
        (vec![vec![1.0, -1.0], vec![0.5, 2.0]], vec![0.0, -1.0]),
        (vec![vec![1.0, 1.0]], vec![0.1]),
    ];
    policy_file(&path, &layers, "telerun.policy/1");
    let mut p = Policy::open(&path).unwrap();
    assert_eq!((p.observation_size(), p.action_size()), (2, 1));
    let mut a = [0.0];
    p.act(&[0.3, 0.2], &mut a).unwrap();
    assert!((a[0] - 0.2f64.tanh()).abs() < 1e-6, "{a:?}");
    let e = p.act(&[0.3], &mut a).unwrap_err();
    assert!(matches!(
        e,
        PolicyError::Observation {
            got: 1,
            expected: 2
        }
    ));

    policy_file(&path, &layers, "other/1");
    let e = Policy::open(&path).unwrap_err().to_string();
    assert!(
        e.contains("p.safetensors") && e.contains("\"other/1\""),
        "{e}"
    );
    let chained = [
        (vec![vec![1.0, -1.0]], vec![0.0]),
        (vec![vec![1.0, 1.0]], vec![0.1]),
    ];
    policy_file(&path, &chained, "telerun.policy/1");
    let e = Policy::open(&path).unwrap_err().to_string();
    assert!(
        e.contains("layers.1.weight") && e.contains("takes 2 inputs"),
        "{e}"
    );
    std::fs::write(&path, b"not a policy").unwrap();
    let e = Policy::open(&path).unwrap_err().to_string();
    assert!(e.contains("not a safetensors file"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `telerun replay --policy`'s refusals name what is wrong: a missing file, a recording asked
/// of it, `--start-s` without it.
#[test]
fn replay_with_a_policy_refuses_what_it_cannot_play() {
    let err = |args: &[&str]| {
        let out = crate::common::telerun(args);
        assert!(!out.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let e = err(&["replay", "thesis", "--policy", "no-such-policy.safetensors"]);
    assert!(e.contains("no-such-policy.safetensors"), "{e}");
    let e = err(&[
        "replay",
        "thesis",
        "--policy",
        "p.safetensors",
        "--record",
        "x.csv",
    ]);
    assert!(e.contains("without --record or --rerun"), "{e}");
    let e = err(&["replay", "thesis", "--start-s", "0.5"]);
    assert!(e.contains("--policy"), "{e}");
}

/// The committed policy (policies/hopper_balance.safetensors) played in Rust from 100 seeded
/// varied starts (seeds 0–99): the thesis's result (3.5.2: upright for 20 s) from at least 90
/// of them, issue 13's 9 in 10 measured on ten times its sample (this policy: 95; its five
/// falls are within 1.3 s, two of them on seeds 2 and 5, so seeds 0–9 alone give 8), each as
/// far as the thesis's 1.9 m or farther. Without it every start falls within 3 s (thesis:
/// after 2–3 jumps).
#[test]
fn the_committed_policy_keeps_the_hopper_upright() {
    let policy = Path::new(env!("CARGO_MANIFEST_DIR")).join("policies/hopper_balance.safetensors");
    let request = |policy: Option<std::path::PathBuf>| PolicyRequest {
        task: TaskSpec {
            vary_start: true,
            ..TaskSpec::thesis()
        },
        policy,
        episodes: 100,
        seed: 0,
    };
    let with = play_policy(&request(Some(policy))).unwrap();
    for e in with.episodes.iter().filter(|e| e.fell) {
        println!("fell after {:.2} s", e.seconds);
    }
    println!(
        "upright {} of 100, {:.2} m on average",
        with.upright, with.distance_m
    );
    assert!(with.upright >= 90, "{} of 100 upright", with.upright);
    // Upright: for the whole 20 s, and at least as far as the thesis's 1.9 m.
    for e in with.episodes.iter().filter(|e| !e.fell) {
        assert!((e.seconds - 20.0).abs() < 0.02, "{}", e.seconds);
        assert!(e.distance_m >= 1.9, "{} m", e.distance_m);
    }
    let alone = play_policy(&request(None)).unwrap();
    assert_eq!(alone.upright, 0);
    assert!(alone.episodes.iter().all(|e| e.seconds < 3.0));
}
