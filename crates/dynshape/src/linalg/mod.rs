//! Dense decompositions the physics depends on: a thin singular value decomposition by one-sided
//! (Hestenes) Jacobi, and what is built on it (pseudo-inverse, numerical rank, null space).
//!
//! # Why our own SVD
//! nalgebra 0.35's `svd(true, _)` can return wrong singular values while its `U` stays
//! orthonormal (nalgebra issues #1172, #983, #1211): for the all-ones 3 x 5 matrix it gives
//! `sigma_1 = 4.54` instead of `sqrt(15) = 3.87`, and it corrupted the spatial built-in's output
//! controllability matrix. Every SVD, pseudo-inverse and rank decision of the crate goes through
//! this module instead, for four reasons:
//! - *Right*: one-sided Jacobi has high relative accuracy (Demmel and Veselic, "Jacobi's method is
//!   more accurate than QR", 1992): a matrix whose columns (of the side it works on) are badly
//!   scaled still gets its small singular values to a few ulps, not to `eps * sigma_max`.
//! - *Reproducible*: plain sequential scalar loops, a fixed cyclic pivot order, no run-time SIMD
//!   dispatch and no threads, so the bits are the same on every instruction set and thread count
//!   (faer, the obvious crate, dispatches SIMD at run time and parallelises with rayon).
//! - *Small*: our matrices are at most about 6 x a few hundred, where Jacobi costs microseconds.
//! - *Cheap to build*: faer would lengthen a clean build by minutes (docs/performance.md).
//!
//! nalgebra's `symmetric_eigen` (a different algorithm: tridiagonalisation and implicit symmetric
//! QR) is not reported wrong and is kept for the covariance's principal axes; the tests check it
//! against this SVD.
//!
//! # Algorithm
//! The side with fewer columns is orthogonalised: `G = A` when `m >= n`, `G = A^T` otherwise.
//! Plane rotations `G <- G J` are applied to column pairs `(p, q)` in cyclic row order
//! (`(0,1), (0,2), ..., (1,2), ...`) until, in one whole sweep, every pair passes the convergence
//! test `|g_p . g_q| <= tol |g_p| |g_q|` with `tol = sqrt(rows) eps` (the test of LAPACK's
//! `dgesvj`). The rotations accumulate into an orthogonal `V_G`; then `G V_G = W` has orthogonal
//! columns, `sigma_j = |w_j|` and `G = (W S^-1) S V_G^T`. For `m < n` the roles swap:
//! `A^T V_G = W` gives `A = V_G S (W S^-1)^T`, so `U = V_G` is orthogonal to rounding whatever the
//! conditioning.
//!
//! The matrix is first scaled by a power of two (exact) so that its largest entry lies in
//! `[1, 2)`: squared column norms can then neither overflow nor, for any column that matters,
//! underflow, and `svd(2^k A)` has exactly `2^k` times the singular values of `svd(A)`.

mod jacobi;
#[cfg(test)]
mod tests;

use nalgebra::{DMatrix, Dim, Matrix, Matrix3, RawStorage, Vector3};

use crate::error::Error;

pub use jacobi::MAX_SWEEPS;

/// A thin singular value decomposition `A = U diag(sigma) V^T` of an `m x n` matrix, with
/// `k = min(m, n)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Svd {
    /// Left singular vectors, `m x k`, orthonormal columns, in the order of the singular values.
    pub u: DMatrix<f64>,
    /// Singular values, descending, non-negative (`k` of them), in the units of `A`.
    pub singular_values: Vec<f64>,
    /// Right singular vectors, `n x k`, orthonormal columns, in the order of the singular values.
    pub v: DMatrix<f64>,
    /// Jacobi sweeps used, the last one without a rotation (at most [`MAX_SWEEPS`]).
    pub sweeps: usize,
}

impl Svd {
    /// `sigma_max / sigma_min`, or `None` when `sigma_min <= rel_tol * sigma_max` (numerically
    /// rank deficient) or the matrix is empty or zero.
    pub fn condition_number(&self, rel_tol: f64) -> Option<f64> {
        let smax = self.singular_values.first().copied()?;
        let smin = self.singular_values.last().copied()?;
        (smin > 0.0 && smin > rel_tol * smax).then(|| smax / smin)
    }

