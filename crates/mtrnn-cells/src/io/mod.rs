//! Files of a network: the tensor naming map ([`names`]), the versioned model file and trainer
//! checkpoints ([`model_file`]), the safetensors export and import ([`safetensors`]) and the
//! evaluation dump ([`eval_dump`]). Dependencies run one way: names <- model_file <-
//! safetensors <- eval_dump.

pub mod eval_dump;
pub mod model_file;
pub mod names;
pub mod safetensors;
