//! Files and resources ([`hri_sim::io`]): the atomic write, run directories with their
//! manifest and lock, memory estimates checked before allocating, and the signals.

pub use hri_sim::io::*;
