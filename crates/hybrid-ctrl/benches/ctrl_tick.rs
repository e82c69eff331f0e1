//! `ctrl_tick`: one controller tick for the 12 learned joints (plus the 4 held ones).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use hybrid_ctrl::{spec_joint_limits, Controller, ControllerConfig, TickInput, N_LEARNED};

fn bench_tick(c: &mut Criterion) {
    let (lo, hi) = spec_joint_limits();
    let cfg = ControllerConfig {
        calibration_ticks: 0,
        ..ControllerConfig::default()
    };
    let mut ctrl = Controller::new(cfg, lo, hi).unwrap();
    let mut input = TickInput::default();
    // Half the joints pushed above threshold, half tracking: both schemes are exercised.
    for j in 0..N_LEARNED {
        input.theta_net[j] = 0.3;
        input.tau_hat[j] = if j % 2 == 0 { 3.0 } else { 0.0 };
    }
    let mut k = 0u64;
    c.bench_function("ctrl_tick", |b| {
        b.iter(|| {
            k += 1;
            input.theta_hat[0] = 1e-6 * (k % 1000) as f64;
            let out = ctrl.tick(black_box(&input));
            black_box(out.theta_star[0])
        })
    });
}

criterion_group!(benches, bench_tick);
criterion_main!(benches);
