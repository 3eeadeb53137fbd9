//! Task success probability (beyond the paper): the probability that the task point's error at
//! the horizon lies within the task's clearance, for the zero-mean Gaussian error that the linear
//! model predicts ([`super::covariance`]).
//!
//! The error that matters is the displacement's component in the precision subspace `S`
//! (orthonormal basis `B`, output coordinates): `e = B^T dp`, with covariance `B^T Sigma B`.
//! - A precision **axis** (`k = 1`): success is `|e| <= a`, `a` the half-width, with probability
//!   `erf(a / (sqrt(2) sigma))`.
//! - A precision **plane** (`k = 2`): success is `|e| <= r`, `r` the radial clearance of a hole.
//!   With the principal deviations `sigma_1 >= sigma_2` and `x = e_1 / sigma_1`,
//!   `P = int_{-u}^{u} phi(x) erf(sqrt(r^2 - sigma_1^2 x^2) / (sqrt(2) sigma_2)) dx`, `u = r / sigma_1`,
//!   `phi` the standard normal density. The substitution `x = u sin(t)` removes the square-root
//!   endpoint singularity:
//!   `P = 2 int_0^{pi/2} u cos(t) phi(u sin(t)) erf(r cos(t) / (sqrt(2) sigma_2)) dt`,
//!   a smooth integrand, integrated by adaptive Simpson quadrature to an absolute error below
//!   [`PROBABILITY_TOLERANCE`]. The isotropic case is `1 - exp(-r^2 / (2 sigma^2))` (the Rayleigh
//!   distribution); `sigma_2 -> 0` gives the axis formula.
//!
//! The inverse, the clearance that gives a stated probability, is found by bisection on the
//! (increasing) probability, to a relative accuracy of [`CLEARANCE_RELATIVE_TOLERANCE`].

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Absolute accuracy of [`within_probability`] (and of its disc quadrature).
pub const PROBABILITY_TOLERANCE: f64 = 1e-12;
/// Relative accuracy of [`clearance_for_probability`].
pub const CLEARANCE_RELATIVE_TOLERANCE: f64 = 1e-10;
pub use crate::system::DEFAULT_TARGET_PROBABILITY;
/// Beyond this many principal deviations of the major axis a clearance holds the error with
/// probability 1 to double precision (`exp(-40^2 / 2)` underflows any tolerance).
const SURE_DEVIATIONS: f64 = 40.0;

/// The shape of the region the error must stay in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Region {
    /// `|e| <= a` along a precision axis.
    Interval,
    /// `|e| <= r` in a precision plane.
    Disc,
}

impl Region {
    /// `"interval"` or `"disc"`.
    pub fn name(self) -> &'static str {
        match self {
            Region::Interval => "interval",
            Region::Disc => "disc",
        }
    }
}

/// Probability that a zero-mean normal variable of standard deviation `std_m` (m) lies within
/// `[-half_width_m, half_width_m]`: `erf(a / (sqrt(2) sigma))`.
pub fn interval_probability(std_m: f64, half_width_m: f64) -> f64 {
    if half_width_m <= 0.0 {
        return 0.0;
    }
    if std_m <= 0.0 {
        return 1.0;
    }
    libm::erf(half_width_m / (std::f64::consts::SQRT_2 * std_m))
}

