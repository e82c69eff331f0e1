//! The study: data sets, trials, the simulated human, metrics and figures.
