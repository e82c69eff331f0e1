//! Instruction count (gungraun: callgrind) of RNEA on the 16-joint Torobo, stable on a noisy
//! machine where the criterion bench (benches/dynamics.rs) is not. 100 calls at varying
//! states, so the count per call is the total / 100 and the call overhead of the harness
//! does not dominate.
//!
//! Needs valgrind and `gungraun-runner` of the library's version:
//! `cargo install gungraun-runner --version 0.20.0`, then
//! `cargo bench -p torobo-model --bench rnea_ic` (docs/performance.md).
use std::hint::black_box;

use gungraun::{library_benchmark, library_benchmark_group, main};
use torobo_model::{rnea, Data, Model};

fn setup() -> (Model, Data, Vec<[Vec<f64>; 3]>) {
    let model = Model::torobo();
    let data = Data::new(&model);
    let n = model.nq();
    let state =
        |k: f64| -> Vec<f64> { (0..n).map(|i| ((i as f64 + 1.0) * k).sin() * 0.7).collect() };
    let states = (0..100)
        .map(|s| {
            let s = s as f64 * 0.01;
            [state(0.37 + s), state(1.3 + s), state(2.1 + s)]
        })
        .collect();
    (model, data, states)
}

#[library_benchmark]
#[bench::torobo_x100(setup())]
fn rnea_x100(input: (Model, Data, Vec<[Vec<f64>; 3]>)) -> f64 {
    let (model, mut data, states) = input;
    let mut acc = 0.0;
    for [q, v, a] in &states {
        acc += rnea(
            &model,
            &mut data,
            black_box(q),
            black_box(v),
            black_box(a),
            &[],
        )[0];
    }
    black_box(acc)
}

library_benchmark_group!(name = dynamics_ic, benchmarks = [rnea_x100]);
main!(library_benchmark_groups = dynamics_ic);
