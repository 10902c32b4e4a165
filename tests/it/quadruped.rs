//! The quadruped (`robots/quadruped.toml`, `telerun::robot::sim::quadruped`): its file, and
//! its simulation standing and trotting under the CPG report's controller.

use telerun::config::quadruped::{QuadrupedDescription, LEGS};
use telerun::config::RobotDescription;
use telerun::gait::cpg::Preset;
use telerun::gait::creep::{BodyShift, Creep};
use telerun::kinematics::leg3::Vec3;
use telerun::replay::cost_of_transport;
use telerun::robot::sim::quadruped::{CpgWalker, PdController, QuadrupedSim};

/// g as the simulation has it, m/s².
const G: f64 = 9.81;

/// The file as the Go1 model gives it: 5.204 kg of trunk and four legs of 0.68 + 1.009 +
/// 0.195862 kg, 12.743 kg in all; every robot's loader takes it (twelve joints, four feet),
/// and says that no device drives it yet.
#[test]
fn the_quadruped_file_is_the_go1() {
    let d = QuadrupedDescription::load("quadruped").unwrap();
    assert!((d.mass_kg() - 12.743448).abs() < 1e-6, "{}", d.mass_kg());
    let loaded = RobotDescription::load("quadruped").unwrap();
    assert_eq!(
        (loaded.joints(), loaded.feet(), loaded.devices()),
        (12, 4, 2)
    );
    assert_eq!(loaded.mass_kg(), d.mass_kg());
    let refused = loaded.leg_mapping().unwrap_err().to_string();
    assert!(refused.contains("no planar leg"), "{refused}");
}

/// The quadruped with every joint rigid (the CPG report's setting).
fn rigid() -> QuadrupedDescription {
    let mut d = QuadrupedDescription::load("quadruped").unwrap();
    d.actuators.rigid = [true; 3];
    d
}

/// Table 2.2's gains.
fn table_2_2() -> PdController {
    Preset::TrotSlow.gait().gains.into()
}

/// Held in its standing pose for 3 s, the rigid quadruped settles level with its weight on its
/// feet: Σ f_z = m g = 12.743 × 9.81 = 125.0 N within 1 %, the trunk within 0.01 rad of
/// level, and sunk below the height it starts at (h + the foot's radius) by what its springs
/// give under a quarter of the weight each: the pad (k = 20 kN/m) and the controller, whose
/// stiffness at the foot is K_p,c + J⁻ᵀ K_p J⁻¹ (the joint PD seen through the leg), within
/// 1 mm (the trunk's centre of mass sits 22 mm ahead, so the legs do not share alike).
#[test]
fn the_rigid_quadruped_stands() {
    let d = rigid();
    let mut sim = QuadrupedSim::standing(&d);
    let start = sim.state().position[2];
    let stand: [Vec3; LEGS] =
        std::array::from_fn(|leg| Vec3::new(0.0, sim.leg(leg).offset, -d.legs.height_m));
    let pd = table_2_2();
    for _ in 0..3000 {
        let s = sim.state();
        assert!(!s.fallen(), "fell at t = {}", s.t);
        let u = pd.torques(&sim, &s, &stand);
        sim.step(&u).unwrap();
    }
    let s = sim.state();
    let weight: f64 = s.foot_forces.iter().map(|f| f[2]).sum();
    assert!(
        (weight - d.mass_kg() * G).abs() < 0.01 * d.mass_kg() * G,
        "Σ f_z = {weight} N"
    );
    let leg = sim.leg(0);
    let j = leg.jacobian(leg.solve(stand[0]).unwrap());
    let j_inv = j.try_inverse().unwrap();
    let stiffness = nalgebra::Matrix3::from_diagonal_element(pd.kp_c)
        + j_inv.transpose() * nalgebra::Matrix3::from_diagonal(&Vec3::from(pd.kp)) * j_inv;
    let quarter = Vec3::new(0.0, 0.0, d.mass_kg() * G / 4.0);
    let sag =
        (stiffness.try_inverse().unwrap() * quarter)[2] + quarter[2] / d.contact.stiffness_n_per_m;
    let sunk = start - s.position[2];
    println!("standing: sunk {sunk:.4} m, springs give {sag:.4} m");
    assert!((sunk - sag).abs() < 0.001, "sunk {sunk} m, springs {sag} m");
    let (roll, pitch, _) = s.roll_pitch_yaw();
    assert!(
        roll.abs() < 0.01 && pitch.abs() < 0.01,
        "roll {roll}, pitch {pitch}"
    );
}

