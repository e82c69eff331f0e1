//! PV-RNN built from MTRNN layers (spec section 3): an immutable [`Network`] (configuration
//! with its model variant, softmax code, parameters), the adaptive variables [`AVars`], and a
//! preallocated [`Workspace`] running the forward pass and BPTT of every variant
//! (`docs/model.md`).

#![warn(missing_docs)]

mod cell;
mod chain;
pub mod config;
pub mod generate;
pub mod io;
pub mod network;
pub mod nrl_io;
pub mod regress;
pub mod train;

pub use train::workspace;

pub use config::{ConfigError, GradientMode, LayerConfig, NetworkConfig, PriorMode};
pub use generate::{
    generate_with_intention, GenState, Generated, Generator, Latent, PriorValues, Source,
};
pub use io::{model_file, safetensors as export};
pub use network::{AVars, Network};
pub use regress::{ErPass, RegressError, Regressor, RegressorConfig, StepOutput};
pub use train::{TrainConfig, TrainError, Trainer, TrainerState};
pub use workspace::{GradMode, Workspace};
