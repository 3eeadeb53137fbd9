//! The one-sided Jacobi iteration and the deterministic completion of orthonormal sets.
//!
//! Every loop here is sequential scalar code in a fixed order: Rust never reassociates or fuses
//! floating-point operations on its own, so the results are bit-identical on every x86-64 level
//! (and thread count) that the compiler may target.

use nalgebra::DMatrix;

use super::{LinalgError, Svd};

/// Upper bound on the Jacobi sweeps. The convergence is quadratic once the columns are nearly
/// orthogonal; matrices of the sizes used here need well under 15 sweeps, so reaching this bound
/// means something is wrong and is reported instead of looping on.
pub const MAX_SWEEPS: usize = 60;

/// A column of `W = G V_G` (scaled so that the largest entry of `G` lies in `[1, 2)`) with a norm
/// below this is treated as zero: its square is near the underflow threshold, so its direction
/// (and its orthogonality to the others) cannot be computed reliably.
const NEGLIGIBLE_COLUMN_NORM: f64 = 1e-140;

fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).fold(0.0, |acc, (a, b)| acc + a * b)
}

/// `[x, y] <- [x, y] [[c, s], [-s, c]]`: `x <- c x - s y`, `y <- s x + c y`.
fn rotate(x: &mut [f64], y: &mut [f64], c: f64, s: f64) {
    for (a, b) in x.iter_mut().zip(y.iter_mut()) {
        let (p, q) = (*a, *b);
        *a = c * p - s * q;
        *b = s * p + c * q;
    }
}

/// Columns `p < q` of a column-major `rows`-row matrix stored in `data`, both mutable.
fn column_pair(data: &mut [f64], rows: usize, p: usize, q: usize) -> (&mut [f64], &mut [f64]) {
    debug_assert!(p < q);
    let (left, right) = data.split_at_mut(q * rows);
    (&mut left[p * rows..(p + 1) * rows], &mut right[..rows])
}

/// `2^k` for `-1022 <= k <= 1023`, built from its bits (exact, no library call).
fn pow2(k: i32) -> f64 {
    debug_assert!((-1022..=1023).contains(&k));
    f64::from_bits(((k + 1023) as u64) << 52)
}

/// The binary exponent `e` of a positive finite `x` (`2^e <= x < 2^(e+1)`), clamped to
/// `[-1022, 1022]` so that both `2^e` and `2^-e` are normal numbers.
fn binary_exponent(x: f64) -> i32 {
    let biased = ((x.to_bits() >> 52) & 0x7ff) as i32;
    (biased - 1023).clamp(-1022, 1022)
}

/// Orthogonalise the `cols` columns of the column-major `rows x cols` matrix `g` by cyclic plane
/// rotations, accumulating them into the `cols x cols` matrix `v` (column-major). Returns the
/// number of sweeps, the last of which made no rotation.
fn orthogonalize(g: &mut [f64], rows: usize, cols: usize, v: &mut [f64]) -> Result<usize, LinalgError> {
    // LAPACK dgesvj's threshold: the rounding error of a computed dot product of two columns is
    // typically sqrt(rows) eps |g_p| |g_q|, so a tighter test could chase noise.
    let tol = (rows.max(1) as f64).sqrt() * f64::EPSILON;
    let mut max_cos = 0.0_f64;
    for sweep in 1..=MAX_SWEEPS {
        let mut rotated = false;
        max_cos = 0.0;
        for p in 0..cols.saturating_sub(1) {
            for q in (p + 1)..cols {
                let (gp, gq) = column_pair(g, rows, p, q);
                let alpha = dot(gp, gp);
                let beta = dot(gq, gq);
                let gamma = dot(gp, gq);
                // The product of the square roots cannot overflow where alpha * beta could.
                let norm_product = alpha.sqrt() * beta.sqrt();
                if norm_product == 0.0 || gamma.abs() <= tol * norm_product {
                    continue;
                }
                max_cos = max_cos.max(gamma.abs() / norm_product);
                rotated = true;
                // Rutishauser's rotation (Golub and Van Loan, Sec. 8.5.2; Demmel and Veselic eq.
                // (4.1)): t = tan(theta) is the smaller root of t^2 + 2 zeta t - 1 = 0, which makes
                // the rotated pair orthogonal, |theta| <= pi/4 and no cancellation in t.
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = if zeta.abs() > 1e150 {
                    // zeta^2 would overflow; the small root is 1/(2 zeta) to full precision.
                    0.5 / zeta
                } else {
                    zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt())
                };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                rotate(gp, gq, c, s);
                let (vp, vq) = column_pair(v, cols, p, q);
                rotate(vp, vq, c, s);
            }
        }
        if !rotated {
            return Ok(sweep);
        }
    }
    Err(LinalgError::NoConvergence { sweeps: MAX_SWEEPS, max_cos })
}

