//! The spatial (3-D) planner (issue 10).

pub mod kernel;
