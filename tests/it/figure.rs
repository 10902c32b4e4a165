//! The robot drawing (`telerun::robot::figure`) agrees with the simulation: the drawn foot
//! (hopper) and ankle (biped), computed from the link angles, sit where the simulated bodies
//! put them, while the robots move.

use telerun::config::RobotDescription;
use telerun::kinematics::{Knee, Vec2};
use telerun::robot::figure::Figure;
use telerun::robot::sim::{exercise, simulate};
use telerun::robot::{RobotCommand, RobotState};

/// Runs `robot` for 2 s under the exercise `make` builds from its first state.
fn check<C: FnMut(f64) -> RobotCommand>(robot: &str, make: impl FnOnce(&RobotState) -> C) {
    let description = RobotDescription::load(robot).unwrap();
    let figure = Figure::new(&description);
    let mut sim = simulate(&description);
    let mut command = make(sim.state());
    let mut worst = 0.0_f64;
    for _ in 0..2000 {
        let t = sim.state().t;
        sim.command(&command(t));
        let state = *sim.step().unwrap();
        let drawing = figure.draw(&state);
        let strips = drawing.strips();
        assert_eq!(strips.len(), 1 + state.feet);
        // The base strip is centred on the hip (hopper) or starts there (biped).
        let base = strips[0].points();
        let hip = state.base.position;
        assert!(((base[0] + base[1]) / 2.0 - hip).norm() < 1e-12 || base[0] == hip);
        for (leg, strip) in strips[1..].iter().enumerate() {
            let points = strip.points();
            assert_eq!(points[0], state.base.position, "each leg starts at the hip");
            let foot: Vec2 = points[2];
            worst = worst.max((foot - state.foot[leg].in_world).norm());
        }
    }
    // Rapier's impulse joints, solved with one iteration (robot/sim/world.rs), open by a few
    // tenths of a millimetre when the hopper lands (0.33 mm seen); the drawing follows the
    // ideal chain, so it may differ by that much and no more.
    assert!(
        worst < 1e-3,
        "{robot}: drawn and simulated foot differ by {worst} m"
    );
}

#[test]
fn the_hopper_drawing_puts_the_foot_where_the_simulation_has_it() {
    check("hopper", |s| {
        exercise::hop([s.q_a[0], s.q_a[1]], Knee::Back, 0.2)
    });
}

#[test]
fn the_biped_drawing_puts_the_ankles_where_the_simulation_has_them() {
    check("biped", |s| exercise::sway(s.q_u, 0.2));
}

/// The quadruped's drawings follow its simulation while it trots: each leg's drawn foot (the
/// forward kinematics of its link angles from its hip, through the trunk's pose) sits where
/// the simulated foot is, in the side view and in the 3-D scene, and the scene's support
/// polygon closes on the feet that stand.
#[test]
fn the_quadruped_drawings_put_the_feet_where_the_simulation_has_them() {
    use telerun::gait::cpg::Preset;
    use telerun::robot::sim::quadruped::{CpgSource, QuadrupedRobot, ROBOT_JOINTS};
    use telerun::robot::Robot;
    let description = RobotDescription::load("quadruped").unwrap();
    let RobotDescription::Quadruped(d) = &description else {
        unreachable!("quadruped.toml is a quadruped")
    };
    let figure = Figure::new(&description);
    let gait = Preset::TrotSlow.gait();
    let mut robot = QuadrupedRobot::with_gains(d, gait.gains.into());
    let mut cpg = CpgSource::new(gait, d);
    let (mut side, mut spatial) = (0.0_f64, 0.0_f64);
    for _ in 0..2000 {
        let s = *robot.state();
        robot.command(&RobotCommand::targets(&cpg.at(s.t, &s)[..ROBOT_JOINTS]));
        let state = *robot.step().unwrap();
        let drawing = figure.draw(&state);
        assert_eq!(drawing.strips().len(), 1 + 4);
        let scene = figure.scene(&state).expect("a 3-D robot has a scene");
        for leg in 0..4 {
            let foot = &state.foot[leg];
            let drawn: Vec2 = drawing.strips()[1 + leg].points()[2];
            side = side.max((drawn - foot.in_world).norm());
            let p = scene.strips[1 + leg][2];
            let sim = [foot.in_world[0], foot.lateral.in_world, foot.in_world[1]];
            let d3 = (0..3).map(|i| (p[i] - sim[i]).powi(2)).sum::<f64>().sqrt();
            spatial = spatial.max(d3);
        }
        let standing = state.foot[..4].iter().filter(|f| f.contact).count();
        if standing >= 3 {
            assert_eq!(
                scene.support.first(),
                scene.support.last(),
                "a closed polygon"
            );
        }
    }
    // As for the planar robots: rapier's joints open by a fraction of a millimetre.
    assert!(
        side < 1e-3,
        "side view: drawn and simulated feet differ by {side} m"
    );
    assert!(
        spatial < 1e-3,
        "3-D: drawn and simulated feet differ by {spatial} m"
    );
    assert!(figure.scene(&RobotState::default()).is_some());
    let hopper = Figure::new(&RobotDescription::load("hopper").unwrap());
    assert!(
        hopper.scene(&RobotState::default()).is_none(),
        "the hopper is planar"
    );
}
