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
