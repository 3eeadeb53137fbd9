//! Classical grasp-matrix metrics, beside the paper's `c`: the smallest singular value of the
//! grasp matrix `W` (eq. (1)) and its isotropy `sigma_min / sigma_max` (Li and Sastry, "Task-
//! oriented optimal grasping by multifingered robot hands", IEEE J. Robot. Autom. 4(1), 1988;
//! Roa and Suarez, "Grasp quality measures: review and performance", Auton. Robots 38, 2015,
//! Sec. 3.1). `W` mixes forces (N) and moments (N m), so its moment rows are divided by a length
//! `L` (m), here the largest distance from the centre of mass to a contact (the usual choice,
//! which makes the metrics independent of the object's scale).

use nalgebra::{DMatrix, Vector3};
use serde::Serialize;

use super::grasp_matrix::{grasp_matrix, grasp_pseudo_inverse};
use crate::space::Restriction;

/// The grasp-matrix metrics of a grasp.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraspMatrixMetrics {
    /// The length `L` dividing the moment rows of `W`, m: the largest distance from the centre
    /// of mass to a contact.
    pub torque_length_m: f64,
    /// Singular values of the scaled `W`, descending (dimensionless).
    pub singular_values: Vec<f64>,
    /// The smallest of them (Li and Sastry's `Q_MSV`).
    pub min_singular_value: f64,
    /// `sigma_min / sigma_max` in [0, 1] (the grasp isotropy index).
    pub isotropy: f64,
}

/// The grasp matrix `W` of contacts at `rho` (contact minus centre of mass, hand frame, m) in
/// `restriction`, its moment rows divided by `L`, the largest contact distance, and `L` (m);
/// `None` without contacts, at a zero length or for a non-finite entry.
pub fn scaled_grasp_matrix(rho: &[Vector3<f64>], restriction: &Restriction) -> Option<(DMatrix<f64>, f64)> {
    let length = rho.iter().map(|r| r.norm()).fold(0.0, f64::max);
    if rho.is_empty() || !(length > 0.0 && length.is_finite()) {
        return None;
    }
    let mut w: DMatrix<f64> = grasp_matrix(rho, restriction);
    let t = restriction.twist_matrix();
    for k in 0..w.nrows() {
        // A twist-basis column without a translational part is a moment row of `W`.
        if t.view((0, k), (3, 1)).norm() == 0.0 {
            let mut row = w.row_mut(k);
            row /= length;
        }
    }
    w.iter().all(|v| v.is_finite()).then_some((w, length))
}

/// The metrics of the grasp with contacts at `rho` (contact minus centre of mass, hand frame, m)
/// in `restriction`; `None` without contacts, at a zero length or for a non-finite entry.
pub fn grasp_matrix_metrics(rho: &[Vector3<f64>], restriction: &Restriction) -> Option<GraspMatrixMetrics> {
    let (w, length) = scaled_grasp_matrix(rho, restriction)?;
    let singular_values = crate::linalg::singular_values(&w).ok()?;
    let (max, min) = (singular_values.first().copied()?, singular_values.last().copied()?);
    Some(GraspMatrixMetrics {
        torque_length_m: length,
        min_singular_value: min,
        isotropy: if max > 0.0 { min / max } else { 0.0 },
        singular_values,
    })
}

/// The manipulability of the hand-object system.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandObjectManipulability {
    /// The length `L` dividing the moment rows of `W`, m (the object's angular velocity enters
    /// as `L w`, m/s).
    pub torque_length_m: f64,
    /// Singular values of the hand-object Jacobian `H`, descending, m/rad (as many as the
    /// object's twist has components, zeros included when the joints cannot move it so).
    pub singular_values: Vec<f64>,
    /// `sqrt(det(H H^T))`, the product of those singular values, (m/rad)^m with `m` = 3 in a
    /// plane and 6 in space: the volume of the object's velocity ellipsoid for unit joint rates
    /// (up to the unit ball's volume). 0 when the joints cannot move the object in every direction.
    pub manipulability: f64,
}

