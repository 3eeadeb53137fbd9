//! The SVD where nalgebra's fails (all-ones matrices, nalgebra issue #1172's full-rank example),
//! closed forms, relative accuracy on badly scaled matrices, invariances, the identities every SVD
//! satisfies on random matrices, an independent route through nalgebra's `symmetric_eigen` of the
//! Gram matrix, the Penrose identities of the pseudo-inverse, and the errors.

use nalgebra::DMatrix;
use rand::{Rng, RngExt};

use super::*;
use crate::testing::rng;

const EPS: f64 = f64::EPSILON;

/// Largest entry of `|X^T X - I|`.
fn orthonormality_error(x: &DMatrix<f64>) -> f64 {
    let k = x.ncols();
    (x.transpose() * x - DMatrix::identity(k, k)).amax()
}

fn random_matrix(g: &mut impl Rng, m: usize, n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(m, n, |_, _| g.random_range(-1.0..1.0))
}

/// An `m x n` matrix with orthonormal columns (`m >= n`) or rows (`m < n`), from nalgebra's
/// Householder QR of a random square matrix.
fn random_orthonormal(g: &mut impl Rng, m: usize, n: usize) -> DMatrix<f64> {
    let p = m.max(n);
    let q = random_matrix(g, p, p).qr().q();
    q.view((0, 0), (m, n)).into_owned()
}

/// The tolerance of the identities for an `m x n` matrix: a few `eps` per dimension.
fn tol(m: usize, n: usize) -> f64 {
    8.0 * (m + n) as f64 * EPS
}

/// Everything a thin SVD `s` of `a` must satisfy: shapes, descending non-negative values,
/// orthonormal `U` and `V`, `U S V^T = A`, `sum sigma^2 = |A|_F^2`, and the squared values equal
/// to the eigenvalues of the smaller Gram matrix by nalgebra's `symmetric_eigen` (an independent
/// route, accurate only to `eps * sigma_max^2`: the Gram matrix squares the condition number).
fn verify(a: &DMatrix<f64>, s: &Svd) -> Result<(), String> {
    let (m, n) = a.shape();
    let k = m.min(n);
    if s.u.shape() != (m, k) || s.v.shape() != (n, k) || s.singular_values.len() != k {
        return Err(format!("shapes U {:?}, V {:?}, {} values", s.u.shape(), s.v.shape(), s.singular_values.len()));
    }
    let sv = &s.singular_values;
    if !sv.iter().all(|x| *x >= 0.0 && x.is_finite()) || !sv.windows(2).all(|w| w[0] >= w[1]) {
        return Err(format!("values not descending and non-negative: {sv:?}"));
    }
    let t = tol(m, n);
    let (eu, ev) = (orthonormality_error(&s.u), orthonormality_error(&s.v));
    if eu > t || ev > t {
        return Err(format!("U^T U - I = {eu:e}, V^T V - I = {ev:e}"));
    }
    let fro = a.norm();
    let recomposition = (s.recompose() - a).norm();
    if recomposition > t * fro {
        return Err(format!("|U S V^T - A| = {recomposition:e}, |A| = {fro:e}"));
    }
    let sum_sq: f64 = sv.iter().map(|x| x * x).sum();
    if (sum_sq - fro * fro).abs() > t * fro * fro {
        return Err(format!("sum sigma^2 = {sum_sq} vs |A|_F^2 = {}", fro * fro));
    }
    if k > 0 {
        let gram = if m <= n { a * a.transpose() } else { a.transpose() * a };
        let mut eig: Vec<f64> = gram.symmetric_eigen().eigenvalues.iter().copied().collect();
        eig.sort_by(|x, y| y.total_cmp(x));
        let s1 = sv[0];
        if sv.iter().zip(&eig).any(|(x, l)| (x * x - l).abs() > t * s1 * s1) {
            return Err(format!("sigma {sv:?} vs sqrt(eig(Gram)) of {eig:?}"));
        }
    }
    Ok(())
}

