//! The grasp at rest: the joint torques that hold the nominal internal force,
//! `tau_0 = J^T (W+ g_O + E f_I0) + g_H` (eq. (7) with zero acceleration and velocity), and the
//! friction state of every contact (eq. (8)).
//!
//! `f_I0` follows the model's [`InternalForceRule`]: the paper's equal squeeze of every contact
//! pair, or the internal force of largest smallest friction margin for a grip force
//! ([`crate::grasp::grip`]).

use nalgebra::{DVector, Vector3};

use super::SystemModel;
use super::configuration::GraspConfiguration;
use super::whole_system::WholeSystem;
use crate::error::Infeasibility;
use crate::grasp::friction::{ContactFrame, FrictionState, friction_state, restricted_cone};
use crate::grasp::grip::{GripFailure, GripOptimum, InternalForceRule, max_margin_internal_force};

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
    /// Under [`InternalForceRule::MaxMargin`]: the optimum of the grip-force program (each
    /// contact's margin in its restricted cone, the smallest one, the grip force). `None` under the
    /// pairwise squeeze or when the program failed.
    pub grip: Option<GripOptimum>,
    /// Why the internal-force rule cannot hold the object at rest
    /// ([`Infeasibility::GripCannotHold`]) or could not be applied
    /// ([`Infeasibility::GripProgramFailed`]; `f_I0` is then the paper's pairwise squeeze).
    /// Reported by [`crate::analysis::analyze`].
    pub rule_infeasibility: Option<Infeasibility>,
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
    let particular = &config.grasp_pinv * &ws.gravity_object;
    let pairwise = || config.internal.nominal(&config.contact_points, &model.restriction, model.internal_force_n);
    let (internal_force, grip, rule_infeasibility) = match model.internal_force_rule {
        InternalForceRule::PairwiseSqueeze => (pairwise(), None, None),
        InternalForceRule::MaxMargin { grip_force_n } => {
            match max_margin_at_rest(model, config, &particular, grip_force_n) {
                Ok(opt) => {
                    let slips = (!opt.holds()).then_some(Infeasibility::GripCannotHold {
                        grip_force_n,
                        best_margin_n: opt.best_margin_n,
                        contact: opt.worst_contact,
                    });
                    (opt.internal_force.clone(), Some(opt), slips)
                }
                Err(e) => (pairwise(), None, Some(Infeasibility::GripProgramFailed { reason: e.to_string() })),
            }
        }
    };
    let f = &particular + &config.internal.basis * &internal_force;
    let joint_torques = config.jacobian.transpose() * &f + &ws.gravity_hand;
    let contact_forces = embed_contact_forces(model, &f);
    let frames = contact_frames(model, config);
    let friction = frames.iter().zip(&contact_forces).map(|(c, f)| friction_state(c, f)).collect();
    Equilibrium { internal_force, joint_torques, contact_forces, friction, grip, rule_infeasibility }
}

/// The rest torques `tau_0` of `eq` that exceed their joints' effort limits
/// (`LinkModel::effort_limit`, N m; the paper assumes unlimited torque): one
/// [`Infeasibility::TorqueLimit`] per such joint, in finger and joint order. A torque equal to its
/// limit is within it.
pub fn torque_limit_violations(model: &SystemModel, eq: &Equilibrium) -> Vec<Infeasibility> {
    let mut out = Vec::new();
    let mut offset = 0;
    for (finger, f) in model.hand.fingers.iter().enumerate() {
        for (joint, link) in f.links.iter().enumerate() {
            let torque_nm = eq.joint_torques[offset + joint];
            if let Some(limit_nm) = link.effort_limit
                && torque_nm.abs() > limit_nm
            {
                out.push(Infeasibility::TorqueLimit {
                    finger,
                    joint,
                    joint_name: link.name.clone(),
                    torque_nm,
                    limit_nm,
                });
            }
        }
        offset += f.dof();
    }
    out
}

