//! One control tick's math for each robot: device position through the mapping chain, robot
//! signals through the feedback law and the force clamp (issue target: under 1 µs).
//!
//! `cargo bench --bench tick`; criterion prints the median-centred estimate per tick.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use telerun::config::{DeviceDescription, RobotDescription};
use telerun::feedback::{BipedSignals, DeviceMotion, HopperSignals};
use telerun::kinematics::Side;
use telerun::kinematics::Vec2;

fn hopper_tick(c: &mut Criterion) {
    let RobotDescription::Hopper(robot) = RobotDescription::load("hopper").unwrap() else {
        unreachable!("hopper.toml is a hopper")
    };
    let mapping = robot.leg_mapping();
    let law = robot.feedback();
    let leg = robot.leg.two_link();
    let limit = DeviceDescription::load("omega3").unwrap().force_limit();
    let device = DeviceMotion {
        position: Vector3::new(0.01, 0.002, -0.03),
        velocity: Vector3::new(0.05, 0.0, -0.2),
    };
    let state = HopperSignals {
        q_u: Vec2::new(-0.55, 0.6),
        tau_j: Vec2::new(0.4, -0.45),
    };
    c.bench_function("tick/hopper map+feedback", |b| {
        b.iter(|| {
            let targets = mapping.map(black_box(device.position), 0.0).unwrap();
            let force = law
                .force(&leg, black_box(&state), black_box(&device), limit)
                .unwrap();
            (targets.q_da, force)
        })
    });
}

fn biped_tick(c: &mut Criterion) {
    let RobotDescription::Biped(robot) = RobotDescription::load("biped").unwrap() else {
        unreachable!("biped.toml is a biped")
    };
    let mapping = robot.leg_mapping();
    let law = robot.feedback();
    let limit = DeviceDescription::load("falcon").unwrap().force_limit();
    let devices = [
        DeviceMotion {
            position: Vector3::new(0.01, 0.0, 0.005),
            velocity: Vector3::new(0.05, 0.0, 0.01),
        },
        DeviceMotion {
            position: Vector3::new(-0.02, 0.001, -0.01),
            velocity: Vector3::new(-0.04, 0.0, 0.0),
        },
    ];
    let state = BipedSignals {
        com_x: 0.02,
        foot_x: [0.1, -0.12],
        f_z: [420.0, 250.0],
    };
    c.bench_function("tick/biped map+feedback (two legs)", |b| {
        b.iter(|| {
            Side::BOTH.map(|side| {
                let device = black_box(&devices[side.index()]);
                let targets = mapping.map(device.position, black_box(0.01)).unwrap();
                let force = law.force(side, black_box(&state), device, limit).unwrap();
                (targets.q_da, targets.ankle, force)
            })
        })
    });
}

criterion_group!(benches, hopper_tick, biped_tick);
criterion_main!(benches);
