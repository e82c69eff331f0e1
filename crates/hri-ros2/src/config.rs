//! Node parameters from TOML files (the keys of the node's config struct; missing keys keep
//! their defaults, unknown keys are an error naming the file).

use std::path::Path;

use serde::de::DeserializeOwned;

use crate::Ros2Error;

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
}
