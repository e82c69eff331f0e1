//! The regression observer of spec section 9 ([`hri_sim::observer`]).

pub use hri_sim::observer::*;
