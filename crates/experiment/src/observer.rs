//! The regression observer of spec section 9: a feed-forward classifier of postures into the
//! primitives A, B, C.
