//! Typed errors of the loader and the plant; each names the file and element at fault.

use thiserror::Error;

/// Errors building a [`crate::Model`] from a URDF (and its armature sidecar).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{file}: cannot read: {msg}")]
    Io {
        /// File name.
        file: String,
        /// The OS error.
        msg: String,
    },
    /// The URDF XML could not be parsed.
    #[error("{file}: URDF parse error: {msg}")]
    Parse {
        /// File name.
        file: String,
        /// Parser message.
        msg: String,
    },
    /// The armature sidecar (TOML) could not be parsed.
    #[error("{file}: armature file parse error: {msg}")]
    ArmatureParse {
        /// File name.
        file: String,
        /// Parser message.
        msg: String,
    },
    /// A joint names a parent or child link that does not exist.
    #[error("{file}: joint '{joint}' names {role} link '{link}', which does not exist")]
    MissingLink {
        /// File name.
        file: String,
        /// Joint name.
        joint: String,
        /// "parent" or "child".
        role: &'static str,
        /// Link name.
        link: String,
    },
    /// Two links or two joints share a name.
    #[error("{file}: duplicate {kind} name '{name}'")]
    Duplicate {
        /// File name.
        file: String,
        /// "link" or "joint".
        kind: &'static str,
        /// The name.
        name: String,
    },
    /// A link is the child of more than one joint.
    #[error("{file}: link '{link}' is the child of several joints ('{first}' and '{second}')")]
    MultipleParents {
        /// File name.
        file: String,
        /// Link name.
        link: String,
        /// First joint.
        first: String,
        /// Second joint.
        second: String,
    },
    /// The links do not form a tree with a single root.
    #[error("{file}: kinematic loop or disconnected links: link '{link}' is not reachable from the root '{root}'")]
    Loop {
        /// File name.
        file: String,
        /// A link on the loop (or detached from the tree).
        link: String,
        /// The root link found.
        root: String,
    },
    /// No root link (every link is some joint's child).
    #[error("{file}: no root link (every link is a child: kinematic loop)")]
    NoRoot {
        /// File name.
        file: String,
    },
    /// Several root links.
    #[error("{file}: several root links ('{first}' and '{second}')")]
    MultipleRoots {
        /// File name.
        file: String,
        /// First root.
        first: String,
        /// Second root.
        second: String,
    },
    /// A joint type the models do not support (floating, planar, spherical).
    #[error("{file}: joint '{joint}' has unsupported type '{kind}': {reason}")]
    UnsupportedJoint {
        /// File name.
        file: String,
        /// Joint name.
        joint: String,
        /// The type.
        kind: String,
        /// Why it is not supported.
        reason: &'static str,
    },
    /// A joint axis of zero (or non-finite) length.
    #[error("{file}: joint '{joint}' has an invalid axis {axis:?}")]
    BadAxis {
        /// File name.
        file: String,
        /// Joint name.
        joint: String,
        /// The axis given.
        axis: [f64; 3],
    },
    /// Joint limits with lower > upper (or NaN), or a negative effort/velocity limit.
    #[error("{file}: joint '{joint}' has invalid limits: {msg}")]
    BadLimits {
        /// File name.
        file: String,
        /// Joint name.
        joint: String,
        /// What is wrong.
        msg: String,
    },
    /// A negative or non-finite mass.
    #[error("{file}: link '{link}' has invalid mass {mass} (must be finite and >= 0)")]
    BadMass {
        /// File name.
        file: String,
        /// Link name.
        link: String,
        /// The mass.
        mass: f64,
    },
    /// A payload point ([`crate::Model::with_payload`]) with a NaN or infinite coordinate.
    #[error("payload on link '{link}': point {point:?} must be finite")]
    BadPayloadPoint {
        /// Link name.
        link: String,
        /// The point, in the frame's coordinates.
        point: [f64; 3],
    },
    /// An inertia tensor that is not physical: not finite, not positive semi-definite, or
    /// principal moments violating the triangle inequality (beyond round-off).
    #[error("{file}: link '{link}' has an invalid inertia tensor: {reason} (principal moments {eigenvalues:?})")]
    BadInertia {
        /// File name.
        file: String,
        /// Link name.
        link: String,
        /// What is wrong.
        reason: &'static str,
        /// Its eigenvalues, ascending.
        eigenvalues: [f64; 3],
    },
    /// The joint-space inertia is not positive definite: singular (the joint moves no mass or
    /// inertia that the joints before it, in q order, do not already move: a massless subtree,
    /// say) or indefinite (non-physical link inertias accepted by [`crate::loader::InertiaCheck::Lenient`]).
    #[error("{file}: the joint-space inertia is not positive definite at joint '{joint}': its motion moves no mass or inertia of its own (a massless subtree?), or the link inertias are not physical; add mass or armature, or lock the joint")]
    SingularInertia {
        /// File name.
        file: String,
        /// The joint.
        joint: String,
    },
    /// A `<mimic>` that cannot be modelled.
    #[error("{file}: joint '{joint}' mimics '{leader}': {msg}")]
    Mimic {
        /// File name.
        file: String,
        /// The mimicking joint.
        joint: String,
        /// The joint it names.
        leader: String,
        /// What is wrong.
        msg: String,
    },
    /// A joint of [`crate::UrdfOptions::locked`] that cannot be locked.
    #[error("{file}: cannot lock joint '{joint}': {msg}")]
    Lock {
        /// File name.
        file: String,
        /// Joint name.
        joint: String,
        /// Why.
        msg: String,
    },
    /// A configuration (e.g. the armature file) names a joint the model does not have.
    #[error("{file}: unknown joint '{joint}'")]
    UnknownJoint {
        /// File name.
        file: String,
        /// Joint name.
        joint: String,
    },
    /// A configuration value that is not acceptable.
    #[error("{file}: invalid value for '{key}': {msg}")]
    BadValue {
        /// File name.
        file: String,
        /// The key.
        key: String,
        /// What is wrong.
        msg: String,
    },
    /// An unknown frame (link) name or index.
    #[error("unknown frame '{0}'")]
    UnknownFrame(String),
}

/// Errors of the plant API (wrong input sizes or values).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlantError {
    /// A vector argument has the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    Length {
        /// Argument name.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A non-finite value.
    #[error("{what}: value {index} is not finite")]
    NonFinite {
        /// Argument name.
        what: &'static str,
        /// Index of the bad value.
        index: usize,
    },
    /// An external force on a frame the model does not have.
    #[error("{what}: unknown frame #{index}")]
    UnknownFrame {
        /// Argument name.
        what: &'static str,
        /// The frame index given.
        index: usize,
    },
    /// A configuration value out of range; names the key.
    #[error("plant config: {0}")]
    Config(#[from] hri_common::ConfigError),
    /// The model cannot be simulated (a singular joint-space inertia, which a model loaded
    /// with `InertiaCheck::Lenient` may have).
    #[error("plant: {0}")]
    Model(Box<ModelError>),
}
