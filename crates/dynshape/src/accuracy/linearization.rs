//! The linearised model of eqs. (9)-(11) about the grasp at rest.
//!
//! Only the object rows of the state reach the output `dp = C dz`, so the model is kept in its
//! reduced form: `ddx_O'' = -K dx_O + B_x dtau`, `dp = P dx_O`, where `B_x` are the object rows of
//! `M_sys^-1` and, in the paper's linearisation, `K = B_x G` with `G = d g_sys / d x_O`.

use nalgebra::{DMatrix, DVector, Vector3};

use crate::error::Infeasibility;
use crate::rotation::skew;
use crate::system::configuration::{GraspConfiguration, configure};
use crate::system::equilibrium::Equilibrium;
use crate::system::whole_system::{WholeSystem, mass_system_inverse, whole_system};
use crate::system::{ObjectPose, StiffnessModel, SystemModel, TaskOutput};

/// Step of the central finite differences over the object pose, m and rad.
pub const POSE_STEP: f64 = 1e-6;

/// The reduced linear model about an equilibrium grasp.
#[derive(Debug, Clone)]
pub struct LinearModel {
    /// `P = dp / dx_O` (d x m): task-point displacement per object displacement.
    pub output_map: DMatrix<f64>,
    /// `B_x` (m x n_q): object rows of `M_sys^-1`, object acceleration per joint torque.
    pub input_map: DMatrix<f64>,
    /// `M_sys^-1` (n_q x n_q).
    pub mass_system_inverse: DMatrix<f64>,
    /// `G = d g_sys / d x_O` (n_q x m), N m per m or rad.
    pub gravity_stiffness: DMatrix<f64>,
    /// `K` (m x m), 1/s^2: `ddx = -K dx + B_x dtau`.
    pub stiffness: DMatrix<f64>,
    /// Which terms `K` holds.
    pub stiffness_model: StiffnessModel,
}

/// The task point in the hand frame and `P` (d x m) at `config`: `dy = P dx_O` with `dx_O` the
/// restricted object twist coordinates `[dp_O; dtheta]` (m, rad, hand frame).
///
/// Position output (the paper): `dp_T = dp_O + dtheta x rho_T = [I, -[rho_T]x] dx_O` restricted to
/// the point subspace, `d` rows. Pose output ([`TaskOutput::Pose`]): those rows, then
/// `L dtheta` restricted to the rotation subspace (the task frame turns with the object, so its
/// small rotation is the object's `dtheta`): 6 rows in space, 3 in a plane.
pub fn task_point_and_map(model: &SystemModel, config: &GraspConfiguration) -> (nalgebra::Vector3<f64>, DMatrix<f64>) {
    let res = &model.restriction;
    let rho_t = config.pose.rotation * model.task.point;
    let mut p6 = DMatrix::<f64>::zeros(3, 6);
    p6.view_mut((0, 0), (3, 3)).fill_with_identity();
    p6.view_mut((0, 3), (3, 3)).copy_from(&(-skew(&rho_t)));
    let p = res.point_matrix().transpose() * p6 * res.twist_matrix();
    let p = match model.task.output {
        TaskOutput::Position => p,
        TaskOutput::Pose { characteristic_length_m } => {
            // The rotational twist coordinates are the restricted angular velocity itself, so the
            // extra rows are L times the identity on them.
            let d = res.point_dim();
            let m = res.twist_dim();
            let mut pose = DMatrix::zeros(m, m);
            pose.view_mut((0, 0), (d, m)).copy_from(&p);
            for k in d..m {
                pose[(k, k)] = characteristic_length_m;
            }
            pose
        }
    };
    (config.pose.position + rho_t, p)
}

/// The rotational part of the restricted twist basis (3 x (m - d), hand frame): the columns
/// `d..m` of [`crate::space::Restriction::twist_basis`] are pure rotations (the plane's normal in a
/// plane, the three axes in space), their rows 3..6 the rotation axes.
pub fn rotation_basis(model: &SystemModel) -> DMatrix<f64> {
    let res = &model.restriction;
    let d = res.point_dim();
    res.twist_matrix().view((3, d), (3, res.twist_dim() - d)).into_owned()
}