/// What a 20 s trot did.
struct Trot {
    v: f64,
    /// E / (m g d) with E the motors' work (eq. 2.1 of the thesis; the CPG report's eq. 3.3).
    cot: f64,
    drift: f64,
    yaw: f64,
    real_time: f64,
}

/// `preset` on the quadruped of `d` for 20 s ([`CpgWalker`]: from its pattern's phases, the
/// preset's gains); fails on a fall.
fn trot(d: &QuadrupedDescription, preset: Preset) -> Trot {
    let mut walker = CpgWalker::new(d, preset);
    let x0 = walker.sim().state().position[0];
    let start = walker.sim().ledger();
    let wall = std::time::Instant::now();
    for tick in 0..20_000 {
        let s = walker.sim().state();
        assert!(
            !s.fallen(),
            "{preset}: fell at t = {} ({tick}): trunk at {:.3} m, {:?} N on the knees and trunk",
            s.t,
            s.position[2],
            s.other_contact
        );
        walker.step().unwrap();
    }
    let sim = walker.sim();
    let s = sim.state();
    let distance = s.position[0] - x0;
    Trot {
        v: distance / s.t,
        cot: cost_of_transport(sim.ledger().since(&start).motor_work, d.mass_kg(), distance),
        drift: s.position[1],
        yaw: s.roll_pitch_yaw().2,
        // Printed, not asserted: the machine is shared (`telerun bench` measures speed).
        real_time: s.t / wall.elapsed().as_secs_f64(),
    }
}

/// Trot slow, trot fast, walk fast and walk slow each keep the quadruped up for 20 s, rigid
/// (the CPG report's robot) and elastic (the controller on the motors, the springs between);
/// the trots and the fast walk carry it forwards. Printed beside the report's table 2.5
/// (0.218, 0.355, 0.298, 0.065 m/s; CoT 0.959, 1.932, 1.937, 3.183): its robot is not ours,
/// so no tolerance.
#[test]
fn the_quadruped_trots_and_walks_rigid_and_elastic() {
    let report = [
        (Preset::TrotSlow, 0.218, 0.959),
        (Preset::TrotFast, 0.355, 1.932),
        (Preset::WalkFast, 0.298, 1.937),
        (Preset::WalkSlow, 0.065, 3.183),
    ];
    for (setting, d) in [
        ("rigid", rigid()),
        ("elastic", QuadrupedDescription::load("quadruped").unwrap()),
    ] {
        for (preset, theirs, their_cot) in report {
            let t = trot(&d, preset);
            println!(
                "{preset}, {setting}: v = {:.3} m/s, CoT {:.2} (the report's {theirs}, \
                 {their_cot}), {:.3} m to the side and {:.3} rad of yaw after 20 s; {:.0}x real \
                 time",
                t.v, t.cot, t.drift, t.yaw, t.real_time
            );
            if preset != Preset::WalkSlow {
                assert!(t.v > 0.05, "{preset}, {setting}: v = {} m/s", t.v);
            }
        }
    }
}

