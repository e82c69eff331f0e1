//! Print g(q), M(q), rnea(q, v, a) and aba(q, v, tau) of the bundled Torobo for a few fixed
//! states, as JSON, for cross-checks against other dynamics libraries (docs/torobo-model.md).
//!
//! `cargo run -p torobo-model --example dump_dynamics > ours.json`

use torobo_model::{aba, crba, gravity_torque, rnea, Data, Model};

fn state(k: f64, amp: f64) -> Vec<f64> {
    (0..16)
        .map(|i| ((i as f64 + 1.0) * k).sin() * amp)
        .collect()
}

fn list(x: &[f64]) -> String {
    let s: Vec<String> = x.iter().map(|v| format!("{v:.15e}")).collect();
    format!("[{}]", s.join(", "))
}

fn main() {
    let model = Model::torobo();
    let mut data = Data::new(&model);
    let mut out = Vec::new();
    for (i, k) in [0.37, 1.1, 2.3].iter().enumerate() {
        let q = state(*k, 1.2);
        let v = state(k * 1.7, 1.5);
        let a = state(k * 2.9, 4.0);
        let tau_in = state(k * 0.6, 5.0);
        let g = gravity_torque(&model, &mut data, &q).as_slice().to_vec();
        let m = crba(&model, &mut data, &q).clone();
        let mrows: Vec<String> = (0..16)
            .map(|r| list(&(0..16).map(|c| m[(r, c)]).collect::<Vec<_>>()))
            .collect();
        let tau = rnea(&model, &mut data, &q, &v, &a, &[]).as_slice().to_vec();
        let qdd = aba(&model, &mut data, &q, &v, &tau_in, &[])
            .as_slice()
            .to_vec();
        out.push(format!(
            "{{\"case\": {i}, \"q\": {}, \"v\": {}, \"a\": {}, \"tau_in\": {}, \"g\": {}, \"M\": [{}], \"rnea\": {}, \"aba\": {}}}",
            list(&q),
            list(&v),
            list(&a),
            list(&tau_in),
            list(&g),
            mrows.join(", "),
            list(&tau),
            list(&qdd)
        ));
    }
    println!(
        "{{\"joints\": {:?}, \"cases\": [{}]}}",
        model.joint_names(),
        out.join(", ")
    );
}