/// Restricted output coordinates (the rows of `P`) of a hand-frame task-point displacement `dp`
/// (m) and task-frame rotation vector `dtheta` (rad): `dp` restricted, then for the pose output
/// `L dtheta` restricted to the rotation subspace.
pub fn restrict_output(model: &SystemModel, dp: &Vector3<f64>, dtheta: &Vector3<f64>) -> DVector<f64> {
    let point = model.restriction.restrict_point(dp);
    match model.task.output {
        TaskOutput::Position => point,
        TaskOutput::Pose { characteristic_length_m } => {
            let rot = rotation_basis(model).transpose() * dtheta * characteristic_length_m;
            DVector::from_iterator(point.len() + rot.len(), point.iter().chain(rot.iter()).copied())
        }
    }
}

/// The object pose displaced by `h` along restricted twist coordinate `k`.
fn displaced_pose(model: &SystemModel, pose: &ObjectPose, k: usize, h: f64) -> ObjectPose {
    let mut e = DVector::zeros(model.restriction.twist_dim());
    e[k] = h;
    let t6 = model.restriction.embed_twist(&e);
    pose.displaced(&t6.fixed_rows::<3>(0).into(), &t6.fixed_rows::<3>(3).into())
}

/// Central differences over the object pose of a function of the configuration.
fn pose_derivative<F>(
    model: &SystemModel,
    config: &GraspConfiguration,
    rows: usize,
    f: F,
) -> Result<DMatrix<f64>, Infeasibility>
where
    F: Fn(&GraspConfiguration, &WholeSystem) -> Result<DVector<f64>, Infeasibility>,
{
    let m = model.restriction.twist_dim();
    let zero = DVector::zeros(m);
    let mut out = DMatrix::zeros(rows, m);
    for k in 0..m {
        let mut vals = Vec::with_capacity(2);
        for s in [1.0, -1.0] {
            let pose = displaced_pose(model, &config.pose, k, s * POSE_STEP);
            let c = configure(model, &pose, Some(&config.finger_angles))?;
            let ws = whole_system(model, &c, &zero);
            vals.push(f(&c, &ws)?);
        }
        out.set_column(k, &((&vals[0] - &vals[1]) / (2.0 * POSE_STEP)));
    }
    Ok(out)
}

/// Linearise about the equilibrium `eq` of the grasp `config` (eqs. (9)-(11)).
pub fn linearize(
    model: &SystemModel,
    config: &GraspConfiguration,
    ws: &WholeSystem,
    eq: &Equilibrium,
    stiffness_model: StiffnessModel,
) -> Result<LinearModel, Infeasibility> {
    let m = model.restriction.twist_dim();
    let nq = model.hand.dof();
    let minv = mass_system_inverse(ws)?;
    let input_map = minv.rows(0, m).into_owned();
    let (_, output_map) = task_point_and_map(model, config);
    let gravity_stiffness = if model.gravity.norm() == 0.0 {
        // Without gravity g_sys vanishes identically: G = 0 exactly.
        DMatrix::zeros(nq, m)
    } else {
        pose_derivative(model, config, nq, |_, ws| Ok(ws.gravity_system.clone()))?
    };
    let stiffness = match stiffness_model {
        StiffnessModel::Paper => &input_map * &gravity_stiffness,
        StiffnessModel::WithInternalForce => {
            // With tau held at tau_0, the object acceleration at a displaced pose is
            // B_x(x) (tau_0 - g_sys(x)); its derivative holds G and the turning of J^T E.
            let tau0 = eq.joint_torques.clone();
            -pose_derivative(model, config, m, |_, ws| {
                let minv = mass_system_inverse(ws)?;
                Ok(minv.rows(0, m) * (&tau0 - &ws.gravity_system))
            })?
        }
    };
    Ok(LinearModel { output_map, input_map, mass_system_inverse: minv, gravity_stiffness, stiffness, stiffness_model })
}
