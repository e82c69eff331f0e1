//! All gains, thresholds and saturations of the controller (spec section 5), TOML-loadable.
//!
//! Per-joint arrays have [`N_LEARNED`] entries, in the robot's joint order (left arm 1-6, then
//! right arm 1-6); in TOML a per-joint key takes one number (every joint), 6 numbers (one arm's
//! joints 1-6, used for both arms) or 12 numbers. Gains are per controller tick at [`ControllerConfig::tick_rate_hz`]; angles
//! in rad, torques in N m. The defaults and their reasons are in `docs/hybrid-ctrl.md`.

use std::path::Path;

use hri_common::ConfigError;
use serde::{Deserialize, Serialize};

use crate::{CtrlError, N_HELD, N_LEARNED};

/// One value per learned joint.
pub type PerJoint = [f64; N_LEARNED];

/// Repeat a per-arm (6-joint) pattern on both arms.
const fn both_arms(a: [f64; 6]) -> PerJoint {
    [
        a[0], a[1], a[2], a[3], a[4], a[5], a[0], a[1], a[2], a[3], a[4], a[5],
    ]
}

/// Deserialise a per-joint array from a number (every joint), 6 values (one arm's joints 1-6,
/// used for both arms) or 12 values (left arm 1-6, right arm 1-6).
fn per_joint<'de, D: serde::Deserializer<'de>>(d: D) -> Result<PerJoint, D::Error> {
    struct V;
    impl<'de> serde::de::Visitor<'de> for V {
        type Value = PerJoint;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(
                f,
                "a number, 6 numbers (one arm, used for both) or {N_LEARNED} numbers"
            )
        }
        fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<PerJoint, E> {
            Ok([v; N_LEARNED])
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<PerJoint, E> {
            Ok([v as f64; N_LEARNED])
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<PerJoint, E> {
            Ok([v as f64; N_LEARNED])
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<PerJoint, A::Error> {
            let mut vals = [0.0; N_LEARNED];
            let mut n = 0;
            while let Some(v) = seq.next_element::<f64>()? {
                if n == N_LEARNED {
                    return Err(serde::de::Error::invalid_length(n + 1, &self));
                }
                vals[n] = v;
                n += 1;
            }
            match n {
                6 => Ok(both_arms([
                    vals[0], vals[1], vals[2], vals[3], vals[4], vals[5],
                ])),
                N_LEARNED => Ok(vals),
                _ => Err(serde::de::Error::invalid_length(n, &self)),
            }
        }
    }
    d.deserialize_any(V)
}

/// Controller configuration. Every field has a documented default; load with
/// [`ControllerConfig::from_toml_str`] or [`ControllerConfig::from_toml_file`] (missing keys take
/// the default, unknown keys are an error), then [`ControllerConfig::validate`] runs implicitly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// Controller rate, Hz (spec section 6: 100). Only the filter's coefficient depends on it.
    pub tick_rate_hz: f64,
    /// Cut-off of the first-order low-pass on tau_ext_hat, Hz; must be below tick_rate_hz / 2.
    pub filter_cutoff_hz: f64,
    /// Ticks at start-up (robot held still) over which the offset of tau_hat - tau_act is
    /// averaged and then subtracted; 0 disables the calibration.
    pub calibration_ticks: u32,
    /// Switching threshold tau_th (N m): compliant while |tau_ext_hat| > tau_th (spec 5.2).
    #[serde(deserialize_with = "per_joint")]
    pub tau_th: PerJoint,
    /// Threshold of the compliant scheme in `M_teach` (N m): below it the joint holds its pose.
    #[serde(deserialize_with = "per_joint")]
    pub tau_th_teach: PerJoint,
    /// Hysteresis band (N m): a joint enters compliance only above tau_th + hysteresis and
    /// leaves it at or below tau_th. 0 (default) = no hysteresis.
    #[serde(deserialize_with = "per_joint")]
    pub hysteresis: PerJoint,
    /// Dwell: consecutive ticks above the entry level before a joint turns compliant.
    /// 0 (default) = switch on the first tick.
    pub dwell_ticks: u32,
    /// Cosine-transition gain eta_a far from the target (|e| >= e_c) (spec 5.3).
    #[serde(deserialize_with = "per_joint")]
    pub eta_min: PerJoint,
    /// Cosine-transition gain eta_a at the target (|e| = 0) (spec 5.3).
    #[serde(deserialize_with = "per_joint")]
    pub eta_max: PerJoint,
    /// Error e_c (rad) at which the cosine transition reaches eta_min (spec 5.3).
    #[serde(deserialize_with = "per_joint")]
    pub e_c: PerJoint,
    /// Proportional compliance gain eta_p, rad per N m per tick (spec 5.4).
    #[serde(deserialize_with = "per_joint")]
    pub eta_p: PerJoint,
    /// Integral compliance gain eta_i, rad per (N m summed over ticks) (spec 5.4).
    #[serde(deserialize_with = "per_joint")]
    pub eta_i: PerJoint,
    /// Anti-windup clip u_max of the integral term f (rad) (spec 5.4).
    #[serde(deserialize_with = "per_joint")]
    pub u_max: PerJoint,
    /// Soft-impedance gain eta_n (dimensionless, per tick) (spec 5.5).
    #[serde(deserialize_with = "per_joint")]
    pub eta_n: PerJoint,
    /// Soft-impedance saturation s_max of s(theta_net - theta_hat) (rad) (spec 5.5).
    #[serde(deserialize_with = "per_joint")]
    pub s_max: PerJoint,
    /// Saturation delta of every target correction theta* - theta_hat (rad per tick) (spec 5.6).
    #[serde(deserialize_with = "per_joint")]
    pub delta: PerJoint,
    /// Constant references of the torso and head (joints 12..16), rad.
    pub held_reference: [f64; N_HELD],
    /// Saturation of the held joints' target correction (rad per tick).
    pub held_delta: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            tick_rate_hz: 100.0,
            filter_cutoff_hz: 5.0,
            calibration_ticks: 50,
            // Firmware's 12/12/5/5/1.5/1.5 N m per arm, scaled by 1/10 (docs/hybrid-ctrl.md).
            tau_th: both_arms([1.2, 1.2, 0.5, 0.5, 0.15, 0.15]),
            tau_th_teach: both_arms([0.6, 0.6, 0.25, 0.25, 0.08, 0.08]),
            hysteresis: [0.0; N_LEARNED],
            dwell_ticks: 0,
            eta_min: [0.01; N_LEARNED],
            eta_max: [0.1; N_LEARNED],
            e_c: [0.3; N_LEARNED],
            // eta_p * tau_th = 0.003 rad/tick: 0.3 rad/s of yield per threshold of push.
            eta_p: both_arms([0.0025, 0.0025, 0.006, 0.006, 0.02, 0.02]),
            eta_i: both_arms([0.000125, 0.000125, 0.0003, 0.0003, 0.001, 0.001]),
            u_max: [0.004; N_LEARNED],
            eta_n: [0.02; N_LEARNED],
            s_max: [0.15; N_LEARNED],
            delta: [0.02; N_LEARNED],
            held_reference: [0.0; N_HELD],
            held_delta: 0.005,
        }
    }
}

