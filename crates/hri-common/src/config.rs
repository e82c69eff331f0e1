//! The shape of a configuration error: which key, its value, and what the key requires.

use std::fmt::Display;

/// A configuration value out of range: names the key, shows the value and says what is
/// required. Displays as ``"`{key}` = {value}: {why}"``, e.g.
/// ``"`layers[1].tau` = 0.5: must be finite and >= 1"``; the caller adds where the config came
/// from (a file, a section).
///
/// `why` is the fixed rule (a `&'static str`); facts computed at validation time (a length
/// expected, another key's value) go into `value`, e.g. `value: "2 values, the robot has 16
/// joints"`, `why: "must have one value per joint"`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("`{key}` = {value}: {why}")]
pub struct ConfigError {
    /// The offending key as the config file spells it, e.g. `layers[1].tau` or `adam.alpha`.
    pub key: String,
    /// Its value, as displayed.
    pub value: String,
    /// What the key requires, e.g. `must be finite and > 0`.
    pub why: &'static str,
}

impl ConfigError {
    /// The error for `key` holding `value`, which breaks the rule `why`.
    pub fn new(key: impl Into<String>, value: impl Display, why: &'static str) -> Self {
        Self {
            key: key.into(),
            value: value.to_string(),
            why,
        }
    }

    /// The same error with its key inside the table `section`: `alpha` becomes `adam.alpha`,
    /// `[3]` becomes `held_reference[3]`. A nested config's `validate()` names its own keys; the
    /// config that holds it calls this to give the full path.
    #[must_use]
    pub fn within(mut self, section: &str) -> Self {
        self.key = if self.key.starts_with('[') {
            format!("{section}{}", self.key)
        } else {
            format!("{section}.{}", self.key)
        };
        self
    }
}

/// `" {origin}"`, or nothing for an empty origin: where a config came from, for an error message
/// such as `"controller config ctrl.toml: ..."` (an in-memory config has no origin).
pub fn origin_suffix(origin: &str) -> String {
    if origin.is_empty() {
        String::new()
    } else {
        format!(" {origin}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn displays_key_value_and_rule() {
        let e = ConfigError::new("layers[1].tau", 0.5, "must be finite and >= 1");
        assert_eq!(
            e.to_string(),
            "`layers[1].tau` = 0.5: must be finite and >= 1"
        );
        assert_eq!(e.key, "layers[1].tau");
        assert_eq!(e.value, "0.5");
        assert_eq!(e.why, "must be finite and >= 1");
        let e = ConfigError::new(String::from("viscous"), "2 values", "must have 16");
        assert_eq!(e.to_string(), "`viscous` = 2 values: must have 16");
        assert_eq!(
            ConfigError::new("x", f64::NAN, "must be finite").to_string(),
            "`x` = NaN: must be finite"
        );
    }

    #[test]
    fn within_prefixes_the_key() {
        let e = ConfigError::new("alpha", -1, "must be > 0").within("adam");
        assert_eq!(e.to_string(), "`adam.alpha` = -1: must be > 0");
        let e = e.within("train");
        assert_eq!(e.key, "train.adam.alpha");
        let e = ConfigError::new("[3]", 11, "must be in [-10, 10]").within("held_reference");
        assert_eq!(e.key, "held_reference[3]");
    }

    #[test]
    fn is_a_std_error_without_a_source() {
        let e: Box<dyn std::error::Error + Send + Sync> =
            Box::new(ConfigError::new("k", 1, "must be 0"));
        assert!(e.source().is_none());
        assert_eq!(e.to_string(), "`k` = 1: must be 0");
    }
}
