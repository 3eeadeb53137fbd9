//! The output controllability matrix `N = C [B, AB, ..., A^(2n-1) B]` of eq. (12), its singular
//! values and left singular vectors, and the condition number `c = sigma_max / sigma_min` of
//! eq. (13).
//!
//! With the state of eq. (9), `C A^(2k) B = 0` and `C A^(2k+1) B = P (-K)^k B_x`, so `N` is built
//! from those `n` blocks (zero blocks change neither singular values nor left singular vectors)
//! with products of the small `m x m` matrix `K`, never powers of `A`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::linearization::LinearModel;

/// How the blocks of `N` are weighted. Block `k` carries units of `1/s^(2k)` times block 0's, so
/// when `K != 0` the result depends on the time unit; when `K = 0` (the paper's planar examples in
/// a horizontal plane) every convention gives the same `N`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum NConvention {
    /// The paper's eq. (12) literally, in SI units (time in seconds).
    #[default]
    PaperSi,
    /// Block `k` multiplied by `time_unit_s^(2k)`: eq. (12) with time measured in that unit.
    TimeScaled {
        /// The time unit, s.
        time_unit_s: f64,
    },
    /// Block 0 only, `P B_x`: task-point acceleration per unit joint torque.
    Acceleration,
}

/// Result of eq. (12)-(13).
#[derive(Debug, Clone)]
pub struct OutputControllability {
    /// `N` without its zero blocks (d x n_blocks n_q).
    pub matrix: DMatrix<f64>,
    /// Singular values, descending (one-sided Jacobi, [`crate::linalg::svd`]).
    pub singular_values: Vec<f64>,
    /// Left singular vectors as columns (d x min(d, columns of N), restricted task coordinates), in
    /// the order of the singular values; each has its largest-magnitude component positive.
    pub left_singular_vectors: DMatrix<f64>,
    /// `sigma_max / sigma_min`, or `None` when `sigma_min` vanishes (not output controllable).
    pub condition_number: Option<f64>,
    /// The convention used.
    pub convention: NConvention,
    /// Whether `K = 0`, in which case every convention gives this `N`.
    pub stiffness_is_zero: bool,
    /// Why `N` could not be decomposed (a non-finite entry), in which case the singular values and
    /// vectors are empty and `condition_number` is `None`.
    pub decomposition_error: Option<crate::linalg::LinalgError>,
}

/// Flip `v` so its largest-magnitude component (the first, on ties) is positive.
pub fn canonical_sign(v: &mut DVector<f64>) {
    let mut best = 0;
    for i in 1..v.len() {
        if v[i].abs() > v[best].abs() + 1e-12 {
            best = i;
        }
    }
    if v[best] < 0.0 {
        *v = -v.clone();
    }
}

/// Build `N` and its singular structure.
pub fn output_controllability(lin: &LinearModel, convention: NConvention) -> OutputControllability {
    let nq = lin.input_map.ncols();
    let stiffness_is_zero = lin.stiffness.iter().all(|v| *v == 0.0);
    let nblocks = match convention {
        NConvention::Acceleration => 1,
        _ if stiffness_is_zero => 1,
        _ => nq,
    };
    let scale = match convention {
        NConvention::TimeScaled { time_unit_s } => time_unit_s * time_unit_s,
        _ => 1.0,
    };
    let d = lin.output_map.nrows();
    let mut matrix = DMatrix::zeros(d, nblocks * nq);
    let mut y = lin.input_map.clone();
    for k in 0..nblocks {
        matrix.columns_mut(k * nq, nq).copy_from(&(&lin.output_map * &y));
        y = -(&lin.stiffness * y) * scale;
    }
    // Our Jacobi SVD, not nalgebra's (whose svd(true, _) returns wrong singular values on some
    // of these matrices, see `crate::linalg`). N is d x (blocks n_q) with d <= 6, so Jacobi
    // orthogonalises the d columns of N^T and U is its accumulated rotations. A non-finite N (an
    // overflowing time unit) leaves the structure empty and is reported by the caller.
    let (singular_values, left_singular_vectors, decomposition_error) = match crate::linalg::svd(&matrix) {
        Ok(svd) => {
            let mut u = svd.u;
            for mut col in u.column_iter_mut() {
                let mut v = col.clone_owned();
                canonical_sign(&mut v);
                col.copy_from(&v);
            }
            (svd.singular_values, u, None)
        }
        Err(e) => (Vec::new(), DMatrix::zeros(d, 0), Some(e)),
    };
    let smax = singular_values.first().copied().unwrap_or(0.0);
    let smin = singular_values.last().copied().unwrap_or(0.0);
    let condition_number = if smin > 1e-14 * smax && smin > 0.0 { Some(smax / smin) } else { None };
    OutputControllability {
        matrix,
        singular_values,
        left_singular_vectors,
        condition_number,
        convention,
        stiffness_is_zero,
        decomposition_error,
    }
}
