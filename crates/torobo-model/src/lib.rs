//! Simulated Torobo: URDF model, rigid-body dynamics and the 1 kHz plant (spec sections 1 and 6).
