//! The precision criterion (Section IV's planner, generalised to a precision plane): the task
//! needs precision along a subspace `S` of `k = 1` (an axis) or `k = 2` (a plane) task-frame
//! directions, and the grasp meets it when `S` lies within a tolerance of the span of the `k`
//! *smallest* left singular vectors of `N` (eq. (12)), the directions the disturbances move the
//! output least.
//!
//! The distance between two `k`-dimensional subspaces is their largest principal angle (Golub and
//! Van Loan, "Matrix Computations", Section 6.4.3): with orthonormal bases `Q1`, `Q2`, the cosines
//! of the principal angles are the singular values of `Q1^T Q2`, and the sines those of
//! `(I - Q2 Q2^T) Q1`. The largest angle has the smallest cosine and the largest sine; we take
//! `atan2(sin, cos)` of the pair, which keeps full accuracy for nearly aligned subspaces, where
//! `acos` of the cosine alone loses half the digits. For `k = 1` this is the angle between two
//! lines, `atan2(|a x b|, |a . b|)`.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::linearization::restrict_output;
use crate::linalg::LinalgError;
use crate::system::SystemModel;

/// Why a principal angle cannot be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PrincipalAngleError {
    /// The two bases have different numbers of columns or rows, or none.
    #[error("subspaces of dimensions {k1} and {k2} in spaces of {d1} and {d2} coordinates cannot be compared")]
    Shape {
        /// Columns of the first basis.
        k1: usize,
        /// Columns of the second basis.
        k2: usize,
        /// Rows of the first basis.
        d1: usize,
        /// Rows of the second basis.
        d2: usize,
    },
    /// An SVD failed (a non-finite entry).
    #[error("{0}")]
    Linalg(#[from] LinalgError),
}

/// The largest principal angle between the column spans of `q1` and `q2` (both `d x k`,
/// orthonormal columns), degrees in `[0, 90]`.
///
/// # Errors
/// [`PrincipalAngleError::Shape`] for mismatched or empty bases, [`PrincipalAngleError::Linalg`]
/// for non-finite entries.
pub fn largest_principal_angle_deg(q1: &DMatrix<f64>, q2: &DMatrix<f64>) -> Result<f64, PrincipalAngleError> {
    let (d1, k1, d2, k2) = (q1.nrows(), q1.ncols(), q2.nrows(), q2.ncols());
    if d1 != d2 || k1 != k2 || k1 == 0 || k1 > d1 {
        return Err(PrincipalAngleError::Shape { k1, k2, d1, d2 });
    }
    let cosines = crate::linalg::singular_values(&(q1.transpose() * q2))?;
    let outside = q1 - q2 * (q2.transpose() * q1);
    let sines = crate::linalg::singular_values(&outside)?;
    let cos_min = cosines.last().copied().unwrap_or(0.0);
    let sin_max = sines.first().copied().unwrap_or(0.0);
    Ok(sin_max.atan2(cos_min).to_degrees())
}

/// Orthonormal columns spanning the columns of `a` (modified Gram-Schmidt, twice), or `None` when
/// they are (numerically, `1e-9` of their norm) dependent.
pub fn orthonormalize(a: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let mut q = a.clone();
    for j in 0..q.ncols() {
        let norm0 = q.column(j).norm();
        for _ in 0..2 {
            for i in 0..j {
                let qi = q.column(i).into_owned();
                let c = qi.dot(&q.column(j));
                let mut col = q.column_mut(j);
                col -= qi * c;
            }
        }
        let n = q.column(j).norm();
        if !n.is_finite() || n <= 1e-9 * norm0 {
            return None;
        }
        let mut col = q.column_mut(j);
        col /= n;
    }
    Some(q)
}

/// The precision subspace of `model`'s task with the object turned by `object_rotation`: its
/// hand-frame directions (unit task-frame axes, 1 or 2) and an orthonormal basis of them in the
/// output coordinates of `P` (translation rows only; the rotation rows of a pose output are zero),
/// `None` when a direction has no component in the analysed subspace (an axis normal to the plane
/// of a planar scene).
pub fn precision_subspace(
    model: &SystemModel,
    object_rotation: &Matrix3<f64>,
) -> (Vec<Vector3<f64>>, Option<DMatrix<f64>>) {
    let frame = object_rotation * model.task.rotation;
    let dirs: Vec<Vector3<f64>> = model.task.precision_axes().iter().map(|&k| frame.column(k).into()).collect();
    let cols: Vec<DVector<f64>> = dirs.iter().map(|a| restrict_output(model, a, &Vector3::zeros())).collect();
    (dirs, orthonormalize(&DMatrix::from_columns(&cols)))
}

/// The criterion: the largest principal angle (degrees) between the precision subspace (`basis`,
/// output coordinates, `k` orthonormal columns) and the span of the last `k` columns of the left
/// singular vectors `u` (ordered by descending singular value). `None` when `u` has fewer than
/// `k` columns.
pub fn precision_subspace_angle_deg(basis: &DMatrix<f64>, u: &DMatrix<f64>) -> Option<f64> {
    let k = basis.ncols();
    if u.ncols() < k || u.nrows() != basis.nrows() {
        return None;
    }
    let smallest = u.columns(u.ncols() - k, k).into_owned();
    largest_principal_angle_deg(basis, &smallest).ok()
}
