//! Kinetic and potential energy (for conservation tests and diagnostics).

use crate::crba::crba;
use crate::data::Data;
use crate::fk::forward_kinematics;
use crate::model::Model;

/// T = 1/2 v^T M(q) v (armature included).
pub fn kinetic_energy(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) -> f64 {
    let m = crba(model, data, q);
    let n = v.len();
    let mut t = 0.0;
    for i in 0..n {
        for j in 0..n {
            t += v[i] * m[(i, j)] * v[j];
        }
    }
    0.5 * t
}

/// V = -sum_k m_k g . c_k (world centres of mass; zero at the world origin).
pub fn potential_energy(model: &Model, data: &mut Data, q: &[f64]) -> f64 {
    forward_kinematics(model, data, q);
    let mut v = 0.0;
    for (b, inertia) in model.inertia.iter().enumerate() {
        if inertia.m == 0.0 {
            continue; // a massless body has no weight (and no centre of mass)
        }
        let c = data.o_m_i[b].transform_point(&inertia.com());
        v -= inertia.m * model.gravity.dot(&c);
    }
    v
}
