//! PV-RNN built from MTRNN layers (spec section 3).
