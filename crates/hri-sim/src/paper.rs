//! The constants of the paper (Chame & Tani, ICRA 2020) the simulated world needs: the
//! profiles and the network's rate. The study's other constants are in `experiment::paper`.

/// The paper's three profiles (spec section 3): the meta-prior `w` of both layers.
pub const PROFILES: [(&str, f64); 3] = [("rigid", 0.01), ("mod", 0.001), ("flex", 0.0001)];

/// The meta-prior of a profile name (`rigid`, `mod`/`moderate`, `flex`/`flexible`).
pub fn profile_w(name: &str) -> Option<f64> {
    match name {
        "rigid" => Some(0.01),
        "mod" | "moderate" => Some(0.001),
        "flex" | "flexible" => Some(0.0001),
        _ => None,
    }
}

/// The rate of the network block (generation and error regression), Hz (spec section 6).
pub const NETWORK_HZ: f64 = 4.0;