/// The CPG report never got its pace and bound to run on the ground (its §2.3.2, §2.3.4).
/// Here both keep the quadruped up for 20 s and carry it forwards, rigid and elastic, with
/// the presets' own parameters; the elastic pace, which rolls over sideways within 2 s on them
/// alone, with the pace's attitude term (`cpg::Attitude`: 0.2 m of foot height per rad of
/// roll). Printed: speed, CoT, drift.
#[test]
fn pace_and_bound_run_rigid_and_elastic() {
    for (setting, d) in [
        ("rigid", rigid()),
        ("elastic", QuadrupedDescription::load("quadruped").unwrap()),
    ] {
        for preset in [Preset::Pace, Preset::Bound] {
            let t = trot(&d, preset);
            println!(
                "{preset}, {setting}: v = {:.3} m/s, CoT {:.2}, {:.3} m to the side and {:.3} \
                 rad of yaw after 20 s",
                t.v, t.cot, t.drift, t.yaw
            );
            assert!(t.v > 0.05, "{preset}, {setting}: v = {} m/s", t.v);
        }
    }
}

/// The same commands give bit-identical states: two 2 s runs of the slow trot end in the same
/// state to the last bit.
#[test]
fn the_quadruped_is_deterministic() {
    let d = QuadrupedDescription::load("quadruped").unwrap();
    let run = || {
        let mut walker = CpgWalker::new(&d, Preset::TrotSlow);
        for _ in 0..2000 {
            walker.step().unwrap();
        }
        walker.sim().state()
    };
    let (a, b) = (run(), run());
    assert_eq!(a, b);
    assert!(a.position[0] != 0.0 && a.t == 2.0, "{a:?}");
}

/// The energy ledger closes over 10 s of the slow trot, elastic and rigid: motor work −
/// Δstored − losses within 1 % of the motor work (the integrators' own error), each part
/// printed.
#[test]
fn the_quadruped_ledger_closes_while_trotting() {
    for (setting, d) in [
        ("rigid", rigid()),
        ("elastic", QuadrupedDescription::load("quadruped").unwrap()),
    ] {
        let mut walker = CpgWalker::new(&d, Preset::TrotSlow);
        let start = walker.sim().ledger();
        for _ in 0..10_000 {
            walker.step().unwrap();
        }
        let l = walker.sim().ledger().since(&start);
        println!("{setting}: {l:?}; residual {:.4} J", l.residual());
        assert!(l.motor_work > 10.0, "{setting}: {l:?}");
        assert!(
            l.residual().abs() <= 0.01 * l.motor_work,
            "{setting}: residual {} J of {} J",
            l.residual(),
            l.motor_work
        );
    }
}

/// What 20 s of creeping did: the ZMP's least margin while a leg swung (after the first
/// period, in which the gait ramps in), its mean, the speed, and the ZMP–CoP gap in the
/// four-legged phases (its median and largest).
struct Crept {
    least: f64,
    mean: f64,
    v: f64,
    gap: (f64, f64),
}

/// The creep gait (T = 2.5 s, β = 0.85, θ_h = 0.2 rad, θ_k = 0.5 rad) on the rigid
/// quadruped: each leg's joint targets the standing posture plus the pattern, its foot target
/// their forward kinematics less the body shift, table 2.2's controller.
fn creep(shift: BodyShift) -> Crept {
    let d = rigid();
    let gait = Creep {
        period: 2.5,
        beta: 0.85,
        hip: 0.2,
        knee: 0.5,
    };
    let mut sim = QuadrupedSim::standing(&d);
    let stand: [Vec3; LEGS] = std::array::from_fn(|leg| {
        sim.leg(leg)
            .solve(Vec3::new(0.0, sim.leg(leg).offset, -d.legs.height_m))
            .unwrap()
    });
    let pd = table_2_2();
    let x0 = sim.state().position[0];
    let (mut least, mut sum, mut n) = (f64::INFINITY, 0.0, 0);
    let mut gaps = Vec::new();
    for _ in 0..20_000 {
        let s = sim.state();
        assert!(!s.fallen(), "fell at t = {}", s.t);
        // Ramped in over the first period, from standing.
        let ramp = (s.t / gait.period).min(1.0);
        let [dx, dy] = shift.at(&gait, s.t);
        let targets: [Vec3; LEGS] = std::array::from_fn(|leg| {
            let a = gait.at(leg, s.t);
            let q = stand[leg] + Vec3::new(0.0, a.hip, a.knee) * ramp;
            sim.leg(leg).foot(q) - Vec3::new(dx, dy, 0.0) * ramp
        });
        sim.step(&pd.torques(&sim, &s, &targets)).unwrap();
        let t = sim.state().t;
        if t < gait.period {
            continue;
        }
        let st = sim.stability();
        let swinging = (0..LEGS).any(|leg| gait.at(leg, t).swing);
        if swinging {
            let m = st.margin.unwrap_or(f64::NEG_INFINITY);
            least = least.min(m);
            sum += m;
            n += 1;
        } else if let (Some(z), Some(c)) = (st.zmp, st.cop) {
            gaps.push((z - c).norm());
        }
    }
    let s = sim.state();
    gaps.sort_by(f64::total_cmp);
    Crept {
        least,
        mean: sum / f64::from(n),
        v: (s.position[0] - x0) / s.t,
        gap: (gaps[gaps.len() / 2], gaps[gaps.len() - 1]),
    }
}

