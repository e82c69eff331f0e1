//! A TOML file over a base configuration, table by table: keys the file omits keep the base's
//! values at every depth (a partial `plant` table keeps the robot's per-joint values).

use std::path::{Path, PathBuf};

use hri_common::ConfigError;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// `text`'s keys over `base` (serialised to TOML), recursively into the tables both have, then
/// deserialised. The error is the parser's message.
pub fn toml_over<T: Serialize + DeserializeOwned>(base: &T, text: &str) -> Result<T, String> {
    let over: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    table_over(base, over)
}

/// [`toml_over`] with a parsed table (e.g. a section of a robot description).
pub fn table_over<T: Serialize + DeserializeOwned>(
    base: &T,
    over: toml::Table,
) -> Result<T, String> {
    let mut table = toml::Table::try_from(base).map_err(|e| e.to_string())?;
    merge(&mut table, over);
    table.try_into().map_err(|e: toml::de::Error| e.to_string())
}

/// The robot a config file is on: the command line's `given` description file, else the
/// table's own `robot` key, else none (the bundled Torobo). A `robot` key naming another file
/// than `given` is an error (key `robot`).
pub fn robot_of(table: &toml::Value, given: Option<&Path>) -> Result<Option<PathBuf>, ConfigError> {
    let own = table
        .get("robot")
        .and_then(|r| r.as_str())
        .map(PathBuf::from);
    match (given, own) {
        (Some(g), Some(o)) if g != o => Err(ConfigError::new(
            "robot",
            format!("{} (the command line's: {})", o.display(), g.display()),
            "must name the command line's robot description, or be left out",
        )),
        (Some(g), _) => Ok(Some(g.to_path_buf())),
        (None, own) => Ok(own),
    }
}

/// `over`'s keys into `base`, recursively into the tables both have.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robot_is_the_command_lines_else_the_files() {
        let t: toml::Value = toml::from_str("robot = \"a.toml\"").unwrap();
        let none: toml::Value = toml::from_str("steps = 3").unwrap();
        let a = Path::new("a.toml");
        assert_eq!(robot_of(&t, None).unwrap(), Some(a.to_path_buf()));
        assert_eq!(robot_of(&t, Some(a)).unwrap(), Some(a.to_path_buf()));
        assert_eq!(robot_of(&none, Some(a)).unwrap(), Some(a.to_path_buf()));
        assert_eq!(robot_of(&none, None).unwrap(), None);
        let e = robot_of(&t, Some(Path::new("b.toml"))).unwrap_err();
        assert_eq!(e.key, "robot");
    }

    #[derive(Debug, PartialEq, Serialize, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        a: Vec<f64>,
        b: f64,
    }

    #[derive(Debug, PartialEq, Serialize, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Outer {
        x: u32,
        inner: Inner,
    }

    #[test]
    fn omitted_keys_keep_the_base_at_every_depth() {
        let base = Outer {
            x: 1,
            inner: Inner {
                a: vec![1.0, 2.0],
                b: 3.0,
            },
        };
        let o = toml_over(&base, "[inner]\nb = 4.0\n").unwrap();
        assert_eq!(
            (o.x, o.inner.a.as_slice(), o.inner.b),
            (1, &[1.0, 2.0][..], 4.0)
        );
        let e = toml_over(&base, "[inner]\nc = 1\n").unwrap_err();
        assert!(e.contains("c"), "{e}");
        assert!(toml_over(&base, "x = ").is_err());
    }
}