/// The grip-force program of [`crate::grasp::grip`] at `config`: `f_p = W+ g_O` (`particular`),
/// the configuration's basis `E` and the contacts' restricted friction cones.
fn max_margin_at_rest(
    model: &SystemModel,
    config: &GraspConfiguration,
    particular: &DVector<f64>,
    grip_force_n: f64,
) -> Result<GripOptimum, GripFailure> {
    let cones = contact_frames(model, config)
        .iter()
        .enumerate()
        .map(|(k, c)| {
            restricted_cone(c, &model.restriction).ok_or_else(|| {
                GripFailure::BadInput(format!(
                    "the friction cone of contact {k} holds no pushing direction in the plane of motion"
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    max_margin_internal_force(particular, &config.internal.basis, &cones, grip_force_n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::{AnalysisOptions, analyze};
    use crate::scenario;

    #[test]
    fn rest_torques_beyond_effort_limits_are_reported() {
        let loaded = scenario::load("hexagon", &[]).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        let (mut model, pose) = (built.model, built.pose);
        let opts = AnalysisOptions::default();
        let base = analyze(&model, &pose, &opts);
        assert!(base.feasible);
        let tau = base.joint_torques.clone().unwrap();
        // Finger 1, joint 0 (the larger lever arm): a limit just above its torque holds, just
        // below it does not.
        let t = tau[1][0];
        assert!(t.abs() > 1e-3, "torque {t}");
        model.hand.fingers[1].links[0].effort_limit = Some(t.abs() * 1.001);
        assert!(analyze(&model, &pose, &opts).feasible);
        model.hand.fingers[1].links[0].effort_limit = Some(t.abs() * 0.999);
        let a = analyze(&model, &pose, &opts);
        assert!(!a.feasible);
        assert_eq!(a.reasons.len(), 1, "{:?}", a.reasons);
        assert_eq!(a.reasons[0].field, "hand.fingers.1.links.0");
        let name = &model.hand.fingers[1].links[0].name;
        assert!(a.reasons[0].message.contains(&format!("`{name}`")), "{}", a.reasons[0].message);
        // The structured violation carries the numbers.
        let config = crate::system::configuration::configure(&model, &pose, None).unwrap();
        let ws = crate::system::whole_system::whole_system(&model, &config, &DVector::zeros(3));
        let v = torque_limit_violations(&model, &equilibrium(&model, &config, &ws));
        match v.as_slice() {
            [Infeasibility::TorqueLimit { finger: 1, joint: 0, torque_nm, limit_nm, .. }] => {
                assert_eq!(*torque_nm, t);
                assert_eq!(*limit_nm, t.abs() * 0.999);
            }
            other => panic!("expected one torque-limit violation, got {other:?}"),
        }
    }

    /// The equilibria of `model` at `pose` under both rules, the max-margin one at the pairwise
    /// squeeze's own grip force (sum of its normal forces in the restricted cones).
    fn both_rules(model: &SystemModel, pose: &crate::system::ObjectPose) -> Option<(Equilibrium, Equilibrium, f64)> {
        let config = crate::system::configuration::configure(model, pose, None).ok()?;
        let ws =
            crate::system::whole_system::whole_system(model, &config, &DVector::zeros(model.restriction.twist_dim()));
        let paper = equilibrium(model, &config, &ws);
        let frames = contact_frames(model, &config);
        let mut grip = 0.0;
        for (c, f) in frames.iter().zip(&paper.contact_forces) {
            let cone = restricted_cone(c, &model.restriction)?;
            grip += cone.axis.dot(&model.restriction.restrict_point(f));
        }
        if grip <= 0.0 {
            return None;
        }
        let mut mm = model.clone();
        mm.internal_force_rule = InternalForceRule::MaxMargin { grip_force_n: grip };
        Some((paper, equilibrium(&mm, &config, &ws), grip))
    }

    #[test]
    fn max_margin_is_never_worse_than_the_pairwise_squeeze_on_random_scenes() {
        // The pairwise squeeze is one candidate of the program at its own grip force, so on every
        // scene the optimum's smallest margin is at least the squeeze's (to the solver's
        // tolerance), and its torques still balance the object (W f = g_O through eq. (7)).
        let mut rng = crate::testing::rng(77);
        let mut compared = 0;
        let mut improved = 0;
        for k in 0..24 {
            let (model, pose) = if k % 2 == 0 {
                crate::testing::random_spatial_scene(&mut rng, true)
            } else {
                crate::testing::random_planar_scene(&mut rng, true)
            };
            let Some((paper, mm, grip)) = both_rules(&model, &pose) else { continue };
            let worst = paper.friction.iter().map(|f| f.margin_n).fold(f64::INFINITY, f64::min);
            let Some(opt) = &mm.grip else { panic!("scene {k}: {:?}", mm.rule_infeasibility) };
            assert!((opt.normal_forces_n.iter().sum::<f64>() - grip).abs() < 1e-6 * grip);
            if model.restriction.dimension == crate::space::Dimension::Spatial {
                assert!(opt.best_margin_n >= worst - 1e-6 * grip, "scene {k}: {} < {worst}", opt.best_margin_n);
                if opt.best_margin_n > worst + 1e-3 * grip {
                    improved += 1;
                }
            } else {
                // Two planar contacts: the grip force fixes f_I, so both rules agree.
                assert!((&paper.internal_force - &mm.internal_force).amax() < 1e-6 * grip, "scene {k}");
            }
            assert_eq!(mm.rule_infeasibility.is_some(), !opt.holds());
            compared += 1;
        }
        eprintln!("compared {compared} scenes, the max margin improved on {improved} spatial ones");
        assert!(compared >= 16 && improved >= 1, "compared {compared}, improved {improved}");
    }

    #[test]
    fn a_failed_grip_program_is_reported_not_panicked() {
        // A normal tilted far out of the plane of motion leaves no in-plane pushing direction: the
        // program cannot be set up, the analysis says why and falls back to the pairwise squeeze.
        let loaded = scenario::load("hexagon", &[]).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        let (mut model, pose) = (built.model, built.pose);
        model.internal_force_rule = InternalForceRule::MaxMargin { grip_force_n: 10.0 };
        let n = model.contacts[0].surface.normal;
        model.contacts[0].surface.normal = (n + Vector3::new(0.0, 0.0, 5.0)).normalize();
        let a = analyze(&model, &pose, &AnalysisOptions::default());
        assert!(!a.feasible);
        let r = a.reasons.iter().find(|r| r.field == "grasp.internal_force_rule").expect("a grip reason");
        assert!(r.message.contains("contact 0"), "{}", r.message);
        assert!(a.grip.is_none());
        assert!(!serde_json::to_string(&a).unwrap().contains("NaN"));
    }
}
