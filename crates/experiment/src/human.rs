//! The simulated human of spec section 8: holds both wrists and leads the robot toward a
//! target primitive.
