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
#[serde(tag = "kind", rename_all = "snake_case")]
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
    /// Singular values, descending.
    pub singular_values: Vec<f64>,
    /// Left singular vectors as columns (d x d, restricted task coordinates), in the order of the
    /// singular values; each has its largest-magnitude component positive.
    pub left_singular_vectors: DMatrix<f64>,
    /// `sigma_max / sigma_min`, or `None` when `sigma_min` vanishes (not output controllable).
    pub condition_number: Option<f64>,
    /// The convention used.
    pub convention: NConvention,
    /// Whether `K = 0`, in which case every convention gives this `N`.
    pub stiffness_is_zero: bool,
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
    let svd = matrix.clone().svd(true, false);
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let u = svd.u.unwrap_or_else(|| DMatrix::identity(d, d));
    let singular_values: Vec<f64> = order.iter().map(|&k| svd.singular_values[k]).collect();
    let mut left_singular_vectors = DMatrix::zeros(d, order.len());
    for (c, &k) in order.iter().enumerate() {
        let mut v = u.column(k).into_owned();
        canonical_sign(&mut v);
        left_singular_vectors.set_column(c, &v);
    }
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
    }
}
