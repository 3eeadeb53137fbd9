//! Forward kinematics, fingertip Jacobian and its time derivative.