/// Decompose `a` by [`svd`], [`verify`] it and bound the sweeps; returns the decomposition.
fn checked(a: &DMatrix<f64>, what: &str) -> Svd {
    let s = svd(a).unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(s.sweeps <= 12, "{what}: {} sweeps", s.sweeps);
    if let Err(e) = verify(a, &s) {
        panic!("{what}: {e}");
    }
    s
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn all_ones_matrices_have_one_singular_value_sqrt_lk() {
    // nalgebra 0.35's svd(true, _) fails on 231 of these 841 shapes (nalgebra issue #1172).
    for l in 2..=30 {
        for k in 2..=30 {
            let a = DMatrix::from_element(l, k, 1.0);
            let what = format!("ones {l}x{k}");
            let s = checked(&a, &what);
            let exact = ((l * k) as f64).sqrt();
            assert!(rel(s.singular_values[0], exact) <= 4.0 * EPS, "{what}: {} vs {exact}", s.singular_values[0]);
            for x in &s.singular_values[1..] {
                assert!(*x <= 4.0 * EPS * exact, "{what}: {:?}", s.singular_values);
            }
            assert_eq!(s.rank(1e-12), 1, "{what}");
            // The singular vectors of sigma_1 are the normalised all-ones vectors.
            let (u0, v0) = (s.u.column(0), s.v.column(0));
            assert!((u0.sum().abs() - (l as f64).sqrt()).abs() <= 1e-13, "{what}: u_1 = {u0}");
            assert!((v0.sum().abs() - (k as f64).sqrt()).abs() <= 1e-13, "{what}: v_1 = {v0}");
        }
    }
}

#[test]
fn full_rank_integer_matrix_of_the_nalgebra_report() {
    // A^T A = [[9, 2, -2], [2, 6, 4], [-2, 4, 6]] has characteristic polynomial
    // l^3 - 21 l^2 + 120 l - 100 = (l - 1)(l - 10)^2, so sigma = sqrt(10), sqrt(10), 1
    // (det A = 10 = sqrt(10)^2 * 1, sum sigma^2 = 21 = |A|_F^2). nalgebra gives 21.0437.
    let a = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 2.0, 2.0, -1.0, -1.0, 2.0, 1.0, -1.0]);
    let s = checked(&a, "integer 3x3");
    let expected = [10f64.sqrt(), 10f64.sqrt(), 1.0];
    for (x, e) in s.singular_values.iter().zip(expected) {
        assert!(rel(*x, e) <= 4.0 * EPS, "{:?} vs {expected:?}", s.singular_values);
    }
    let sum_sq: f64 = s.singular_values.iter().map(|x| x * x).sum();
    assert!((sum_sq - 21.0).abs() <= 16.0 * EPS);
    assert!(rel(s.condition_number(1e-14).unwrap(), 10f64.sqrt()) <= 8.0 * EPS);
}

#[test]
fn diagonal_matrices_give_their_absolute_entries() {
    let d = [3.0, -7.5, 0.0, 1e-3, -2.0];
    for (m, n) in [(5, 5), (5, 8), (9, 5)] {
        let mut a = DMatrix::zeros(m, n);
        for (i, x) in d.iter().enumerate() {
            a[(i, i)] = *x;
        }
        let s = checked(&a, &format!("diagonal {m}x{n}"));
        let mut expected: Vec<f64> = d.iter().map(|x| x.abs()).collect();
        expected.sort_by(|x, y| y.total_cmp(x));
        // A diagonal matrix is already orthogonal: no rotation, exact values.
        assert_eq!(s.singular_values, expected, "diagonal {m}x{n}");
        assert_eq!(s.sweeps, 1);
        assert_eq!(s.rank(1e-12), 4);
    }
}

