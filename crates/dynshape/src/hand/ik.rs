//! Inverse kinematics of a finger onto its contact point.
