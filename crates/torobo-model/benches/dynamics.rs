//! Criterion benchmarks of the dynamics on the 16-joint Torobo (names fixed by the task:
//! rnea, gravity, crba, aba).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use torobo_model::{aba, crba, gravity_torque, rnea, Data, Model};

fn state(n: usize, k: f64) -> Vec<f64> {
    (0..n).map(|i| ((i as f64 + 1.0) * k).sin() * 0.7).collect()
}

fn dynamics(c: &mut Criterion) {
    let model = Model::torobo();
    let mut data = Data::new(&model);
    let n = model.nq();
    let (q, v, a) = (state(n, 0.37), state(n, 1.3), state(n, 2.1));
    c.bench_function("rnea", |b| {
        b.iter(|| {
            rnea(
                &model,
                &mut data,
                black_box(&q),
                black_box(&v),
                black_box(&a),
                &[],
            )[0]
        })
    });
    c.bench_function("gravity", |b| {
        b.iter(|| gravity_torque(&model, &mut data, black_box(&q))[0])
    });
    c.bench_function("crba", |b| {
        b.iter(|| crba(&model, &mut data, black_box(&q))[(0, 0)])
    });
    c.bench_function("aba", |b| {
        b.iter(|| {
            aba(
                &model,
                &mut data,
                black_box(&q),
                black_box(&v),
                black_box(&a),
                &[],
            )[0]
        })
    });
}

criterion_group!(benches, dynamics);
criterion_main!(benches);
