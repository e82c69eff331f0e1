//! Numerical foundation of the PV-RNN (spec sections 2 and 3).
