//! The grasp: contacts fixed on the object, the grasp matrix, internal forces, friction and force
//! closure (eqs. (1), (5), (8)).

pub mod force_closure;
pub mod friction;
pub mod grasp_matrix;
pub mod grip;
pub mod internal_forces;
pub mod metrics;
pub mod wrench_space;