#[test]
fn rank_one_outer_products() {
    let mut g = rng(801);
    for (m, n) in [(1, 1), (2, 7), (6, 3), (5, 5), (3, 81), (40, 4)] {
        let u = random_matrix(&mut g, m, 1);
        let v = random_matrix(&mut g, n, 1);
        let a = &u * v.transpose();
        let what = format!("u v^T {m}x{n}");
        let s = checked(&a, &what);
        let exact = u.norm() * v.norm();
        assert!(rel(s.singular_values[0], exact) <= 8.0 * EPS, "{what}");
        assert!(s.singular_values[1..].iter().all(|x| *x <= 8.0 * EPS * exact), "{what}: {:?}", s.singular_values);
        // u_1 = +-u/|u| with v_1 of the same sign.
        let sign = s.u.column(0).dot(&u).signum();
        assert!((s.u.column(0) * sign - &u / u.norm()).amax() <= 1e-14, "{what}");
        assert!((s.v.column(0) * sign - &v / v.norm()).amax() <= 1e-14, "{what}");
    }
}

#[test]
fn orthogonal_matrices_have_unit_singular_values() {
    let mut g = rng(802);
    for (m, n) in [(2, 2), (3, 3), (6, 6), (4, 9), (12, 5), (30, 30)] {
        let q = random_orthonormal(&mut g, m, n);
        let s = checked(&q, &format!("orthonormal {m}x{n}"));
        assert!(s.singular_values.iter().all(|x| (x - 1.0).abs() <= 32.0 * EPS), "{:?}", s.singular_values);
    }
}

#[test]
fn two_by_two_closed_form() {
    // A = [[a, b], [c, d]] is a scaled rotation [[e, -f], [f, e]] (e = (a + d)/2, f = (c - b)/2)
    // plus a scaled reflection [[g, h], [h, -g]] (g = (a - d)/2, h = (b + c)/2), whose singular
    // values add on one axis and subtract on the other: sigma_1,2 = |hypot(e, f) +- hypot(g, h)|.
    let mut g = rng(803);
    for _ in 0..200 {
        let a = random_matrix(&mut g, 2, 2);
        let p = (a[(0, 0)] + a[(1, 1)]).hypot(a[(1, 0)] - a[(0, 1)]);
        let q = (a[(0, 0)] - a[(1, 1)]).hypot(a[(0, 1)] + a[(1, 0)]);
        let (s1, s2) = (0.5 * (p + q), 0.5 * (p - q).abs());
        let s = checked(&a, "2x2");
        assert!(rel(s.singular_values[0], s1) <= 8.0 * EPS, "{a}: {:?} vs {s1}", s.singular_values);
        assert!((s.singular_values[1] - s2).abs() <= 8.0 * EPS * s1, "{a}: {:?} vs {s2}", s.singular_values);
    }
}

#[test]
fn rank_deficient_products_rank_pinv_and_null_space() {
    let mut g = rng(804);
    for (m, n, r) in [(3, 5, 2), (5, 3, 1), (6, 6, 4), (3, 81, 2), (8, 20, 5), (20, 8, 7), (4, 4, 0)] {
        let a = random_matrix(&mut g, m, r) * random_matrix(&mut g, r, n);
        let what = format!("rank {r} of {m}x{n}");
        let s = checked(&a, &what);
        let smax = s.singular_values[0];
        assert!(s.singular_values[r..].iter().all(|x| *x <= 1e-14 * smax.max(1.0)), "{what}: {:?}", s.singular_values);
        assert_eq!(rank(&a, 1e-10).unwrap(), r, "{what}");
        let ns = null_space(&a, 1e-10).unwrap();
        assert_eq!(ns.shape(), (n, n - r), "{what}");
        assert!(orthonormality_error(&ns) <= tol(m, n), "{what}: null space not orthonormal");
        assert!((&a * &ns).amax() <= 1e-13 * smax.max(1.0), "{what}: A N != 0");
        check_penrose(&a, &pseudo_inverse(&a, 1e-10).unwrap(), &what);
    }
}