/// The range a value must lie in, `(lo, hi]` or `[lo, hi]`, with the rule in words.
struct Range {
    lo: f64,
    hi: f64,
    incl_lo: bool,
    why: &'static str,
}

const RATE: Range = Range {
    lo: 0.0,
    hi: 1.0e5,
    incl_lo: false,
    why: "must be a finite value in (0, 100000]",
};
const TICKS_1E5: Range = Range {
    lo: 0.0,
    hi: 1.0e5,
    incl_lo: true,
    why: "must be a finite value in [0, 100000]",
};
const TICKS_1E6: Range = Range {
    lo: 0.0,
    hi: 1.0e6,
    incl_lo: true,
    why: "must be a finite value in [0, 1000000]",
};
const POSITIVE_1E3: Range = Range {
    lo: 0.0,
    hi: 1.0e3,
    incl_lo: false,
    why: "must be a finite value in (0, 1000]",
};
const NONNEG_1E3: Range = Range {
    lo: 0.0,
    hi: 1.0e3,
    incl_lo: true,
    why: "must be a finite value in [0, 1000]",
};
const POSITIVE_10: Range = Range {
    lo: 0.0,
    hi: 10.0,
    incl_lo: false,
    why: "must be a finite value in (0, 10]",
};
const NONNEG_10: Range = Range {
    lo: 0.0,
    hi: 10.0,
    incl_lo: true,
    why: "must be a finite value in [0, 10]",
};
const POSITIVE_1: Range = Range {
    lo: 0.0,
    hi: 1.0,
    incl_lo: false,
    why: "must be a finite value in (0, 1]",
};
const UNIT: Range = Range {
    lo: 0.0,
    hi: 1.0,
    incl_lo: true,
    why: "must be a finite value in [0, 1]",
};
const HELD_RAD: Range = Range {
    lo: -10.0,
    hi: 10.0,
    incl_lo: true,
    why: "must be a finite value in [-10, 10]",
};

fn check(key: &str, j: Option<usize>, v: f64, r: &Range) -> Result<(), ConfigError> {
    let ok = v.is_finite() && (if r.incl_lo { v >= r.lo } else { v > r.lo }) && v <= r.hi;
    if ok {
        return Ok(());
    }
    let key = match j {
        Some(j) => format!("{key}[{j}]"),
        None => key.to_string(),
    };
    Err(ConfigError::new(key, v, r.why))
}

