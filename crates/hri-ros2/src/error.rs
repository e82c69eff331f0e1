//! Errors of the nodes.

/// What can go wrong building or running a node.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    /// The DDS layer (context, node, topic, reader or writer) failed; names the entity.
    #[error("ros2 {what}: {message}")]
    Dds {
        /// The entity being created or used.
        what: String,
        /// The middleware's message.
        message: String,
    },
    /// A configuration value is invalid; names the key.
    #[error("ros2 config: {key}: {message}")]
    Config {
        /// The key.
        key: String,
        /// Why it is invalid.
        message: String,
    },
    /// A configuration value is out of range: the workspace's one shape of a config error,
    /// naming the key and the value.
    #[error("ros2 config: {0}")]
    ConfigValue(#[from] hri_common::ConfigError),
    /// A library component rejected its configuration or failed while running.
    #[error("ros2 {component}: {message}")]
    Component {
        /// Which component (controller, regressor, plant, human, model).
        component: &'static str,
        /// Its message.
        message: String,
    },
    /// A peer did not answer within the wait (lock-step handshake, start-up).
    #[error("ros2 timeout: {0}")]
    Timeout(String),
}

impl Ros2Error {
    /// A configuration error for `key`.
    pub fn config(key: &str, message: impl Into<String>) -> Self {
        Ros2Error::Config {
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// A DDS error while handling `what`.
    pub fn dds(what: impl Into<String>, e: impl std::fmt::Debug) -> Self {
        Ros2Error::Dds {
            what: what.into(),
            message: format!("{e:?}"),
        }
    }

    /// A failure of the library component `component`.
    pub fn component(component: &'static str, e: impl std::fmt::Display) -> Self {
        Ros2Error::Component {
            component,
            message: e.to_string(),
        }
    }
}
