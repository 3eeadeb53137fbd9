//! The spatial planner (issue 10).

pub mod collision;
