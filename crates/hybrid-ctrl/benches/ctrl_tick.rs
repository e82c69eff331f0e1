//! `ctrl_tick`: one controller tick of the Torobo (its 12 learned joints plus the 4 held ones),
//! alone and together with the inverse-dynamics prediction tau_act (torobo-model's RNEA) that
//! feeds it.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use hybrid_ctrl::{Controller, ControllerConfig, MotionEstimator, TickInput, TorqueAverager};
use torobo_model::joints::{N_JOINTS, N_LEARNED};
use torobo_model::{rnea, Data, Plant, RobotDescription};

fn controller() -> (Controller, TickInput) {
    let (lo, hi) = torobo_model::joints::limits_rad();
    let desc = RobotDescription::torobo();
    let cfg = ControllerConfig {
        calibration_ticks: 0,
        ..ControllerConfig::default()
    }
    .with_table(desc.controller_table().clone(), desc.file())
    .unwrap();
    let ctrl = Controller::new(cfg, &lo, &hi, &desc.learned_indices()).unwrap();
    let mut input = ctrl.new_input();
    // Half the joints pushed above threshold, half tracking: both schemes are exercised.
    for j in 0..N_LEARNED {
        input.theta_net[j] = 0.3;
        input.tau_hat[j] = if j % 2 == 0 { 3.0 } else { 0.0 };
    }
    (ctrl, input)
}

fn bench_tick(c: &mut Criterion) {
    let (mut ctrl, mut input) = controller();
    let mut k = 0u64;
    c.bench_function("ctrl_tick", |b| {
        b.iter(|| {
            k += 1;
            input.theta_hat[0] = 1e-6 * (k % 1000) as f64;
            let out = ctrl.tick(black_box(&input));
            black_box(out.theta_star[0])
        })
    });

    // One tick with its inverse-dynamics prediction: motion estimate, RNEA of the
    // controller-side (perturbed) model, tick.
    let model = Plant::torobo().controller_model().clone();
    let mut data = Data::new(&model);
    let mut motion = MotionEstimator::new(N_JOINTS, 0.01, 10.0).unwrap();
    let (mut ctrl, mut input) = controller();
    let mut q = [0.0; N_JOINTS];
    let mut k = 0u64;
    c.bench_function("ctrl_tick_with_rnea", |b| {
        b.iter(|| {
            k += 1;
            for (j, qj) in q.iter_mut().enumerate() {
                *qj = 0.3 + 1e-4 * ((k + j as u64) % 100) as f64;
            }
            let (v, a) = motion.update(&q);
            let tau = rnea(&model, &mut data, &q, v, a, &[]);
            input.tau_act.copy_from_slice(tau.as_slice());
            input.theta_hat.copy_from_slice(&q);
            let out = ctrl.tick(black_box(&input));
            black_box(out.theta_star[0])
        })
    });

    // The whole controller-side work of one 10 ms period as the closed-loop tests run it:
    // RNEA at each of the 10 servo ticks, the period mean, then the tick.
    let (mut ctrl, mut input) = controller();
    let mut avg = TorqueAverager::new(N_JOINTS);
    let (v, a) = ([0.1; N_JOINTS], [0.5; N_JOINTS]);
    let tau_hat = [0.2; N_JOINTS];
    let mut k = 0u64;
    c.bench_function("ctrl_period_10x_rnea", |b| {
        b.iter(|| {
            for s in 0..10u64 {
                k += 1;
                for (j, qj) in q.iter_mut().enumerate() {
                    *qj = 0.3 + 1e-4 * ((k + s + j as u64) % 100) as f64;
                }
                let tau = rnea(&model, &mut data, &q, &v, &a, &[]);
                avg.add(&tau_hat, tau.as_slice());
            }
            avg.take_into(&mut input.tau_hat, &mut input.tau_act);
            input.theta_hat.copy_from_slice(&q);
            let out = ctrl.tick(black_box(&input));
            black_box(out.theta_star[0])
        })
    });
}

criterion_group!(benches, bench_tick);
criterion_main!(benches);
