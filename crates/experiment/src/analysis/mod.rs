//! Pure analysis on arrays: standardised PCA, statistics over seeds, and the transition
//! measures of the simulation study.

pub mod pca;
pub mod stats;
pub mod transitions;
