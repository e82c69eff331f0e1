//! Load URDF files with the crate's loader and print, as one JSON document, for each file either
//! the loader's error or the joints and, at a few seeded random states, g, M, rnea, aba, and the
//! pose and Jacobian of every link frame: the input of `tools/pinocchio_collection.py`.
//!
//! `cargo run --release -p torobo-model --example urdf_dynamics -- [--states N] [--seed S]
//! [--lock JOINT=VALUE]... [--lenient] FILE...`
//!
//! `--lenient`: a file whose inertias or singular joint-space inertia the default check
//! ([`InertiaCheck::Physical`]) refuses is loaded again with [`InertiaCheck::Lenient`]; the
//! first error is kept as `strict_error` (ABA of a singular model is written as `NaN`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use torobo_model::{
    aba, crba, forward_kinematics, gravity_torque, point_jacobian, rnea, Data, InertiaCheck,
    JointKind, Model, ModelError, UrdfOptions, V3,
};

fn list(x: &[f64]) -> String {
    // A non-finite value (ABA of a singular mass matrix) as `NaN`, which Python's json reads.
    let s: Vec<String> = x
        .iter()
        .map(|v| {
            if v.is_finite() {
                format!("{v:.17e}")
            } else {
                "NaN".into()
            }
        })
        .collect();
    format!("[{}]", s.join(","))
}

fn json_str(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// A random position within the joint's limits (or a moderate range where it has none).
fn position(model: &Model, j: usize, rng: &mut ChaCha8Rng) -> f64 {
    let (lo, hi) = (model.q_min()[j], model.q_max()[j]);
    if lo.is_finite() && hi.is_finite() {
        if hi > lo {
            rng.random_range(lo..hi)
        } else {
            lo
        }
    } else {
        let r = match model.joint_kind(j) {
            JointKind::Revolute => std::f64::consts::PI,
            JointKind::Prismatic => 0.5,
        };
        rng.random_range(-r..r).clamp(lo, hi)
    }
}

fn robot_json(model: &Model, states: usize, seed: u64) -> String {
    let n = model.nq();
    let mut data = Data::new(model);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cases = Vec::new();
    for _ in 0..states {
        let q: Vec<f64> = (0..n).map(|j| position(model, j, &mut rng)).collect();
        let v: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let tau: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let g = gravity_torque(model, &mut data, &q).as_slice().to_vec();
        let m = crba(model, &mut data, &q).clone();
        let rows: Vec<String> = (0..n)
            .map(|r| list(&(0..n).map(|c| m[(r, c)]).collect::<Vec<_>>()))
            .collect();
        let t = rnea(model, &mut data, &q, &v, &a, &[]).as_slice().to_vec();
        let qdd = aba(model, &mut data, &q, &v, &tau, &[]).as_slice().to_vec();
        forward_kinematics(model, &mut data, &q);
        let mut frames = Vec::new();
        for (k, fr) in model.frames().iter().enumerate() {
            let id = torobo_model::FrameId(k);
            let x = data.frame_se3(model, id);
            let rot: Vec<f64> = (0..3)
                .flat_map(|r| (0..3).map(move |c| (r, c)))
                .map(|(r, c)| x.rot[(r, c)])
                .collect();
            let jac = point_jacobian(model, &mut data, &q, id, &V3::zeros());
            let jrows: Vec<String> = (0..6)
                .map(|r| list(&(0..n).map(|c| jac[(r, c)]).collect::<Vec<_>>()))
                .collect();
            frames.push(format!(
                "{{\"name\":{},\"pos\":{},\"rot\":{},\"jac\":[{}]}}",
                json_str(&fr.name),
                list(x.trans.as_slice()),
                list(&rot),
                jrows.join(",")
            ));
        }
        cases.push(format!(
            "{{\"q\":{},\"v\":{},\"a\":{},\"tau_in\":{},\"g\":{},\"M\":[{}],\"rnea\":{},\"aba\":{},\"frames\":[{}]}}",
            list(&q),
            list(&v),
            list(&a),
            list(&tau),
            list(&g),
            rows.join(","),
            list(&t),
            list(&qdd),
            frames.join(",")
        ));
    }
    let names: Vec<String> = model.joint_names().iter().map(|s| json_str(s)).collect();
    let mimics: Vec<String> = model
        .mimics()
        .iter()
        .map(|m| {
            format!(
                "{{\"joint\":{},\"leader\":{},\"multiplier\":{:e},\"offset\":{:e}}}",
                json_str(&m.joint),
                json_str(&m.leader),
                m.multiplier,
                m.offset
            )
        })
        .collect();
    format!(
        "\"joints\":[{}],\"mimics\":[{}],\"cases\":[{}]",
        names.join(","),
        mimics.join(","),
        cases.join(",")
    )
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut states, mut seed) = (3usize, 1u64);
    let mut options = UrdfOptions::default();
    let mut files = Vec::new();
    let mut lenient = false;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--states" => {
                states = args
                    .next()
                    .and_then(|s| s.parse().ok())
                    .expect("--states N")
            }
            "--seed" => seed = args.next().and_then(|s| s.parse().ok()).expect("--seed S"),
            "--lock" => {
                let spec = args.next().expect("--lock JOINT=VALUE");
                let (j, x) = spec.rsplit_once('=').expect("--lock JOINT=VALUE");
                options = options.lock(j, x.parse().expect("a number after '='"));
            }
            "--lenient" => lenient = true,
            _ => files.push(a),
        }
    }
    let mut out = Vec::new();
    for file in &files {
        let mut strict = String::new();
        let mut loaded = Model::from_urdf_file_with(file, &options);
        if let Err(e @ (ModelError::BadInertia { .. } | ModelError::SingularInertia { .. })) =
            &loaded
        {
            if lenient {
                strict = format!(",\"strict_error\":{}", json_str(&e.to_string()));
                let opts = options.clone().inertia(InertiaCheck::Lenient);
                loaded = Model::from_urdf_file_with(file, &opts);
            }
        }
        let body = match loaded {
            Ok(model) => robot_json(&model, states, seed),
            Err(e) => format!("\"error\":{}", json_str(&e.to_string())),
        };
        out.push(format!("{{\"file\":{}{strict},{body}}}", json_str(file)));
    }
    println!("{{\"robots\":[{}]}}", out.join(",\n"));
}