/// Probability that a zero-mean 2-D normal variable with principal standard deviations `std_m`
/// (m, any order) lies within the disc of radius `radius_m` (m) about the origin, to an absolute
/// error below [`PROBABILITY_TOLERANCE`] (see the module documentation).
pub fn disc_probability(std_m: [f64; 2], radius_m: f64) -> f64 {
    let (s1, s2) = (std_m[0].max(std_m[1]).max(0.0), std_m[0].min(std_m[1]).max(0.0));
    if radius_m <= 0.0 {
        return 0.0;
    }
    if s1 == 0.0 || radius_m >= SURE_DEVIATIONS * s1 {
        return 1.0;
    }
    if s2 == 0.0 {
        return interval_probability(s1, radius_m);
    }
    let u = radius_m / s1;
    let c = radius_m / (std::f64::consts::SQRT_2 * s2);
    let inv_sqrt_2pi = 1.0 / (2.0 * std::f64::consts::PI).sqrt();
    let g = |t: f64| {
        let (s, co) = t.sin_cos();
        let x = u * s;
        2.0 * u * co * inv_sqrt_2pi * (-0.5 * x * x).exp() * libm::erf(c * co)
    };
    // Uniform panels first, so that a narrow feature (the density's peak of width ~1/u at t = 0)
    // cannot be stepped over, then adaptive Simpson in each.
    const PANELS: usize = 64;
    let h = std::f64::consts::FRAC_PI_2 / PANELS as f64;
    let tol = PROBABILITY_TOLERANCE / PANELS as f64;
    let mut total = 0.0;
    for k in 0..PANELS {
        let (a, b) = (k as f64 * h, (k + 1) as f64 * h);
        let (fa, fm, fb) = (g(a), g(0.5 * (a + b)), g(b));
        let whole = (b - a) / 6.0 * (fa + 4.0 * fm + fb);
        total += adaptive_simpson(&g, a, b, fa, fm, fb, whole, tol, 40);
    }
    total.clamp(0.0, 1.0)
}

/// Adaptive Simpson quadrature with Richardson extrapolation (Lyness' criterion
/// `|S2 - S1| <= 15 tol`).
#[allow(clippy::too_many_arguments)]
fn adaptive_simpson(
    f: &dyn Fn(f64) -> f64,
    a: f64,
    b: f64,
    fa: f64,
    fm: f64,
    fb: f64,
    whole: f64,
    tol: f64,
    depth: u32,
) -> f64 {
    let m = 0.5 * (a + b);
    let (lm, rm) = (0.5 * (a + m), 0.5 * (m + b));
    let (flm, frm) = (f(lm), f(rm));
    let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
    let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
    let delta = left + right - whole;
    if depth == 0 || delta.abs() <= 15.0 * tol {
        return left + right + delta / 15.0;
    }
    adaptive_simpson(f, a, m, fa, flm, fm, left, 0.5 * tol, depth - 1)
        + adaptive_simpson(f, m, b, fm, frm, fb, right, 0.5 * tol, depth - 1)
}

/// The error's covariance in the precision subspace, `B^T Sigma B` (k x k, m^2), from the
/// output covariance `cov` (m^2) and the subspace's orthonormal basis `basis` (output
/// coordinates, `k` columns).
pub fn precision_covariance(cov: &DMatrix<f64>, basis: &DMatrix<f64>) -> DMatrix<f64> {
    basis.transpose() * cov * basis
}

/// The principal standard deviations (m, descending) of a 1 x 1 or 2 x 2 covariance.
pub fn principal_std(cov_k: &DMatrix<f64>) -> Vec<f64> {
    match cov_k.nrows() {
        1 => vec![cov_k[(0, 0)].max(0.0).sqrt()],
        _ => {
            let (a, b, d) = (cov_k[(0, 0)], 0.5 * (cov_k[(0, 1)] + cov_k[(1, 0)]), cov_k[(1, 1)]);
            let mean = 0.5 * (a + d);
            let half = (0.25 * (a - d) * (a - d) + b * b).sqrt();
            vec![(mean + half).max(0.0).sqrt(), (mean - half).max(0.0).sqrt()]
        }
    }
}

/// Probability that the error with covariance `cov_k` (the precision subspace's, 1 x 1 or 2 x 2,
/// m^2) lies within `clearance_m` (m): [`interval_probability`] or [`disc_probability`].
pub fn within_probability(cov_k: &DMatrix<f64>, clearance_m: f64) -> f64 {
    let s = principal_std(cov_k);
    match s.as_slice() {
        [s1] => interval_probability(*s1, clearance_m),
        [s1, s2, ..] => disc_probability([*s1, *s2], clearance_m),
        [] => 1.0,
    }
}

