//! The grasp at rest: the joint torques that hold the nominal internal force,
//! `tau_0 = J^T (W+ g_O + E f_I0) + g_H` (eq. (7) with zero acceleration and velocity), and the
//! friction state of every contact (eq. (8)).

use nalgebra::{DVector, Vector3};

use super::SystemModel;
use super::configuration::GraspConfiguration;
use super::whole_system::WholeSystem;
use crate::grasp::friction::{ContactFrame, FrictionState, friction_state};

/// The grasp held at rest.
#[derive(Debug, Clone)]
pub struct Equilibrium {
    /// Internal-force magnitudes `f_I0` (N, in the basis `E`).
    pub internal_force: DVector<f64>,
    /// Joint torques `tau_0`, N m, all joints stacked.
    pub joint_torques: DVector<f64>,
    /// Contact force of each finger on the object, hand frame, N.
    pub contact_forces: Vec<Vector3<f64>>,
    /// Friction state of each contact.
    pub friction: Vec<FrictionState>,
}

impl Equilibrium {
    /// Whether every contact force lies inside its friction cone.
    pub fn friction_ok(&self) -> bool {
        self.friction.iter().all(|f| f.inside)
    }
}

/// The contact frames (position, outward normal, friction coefficient) of a configuration.
pub fn contact_frames(model: &SystemModel, config: &GraspConfiguration) -> Vec<ContactFrame> {
    model
        .contacts
        .iter()
        .enumerate()
        .map(|(i, c)| ContactFrame { position: config.contact_points[i], normal: config.normals[i], mu: c.mu })
        .collect()
}

/// Split restricted contact-force coordinates (d n) into hand-frame 3-D forces.
pub fn embed_contact_forces(model: &SystemModel, f: &DVector<f64>) -> Vec<Vector3<f64>> {
    let d = model.restriction.point_dim();
    (0..model.contacts.len()).map(|i| model.restriction.embed_point(&f.rows(d * i, d).into_owned())).collect()
}

/// The torques that hold the nominal internal force at rest, and the resulting contact forces.
pub fn equilibrium(model: &SystemModel, config: &GraspConfiguration, ws: &WholeSystem) -> Equilibrium {
    let internal_force = config.internal.nominal(&config.contact_points, &model.restriction, model.internal_force_n);
    let f = &config.grasp_pinv * &ws.gravity_object + &config.internal.basis * &internal_force;
    let joint_torques = config.jacobian.transpose() * &f + &ws.gravity_hand;
    let contact_forces = embed_contact_forces(model, &f);
    let frames = contact_frames(model, config);
    let friction = frames.iter().zip(&contact_forces).map(|(c, f)| friction_state(c, f)).collect();
    Equilibrium { internal_force, joint_torques, contact_forces, friction }
}