/// The creep slides' toppling, reproduced and cured: without a body shift the ZMP leaves the
/// support triangle while legs swing (its margin below zero: the robot tips towards the
/// swinging leg until it lands); with the shift (3 cm fore and aft, 4 cm sideways) it stays at
/// least 10 mm inside through every swing of 20 s, creeping forwards at 3 cm/s or more; on
/// four feet the ZMP and the centre of pressure agree within a few mm (`stability`'s note).
#[test]
fn the_creep_gait_needs_its_body_shift() {
    let still = creep(BodyShift {
        fore_aft: 0.0,
        lateral: 0.0,
    });
    let shifted = creep(BodyShift {
        fore_aft: 0.03,
        lateral: 0.04,
    });
    for (name, c) in [("no shift", &still), ("shifted", &shifted)] {
        println!(
            "creep, {name}: ZMP margin in swing ≥ {:.4} m (mean {:.4} m), v = {:.3} m/s, \
             ZMP–CoP on four feet median {:.4} m, largest {:.4} m",
            c.least, c.mean, c.v, c.gap.0, c.gap.1
        );
    }
    assert!(still.least < 0.0, "{}", still.least);
    assert!(shifted.least >= 0.01, "{}", shifted.least);
    assert!(shifted.v >= 0.03, "{}", shifted.v);
    assert!(shifted.gap.1 < 0.003, "ZMP–CoP {:?} m", shifted.gap);
}

