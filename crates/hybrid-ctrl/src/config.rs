//! All gains, thresholds and saturations of the controller (spec section 5), TOML-loadable.
//!
//! Per-joint keys hold one value per learned joint, in the network's order (the robot
//! description's `learned` list); `held_reference` one per held joint, in q order. A shorter
//! list whose length divides the joint count is repeated to fill it (one number: every joint;
//! one arm's values for both arms of a two-armed robot); [`ControllerConfig::resolved`] does the
//! expansion for a robot. Gains are per controller tick at [`ControllerConfig::tick_rate_hz`];
//! angles in rad, torques in N m. The defaults and their reasons are in `docs/hybrid-ctrl.md`.

use std::path::Path;

use hri_common::ConfigError;
use serde::{Deserialize, Serialize};

use crate::CtrlError;

/// Per-joint values: one per joint, or a pattern repeated (see the module docs).
pub type PerJoint = Vec<f64>;

/// Deserialise a per-joint list from a number (a list of one) or a non-empty list of numbers.
fn per_joint<'de, D: serde::Deserializer<'de>>(d: D) -> Result<PerJoint, D::Error> {
    d.deserialize_any(PerJointVisitor { empty: false })
}

/// [`per_joint`] that also takes an empty list: `held_reference` of a robot without held
/// joints (a config resolved for it serialises so; issue 22, the Panda).
fn per_joint_or_none<'de, D: serde::Deserializer<'de>>(d: D) -> Result<PerJoint, D::Error> {
    d.deserialize_any(PerJointVisitor { empty: true })
}

/// The visitor of [`per_joint`]; `empty`: an empty list is accepted.
struct PerJointVisitor {
    empty: bool,
}

impl<'de> serde::de::Visitor<'de> for PerJointVisitor {
    type Value = PerJoint;
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "a number or a list of numbers (one per joint, or a repeated pattern)"
        )
    }
    fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<PerJoint, E> {
        Ok(vec![v])
    }
    fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<PerJoint, E> {
        Ok(vec![v as f64])
    }
    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<PerJoint, E> {
        Ok(vec![v as f64])
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<PerJoint, A::Error> {
        let mut vals = Vec::new();
        while let Some(v) = seq.next_element::<f64>()? {
            vals.push(v);
        }
        if vals.is_empty() && !self.empty {
            return Err(serde::de::Error::invalid_length(0, &self));
        }
        Ok(vals)
    }
}

/// `v` expanded to `n` values: as is when it has `n`, repeated when its length divides `n`.
fn expand(key: &str, v: &[f64], n: usize) -> Result<PerJoint, ConfigError> {
    if n == 0 {
        return Ok(Vec::new());
    }
    if v.is_empty() || !n.is_multiple_of(v.len()) {
        return Err(ConfigError::new(
            key,
            format!("{} values for {n} joints", v.len()),
            "must have one value per joint, or a pattern whose length divides the joint count",
        ));
    }
    Ok(v.iter().copied().cycle().take(n).collect())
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
    /// Constant references of the held joints (the robot's joints that are not learned, e.g.
    /// torso and head), rad, in q order.
    #[serde(deserialize_with = "per_joint_or_none")]
    pub held_reference: PerJoint,
    /// Saturation of the held joints' target correction (rad per tick).
    pub held_delta: f64,
}

