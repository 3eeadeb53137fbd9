//! The task point's covariance after disturbances over a horizon, predicted by the linear model
//! in closed form (unit-consistent, beyond the paper): `dp(t_f) = P dx_O(t_f)` with
//! `ddx = -K dx + B_x d`, `d` the joint-torque disturbance (independent per joint, zero mean,
//! variance `sigma^2`, N^2 m^2).

use nalgebra::DMatrix;

use super::linearization::LinearModel;

/// `exp([[A, B], [0, 0]] h)` gives the transition `Phi = e^(A h)` and the input integral
/// `Gamma = int_0^h e^(A s) ds B` of the reduced state `[dx; dxdot]` in one matrix exponential.
pub fn discretize(lin: &LinearModel, h: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let m = lin.stiffness.nrows();
    let nq = lin.input_map.ncols();
    let n = 2 * m;
    let mut aug = DMatrix::zeros(n + nq, n + nq);
    aug.view_mut((0, m), (m, m)).fill_with_identity();
    aug.view_mut((m, 0), (m, m)).copy_from(&(-&lin.stiffness));
    aug.view_mut((m, n), (m, nq)).copy_from(&lin.input_map);
    let e = (aug * h).exp();
    (e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, nq)).into_owned())
}

/// Covariance (d x d, m^2) of the task-point displacement after `horizon_s` when each joint's
/// disturbance is drawn afresh every `sample_period_s` and held over it (white noise). The
/// horizon is rounded to a whole number of periods. As the period shrinks the scatter shrinks with
/// its square root: the process tends to white noise of intensity `sigma^2 * period`.
pub fn white_noise_covariance(lin: &LinearModel, variance: f64, sample_period_s: f64, horizon_s: f64) -> DMatrix<f64> {
    let m = lin.stiffness.nrows();
    let (phi, gamma) = discretize(lin, sample_period_s);
    let periods = prediction_periods(sample_period_s, horizon_s);
    let q = &gamma * gamma.transpose() * variance;
    let sigma = periodic_sum(&phi, &q, periods);
    let p = &lin.output_map;
    p * sigma.view((0, 0), (m, m)) * p.transpose()
}

/// The whole number of sample periods in the horizon (at least one), as
/// [`white_noise_covariance`] rounds it. Saturates at `u64::MAX` (the scenario's budget refuses
/// such horizons long before).
pub fn prediction_periods(sample_period_s: f64, horizon_s: f64) -> u64 {
    // `as` saturates (and maps NaN to 0), so the count is always defined.
    ((horizon_s / sample_period_s).round() as u64).max(1)
}

/// The covariance of the reduced state after `periods` sample periods from rest,
/// `S_n = sum_{k<n} Phi^k Q Phi^kT` (the recurrence `S_{k+1} = Phi S_k PhiT + Q`), by doubling:
/// `S_2k = S_k + Phi^k S_k (Phi^k)T` and `Phi^2k = Phi^k Phi^k`, one binary digit of `n` at a
/// time. The cost grows with the number of digits of `n` (at most 64 doublings), not with `n`: a
/// 10 s horizon of 10 us periods is 20 doublings, not 10^6 updates.
pub fn periodic_sum(phi: &DMatrix<f64>, q: &DMatrix<f64>, periods: u64) -> DMatrix<f64> {
    let n = phi.nrows();
    let mut sum = DMatrix::zeros(n, n);
    // phi_k = Phi^k for the k of the digits read so far.
    let mut phi_k = DMatrix::identity(n, n);
    for bit in (0..u64::BITS - periods.leading_zeros()).rev() {
        // k -> 2k.
        let doubled = &phi_k * &sum * phi_k.transpose();
        sum += doubled;
        phi_k = &phi_k * &phi_k;
        if periods >> bit & 1 == 1 {
            // k -> k + 1.
            sum = phi * sum * phi.transpose() + q;
            phi_k = phi * phi_k;
        }
    }
    sum
}

/// Covariance (d x d, m^2) of the task-point displacement after `horizon_s` when one disturbance
/// is drawn per run and held constant: `C (int_0^t_f e^(A s) ds) B`.
pub fn held_disturbance_covariance(lin: &LinearModel, variance: f64, horizon_s: f64) -> DMatrix<f64> {
    let m = lin.stiffness.nrows();
    let (_, gamma) = discretize(lin, horizon_s);
    let g = &lin.output_map * gamma.rows(0, m);
    &g * g.transpose() * variance
}

/// Principal standard deviations (m, descending) and axes (columns) of a covariance matrix.
pub fn principal_axes(cov: &DMatrix<f64>) -> (Vec<f64>, DMatrix<f64>) {
    let eig = cov.clone().symmetric_eigen();
    let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let d = cov.nrows();
    let mut axes = DMatrix::zeros(d, d);
    let mut stds = Vec::with_capacity(d);
    for (c, &k) in order.iter().enumerate() {
        let mut v = eig.eigenvectors.column(k).into_owned();
        super::output_controllability::canonical_sign(&mut v);
        axes.set_column(c, &v);
        stds.push(eig.eigenvalues[k].max(0.0).sqrt());
    }
    (stds, axes)
}