    /// Number of singular values above `rel_tol * sigma_max` (see [`rank`]).
    pub fn rank(&self, rel_tol: f64) -> usize {
        let Some(&smax) = self.singular_values.first() else { return 0 };
        self.singular_values.iter().take_while(|&&s| s > 0.0 && s > rel_tol * smax).count()
    }

    /// The Moore-Penrose pseudo-inverse `V diag(1/sigma_i) U^T` over the singular values above
    /// `rel_tol * sigma_max` (see [`pseudo_inverse`]).
    pub fn pseudo_inverse(&self, rel_tol: f64) -> DMatrix<f64> {
        let r = self.rank(rel_tol);
        let mut vs = self.v.columns(0, r).into_owned();
        for j in 0..r {
            vs.column_mut(j).scale_mut(1.0 / self.singular_values[j]);
        }
        vs * self.u.columns(0, r).transpose()
    }

    /// `U diag(sigma) V^T`, for checks.
    pub fn recompose(&self) -> DMatrix<f64> {
        let mut us = self.u.clone();
        for (j, s) in self.singular_values.iter().enumerate() {
            us.column_mut(j).scale_mut(*s);
        }
        us * self.v.transpose()
    }
}

/// Why a decomposition could not be computed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LinalgError {
    /// An entry is NaN or infinite.
    #[error("the matrix has a non-finite entry ({value}) at row {row}, column {col}")]
    NonFinite {
        /// Row of the first non-finite entry (column-major order).
        row: usize,
        /// Its column.
        col: usize,
        /// Its value.
        value: f64,
    },
    /// A singular value overflows `f64` (entries near `f64::MAX`).
    #[error("a singular value overflows f64 (entries too large)")]
    Overflow,
    /// The Jacobi sweeps did not converge within [`MAX_SWEEPS`] (never observed: the convergence
    /// is quadratic and takes fewer than 15 sweeps on every matrix of the tests).
    #[error("the Jacobi SVD did not converge in {sweeps} sweeps (largest remaining |cos| {max_cos:e})")]
    NoConvergence {
        /// Sweeps done.
        sweeps: usize,
        /// Largest `|g_p . g_q| / (|g_p| |g_q|)` of the last sweep.
        max_cos: f64,
    },
}

/// The thin SVD of `a` by one-sided Jacobi (see the module documentation). Singular vectors of
/// zero singular values (a column of `W` that is exactly zero, or below `1e-140` times the largest
/// entry, where its direction would be lost to underflow; its singular value is then reported as
/// 0) are completed to an orthonormal set deterministically from the unit vectors `e_i`.
///
/// # Errors
/// [`LinalgError::NonFinite`] for NaN or infinite entries, [`LinalgError::Overflow`] when a
/// singular value exceeds `f64::MAX`, [`LinalgError::NoConvergence`] after [`MAX_SWEEPS`] sweeps.
pub fn svd(a: &DMatrix<f64>) -> Result<Svd, LinalgError> {
    jacobi::thin_svd(a)
}

/// The singular values of `a`, descending (the same computation and bits as [`svd`]).
///
/// # Errors
/// As [`svd`].
pub fn singular_values(a: &DMatrix<f64>) -> Result<Vec<f64>, LinalgError> {
    Ok(svd(a)?.singular_values)
}

/// Numerical rank of `a`: the number of singular values `sigma_i > rel_tol * sigma_max`. The
/// computed singular values carry an absolute error of a small multiple of `eps * sigma_max`
/// (relative to the largest, whatever the conditioning of the scaled side), so `rel_tol` should be
/// well above `1e-15`; a zero matrix has rank 0.
///
/// # Errors
/// As [`svd`].
pub fn rank(a: &DMatrix<f64>, rel_tol: f64) -> Result<usize, LinalgError> {
    Ok(svd(a)?.rank(rel_tol))
}

/// The Moore-Penrose pseudo-inverse `A+ = V diag(1/sigma_i) U^T` (`n x m`), inverting the
/// singular values above `rel_tol * sigma_max` (the rule of [`rank`]) and dropping the others.
///
/// # Errors
/// As [`svd`].
pub fn pseudo_inverse(a: &DMatrix<f64>, rel_tol: f64) -> Result<DMatrix<f64>, LinalgError> {
    Ok(svd(a)?.pseudo_inverse(rel_tol))
}

