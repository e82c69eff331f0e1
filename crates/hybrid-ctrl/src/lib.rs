//! Hybrid intermittent joint controller (motor compliance, spec section 5).