/// `telerun replay cpg:trot-slow` on the (elastic) quadruped: the footfalls the slow trot's
/// pattern commands, measured from the feet's contacts. Its stride is π/ω_swing + π/ω_stance =
/// 1/12 + 1/3 s = 0.4167 s and its stance share (1/3)/(5/12) = 0.8; FR and RL touch down
/// together, FL and RR half a stride later. The recording carries the twelve joints, the
/// feet's lateral columns and the balance, and the MCAP and LeRobot exports take them; the
/// figures are the gait diagram and the top view.
#[test]
fn a_replayed_cpg_trot_shows_its_pattern_and_records_in_3d() {
    let dir = std::env::temp_dir().join(format!("telerun-cpg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("trot.csv");
    let plots = dir.join("plots");
    let out = crate::common::telerun_ok(&[
        "replay",
        "cpg:trot-slow",
        "--record",
        csv.to_str().unwrap(),
        "--plots",
        plots.to_str().unwrap(),
        "--force",
    ]);
    // 5 + 20 strides after the hold: a stance bar per leg and stride in the gait diagram (one
    // more where a stance is cut at the start, a touchdown's chatter splitting one now and
    // then: the diagram draws the raw contacts), and a top view.
    let diagram = std::fs::read_to_string(plots.join("gait-diagram.svg")).unwrap();
    let bars = diagram.matches(r##"fill="#333""##).count();
    assert!((4 * 25..=4 * 28).contains(&bars), "{bars} stance bars");
    let top = std::fs::read_to_string(plots.join("top-view.svg")).unwrap();
    assert!(
        top.contains("ZMP") && top.contains("RL"),
        "the top view's legend"
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let stride = 1.0 / 12.0 + 1.0 / 3.0;
    assert!((r["commanded_duty_factor"].as_f64().unwrap() - 0.8).abs() < 1e-12);
    let f = &r["footfalls"];
    let measured = f["stride_s"].as_f64().unwrap();
    assert!(
        (measured - stride).abs() < 0.03 * stride,
        "stride {measured} s"
    );
    for (leg, duty) in f["duty_factor"].as_array().unwrap().iter().enumerate() {
        let duty = duty.as_f64().unwrap();
        assert!((duty - 0.8).abs() < 0.06, "leg {leg}'s duty factor {duty}");
    }
    let phases: Vec<f64> = f["phase"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_f64().unwrap())
        .collect();
    // FR, FL, RR, RL against FR, on the circle.
    for (leg, want) in [0.0, 0.5, 0.5, 0.0].iter().enumerate() {
        let off = (phases[leg] - want).rem_euclid(1.0);
        assert!(
            off.min(1.0 - off) < 0.05,
            "leg {leg}'s phase {}",
            phases[leg]
        );
    }
    assert!(r["v_m_s"].as_f64().unwrap() > 0.05, "{r}");
    // What the motors consume is at least their net work: E⁺ ≥ E.
    assert!(
        r["cot_consumed"].as_f64().unwrap() >= r["cot"].as_f64().unwrap(),
        "{r}"
    );
    assert!(f["margin_mean_m"].as_f64().unwrap() > 0.0, "{f}");
    assert!(f["pitch_amplitude_rad"].as_f64().unwrap() < 0.1, "{f}");
    let recorded = telerun::formats::open(&csv, None).unwrap();
    let columns = recorded.columns();
    for c in [
        "q_u_12", "tau_j_12", "foot3_fy", "foot3_wy", "base_qw", "zmp_x", "margin", "roll",
    ] {
        assert!(columns.iter().any(|k| k == c), "no column {c}");
    }
    assert!(
        !columns.iter().any(|k| k.starts_with("dev")),
        "no device drives it"
    );
    let mcap = dir.join("trot.mcap");
    crate::common::telerun_ok(&[
        "export",
        csv.to_str().unwrap(),
        "--to",
        "mcap",
        "--out",
        mcap.to_str().unwrap(),
    ]);
    let from_mcap = telerun::formats::open(&mcap, None).unwrap();
    assert_eq!(
        from_mcap.columns(),
        columns,
        "the MCAP file holds every column"
    );
    let a = &recorded.select(&["q_u_12"]).unwrap().columns[0];
    let b = &from_mcap.select(&["q_u_12"]).unwrap().columns[0];
    assert_eq!(a.len(), b.len(), "every row");
    let worst = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-6,
        "the twelfth joint within f32 precision: {worst}"
    );
    let dataset = dir.join("dataset");
    crate::common::telerun_ok(&[
        "export",
        csv.to_str().unwrap(),
        "--to",
        "lerobot",
        "--out",
        dataset.to_str().unwrap(),
    ]);
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dataset.join("meta/info.json")).unwrap())
            .unwrap();
    // Four joint signals of twelve joints, the base's eight, a 3-D base's seventeen.
    assert_eq!(
        info["features"]["observation.state"]["shape"],
        serde_json::json!([4 * 12 + 8 + 17])
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A study over the slow trot's Θ (TPE, from the preset's own Θ as the baseline) finds a gait
/// nearer v0 = 0.3 m/s: a lower CoT_v0 than the preset's. The study follows from its seed.
#[test]
fn a_cpg_study_lowers_the_trots_cot_v0() {
    use telerun::app::cpg_study::{cpg_study, CpgStudyRequest, SEARCHED};
    use telerun::optimize::sampler::Kind;
    use telerun::optimize::Objective;
    let request = CpgStudyRequest {
        preset: "trot-slow".into(),
        trials: 8,
        startup: 4,
        sampler: Kind::Tpe,
        seed: 3,
        objective: Objective::CotV0,
        v0: 0.3,
        transient: 2,
        periods: 6,
        robot: "quadruped".into(),
        set: Vec::new(),
    };
    let report = cpg_study(&request).unwrap();
    let preset = Preset::TrotSlow.gait();
    assert_eq!(
        report.baseline.theta["omega_swing"],
        preset.hopf.omega_swing
    );
    let baseline = report.baseline.cost.expect("the preset walks");
    let best = report.best.as_ref().expect("a trial completed");
    let cost = best.cost.unwrap();
    eprintln!(
        "baseline CoT_v0 {baseline:.3} (v {:.3} m/s) → best {cost:.3} (v {:.3} m/s) at {:?}",
        report.baseline.v_m_s.unwrap(),
        best.v_m_s.unwrap(),
        best.theta
    );
    assert!(cost < baseline, "{cost} ≥ {baseline}");
    for name in SEARCHED {
        let [lo, hi] = report.bounds[name];
        let v = best.theta[name];
        assert!((lo..=hi).contains(&v), "{name} = {v} outside [{lo}, {hi}]");
    }
    let again = cpg_study(&CpgStudyRequest {
        trials: 2,
        ..request
    })
    .unwrap();
    let costs = |r: &telerun::app::cpg_study::CpgStudyReport| -> Vec<Option<f64>> {
        r.trials.iter().map(|t| t.cost).collect()
    };
    assert_eq!(
        costs(&again)[..],
        costs(&report)[..2],
        "the same seed, the same trials"
    );
}

/// A CPG gait on a planar robot names the flag; `map`, which draws a planar leg, refuses the
/// quadruped in one line naming what to run instead.
#[test]
fn the_commands_refuse_what_the_robot_cannot_do() {
    let replay = crate::common::telerun(&["replay", "cpg:trot-slow", "--robot", "hopper"]);
    let stderr = String::from_utf8_lossy(&replay.stderr);
    assert!(!replay.status.success());
    assert!(
        stderr.contains("--robot") && stderr.contains("a CPG gait walks a quadruped"),
        "{stderr}"
    );
    let map = crate::common::telerun(&["map", "--robot", "quadruped", "--pos", "0,0,0"]);
    let stderr = String::from_utf8_lossy(&map.stderr);
    assert!(!map.status.success());
    assert!(
        stderr.contains("no planar leg") && stderr.contains("replay cpg:"),
        "{stderr}"
    );
}

/// The solver's iterations (`simulation.solver_iterations`) bound the rigid robot's accuracy:
/// at the file's four rapier's joints take a share of the rigid fast trot's motor work that
/// its stiff servo must replace (their residual error), at sixteen almost none; the gait
/// itself is the same. (Measured: 23 J of 78 J at four, 0.1 J of 50 J at sixteen over 20
/// strides.)
#[test]
fn more_solver_iterations_close_the_rigid_joints_loss() {
    let run = |iterations: &str| -> serde_json::Value {
        let set = format!("simulation.solver_iterations={iterations}");
        let out = crate::common::telerun_ok(&[
            "replay",
            "cpg:trot-fast",
            "--set",
            "actuators.rigid=[true,true,true]",
            "--set",
            &set,
            "--transient",
            "2",
            "--periods",
            "8",
        ]);
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let share = |r: &serde_json::Value| {
        r["ledger"]["joints"].as_f64().unwrap() / r["ledger"]["motor_work"].as_f64().unwrap()
    };
    let (four, sixteen) = (run("4"), run("16"));
    eprintln!(
        "joints' share of the motor work: {:.3} at 4, {:.4} at 16; CoT {:.2} and {:.2}",
        share(&four),
        share(&sixteen),
        four["cot"],
        sixteen["cot"]
    );
    assert!(share(&four) > 0.1, "{four}");
    assert!(share(&sixteen) < 0.01, "{sixteen}");
    assert!(sixteen["cot"].as_f64().unwrap() < four["cot"].as_f64().unwrap());
    let v = |r: &serde_json::Value| r["v_m_s"].as_f64().unwrap();
    assert!(
        (v(&four) - v(&sixteen)).abs() < 0.05,
        "{} vs {}",
        v(&four),
        v(&sixteen)
    );
}
