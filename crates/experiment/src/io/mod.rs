//! Files and resources: the atomic write, run directories with their manifest and lock, and
//! memory estimates checked before allocating.

pub mod atomic;
pub mod memory;
pub mod run;
