//! The grasp: contacts fixed on the object, the grasp matrix, internal forces, friction and force
//! closure (eqs. (1), (5), (8)).

pub mod grasp_matrix;