fn check_penrose(a: &DMatrix<f64>, x: &DMatrix<f64>, what: &str) {
    assert_eq!(x.shape(), (a.ncols(), a.nrows()), "{what}");
    let t = 1e-11;
    let (ax, xa) = (a * x, x * a);
    let scale_a = a.norm().max(1e-300);
    let scale_x = x.norm().max(1e-300);
    assert!((&ax * a - a).norm() <= t * scale_a, "{what}: A X A != A");
    assert!((&xa * x - x).norm() <= t * scale_x, "{what}: X A X != X");
    assert!((&ax - ax.transpose()).norm() <= t * ax.norm().max(1.0), "{what}: A X not symmetric");
    assert!((&xa - xa.transpose()).norm() <= t * xa.norm().max(1.0), "{what}: X A not symmetric");
}

#[test]
fn pseudo_inverse_satisfies_the_penrose_identities() {
    let mut g = rng(805);
    for (m, n) in [(1, 1), (3, 4), (4, 3), (6, 6), (3, 12), (6, 18), (10, 2)] {
        let a = random_matrix(&mut g, m, n);
        let x = pseudo_inverse(&a, 1e-12).unwrap();
        let what = format!("pinv {m}x{n}");
        check_penrose(&a, &x, &what);
        // Full rank: a one-sided inverse.
        let k = m.min(n);
        let one_sided = if m <= n { &a * &x } else { &x * &a };
        assert!((one_sided - DMatrix::identity(k, k)).amax() <= 1e-12, "{what}");
    }
    let zero = DMatrix::<f64>::zeros(3, 5);
    assert_eq!(pseudo_inverse(&zero, 1e-12).unwrap(), DMatrix::zeros(5, 3));
}

#[test]
fn badly_scaled_rows_keep_relative_accuracy() {
    // A = D Q with D diagonal and Q with orthonormal rows: A A^T = D^2, so sigma = |d| exactly.
    // One-sided Jacobi works on A^T = Q^T D, whose columns are scaled by d: Demmel and Veselic's
    // theorem gives every sigma to a few ulps, the small ones included (a bidiagonalising SVD
    // gets the 1e-8 one only to eps * 1e8 relative).
    let mut g = rng(806);
    let d = [1e8, 1.0, -1e-8, 3e4, 2e-4, 7.0];
    for (m, n) in [(3, 3), (3, 20), (6, 6), (6, 81)] {
        let q = random_orthonormal(&mut g, m, n);
        let dm = DMatrix::from_fn(m, m, |i, j| if i == j { d[i] } else { 0.0 });
        let a = &dm * q;
        let what = format!("row-scaled {m}x{n}");
        let s = checked(&a, &what);
        let mut expected: Vec<f64> = d[..m].iter().map(|x| x.abs()).collect();
        expected.sort_by(|x, y| y.total_cmp(x));
        for (x, e) in s.singular_values.iter().zip(&expected) {
            assert!(rel(*x, *e) <= 64.0 * EPS, "{what}: {:?} vs {expected:?}", s.singular_values);
        }
        // And the same for the transpose (a tall matrix with badly scaled columns).
        let t = checked(&a.transpose(), &format!("column-scaled {n}x{m}"));
        for (x, e) in t.singular_values.iter().zip(&expected) {
            assert!(rel(*x, *e) <= 64.0 * EPS, "{what}^T: {:?} vs {expected:?}", t.singular_values);
        }
    }
    // Tall with badly scaled rows: the identities (norm-wise accuracy) still hold.
    for (m, n) in [(6, 3), (20, 6), (81, 3)] {
        let mut a = random_matrix(&mut g, m, n);
        for i in 0..m {
            a.row_mut(i).scale_mut(if i % 2 == 0 { 1e8 } else { 1.0 });
        }
        checked(&a, &format!("tall row-scaled {m}x{n}"));
    }
}

