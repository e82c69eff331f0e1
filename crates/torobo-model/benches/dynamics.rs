//! Criterion benchmarks on the 16-joint Torobo (names fixed by the task): the dynamics
//! (`rnea`, `gravity`, `crba`, `aba`) and one simulated second of the plant (`plant_1s`: 1000
//! ticks of planner + servo + physics + sensors, a new target every 10 ticks, a force on the
//! left wrist); and the dynamics of the second robot, the 7-joint Franka Panda with its fingers
//! locked (`panda/rnea`, `panda/crba`, `panda/aba`; `robots/panda/panda.toml`).
//!
//! Each is measured twice: by wall time under its plain name, and by the thread's CPU time
//! (`thread_cpu/<name>`, clock_gettime(CLOCK_THREAD_CPUTIME_ID)), which is not inflated when
//! other processes share the two cores.

#![allow(clippy::needless_range_loop)]

use std::hint::black_box;

use criterion::measurement::Measurement;
use criterion::{criterion_group, criterion_main, Criterion};
use test_support::cpu::ThreadCpu;
use torobo_model::{aba, crba, gravity_torque, rnea, Data, ExtForce, Model, Plant, V3};

fn state(n: usize, k: f64) -> Vec<f64> {
    (0..n).map(|i| ((i as f64 + 1.0) * k).sin() * 0.7).collect()
}

fn dynamics_named<M: Measurement + 'static>(c: &mut Criterion<M>, prefix: &str) {
    dynamics_of(c, &Model::torobo(), prefix, true);
}

/// The Panda's model (its description: fingers locked).
fn panda() -> Model {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/robots/panda/panda.toml");
    torobo_model::RobotDescription::from_file(path)
        .expect("the Panda's description loads (tests/description.rs)")
        .model()
        .clone()
}

/// rnea, crba, aba (and gravity when `gravity`) of `model`, named `<prefix><name>`.
fn dynamics_of<M: Measurement + 'static>(
    c: &mut Criterion<M>,
    model: &Model,
    prefix: &str,
    gravity: bool,
) {
    let model = model.clone();
    let mut data = Data::new(&model);
    let n = model.nq();
    let (q, v, a) = (state(n, 0.37), state(n, 1.3), state(n, 2.1));
    c.bench_function(&format!("{prefix}rnea"), |b| {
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
    if gravity {
        c.bench_function(&format!("{prefix}gravity"), |b| {
            b.iter(|| gravity_torque(&model, &mut data, black_box(&q))[0])
        });
    }
    c.bench_function(&format!("{prefix}crba"), |b| {
        b.iter(|| crba(&model, &mut data, black_box(&q))[(0, 0)])
    });
    c.bench_function(&format!("{prefix}aba"), |b| {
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

fn plant_named<M: Measurement + 'static>(c: &mut Criterion<M>, name: &str) {
    let mut plant = Plant::torobo();
    let mut q0 = vec![0.0; 16];
    for arm in [0, 6] {
        q0[arm] = 0.6;
        q0[arm + 1] = 0.9;
        q0[arm + 3] = 0.8;
    }
    let flange = plant.model().frame("left_arm/flange").unwrap();
    let w = [ExtForce::at_point(
        flange,
        V3::zeros(),
        V3::new(5.0, 0.0, -10.0),
    )];
    let mut target = q0.clone();
    c.bench_function(name, |b| {
        b.iter(|| {
            plant.reset(&q0).unwrap();
            for k in 0..1000 {
                if k % 10 == 0 {
                    let s = (k as f64 * 0.01).sin() * 0.1;
                    for (t, q) in target.iter_mut().zip(&q0) {
                        *t = q + s;
                    }
                    plant.set_target(&target).unwrap();
                }
                plant.step(&w).unwrap();
            }
            plant.sensed().1[0]
        })
    });
}

fn wall(c: &mut Criterion) {
    dynamics_named(c, "");
    plant_named(c, "plant_1s");
    dynamics_of(c, &panda(), "panda/", false);
}

fn cpu(c: &mut Criterion<ThreadCpu>) {
    dynamics_named(c, "thread_cpu/");
    plant_named(c, "thread_cpu/plant_1s");
    dynamics_of(c, &panda(), "thread_cpu/panda/", false);
}

criterion_group!(benches, wall);
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = cpu
}
criterion_main!(benches, cpu_benches);
