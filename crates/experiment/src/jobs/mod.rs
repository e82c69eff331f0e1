//! Jobs that produce artefacts: training runs of the profiles, loading and checking trained
//! models, the evaluation dump, kinesthetic teaching, importing demonstrations from recordings,
//! and the worker pool they run on.

pub mod eval;
pub mod import;
pub use hri_sim::models;
pub mod nrl;
pub mod pool;
pub mod teach;
pub mod train;