#[test]
fn random_matrices_of_many_shapes() {
    let mut g = rng(807);
    let mut shapes: Vec<(usize, usize)> = (1..=9).flat_map(|m| (1..=9).map(move |n| (m, n))).collect();
    shapes.extend([(2, 16), (3, 81), (6, 36), (6, 300), (300, 6), (30, 30), (50, 7), (7, 50)]);
    for &(m, n) in &shapes {
        for rep in 0..3 {
            let mut a = random_matrix(&mut g, m, n);
            if rep == 2 {
                // Graded columns, 16 orders of magnitude.
                for j in 0..n {
                    let e: f64 = g.random_range(-8.0..8.0);
                    a.column_mut(j).scale_mut(10f64.powf(e));
                }
            }
            checked(&a, &format!("random {m}x{n} #{rep}"));
        }
    }
}

#[test]
fn scaling_by_a_power_of_two_and_transposing_are_exact() {
    let mut g = rng(808);
    for (m, n) in [(3, 7), (7, 3), (6, 81), (4, 4)] {
        let a = random_matrix(&mut g, m, n);
        let s = svd(&a).unwrap();
        for k in [-1000, -300, -1, 1, 200, 1000] {
            let f = 2f64.powi(k);
            let sk = svd(&(&a * f)).unwrap();
            let scaled: Vec<f64> = s.singular_values.iter().map(|x| x * f).collect();
            assert_eq!(sk.singular_values, scaled, "2^{k}");
            assert_eq!(sk.u, s.u, "2^{k}");
            assert_eq!(sk.v, s.v, "2^{k}");
        }
        if m != n {
            // The same side is orthogonalised, so the same bits, U and V swapped.
            let t = svd(&a.transpose()).unwrap();
            assert_eq!(t.singular_values, s.singular_values);
            assert_eq!(t.u, s.v);
            assert_eq!(t.v, s.u);
        }
    }
}

#[test]
fn zero_empty_and_tiny_matrices() {
    let z = checked(&DMatrix::zeros(3, 5), "zero 3x5");
    assert_eq!(z.singular_values, vec![0.0; 3]);
    assert_eq!(z.rank(1e-12), 0);
    assert_eq!(z.condition_number(1e-14), None);
    let e = svd(&DMatrix::zeros(0, 4)).unwrap();
    assert_eq!((e.u.shape(), e.v.shape(), e.singular_values.len()), ((0, 0), (4, 0), 0));
    assert_eq!(e.condition_number(1e-14), None);
    let one = checked(&DMatrix::from_element(1, 1, -2.5), "1x1");
    assert_eq!(one.singular_values, vec![2.5]);
    assert_eq!(one.u[(0, 0)] * one.v[(0, 0)], -1.0);
    // Entries near the bottom of the exponent range: the power-of-two scaling keeps full accuracy.
    let mut g = rng(809);
    let a = random_matrix(&mut g, 4, 6);
    let tiny = checked(&(&a * 1e-300), "tiny");
    let normal = svd(&a).unwrap();
    for (x, y) in tiny.singular_values.iter().zip(&normal.singular_values) {
        assert!(rel(*x, y * 1e-300) <= 16.0 * EPS);
    }
    // A zero column among others: a zero singular value with a completed vector.
    let mut b = random_matrix(&mut g, 5, 4);
    b.column_mut(2).fill(0.0);
    let s = checked(&b, "zero column");
    assert_eq!(s.singular_values[3], 0.0);
}

#[test]
fn non_finite_input_is_an_error_not_a_panic() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut a = DMatrix::from_element(3, 4, 1.0);
        a[(1, 2)] = bad;
        match svd(&a) {
            Err(LinalgError::NonFinite { row: 1, col: 2, .. }) => {}
            other => panic!("{bad}: {other:?}"),
        }
        assert!(rank(&a, 1e-10).is_err() && pseudo_inverse(&a, 1e-10).is_err() && null_space(&a, 1e-10).is_err());
    }
    let huge = DMatrix::from_element(3, 3, 1e308);
    assert_eq!(svd(&huge), Err(LinalgError::Overflow));
}