fn check_all(key: &str, a: &PerJoint, r: &Range) -> Result<(), ConfigError> {
    a.iter()
        .enumerate()
        .try_for_each(|(j, &v)| check(key, Some(j), v, r))
}

impl ControllerConfig {
    /// Parse TOML text (missing keys take the defaults) and validate it.
    pub fn from_toml_str(text: &str) -> Result<Self, CtrlError> {
        Self::parse(text, "<string>")
    }

    /// Read, parse and validate a TOML file.
    pub fn from_toml_file(path: &Path) -> Result<Self, CtrlError> {
        let text = std::fs::read_to_string(path).map_err(|source| CtrlError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    fn parse(text: &str, origin: &str) -> Result<Self, CtrlError> {
        let cfg: Self = toml::from_str(text).map_err(|e| CtrlError::Toml {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        cfg.validate().map_err(|e| match e {
            CtrlError::Config { source, .. } => CtrlError::Config {
                origin: origin.to_string(),
                source,
            },
            other => other,
        })?;
        Ok(cfg)
    }

    /// Serialise to TOML (every key, so a run manifest records the full configuration).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a config of numbers always serialises")
    }

    /// Check every value's range; the error ([`CtrlError::Config`]) names the first offending
    /// key.
    pub fn validate(&self) -> Result<(), CtrlError> {
        check("tick_rate_hz", None, self.tick_rate_hz, &RATE)?;
        let nyquist = self.tick_rate_hz / 2.0;
        if !(self.filter_cutoff_hz.is_finite()
            && self.filter_cutoff_hz > 0.0
            && self.filter_cutoff_hz < nyquist)
        {
            return Err(ConfigError::new(
                "filter_cutoff_hz",
                format!("{} (tick_rate_hz / 2 = {nyquist})", self.filter_cutoff_hz),
                "must be a finite value in (0, tick_rate_hz / 2)",
            )
            .into());
        }
        let calibration_ticks = f64::from(self.calibration_ticks);
        check("calibration_ticks", None, calibration_ticks, &TICKS_1E6)?;
        check_all("tau_th", &self.tau_th, &POSITIVE_1E3)?;
        check_all("tau_th_teach", &self.tau_th_teach, &POSITIVE_1E3)?;
        check_all("hysteresis", &self.hysteresis, &NONNEG_1E3)?;
        check("dwell_ticks", None, f64::from(self.dwell_ticks), &TICKS_1E5)?;
        check_all("eta_min", &self.eta_min, &UNIT)?;
        check_all("eta_max", &self.eta_max, &UNIT)?;
        for j in 0..N_LEARNED {
            if self.eta_max[j] < self.eta_min[j] {
                return Err(ConfigError::new(
                    format!("eta_max[{j}]"),
                    format!("{} (eta_min[{j}] = {})", self.eta_max[j], self.eta_min[j]),
                    "must be >= the joint's eta_min",
                )
                .into());
            }
        }
        check_all("e_c", &self.e_c, &POSITIVE_10)?;
        check_all("eta_p", &self.eta_p, &UNIT)?;
        check_all("eta_i", &self.eta_i, &UNIT)?;
        check_all("u_max", &self.u_max, &UNIT)?;
        check_all("eta_n", &self.eta_n, &UNIT)?;
        check_all("s_max", &self.s_max, &NONNEG_10)?;
        check_all("delta", &self.delta, &POSITIVE_1)?;
        for (i, &v) in self.held_reference.iter().enumerate() {
            check("held_reference", Some(i), v, &HELD_RAD)?;
        }
        check("held_delta", None, self.held_delta, &POSITIVE_1)?;
        Ok(())
    }

    /// Coefficient alpha of the first-order low-pass y += alpha (x - y):
    /// alpha = 1 - exp(-2 pi f_c / f_tick) (exact discretisation of 1 / (1 + s / (2 pi f_c))).
    pub fn filter_alpha(&self) -> f64 {
        1.0 - (-2.0 * std::f64::consts::PI * self.filter_cutoff_hz / self.tick_rate_hz).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip() {
        let c = ControllerConfig::default();
        c.validate().unwrap();
        let back = ControllerConfig::from_toml_str(&c.to_toml_string()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn partial_toml_keeps_defaults() {
        let c =
            ControllerConfig::from_toml_str("filter_cutoff_hz = 3.0\ndwell_ticks = 2\n").unwrap();
        assert_eq!(c.filter_cutoff_hz, 3.0);
        assert_eq!(c.dwell_ticks, 2);
        assert_eq!(c.tau_th, ControllerConfig::default().tau_th);
    }

    #[test]
    fn per_joint_keys_take_one_six_or_twelve_values() {
        let c = ControllerConfig::from_toml_str(
            "delta = 0.01\neta_p = [1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3]\nu_max = 0\n",
        )
        .unwrap();
        assert_eq!(c.delta, [0.01; N_LEARNED]);
        assert_eq!(c.eta_p[1], 2e-3);
        assert_eq!(c.eta_p[7], 2e-3, "6 values are used for both arms");
        assert_eq!(c.u_max, [0.0; N_LEARNED]);
        let twelve: Vec<String> = (0..12).map(|j| format!("0.{j}")).collect();
        let c =
            ControllerConfig::from_toml_str(&format!("s_max = [{}]", twelve.join(", "))).unwrap();
        assert_eq!(c.s_max[3], 0.3);
        assert_eq!(c.s_max[10], 0.10);
        assert_eq!(c.s_max[11], 0.11);
        let e = ControllerConfig::from_toml_str("delta = [0.1, 0.2, 0.3]")
            .unwrap_err()
            .to_string();
        assert!(e.contains("delta") && e.contains("6 numbers"), "{e}");
        let e = ControllerConfig::from_toml_str("delta = \"big\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("delta"), "{e}");
    }

    #[test]
    fn out_of_range_names_the_key() {
        let mut c = ControllerConfig::default();
        c.delta[7] = -0.1;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("`delta[7]`"), "{e}");
        let mut c = ControllerConfig::default();
        c.eta_p[2] = f64::NAN;
        assert!(c.validate().unwrap_err().to_string().contains("`eta_p[2]`"));
        let mut c = ControllerConfig::default();
        c.eta_max[4] = 0.005;
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("`eta_max[4]`") && e.contains("eta_min[4]"),
            "{e}"
        );
        let c = ControllerConfig {
            filter_cutoff_hz: 60.0,
            ..ControllerConfig::default()
        };
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("`filter_cutoff_hz`"));
    }

    #[test]
    fn toml_errors_name_key_and_origin() {
        let e = ControllerConfig::from_toml_str("tau_th = [1.0, 2.0]")
            .unwrap_err()
            .to_string();
        assert!(e.contains("<string>") && e.contains("tau_th"), "{e}");
        let e = ControllerConfig::from_toml_str("no_such_gain = 1.0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no_such_gain"), "{e}");
        let e = ControllerConfig::from_toml_str("held_delta = inf")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`held_delta`"), "{e}");
    }

    #[test]
    fn file_errors_name_the_file() {
        let e = ControllerConfig::from_toml_file(Path::new("/nonexistent/ctrl.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/ctrl.toml"), "{e}");
        let dir = std::env::temp_dir().join(format!("hybrid-ctrl-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("ctrl.toml");
        std::fs::write(&path, "eta_n = 2.0\n").unwrap();
        let e = ControllerConfig::from_toml_file(&path)
            .unwrap_err()
            .to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(
            e.contains("ctrl.toml") && e.contains("`eta_n[0]` = 2"),
            "{e}"
        );
    }

    #[test]
    fn range_rules_say_their_bounds() {
        for r in [
            &RATE,
            &TICKS_1E5,
            &TICKS_1E6,
            &POSITIVE_1E3,
            &NONNEG_1E3,
            &POSITIVE_10,
            &NONNEG_10,
            &POSITIVE_1,
            &UNIT,
            &HELD_RAD,
        ] {
            let open = if r.incl_lo { '[' } else { '(' };
            let words = format!("must be a finite value in {open}{}, {}]", r.lo, r.hi);
            assert_eq!(r.why, words);
        }
    }

    #[test]
    fn config_errors_show_key_value_and_range() {
        let mut c = ControllerConfig::default();
        c.tau_th[9] = 5000.0;
        let e = c.validate().unwrap_err();
        match &e {
            CtrlError::Config { origin, source } => {
                assert_eq!(origin, "");
                assert_eq!(
                    *source,
                    ConfigError::new("tau_th[9]", 5000, "must be a finite value in (0, 1000]")
                );
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            e.to_string(),
            "controller config: `tau_th[9]` = 5000: must be a finite value in (0, 1000]"
        );
        let mut c = ControllerConfig::default();
        c.eta_max[4] = 0.005;
        c.eta_min[4] = 0.01;
        assert_eq!(
            c.validate().unwrap_err().to_string(),
            "controller config: `eta_max[4]` = 0.005 (eta_min[4] = 0.01): \
             must be >= the joint's eta_min"
        );
        let e = ControllerConfig::from_toml_str("held_reference = [0.0, 0.0, 11.0, 0.0]")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "controller config <string>: `held_reference[2]` = 11: \
             must be a finite value in [-10, 10]"
        );
    }

    #[test]
    fn filter_alpha_matches_cutoff() {
        let c = ControllerConfig::default();
        let a = c.filter_alpha();
        assert!((a - (1.0 - (-std::f64::consts::PI / 10.0).exp())).abs() < 1e-15);
    }
}