/// The clearance (m) within which the error with covariance `cov_k` lies with probability
/// `probability` (in (0, 1)), by bisection to [`CLEARANCE_RELATIVE_TOLERANCE`]; 0 for an error
/// that does not spread.
pub fn clearance_for_probability(cov_k: &DMatrix<f64>, probability: f64) -> f64 {
    let s = principal_std(cov_k);
    let major = s.first().copied().unwrap_or(0.0);
    if major <= 0.0 || !(probability > 0.0 && probability < 1.0) {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, SURE_DEVIATIONS * major);
    while hi - lo > CLEARANCE_RELATIVE_TOLERANCE * hi {
        let mid = 0.5 * (lo + hi);
        if within_probability(cov_k, mid) < probability {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The length (m) of a displacement's component in the precision subspace, `|B^T dp|`: the
/// error that a clearance must hold.
pub fn precision_error(displacement: &DVector<f64>, basis: &DMatrix<f64>) -> f64 {
    (basis.transpose() * displacement).norm()
}

/// The success probability of a predicted scatter, in a report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskSuccess {
    /// `"interval"` (a precision axis: `|e| <= clearance`) or `"disc"` (a precision plane).
    pub region: Region,
    /// Principal standard deviations of the error in the precision subspace, descending, m.
    pub precision_std_m: Vec<f64>,
    /// The task's clearance (`task.clearance_m`), m; `None` when the scenario gives none.
    pub clearance_m: Option<f64>,
    /// Probability that the error lies within it (absolute accuracy 1e-12); `None` without a
    /// clearance.
    pub probability: Option<f64>,
    /// The stated probability (`task.target_probability`).
    pub target_probability: f64,
    /// The clearance that gives it, m.
    pub clearance_for_target_m: f64,
}

/// The [`TaskSuccess`] of the output covariance `cov` (m^2) for the precision subspace `basis`.
pub fn task_success(
    cov: &DMatrix<f64>,
    basis: &DMatrix<f64>,
    clearance_m: Option<f64>,
    target_probability: f64,
) -> TaskSuccess {
    let cov_k = precision_covariance(cov, basis);
    TaskSuccess {
        region: if basis.ncols() == 1 { Region::Interval } else { Region::Disc },
        precision_std_m: principal_std(&cov_k),
        clearance_m,
        probability: clearance_m.map(|r| within_probability(&cov_k, r)),
        target_probability,
        clearance_for_target_m: clearance_for_probability(&cov_k, target_probability),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isotropic_disc_is_the_rayleigh_distribution() {
        for (s, r) in [(1.0f64, 0.3f64), (1.0, 1.0), (2e-4, 3e-4), (1e-3, 5e-3), (0.5, 0.05)] {
            let exact = 1.0 - (-r * r / (2.0 * s * s)).exp();
            let p = disc_probability([s, s], r);
            assert!((p - exact).abs() < 1e-12, "sigma {s} r {r}: {p} vs {exact}");
        }
    }

    #[test]
    fn interval_is_erf_and_a_flat_disc_tends_to_it() {
        // erf(1/sqrt 2) = 0.682689492137086 (the one-sigma rule), erf(2/sqrt 2) = 0.954499736103642.
        assert!((interval_probability(1.0, 1.0) - 0.682_689_492_137_086).abs() < 1e-14);
        assert!((interval_probability(2e-3, 4e-3) - 0.954_499_736_103_642).abs() < 1e-14);
        for r in [0.5, 1.0, 2.5] {
            let flat = disc_probability([1.0, 1e-9], r);
            assert!((flat - interval_probability(1.0, r)).abs() < 1e-8, "{r}: {flat}");
            assert_eq!(disc_probability([1.0, 0.0], r), interval_probability(1.0, r));
        }
    }

    /// Brute force: the density in polar coordinates on a fine midpoint grid.
    fn disc_brute_force(s1: f64, s2: f64, r: f64) -> f64 {
        let (nr, nt) = (2000, 2000);
        let mut sum = 0.0;
        for i in 0..nr {
            let rho = (i as f64 + 0.5) / nr as f64 * r;
            for j in 0..nt {
                let t = (j as f64 + 0.5) / nt as f64 * 2.0 * std::f64::consts::PI;
                let (x, y) = (rho * t.cos(), rho * t.sin());
                let pdf =
                    (-0.5 * (x * x / (s1 * s1) + y * y / (s2 * s2))).exp() / (2.0 * std::f64::consts::PI * s1 * s2);
                sum += pdf * rho;
            }
        }
        sum * (r / nr as f64) * (2.0 * std::f64::consts::PI / nt as f64)
    }

    #[test]
    fn anisotropic_disc_matches_a_brute_force_integral() {
        for (s1, s2, r) in [(1.0, 0.3, 0.8), (1.0, 0.1, 2.0), (3.0, 1.0, 1.5), (1.0, 0.05, 0.2)] {
            let p = disc_probability([s1, s2], r);
            let b = disc_brute_force(s1, s2, r);
            assert!((p - b).abs() < 1e-5, "{s1} {s2} {r}: {p} vs brute force {b}");
            // Order of the deviations does not matter.
            assert_eq!(p, disc_probability([s2, s1], r));
        }
    }

    #[test]
    fn a_rotated_covariance_gives_the_same_probability() {
        let (s1, s2, r) = (2.0e-3, 0.7e-3, 1.9e-3);
        let (c, s) = (0.6f64, 0.8f64);
        let rot = DMatrix::from_row_slice(2, 2, &[c, -s, s, c]);
        let diag = DMatrix::from_diagonal(&DVector::from_vec(vec![s1 * s1, s2 * s2]));
        let cov = &rot * diag * rot.transpose();
        assert!((within_probability(&cov, r) - disc_probability([s1, s2], r)).abs() < 1e-14);
    }

    #[test]
    fn the_clearance_for_a_probability_inverts_it() {
        // The isotropic disc inverts in closed form: r = sigma sqrt(-2 ln(1 - p)).
        let s = 1.5e-4;
        let cov = DMatrix::from_diagonal(&DVector::from_vec(vec![s * s, s * s]));
        for p in [0.1, 0.5, 0.9, 0.99] {
            let r = clearance_for_probability(&cov, p);
            let exact = s * (-2.0 * (1.0f64 - p).ln()).sqrt();
            assert!((r / exact - 1.0).abs() < 1e-9, "{p}: {r} vs {exact}");
        }
        // The 99 % half-width of an interval: 2.5758293035489 sigma.
        let cov1 = DMatrix::from_element(1, 1, s * s);
        let r = clearance_for_probability(&cov1, 0.99);
        assert!((r / (2.575_829_303_548_9 * s) - 1.0).abs() < 1e-9, "{r}");
        // An anisotropic disc: the probability at the found clearance is the one asked for.
        let cov2 = DMatrix::from_row_slice(2, 2, &[4e-6, 1e-6, 1e-6, 1e-6]);
        for p in [0.1, 0.5, 0.9] {
            let r = clearance_for_probability(&cov2, p);
            assert!((within_probability(&cov2, r) - p).abs() < 1e-9);
        }
    }

    #[test]
    fn edge_cases_are_finite() {
        assert_eq!(disc_probability([1.0, 1.0], 0.0), 0.0);
        assert_eq!(disc_probability([0.0, 0.0], 1e-3), 1.0);
        assert_eq!(disc_probability([1e-6, 1e-6], 1.0), 1.0);
        assert_eq!(interval_probability(0.0, 1e-3), 1.0);
        assert_eq!(clearance_for_probability(&DMatrix::zeros(2, 2), 0.99), 0.0);
        // Extreme anisotropy stays within [0, 1] and close to the axis formula.
        let p = disc_probability([1.0, 1e-15], 1.0);
        assert!((p - interval_probability(1.0, 1.0)).abs() < 1e-9, "{p}");
    }
}