#[test]
fn orthonormal_complement_completes_a_basis() {
    let mut g = rng(810);
    for (n, r) in [(1, 0), (4, 0), (4, 1), (6, 3), (9, 8), (9, 9), (12, 5)] {
        let q = random_orthonormal(&mut g, n, r);
        let c = orthonormal_complement(&q);
        assert_eq!(c.shape(), (n, n - r));
        let mut full = DMatrix::zeros(n, n);
        full.columns_mut(0, r).copy_from(&q);
        full.columns_mut(r, n - r).copy_from(&c);
        assert!(orthonormality_error(&full) <= 16.0 * n as f64 * EPS, "n = {n}, r = {r}");
    }
    // Deterministic and canonical for the unit vectors: the complement of e_1 in R^3 is e_2, e_3.
    let e1 = DMatrix::from_column_slice(3, 1, &[1.0, 0.0, 0.0]);
    assert_eq!(orthonormal_complement(&e1), DMatrix::from_column_slice(3, 2, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]));
}

#[test]
fn nalgebra_symmetric_eigen_agrees_with_the_svd_on_covariances() {
    // The covariance's principal axes use nalgebra's symmetric_eigen (kept: a different algorithm
    // from its faulty SVD). For a symmetric positive semi-definite matrix the eigen- and singular
    // decompositions coincide; check values and, where separated, the axes as lines.
    let mut g = rng(811);
    for d in [2, 3, 6] {
        for rank_deficient in [false, true] {
            let b = random_matrix(&mut g, d, if rank_deficient { d - 1 } else { 2 * d });
            let cov = &b * b.transpose() * 1e-6;
            let eig = cov.clone().symmetric_eigen();
            let mut order: Vec<usize> = (0..d).collect();
            order.sort_by(|&x, &y| eig.eigenvalues[y].total_cmp(&eig.eigenvalues[x]));
            let s = checked(&cov, "covariance");
            let lmax = s.singular_values[0];
            for (c, &k) in order.iter().enumerate() {
                assert!((eig.eigenvalues[k] - s.singular_values[c]).abs() <= 1e-13 * lmax);
                let separated =
                    (0..d).all(|o| o == c || (s.singular_values[o] - s.singular_values[c]).abs() > 1e-3 * lmax);
                if separated {
                    let cos = eig.eigenvectors.column(k).dot(&s.u.column(c)).abs();
                    assert!((cos - 1.0).abs() <= 1e-10, "d = {d}: axis {c} off by cos {cos}");
                }
            }
        }
    }
}

#[test]
fn the_checks_reject_a_wrong_decomposition() {
    // The checks can fail: on nalgebra 0.35's own svd(true, true) of the all-ones 3 x 5 matrix
    // (sigma_1 = 4.54 for sqrt(15), U and V orthonormal: nalgebra issue #1172), and on ours with
    // sigma_1 off by 1e-12 relative.
    let a = DMatrix::from_element(3, 5, 1.0);
    let theirs: nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn> = a.clone().svd(true, true);
    let mut order: Vec<usize> = (0..3).collect();
    order.sort_by(|&x, &y| theirs.singular_values[y].total_cmp(&theirs.singular_values[x]));
    let (u, vt) = (theirs.u.unwrap(), theirs.v_t.unwrap());
    let nalgebra_svd = Svd {
        u: DMatrix::from_fn(3, 3, |i, c| u[(i, order[c])]),
        singular_values: order.iter().map(|&c| theirs.singular_values[c]).collect(),
        v: DMatrix::from_fn(5, 3, |i, c| vt[(order[c], i)]),
        sweeps: 0,
    };
    let e = verify(&a, &nalgebra_svd).expect_err("nalgebra 0.35 is wrong here (if this fails, it was fixed)");
    assert!(e.contains("sum sigma^2") || e.contains("U S V^T"), "{e}");
    let mut ours = svd(&a).unwrap();
    verify(&a, &ours).unwrap();
    ours.singular_values[0] *= 1.0 + 1e-12;
    assert!(verify(&a, &ours).is_err());
}
