//! Node parameters from TOML files (the keys of the node's config struct; missing keys keep
//! their defaults, unknown keys are an error naming the file).

use std::path::Path;
use std::sync::Arc;

use serde::de::DeserializeOwned;
use serde::Serialize;
use torobo_model::RobotDescription;

use crate::Ros2Error;

/// The robot a node runs on: a shared [`RobotDescription`] (joint names and count, learned
/// joints, limits, plant and controller values). Not a key of the nodes' TOML files: the
/// caller sets it (`cargo xtask ros ... --robot`, or the protocol config's robot in a trial);
/// the default is the bundled Torobo. Two handles are equal when they share the description
/// or name the same robot file.
#[derive(Clone, Debug)]
pub struct Robot(pub Arc<RobotDescription>);

impl Robot {
    /// The robot of the description file at `path` (docs/robots.md); the error names the file.
    pub fn from_file(path: &Path) -> Result<Self, Ros2Error> {
        RobotDescription::from_file(path)
            .map(Self::from)
            .map_err(|e| Ros2Error::config(&path.display().to_string(), e.to_string()))
    }
}

impl Default for Robot {
    fn default() -> Self {
        RobotDescription::torobo().into()
    }
}

impl From<RobotDescription> for Robot {
    fn from(d: RobotDescription) -> Self {
        Self(Arc::new(d))
    }
}

impl std::ops::Deref for Robot {
    type Target = RobotDescription;
    fn deref(&self) -> &RobotDescription {
        &self.0
    }
}

impl PartialEq for Robot {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
            || (self.0.name() == other.0.name() && self.0.file() == other.0.file())
    }
}

/// Reads a node configuration from the TOML file at `path`.
pub fn from_toml_file<T: DeserializeOwned>(path: &Path) -> Result<T, Ros2Error> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Ros2Error::config(&path.display().to_string(), e.to_string()))?;
    toml::from_str(&text).map_err(|e| Ros2Error::config(&path.display().to_string(), e.to_string()))
}

/// Reads the node configuration at `path`, or the defaults without a file.
pub fn from_toml_or_default<T: DeserializeOwned + Default>(
    path: Option<&Path>,
) -> Result<T, Ros2Error> {
    path.map_or_else(|| Ok(T::default()), from_toml_file)
}

/// Reads the node configuration at `path` over `base` (a robot's defaults, e.g.
/// [`crate::ControllerNodeConfig::for_robot`]): the file's keys replace `base`'s, nested tables
/// key by key; without a file, `base`. The result has `base`'s robot (not a TOML key).
pub fn from_toml_over<T>(base: &T, path: Option<&Path>) -> Result<T, Ros2Error>
where
    T: Serialize + DeserializeOwned + Clone + WithRobot,
{
    let Some(path) = path else {
        return Ok(base.clone());
    };
    let file = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|e| Ros2Error::config(&file, e.to_string()))?;
    let over: toml::Table =
        toml::from_str(&text).map_err(|e| Ros2Error::config(&file, e.to_string()))?;
    let mut table = toml::Table::try_from(base)
        .map_err(|e| Ros2Error::config(&file, format!("the defaults as TOML: {e}")))?;
    merge(&mut table, over);
    let mut cfg: T = table
        .try_into()
        .map_err(|e: toml::de::Error| Ros2Error::config(&file, e.to_string()))?;
    cfg.set_robot(base.robot().clone());
    Ok(cfg)
}

/// `over`'s keys into `base`, tables merged key by key, other values replaced.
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

/// A node configuration with a [`Robot`].
pub trait WithRobot {
    /// The robot.
    fn robot(&self) -> &Robot;
    /// Replaces the robot.
    fn set_robot(&mut self, robot: Robot);
}

macro_rules! with_robot {
    ($($t:ty),*) => {$(
        impl WithRobot for $t {
            fn robot(&self) -> &Robot {
                &self.robot
            }
            fn set_robot(&mut self, robot: Robot) {
                self.robot = robot;
            }
        }
    )*};
}

with_robot!(
    crate::ControllerNodeConfig,
    crate::NetworkNodeConfig,
    crate::SimRobotConfig
);

/// Loads a trained model (`model.bin`); the error names the file.
pub fn load_model(path: &Path) -> Result<mtrnn_cells::model_file::Model, Ros2Error> {
    mtrnn_cells::model_file::load_model(path)
        .map_err(|e| Ros2Error::config(&path.display().to_string(), e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ControllerNodeConfig;

    #[test]
    fn reads_keys_and_names_the_file_on_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.toml");
        std::fs::write(
            &p,
            "stale_timeout_s = 0.2\n[topics]\ncommands = \"/fwd/commands\"\n",
        )
        .unwrap();
        let c: ControllerNodeConfig = from_toml_file(&p).unwrap();
        assert_eq!(c.stale_timeout_s, 0.2);
        assert_eq!(c.topics.commands, "/fwd/commands");
        assert_eq!(c.topics.joint_states, "/joint_states");
        std::fs::write(&p, "stale_timeout = 0.2\n").unwrap();
        let e = from_toml_file::<ControllerNodeConfig>(&p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.toml") && e.contains("stale_timeout"), "{e}");
    }

    /// A file over a robot's defaults keeps the robot and the defaults of the keys it omits,
    /// nested keys included; without a file the defaults are the result.
    #[test]
    fn a_file_over_a_robots_defaults_replaces_only_its_keys() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.toml");
        let mut base = ControllerNodeConfig::for_robot(Robot::default()).unwrap();
        base.controller.tau_th[1] = 0.7;
        std::fs::write(
            &p,
            "stale_timeout_s = 0.2
[controller]
u_max = 0.002
",
        )
        .unwrap();
        let c = from_toml_over(&base, Some(&p)).unwrap();
        assert_eq!(c.stale_timeout_s, 0.2);
        assert_eq!(c.controller.u_max, vec![0.002]);
        assert_eq!(c.controller.tau_th, base.controller.tau_th);
        assert!(Arc::ptr_eq(&c.robot.0, &base.robot.0));
        assert_eq!(from_toml_over(&base, None).unwrap(), base);
        std::fs::write(
            &p,
            "[controller]
bogus = 1
",
        )
        .unwrap();
        let e = from_toml_over(&base, Some(&p)).unwrap_err().to_string();
        assert!(e.contains("c.toml") && e.contains("bogus"), "{e}");
    }
}