/// The manipulability `sqrt(det(H H^T))` of the hand-object Jacobian `H = (W+)^T J`, which maps the
/// joint rates to the object's twist `[v; L w]` that the contacts (held rigid, eq. (1):
/// `W^T [v; w] = J qdot`) impose, with `W` the grasp matrix of contacts at `rho` (m, hand frame) in
/// `restriction` with moment rows divided by `L` (as in [`grasp_matrix_metrics`]), `W+` its right
/// pseudo-inverse (eq. (5)) and `J` the block-diagonal contact Jacobians restricted to the
/// subspace. The measure of Roa and Suarez, "Grasp quality measures: review and performance",
/// Auton. Robots 38, 2015, Sec. 4 (the volume of the manipulability ellipsoid, after Yoshikawa's
/// manipulability). `contact_jacobians[i]` is finger `i`'s contact-point Jacobian
/// (3 x its joints, m/rad, hand frame). `None` when `W` lacks full row rank or the input is not
/// finite.
pub fn hand_object_manipulability(
    rho: &[Vector3<f64>],
    restriction: &Restriction,
    contact_jacobians: &[DMatrix<f64>],
) -> Option<HandObjectManipulability> {
    if contact_jacobians.len() != rho.len() || contact_jacobians.iter().any(|j| j.nrows() != 3) {
        return None;
    }
    let (w, length) = scaled_grasp_matrix(rho, restriction)?;
    let wp = grasp_pseudo_inverse(&w)?;
    let d = restriction.point_dim();
    let nq: usize = contact_jacobians.iter().map(|j| j.ncols()).sum();
    let p = restriction.point_matrix();
    let mut jac = DMatrix::zeros(d * rho.len(), nq);
    let mut col = 0;
    for (i, j) in contact_jacobians.iter().enumerate() {
        jac.view_mut((d * i, col), (d, j.ncols())).copy_from(&(p.transpose() * j));
        col += j.ncols();
    }
    let h = wp.transpose() * jac;
    if !h.iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut singular_values = crate::linalg::singular_values(&h).ok()?;
    singular_values.resize(h.nrows(), 0.0);
    let manipulability = singular_values.iter().product();
    Some(HandObjectManipulability { torque_length_m: length, singular_values, manipulability })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_antipodal_planar_contacts_are_isotropic_at_their_own_length() {
        // rho = (-a, 0), (a, 0): W W^T = diag(2, 2, 2 a^2 / L^2), L = a.
        let a = 0.03;
        let rho = [Vector3::new(-a, 0.0, 0.0), Vector3::new(a, 0.0, 0.0)];
        let m = grasp_matrix_metrics(&rho, &Restriction::planar()).unwrap();
        assert!((m.torque_length_m - a).abs() < 1e-15);
        for s in &m.singular_values {
            assert!((s - 2f64.sqrt()).abs() < 1e-12, "{:?}", m.singular_values);
        }
        assert!((m.isotropy - 1.0).abs() < 1e-12);
        // Moving one contact closer: L stays the far one's, the moment row shrinks.
        let rho = [Vector3::new(-a / 2.0, 0.0, 0.0), Vector3::new(a, 0.0, 0.0)];
        let m = grasp_matrix_metrics(&rho, &Restriction::planar()).unwrap();
        // Rows [1 0 1 0], [0 1 0 1], [0 -1/2 0 1]: W W^T = [[2,0,0],[0,2,1/2],[0,1/2,5/4]].
        let ww = nalgebra::Matrix3::<f64>::new(2.0, 0.0, 0.0, 0.0, 2.0, 0.5, 0.0, 0.5, 1.25);
        let mut ev: Vec<f64> = ww.symmetric_eigenvalues().iter().map(|e: &f64| e.sqrt()).collect();
        ev.sort_by(|x, y| y.total_cmp(x));
        for (s, e) in m.singular_values.iter().zip(&ev) {
            assert!((s - e).abs() < 1e-12, "{:?} vs {ev:?}", m.singular_values);
        }
    }

    #[test]
    fn three_contacts_at_120_degrees_have_the_closed_form_spectrum() {
        // On a circle of radius a in the x-y plane: W W^T = diag(3 I, 1.5, 1.5, 3) at L = a, so
        // the singular values are sqrt 3 (four times) and sqrt 1.5 (twice).
        let a = 0.02;
        let rho: Vec<Vector3<f64>> = (0..3)
            .map(|k| {
                let t = 2.0 * std::f64::consts::PI * k as f64 / 3.0;
                Vector3::new(a * t.cos(), a * t.sin(), 0.0)
            })
            .collect();
        let m = grasp_matrix_metrics(&rho, &Restriction::spatial()).unwrap();
        let expected = [3f64.sqrt(), 3f64.sqrt(), 3f64.sqrt(), 3f64.sqrt(), 1.5f64.sqrt(), 1.5f64.sqrt()];
        for (s, e) in m.singular_values.iter().zip(&expected) {
            assert!((s - e).abs() < 1e-12, "{:?}", m.singular_values);
        }
        assert!((m.isotropy - 0.5f64.sqrt()).abs() < 1e-12);
        // Scale invariance: the same grasp ten times larger has the same metrics.
        let big: Vec<Vector3<f64>> = rho.iter().map(|r| r * 10.0).collect();
        let mb = grasp_matrix_metrics(&big, &Restriction::spatial()).unwrap();
        assert!((mb.min_singular_value - m.min_singular_value).abs() < 1e-12);
    }

    #[test]
    fn manipulability_with_identity_jacobians_is_the_inverse_volume_of_w() {
        // J = I: H = (W+)^T, whose singular values are 1 / sigma_i(W) = 1 / sqrt 2 (three times).
        let a = 0.03;
        let rho = [Vector3::new(-a, 0.0, 0.0), Vector3::new(a, 0.0, 0.0)];
        let j = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        let m = hand_object_manipulability(&rho, &Restriction::planar(), &[j.clone(), j]).unwrap();
        assert!((m.manipulability - 0.5f64.sqrt().powi(3)).abs() < 1e-12, "{}", m.manipulability);
        // Two contacts in space: W has rank 5, no manipulability.
        let j3 = DMatrix::<f64>::identity(3, 3);
        assert!(hand_object_manipulability(&rho, &Restriction::spatial(), &[j3.clone(), j3]).is_none());
    }

    #[test]
    fn manipulability_is_the_closed_form_of_eq_5_and_turns_with_the_scene() {
        // sqrt(det(H H^T)) with H = (W W^T)^-1 W J (eq. (5)), by LU determinants, for random
        // three-finger grasps with three joints a finger; and unchanged by a rotation of the scene.
        let rho =
            [Vector3::new(0.03, -0.01, 0.005), Vector3::new(-0.02, 0.025, -0.01), Vector3::new(0.001, -0.02, 0.03)];
        let jac: Vec<DMatrix<f64>> = (0..3)
            .map(|i| {
                DMatrix::from_fn(3, 3, |r, c| {
                    0.05 * (((3 * i + r) * 7 + c * 3) % 11) as f64 / 11.0 + 0.01 * (r == c) as u8 as f64
                })
            })
            .collect();
        let r = Restriction::spatial();
        let m = hand_object_manipulability(&rho, &r, &jac).unwrap();
        let (w, _) = scaled_grasp_matrix(&rho, &r).unwrap();
        let mut jb = DMatrix::zeros(9, 9);
        for (i, j) in jac.iter().enumerate() {
            jb.view_mut((3 * i, 3 * i), (3, 3)).copy_from(j);
        }
        let h = (&w * w.transpose()).try_inverse().unwrap() * &w * jb;
        let closed = (&h * h.transpose()).determinant().sqrt();
        assert!((m.manipulability - closed).abs() < 1e-9 * closed, "{} vs {closed}", m.manipulability);
        let q = crate::rotation::from_rpy(&Vector3::new(0.4, -1.2, 2.0));
        let turned: Vec<Vector3<f64>> = rho.iter().map(|p| q * p).collect();
        let qj: Vec<DMatrix<f64>> = jac
            .iter()
            .map(|j| {
                DMatrix::from_column_slice(3, 3, (q * nalgebra::Matrix3::from_iterator(j.iter().copied())).as_slice())
            })
            .collect();
        let mt = hand_object_manipulability(&turned, &r, &qj).unwrap();
        assert!((mt.manipulability - m.manipulability).abs() < 1e-9 * closed);
    }
}