impl Default for ControllerConfig {
    /// Robot-independent values, one per key for every joint. A robot's description gives its
    /// own per-joint thresholds and gains (the Torobo's: `crates/torobo-model/robots/torobo/`);
    /// the thresholds here are the Torobo's shoulder values.
    fn default() -> Self {
        Self {
            tick_rate_hz: 100.0,
            filter_cutoff_hz: 5.0,
            calibration_ticks: 50,
            tau_th: vec![1.2],
            tau_th_teach: vec![0.6],
            hysteresis: vec![0.0],
            dwell_ticks: 0,
            eta_min: vec![0.01],
            eta_max: vec![0.1],
            e_c: vec![0.3],
            // eta_p * tau_th = 0.003 rad/tick: 0.3 rad/s of yield per threshold of push.
            eta_p: vec![0.0025],
            eta_i: vec![0.000125],
            u_max: vec![0.004],
            eta_n: vec![0.02],
            s_max: vec![0.15],
            delta: vec![0.02],
            held_reference: vec![0.0],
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
    /// Parse TOML text over the defaults (missing keys take them) and validate it.
    pub fn from_toml_str(text: &str) -> Result<Self, CtrlError> {
        Self::default().with_toml_str(text, "<string>")
    }

    /// Read, parse and validate a TOML file over the defaults.
    pub fn from_toml_file(path: &Path) -> Result<Self, CtrlError> {
        Self::default().with_toml_file(path)
    }

    /// A TOML file's keys over `self` (a robot's configuration, say): keys the file omits keep
    /// `self`'s values. Validated.
    pub fn with_toml_file(&self, path: &Path) -> Result<Self, CtrlError> {
        let text = std::fs::read_to_string(path).map_err(|source| CtrlError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        self.with_toml_str(&text, &path.display().to_string())
    }

    /// TOML text over `self`; `origin` names the text in errors. Validated.
    pub fn with_toml_str(&self, text: &str, origin: &str) -> Result<Self, CtrlError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| CtrlError::Toml {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        self.with_table(table, origin)
    }

    /// A parsed TOML table's keys over `self` (e.g. a robot description's `[controller]`
    /// table); `origin` names its source in errors. Validated.
    pub fn with_table(&self, table: toml::Table, origin: &str) -> Result<Self, CtrlError> {
        let mut merged = toml::Table::try_from(self).map_err(|e| CtrlError::Toml {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        merged.extend(table);
        let cfg: Self = merged
            .try_into()
            .map_err(|e: toml::de::Error| CtrlError::Toml {
                origin: origin.to_string(),
                message: e.to_string(),
            })?;
        cfg.validate().map_err(|e| e.with_origin(origin))?;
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
        let n = self.eta_max.len().max(self.eta_min.len());
        let (eta_min, eta_max) = (
            expand("eta_min", &self.eta_min, n)?,
            expand("eta_max", &self.eta_max, n)?,
        );
        for j in 0..n {
            if eta_max[j] < eta_min[j] {
                return Err(ConfigError::new(
                    format!("eta_max[{j}]"),
                    format!("{} (eta_min[{j}] = {})", eta_max[j], eta_min[j]),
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

    /// The configuration of a robot with `n_learned` learned and `n_held` held joints: every
    /// per-joint key expanded to its joint count (see the module docs), then validated. The
    /// error names the key whose length fits neither.
    pub fn resolved(&self, n_learned: usize, n_held: usize) -> Result<Self, CtrlError> {
        let l = |key: &str, v: &PerJoint| expand(key, v, n_learned);
        let cfg = Self {
            tau_th: l("tau_th", &self.tau_th)?,
            tau_th_teach: l("tau_th_teach", &self.tau_th_teach)?,
            hysteresis: l("hysteresis", &self.hysteresis)?,
            eta_min: l("eta_min", &self.eta_min)?,
            eta_max: l("eta_max", &self.eta_max)?,
            e_c: l("e_c", &self.e_c)?,
            eta_p: l("eta_p", &self.eta_p)?,
            eta_i: l("eta_i", &self.eta_i)?,
            u_max: l("u_max", &self.u_max)?,
            eta_n: l("eta_n", &self.eta_n)?,
            s_max: l("s_max", &self.s_max)?,
            delta: l("delta", &self.delta)?,
            held_reference: expand("held_reference", &self.held_reference, n_held)?,
            ..self.clone()
        };
        cfg.validate()?;
        Ok(cfg)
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

    /// A config resolved for a robot of 12 learned and 4 held joints.
    fn twelve() -> ControllerConfig {
        ControllerConfig::default().resolved(12, 4).unwrap()
    }

    #[test]
    fn per_joint_keys_take_one_value_a_pattern_or_one_per_joint() {
        let c = ControllerConfig::from_toml_str(
            "delta = 0.01\neta_p = [1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3]\nu_max = 0\n",
        )
        .unwrap();
        assert_eq!(c.delta, [0.01]);
        let r = c.resolved(12, 4).unwrap();
        assert_eq!(r.delta, [0.01; 12]);
        assert_eq!(r.eta_p[1], 2e-3);
        assert_eq!(r.eta_p[7], 2e-3, "6 values repeat over 12 joints");
        assert_eq!(r.u_max, [0.0; 12]);
        assert_eq!(r.held_reference, [0.0; 4]);
        let seven = c.resolved(7, 0).unwrap_err().to_string();
        assert!(
            seven.contains("`eta_p` = 6 values for 7 joints"),
            "a pattern must divide the joint count: {seven}"
        );
        let twelve: Vec<String> = (0..12).map(|j| format!("0.{j}")).collect();
        let c = ControllerConfig::from_toml_str(&format!("s_max = [{}]", twelve.join(", ")))
            .unwrap()
            .resolved(12, 4)
            .unwrap();
        assert_eq!(c.s_max[3], 0.3);
        assert_eq!(c.s_max[10], 0.10);
        assert_eq!(c.s_max[11], 0.11);
        let e = ControllerConfig::from_toml_str("delta = [0.1, 0.2, 0.3, 0.4, 0.5]")
            .unwrap()
            .resolved(12, 4)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`delta` = 5 values for 12 joints"), "{e}");
        let e = ControllerConfig::from_toml_str("delta = \"big\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("delta"), "{e}");
        let e = ControllerConfig::from_toml_str("delta = []")
            .unwrap_err()
            .to_string();
        assert!(e.contains("delta"), "{e}");
    }

    #[test]
    fn toml_over_a_base_keeps_the_base_for_missing_keys() {
        let base = ControllerConfig {
            tau_th: vec![3.0, 2.0],
            ..ControllerConfig::default()
        };
        let c = base.with_toml_str("delta = 0.01", "over.toml").unwrap();
        assert_eq!((c.tau_th, c.delta), (vec![3.0, 2.0], vec![0.01]));
        let e = base
            .with_toml_str("eta_n = 2.0", "over.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("over.toml") && e.contains("`eta_n[0]` = 2"),
            "{e}"
        );
    }

    #[test]
    fn zero_held_joints_take_no_reference() {
        let c = ControllerConfig::default().resolved(7, 0).unwrap();
        assert!(c.held_reference.is_empty());
        assert_eq!(c.tau_th.len(), 7);
    }

    #[test]
    fn a_config_without_held_joints_round_trips_through_toml() {
        let c = ControllerConfig::default().resolved(7, 0).unwrap();
        let back = ControllerConfig::from_toml_str(&c.to_toml_string()).unwrap();
        assert_eq!(back, c);
        let e = ControllerConfig::from_toml_str("held_reference = []")
            .unwrap()
            .resolved(7, 2)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`held_reference` = 0 values for 2 joints"),
            "{e}"
        );
    }

    #[test]
    fn out_of_range_names_the_key() {
        let mut c = twelve();
        c.delta[7] = -0.1;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("`delta[7]`"), "{e}");
        let mut c = twelve();
        c.eta_p[2] = f64::NAN;
        assert!(c.validate().unwrap_err().to_string().contains("`eta_p[2]`"));
        let mut c = twelve();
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
        let e = ControllerConfig::from_toml_str("tau_th = [1.0, \"x\"]")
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
        let mut c = twelve();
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
        let mut c = twelve();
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
