//! Classical grasp-matrix metrics, beside the paper's `c`: the smallest singular value of the
//! grasp matrix `W` (eq. (1)) and its isotropy `sigma_min / sigma_max` (Li and Sastry, "Task-
//! oriented optimal grasping by multifingered robot hands", IEEE J. Robot. Autom. 4(1), 1988;
//! Roa and Suarez, "Grasp quality measures: review and performance", Auton. Robots 38, 2015,
//! Sec. 3.1). `W` mixes forces (N) and moments (N m), so its moment rows are divided by a length
//! `L` (m), here the largest distance from the centre of mass to a contact (the usual choice,
//! which makes the metrics independent of the object's scale).

use nalgebra::{DMatrix, Vector3};
use serde::Serialize;

use super::grasp_matrix::grasp_matrix;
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

/// The metrics of the grasp with contacts at `rho` (contact minus centre of mass, hand frame, m)
/// in `restriction`; `None` without contacts, at a zero length or for a non-finite entry.
pub fn grasp_matrix_metrics(rho: &[Vector3<f64>], restriction: &Restriction) -> Option<GraspMatrixMetrics> {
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
    let singular_values = crate::linalg::singular_values(&w).ok()?;
    let (max, min) = (singular_values.first().copied()?, singular_values.last().copied()?);
    Some(GraspMatrixMetrics {
        torque_length_m: length,
        min_singular_value: min,
        isotropy: if max > 0.0 { min / max } else { 0.0 },
        singular_values,
    })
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
}