/// Fill columns `r..` of `basis` (`n x c`, `c <= n`, columns `0..r` orthonormal) so that all
/// `c` columns are orthonormal: each new column is the unit vector `e_i` with the largest part
/// outside the span so far (first `i` on ties), orthogonalised twice by classical Gram-Schmidt
/// and normalised.
pub(super) fn complete_columns(basis: &mut DMatrix<f64>, r: usize) {
    let (n, c) = basis.shape();
    debug_assert!(c <= n);
    for col in r..c {
        let mut best = 0;
        let mut best_outside = f64::NEG_INFINITY;
        for i in 0..n {
            let inside: f64 = (0..col).map(|j| basis[(i, j)] * basis[(i, j)]).sum();
            let outside = 1.0 - inside;
            if outside > best_outside {
                best = i;
                best_outside = outside;
            }
        }
        let mut x = vec![0.0; n];
        x[best] = 1.0;
        for _pass in 0..2 {
            for j in 0..col {
                let qj = basis.column(j);
                let d = dot(qj.as_slice(), &x);
                for (xi, qi) in x.iter_mut().zip(qj.iter()) {
                    *xi -= d * qi;
                }
            }
        }
        let norm = dot(&x, &x).sqrt();
        for (i, xi) in x.iter().enumerate() {
            basis[(i, col)] = xi / norm;
        }
    }
}

/// The thin SVD of the module documentation.
pub(super) fn thin_svd(a: &DMatrix<f64>) -> Result<Svd, LinalgError> {
    let (m, n) = a.shape();
    if let Some(idx) = a.iter().position(|x| !x.is_finite()) {
        return Err(LinalgError::NonFinite { row: idx % m, col: idx / m, value: a[idx] });
    }
    let k = m.min(n);
    if k == 0 {
        return Ok(Svd { u: DMatrix::zeros(m, 0), singular_values: Vec::new(), v: DMatrix::zeros(n, 0), sweeps: 0 });
    }
    // Orthogonalise the side with fewer columns: G is rows x k.
    let transposed = m < n;
    let mut g = if transposed { a.transpose() } else { a.clone() };
    let rows = g.nrows();
    let largest = g.iter().fold(0.0_f64, |acc, x| acc.max(x.abs()));
    let exponent = if largest > 0.0 { binary_exponent(largest) } else { 0 };
    let (down, up) = (pow2(-exponent), pow2(exponent));
    g.iter_mut().for_each(|x| *x *= down);

    let mut rotations = DMatrix::<f64>::identity(k, k);
    let sweeps = orthogonalize(g.as_mut_slice(), rows, k, rotations.as_mut_slice())?;

    let norms: Vec<f64> = (0..k).map(|j| dot(g.column(j).as_slice(), g.column(j).as_slice()).sqrt()).collect();
    let mut order: Vec<usize> = (0..k).collect();
    // Stable: equal singular values keep their column order.
    order.sort_by(|&x, &y| norms[y].total_cmp(&norms[x]));

    let mut w = DMatrix::zeros(rows, k);
    let mut v_g = DMatrix::zeros(k, k);
    let mut singular_values = Vec::with_capacity(k);
    let mut nonzero = 0;
    for (c, &j) in order.iter().enumerate() {
        v_g.set_column(c, &rotations.column(j));
        let s = norms[j];
        if s > NEGLIGIBLE_COLUMN_NORM {
            for (dst, src) in w.column_mut(c).iter_mut().zip(g.column(j).iter()) {
                *dst = src / s;
            }
            let sigma = s * up;
            if !sigma.is_finite() {
                return Err(LinalgError::Overflow);
            }
            singular_values.push(sigma);
            nonzero += 1;
        } else {
            singular_values.push(0.0);
        }
    }
    // Descending order puts the negligible columns last.
    complete_columns(&mut w, nonzero);
    let (u, v) = if transposed { (v_g, w) } else { (w, v_g) };
    Ok(Svd { u, singular_values, v, sweeps })
}