/// `sigma_min / sigma_max` of any nalgebra matrix (1 for an isotropic map, 0 for a singular, zero
/// or empty one), from [`svd`].
///
/// # Errors
/// As [`svd`].
pub fn inverse_condition<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(
    a: &Matrix<f64, R, C, S>,
) -> Result<f64, LinalgError> {
    let s = svd(&DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)]))?;
    Ok(match (s.singular_values.first(), s.singular_values.last()) {
        (Some(&smax), Some(&smin)) if smax > 0.0 => smin / smax,
        _ => 0.0,
    })
}

/// An orthonormal basis (columns, `n x (n - rank)`) of the null space `{x : A x = 0}` of the
/// `m x n` matrix `a`, rank by the rule of [`rank`]: the orthonormal complement of the right
/// singular vectors of the retained singular values.
///
/// # Errors
/// As [`svd`].
pub fn null_space(a: &DMatrix<f64>, rel_tol: f64) -> Result<DMatrix<f64>, LinalgError> {
    let s = svd(a)?;
    let r = s.rank(rel_tol);
    Ok(orthonormal_complement(&s.v.columns(0, r).into_owned()))
}

/// An orthonormal basis (`n x (n - r)`) of the orthogonal complement of the span of `q`'s `r`
/// columns, which must be orthonormal. Deterministic: each new column starts from the unit vector
/// `e_i` with the largest component outside the span so far (the first such `i` on ties), made
/// orthogonal by two passes of Gram-Schmidt ("twice is enough", Kahan-Parlett) and normalised.
pub fn orthonormal_complement(q: &DMatrix<f64>) -> DMatrix<f64> {
    let n = q.nrows();
    let r = q.ncols().min(n);
    let mut basis = DMatrix::zeros(n, n);
    basis.columns_mut(0, r).copy_from(&q.columns(0, r));
    jacobi::complete_columns(&mut basis, r);
    basis.columns(r, n - r).into_owned()
}

/// An inertia tensor given as numbers (kg m^2, about the body's centre of mass, body frame):
/// 3 values are the principal moments `[ixx, iyy, izz]` along the frame's axes, 6 values
/// `[ixx, iyy, izz, ixy, ixz, iyz]` the tensor's entries (as URDF's `<inertia>` attributes, so
/// `ixy = -∫ x y dm`). The tensor must be symmetric positive semi-definite and its principal moments
/// must satisfy the triangle inequality (each at most the sum of the other two), as every rigid
/// body's do; a thin rod's `[0, I, I]` is allowed.
pub fn inertia_tensor(v: &[f64], field: &str) -> Result<Matrix3<f64>, Error> {
    let t = match *v {
        [ixx, iyy, izz] => Matrix3::from_diagonal(&Vector3::new(ixx, iyy, izz)),
        [ixx, iyy, izz, ixy, ixz, iyz] => Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz),
        _ => {
            return Err(Error::invalid(
                field,
                format!("an inertia needs 3 or 6 values, got {}", v.len()),
                "give [ixx, iyy, izz] (principal moments) or [ixx, iyy, izz, ixy, ixz, iyz], kg m^2",
            ));
        }
    };
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(Error::invalid(field, format!("inertia entry {x} is not finite"), "give finite values in kg m^2"));
    }
    let moments = nalgebra::SymmetricEigen::new(t).eigenvalues;
    let scale = moments.amax();
    let tol = 1e-9 * scale;
    let (lo, sum) = (moments.min(), moments.sum());
    if lo < -tol {
        return Err(Error::invalid(
            field,
            format!("the inertia tensor has a negative principal moment ({lo:e} kg m^2)"),
            "give the tensor about the centre of mass with non-negative principal moments",
        ));
    }
    if let Some(m) = moments.iter().find(|m| **m > sum - **m + tol) {
        return Err(Error::invalid(
            field,
            format!(
                "the principal moments {moments:?} violate the triangle inequality: {m:e} exceeds the sum of the other two"
            ),
            "check the values (a rigid body's moments satisfy I_a <= I_b + I_c), and that products of inertia are tensor entries",
        ));
    }
    Ok(t)
}
