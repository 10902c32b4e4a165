//! Fitting a 60 s, 1 kHz, two-channel demonstration (issue target: ≤ 50 ms).
//!
//! `cargo bench --bench fit`; criterion prints the estimate per fit.

use std::f64::consts::PI;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use telerun::fit::fit;

fn sixty_seconds(c: &mut Criterion) {
    let omega = 2.0 * PI * 2.04;
    let t: Vec<f64> = (0..60_000).map(|i| i as f64 * 1e-3).collect();
    let wave = |phase: f64, k: f64| -> Vec<f64> {
        t.iter()
            .map(|x| {
                let u = omega * x + phase;
                0.39 + 0.2 * u.sin() + 0.05 * (2.0 * u).cos() + 0.01 * (k * x).sin()
            })
            .collect()
    };
    let (q1, q2) = (wave(0.0, 97.0), wave(1.1, 131.0));
    let mut group = c.benchmark_group("fit");
    group.sample_size(20);
    group.bench_function("60 s, 1 kHz, 2 channels", |b| {
        b.iter(|| {
            fit(
                black_box(&t),
                &[("q_da_1", &q1[..]), ("q_da_2", &q2[..])],
                None,
                4,
            )
            .unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, sixty_seconds);
criterion_main!(benches);
