//! Grip forces for any number of contacts: the internal force that holds the object at rest with
//! the largest friction margin for a given grip force.
//!
//! At rest, eq. (5) with zero acceleration gives the contact forces (forces of the fingers on the
//! object, restricted coordinates, N)
//!
//! `f = f_p + E f_I`,  `f_p = W+ g_O`,
//!
//! for any internal force `f_I` (`W E = 0`). The paper fixes `f_I` (one squeeze per contact pair,
//! [`crate::grasp::internal_forces::InternalForces::nominal`]); with three or more contacts that
//! choice can leave a contact outside its friction cone while another `f_I` would hold the object.
//! This module chooses `f_I` by the second-order-cone program
//!
//! `max t  s.t.  sum_i f_n,i = G,   mu_i f_n,i - |f_t,i| >= t  (i = 1..n)`
//!
//! over `(f_I, t)`, with `f_n,i = a_i . f_i` and `f_t,i = (I - a_i a_i^T) f_i`, `a_i` the axis and
//! `mu_i` the coefficient of contact `i`'s friction cone restricted to the analysis subspace
//! ([`restricted_cone`](super::friction::restricted_cone); the full cone in space and for in-plane
//! normals in a plane). The cone constraints are the exact second-order cones of eq. (8), not a
//! polyhedral approximation.
//!
//! # Definitions
//! - **Grip force** `G` (N): the sum of the contacts' normal forces `sum_i f_n,i` of the whole
//!   contact force `f` (the part that carries the object's weight included). It is what a hand
//!   "squeezes with" and scales every margin: for `g_O = 0` the optimum is proportional to `G`.
//! - **Friction margin** of a contact (N): `mu_i f_n,i - |f_t,i|`, the same quantity as
//!   [`FrictionState::margin_n`](super::friction::FrictionState::margin_n); positive inside the
//!   cone. The program maximises the smallest margin, `t`.
//!
//! The margin is in newtons, not normalised by `f_n` (`mu - |f_t| / f_n`), for three reasons:
//! with the grip force fixed, newtons make the contacts comparable (a normalised margin would
//! favour a contact that carries almost no load, whose margin means little); the constraint
//! `|f_t| <= mu f_n - t` is then one second-order cone, jointly convex in `(f_I, t)`, so the optimum
//! is one SOCP solve (a normalised margin is only quasi-concave and needs a bisection); and it is
//! the margin every other part of the crate reports.
//!
//! Both `G` and the margins depend on `f` alone, and `{f_p + E f_I}` is the same affine set for
//! every basis `E` of `null(W)`: the optimal margin does not depend on the choice of basis (tested
//! with a random rotated basis), only the coordinates `f_I` do.
//!
//! The object is held at rest with grip force `G` iff the optimal `t* >= 0`; `t* < 0` means that no
//! internal force with that grip force puts every contact force in its cone (the caller reports an
//! infeasibility with `t*` and the worst contact).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::force_closure::dense_to_csc;
use super::friction::RestrictedCone;

/// How the nominal internal force `f_I0` at rest is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "rule", rename_all = "snake_case")]
pub enum InternalForceRule {
    /// The paper's: the same squeeze (`SystemModel::internal_force_n`, N) between every contact
    /// pair ([`crate::grasp::internal_forces::InternalForces::nominal`]).
    #[default]
    PairwiseSqueeze,
    /// The internal force of largest smallest friction margin for the grip force `grip_force_n`
    /// (N, the sum of the normal forces), by [`max_margin_internal_force`].
    MaxMargin {
        /// Grip force `G`, N (positive).
        grip_force_n: f64,
    },
}

/// The optimum of the grip-force program.
#[derive(Debug, Clone, PartialEq)]
pub struct GripOptimum {
    /// Grip force `G` asked for, N.
    pub grip_force_n: f64,
    /// Internal force `f_I` in the coordinates of the basis `E` given, N (per unit column of `E`).
    pub internal_force: DVector<f64>,
    /// Contact forces `f = f_p + E f_I`, restricted coordinates (d per contact), N.
    pub contact_forces: DVector<f64>,
    /// Normal force `f_n,i` of each contact along its restricted cone's axis, N.
    pub normal_forces_n: Vec<f64>,
    /// Friction margin `mu_i f_n,i - |f_t,i|` of each contact in its restricted cone, N,
    /// recomputed from `contact_forces` (not the solver's `t`).
    pub margins_n: Vec<f64>,
    /// The smallest margin (the optimal `t*`, recomputed), N.
    pub best_margin_n: f64,
    /// The contact with the smallest margin.
    pub worst_contact: usize,
}

impl GripOptimum {
    /// Whether the optimum holds the object at rest: every margin non-negative.
    pub fn holds(&self) -> bool {
        self.best_margin_n >= 0.0
    }
}

/// Why the grip-force program gave no optimum.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GripFailure {
    /// The inputs are not a program (non-finite data, bad dimensions, non-positive grip force).
    #[error("{0}")]
    BadInput(String),
    /// No internal force reaches the grip force: the internal forces exert no net normal force
    /// (the sum of normal forces is `achieved_n` for every `f_I`).
    #[error(
        "no internal force changes the sum of the normal forces (it is {achieved_n:.4} N for every internal force), so a grip force of {grip_force_n} N cannot be reached"
    )]
    GripUnreachable {
        /// Grip force asked for, N.
        grip_force_n: f64,
        /// The sum of the normal forces of `f_p`, N.
        achieved_n: f64,
    },
    /// The solver did not reach an optimum.
    #[error("the grip-force SOCP solver stopped: {0}")]
    Solver(String),
}

/// Relative size below which the internal forces' net normal force counts as zero.
const NET_NORMAL_TOLERANCE: f64 = 1e-12;

/// Friction margin `mu (a . f) - |(I - a a^T) f|` (N) and normal force `a . f` (N) of the force
/// `f` (restricted coordinates) in the restricted cone `cone`.
pub fn cone_margin(cone: &RestrictedCone, f: &DVector<f64>) -> (f64, f64) {
    let f_n = cone.axis.dot(f);
    let f_t = (f - &cone.axis * f_n).norm();
    (cone.mu() * f_n - f_t, f_n)
}

/// The internal force `f_I` that maximises the smallest friction margin for the grip force
/// `grip_force_n` (N), by the SOCP of the module documentation solved with Clarabel.
///
/// `particular` is `f_p = W+ g_O` (d n, N), `basis` an internal-force basis `E` (d n x n_I, any
/// basis of `null(W)`), `cones` the restricted friction cones (one per contact, d = axis length).
///
/// # Errors
/// [`GripFailure`]: bad input (checked before the solver, never a panic), a grip force the internal
/// forces cannot reach, or a solver that stopped without an optimum. A program whose optimum is
/// negative is *not* an error: see [`GripOptimum::holds`].
pub fn max_margin_internal_force(
    particular: &DVector<f64>,
    basis: &DMatrix<f64>,
    cones: &[RestrictedCone],
    grip_force_n: f64,
) -> Result<GripOptimum, GripFailure> {
    let n = cones.len();
    if n == 0 {
        return Err(GripFailure::BadInput("no contacts".into()));
    }
    let d = cones[0].axis.len();
    if cones.iter().any(|c| c.axis.len() != d) || particular.len() != d * n || basis.nrows() != d * n {
        return Err(GripFailure::BadInput(format!(
            "dimensions do not match: {n} cones of dimension {d}, f_p of length {}, E with {} rows",
            particular.len(),
            basis.nrows()
        )));
    }
    if !(grip_force_n.is_finite() && grip_force_n > 0.0) {
        return Err(GripFailure::BadInput(format!(
            "the grip force must be a positive number of N, got {grip_force_n}"
        )));
    }
    let finite = particular.iter().chain(basis.iter()).all(|v| v.is_finite())
        && cones.iter().all(|c| c.axis.iter().all(|v| v.is_finite()) && c.mu().is_finite() && c.mu() >= 0.0);
    if !finite {
        return Err(GripFailure::BadInput("the grip-force program has non-finite data".into()));
    }
    let n_i = basis.ncols();
    let nv = n_i + 1;
    let it = n_i;
    // The grip constraint `sum_i a_i . (f_p,i + E_i f_I) = G` as `c^T f_I = G - sum_i a_i . f_p,i`.
    let mut c = DVector::<f64>::zeros(n_i);
    let mut grip_p = 0.0;
    for (i, cone) in cones.iter().enumerate() {
        c += basis.rows(d * i, d).transpose() * &cone.axis;
        grip_p += cone.axis.dot(&particular.rows(d * i, d));
    }
    let scale = basis.amax().max(1.0);
    // Internal forces without a net normal force cannot set the grip force (and the grip row of
    // the program would vanish): refused, even in the measure-zero case where f_p happens to
    // have the grip force asked for.
    if c.norm() <= NET_NORMAL_TOLERANCE * scale * (n as f64) {
        return Err(GripFailure::GripUnreachable { grip_force_n, achieved_n: grip_p });
    }

    // Clarabel: min q'x s.t. A x + s = b, s in K, x = [f_I; t].
    let rows = 1 + n * (d + 1);
    let mut a = DMatrix::<f64>::zeros(rows, nv);
    let mut b = DVector::<f64>::zeros(rows);
    a.view_mut((0, 0), (1, n_i)).copy_from(&c.transpose());
    b[0] = grip_force_n - grip_p;
    let mut cone_specs = vec![SupportedConeT::ZeroConeT(1)];
    for (i, cone) in cones.iter().enumerate() {
        let r0 = 1 + i * (d + 1);
        let mu = cone.mu();
        let e_i = basis.rows(d * i, d);
        let f_p = particular.rows(d * i, d);
        let tangential = DMatrix::<f64>::identity(d, d) - &cone.axis * cone.axis.transpose();
        // s_0 = mu a.(f_p + E_i f_I) - t >= |s_1..d| = |P (f_p + E_i f_I)|.
        a.view_mut((r0, 0), (1, n_i)).copy_from(&(cone.axis.transpose() * e_i * -mu));
        a[(r0, it)] = 1.0;
        b[r0] = mu * cone.axis.dot(&f_p);
        a.view_mut((r0 + 1, 0), (d, n_i)).copy_from(&(-(&tangential * e_i)));
        b.rows_mut(r0 + 1, d).copy_from(&(&tangential * f_p));
        cone_specs.push(SupportedConeT::SecondOrderConeT(d + 1));
    }
    let p = CscMatrix::<f64>::zeros((nv, nv));
    let mut q = vec![0.0; nv];
    q[it] = -1.0;
    let settings = DefaultSettings::<f64> { verbose: false, ..DefaultSettings::default() };
    let mut solver = DefaultSolver::new(&p, &q, &dense_to_csc(&a), b.as_slice(), &cone_specs, settings)
        .map_err(|e| GripFailure::Solver(format!("the problem was rejected: {e}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            return Err(GripFailure::GripUnreachable { grip_force_n, achieved_n: grip_p });
        }
        status => return Err(GripFailure::Solver(format!("status {status:?}"))),
    }
    let x = &solver.solution.x;
    if x.len() != nv || !x.iter().all(|v| v.is_finite()) {
        return Err(GripFailure::Solver("no finite solution returned".into()));
    }
    let internal_force = DVector::from_column_slice(&x[..n_i]);
    Ok(optimum_of(particular, basis, cones, grip_force_n, internal_force))
}

/// The margins of `f = f_p + E f_I` for a given `f_I`.
fn optimum_of(
    particular: &DVector<f64>,
    basis: &DMatrix<f64>,
    cones: &[RestrictedCone],
    grip_force_n: f64,
    internal_force: DVector<f64>,
) -> GripOptimum {
    let d = cones[0].axis.len();
    let contact_forces = particular + basis * &internal_force;
    let (margins_n, normal_forces_n): (Vec<f64>, Vec<f64>) = cones
        .iter()
        .enumerate()
        .map(|(i, cone)| cone_margin(cone, &contact_forces.rows(d * i, d).into_owned()))
        .unzip();
    let (worst_contact, best_margin_n) = margins_n
        .iter()
        .copied()
        .enumerate()
        .fold((0, f64::INFINITY), |acc, (k, m)| if m < acc.1 { (k, m) } else { acc });
    GripOptimum {
        grip_force_n,
        internal_force,
        contact_forces,
        normal_forces_n,
        margins_n,
        best_margin_n,
        worst_contact,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::friction::{ContactFrame, restricted_cone};
    use crate::grasp::grasp_matrix::grasp_matrix;
    use crate::grasp::internal_forces::internal_force_basis;
    use crate::linalg;
    use crate::space::Restriction;
    use nalgebra::Vector3;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};

    /// A small grasp: contacts (hand frame, centre of mass at the origin), restriction, and a
    /// particular solution `f_p = W+ g` for the object wrench `g` (N, N m).
    struct Case {
        frames: Vec<ContactFrame>,
        restriction: Restriction,
        wrench: DVector<f64>,
    }

    impl Case {
        fn w(&self) -> DMatrix<f64> {
            let p: Vec<Vector3<f64>> = self.frames.iter().map(|c| c.position).collect();
            grasp_matrix(&p, &self.restriction)
        }
        fn cones(&self) -> Vec<RestrictedCone> {
            self.frames.iter().map(|c| restricted_cone(c, &self.restriction).unwrap()).collect()
        }
        fn particular(&self) -> DVector<f64> {
            linalg::pseudo_inverse(&self.w(), 1e-12).unwrap() * &self.wrench
        }
        fn basis(&self) -> DMatrix<f64> {
            let p: Vec<Vector3<f64>> = self.frames.iter().map(|c| c.position).collect();
            internal_force_basis(&self.w(), &p, &self.restriction).basis
        }
        fn solve(&self, g: f64) -> GripOptimum {
            max_margin_internal_force(&self.particular(), &self.basis(), &self.cones(), g).unwrap()
        }
    }

    /// Contacts on a circle of radius 3 cm (angles rad) with outward normals, in the x-y plane.
    fn circle(angles: &[f64], mu: f64) -> Vec<ContactFrame> {
        angles
            .iter()
            .map(|a| {
                let n = Vector3::new(a.cos(), a.sin(), 0.0);
                ContactFrame { position: n * 0.03, normal: n, mu }
            })
            .collect()
    }

    fn planar(angles: &[f64], mu: f64, wrench: [f64; 3]) -> Case {
        Case {
            frames: circle(angles, mu),
            restriction: Restriction::planar(),
            wrench: DVector::from_row_slice(&wrench),
        }
    }

    /// Three contacts on a box-like object in space, rotated by `r`, contacts tilted so the
    /// normals are not coplanar.
    fn spatial3(mu: f64, wrench: [f64; 6]) -> Case {
        let normals = [Vector3::new(1.0, 0.0, 0.2), Vector3::new(-0.5, 0.87, -0.1), Vector3::new(-0.5, -0.87, 0.3)];
        let frames = normals
            .iter()
            .map(|n| {
                let n = n.normalize();
                ContactFrame { position: n * 0.03 + Vector3::new(0.0, 0.0, 0.004), normal: n, mu }
            })
            .collect();
        Case { frames, restriction: Restriction::spatial(), wrench: DVector::from_row_slice(&wrench) }
    }

    /// The smallest margin of `f = f_p + N z` for the orthonormal null-space basis `N` (an
    /// independent route from the program's basis).
    fn min_margin(case: &Case, null: &DMatrix<f64>, z: &DVector<f64>) -> f64 {
        let f = case.particular() + null * z;
        let d = case.restriction.point_dim();
        case.cones()
            .iter()
            .enumerate()
            .map(|(i, c)| cone_margin(c, &f.rows(d * i, d).into_owned()).0)
            .fold(f64::INFINITY, f64::min)
    }

    /// Brute force over the affine set of internal forces with grip force `g`: a grid over its
    /// free coordinates, zoomed in around the best node 12 times. Every value it finds is
    /// achievable, so it can never beat the true optimum.
    fn brute_force(case: &Case, g: f64) -> f64 {
        let null = linalg::null_space(&case.w(), 1e-12).unwrap();
        let d = case.restriction.point_dim();
        let cones = case.cones();
        let fp = case.particular();
        let mut c = DVector::zeros(null.ncols());
        let mut gp = 0.0;
        for (i, cone) in cones.iter().enumerate() {
            c += null.rows(d * i, d).transpose() * &cone.axis;
            gp += cone.axis.dot(&fp.rows(d * i, d));
        }
        let z0 = &c * ((g - gp) / c.norm_squared());
        let free = linalg::null_space(&DMatrix::from_row_slice(1, c.len(), c.as_slice()), 1e-12).unwrap();
        let k = free.ncols();
        if k == 0 {
            return min_margin(case, &null, &z0);
        }
        assert!(k <= 2, "brute force is for one or two free coordinates");
        let steps = 40i32;
        let mut centre = DVector::<f64>::zeros(k);
        let mut half = 4.0 * g;
        let mut best = f64::NEG_INFINITY;
        for _ in 0..12 {
            let mut best_at = centre.clone();
            let nodes: Vec<f64> = (-steps..=steps).map(|s| s as f64 / steps as f64 * half).collect();
            let grid: Vec<DVector<f64>> = if k == 1 {
                nodes.iter().map(|&u| &centre + DVector::from_element(1, u)).collect()
            } else {
                nodes
                    .iter()
                    .flat_map(|&u| nodes.iter().map(move |&v| (u, v)))
                    .map(|(u, v)| &centre + DVector::from_row_slice(&[u, v]))
                    .collect()
            };
            for w in grid {
                let m = min_margin(case, &null, &(&z0 + &free * &w));
                if m > best {
                    best = m;
                    best_at = w;
                }
            }
            centre = best_at;
            half /= 5.0;
        }
        best
    }

    fn check_against_brute_force(case: &Case, g: f64) {
        let opt = case.solve(g);
        let bf = brute_force(case, g);
        // Grip force reached.
        let total: f64 = opt.normal_forces_n.iter().sum();
        assert!((total - g).abs() < 1e-7 * g, "grip {total} vs {g}");
        // Both values are achievable; neither may beat the other by more than the solver's and the
        // grid's resolution.
        eprintln!("optimum {:.9} N, brute force {:.9} N", opt.best_margin_n, bf);
        assert!((opt.best_margin_n - bf).abs() < 1e-6 * g, "optimum {} vs brute force {bf}", opt.best_margin_n);
    }

    #[test]
    fn two_planar_contacts_match_brute_force() {
        // n_I = 1: the grip force fixes f_I; with a weight on the object.
        check_against_brute_force(&planar(&[0.1, 3.3], 0.5, [0.0, -0.5, 0.0]), 10.0);
    }

    #[test]
    fn three_planar_contacts_match_brute_force() {
        check_against_brute_force(&planar(&[0.0, 1.9, 4.0], 0.4, [0.3, -1.0, 0.01]), 12.0);
        check_against_brute_force(&planar(&[0.3, 2.0, 3.5], 0.8, [0.0, 0.0, 0.0]), 5.0);
    }

    #[test]
    fn three_spatial_contacts_match_brute_force() {
        check_against_brute_force(&spatial3(0.5, [0.0, 0.0, -1.5, 0.0, 0.01, 0.0]), 15.0);
    }

    #[test]
    fn margin_is_invariant_under_a_change_of_null_space_basis() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for case in [planar(&[0.0, 1.9, 4.0], 0.4, [0.3, -1.0, 0.01]), spatial3(0.5, [0.2, 0.0, -1.5, 0.0, 0.01, 0.0])]
        {
            let e = case.basis();
            let base = case.solve(10.0);
            // A random orthogonal mixing (QR of a random matrix), scaled: another basis of null(W).
            let k = e.ncols();
            let r = DMatrix::from_fn(k, k, |_, _| rng.random_range(-1.0..1.0));
            let q = r.qr().q() * 3.7;
            let rotated = &e * &q;
            assert!((case.w() * &rotated).amax() < 1e-12);
            let other = max_margin_internal_force(&case.particular(), &rotated, &case.cones(), 10.0).unwrap();
            assert!(
                (base.best_margin_n - other.best_margin_n).abs() < 1e-7,
                "{} vs {}",
                base.best_margin_n,
                other.best_margin_n
            );
            // The coordinates change with the basis, the forces do not (the optimum is unique here
            // up to the solver's tolerance, the worst contacts being active).
            assert!((&base.contact_forces - &other.contact_forces).amax() < 1e-5);
            let back = q.clone().try_inverse().unwrap() * &base.internal_force;
            assert!((back - &other.internal_force).amax() < 1e-5);
        }
    }

    #[test]
    fn optimum_lies_in_the_cones_with_the_reported_margins() {
        let case = spatial3(0.6, [0.0, 0.0, -2.0, 0.0, 0.0, 0.0]);
        let opt = case.solve(20.0);
        assert!(opt.holds());
        // Independent check of the cone constraints with the spatial friction state of eq. (8).
        for (i, frame) in case.frames.iter().enumerate() {
            let f = opt.contact_forces.fixed_rows::<3>(3 * i).into_owned();
            let s = crate::grasp::friction::friction_state(frame, &f);
            assert!(s.inside, "contact {i}: {s:?}");
            assert!((s.margin_n - opt.margins_n[i]).abs() < 1e-12);
            assert!(s.margin_n >= opt.best_margin_n - 1e-12);
        }
        // Equilibrium: W f = g.
        assert!((case.w() * &opt.contact_forces - &case.wrench).amax() < 1e-9);
        // Without a load the optimum scales with the grip force.
        let free = spatial3(0.6, [0.0; 6]);
        let (a, b) = (free.solve(5.0), free.solve(15.0));
        assert!((3.0 * a.best_margin_n - b.best_margin_n).abs() < 1e-6, "{} {}", a.best_margin_n, b.best_margin_n);
    }

    #[test]
    fn max_margin_holds_where_the_pairwise_squeeze_slips() {
        // Three uneven contacts: the equal squeeze of every pair puts contact 0's force far off
        // its normal.
        let case = planar(&[0.0, 1.2, 2.6], 0.5, [0.0, 0.0, 0.0]);
        let p: Vec<Vector3<f64>> = case.frames.iter().map(|c| c.position).collect();
        let e = internal_force_basis(&case.w(), &p, &case.restriction);
        let nominal = e.nominal(&p, &case.restriction, 10.0);
        let f = &e.basis * &nominal;
        let cones = case.cones();
        let worst =
            (0..3).map(|i| cone_margin(&cones[i], &f.rows(2 * i, 2).into_owned()).0).fold(f64::INFINITY, f64::min);
        let grip: f64 = (0..3).map(|i| cone_margin(&cones[i], &f.rows(2 * i, 2).into_owned()).1).sum();
        assert!(worst < 0.0, "the pairwise squeeze should slip here, margin {worst}");
        let opt = case.solve(grip);
        assert!(opt.holds() && opt.best_margin_n > 0.1, "max margin {}", opt.best_margin_n);
    }

    #[test]
    fn too_little_friction_cannot_hold() {
        // The same uneven contacts with mu = 0.05: the best internal force still slips, with a
        // negative optimum that grows in magnitude with the grip force.
        let case = planar(&[0.0, 1.2, 2.6], 0.05, [0.0, 0.0, 0.0]);
        let a = case.solve(10.0);
        assert!(!a.holds() && a.best_margin_n < -0.01, "{}", a.best_margin_n);
        assert!(brute_force(&case, 10.0) <= a.best_margin_n + 1e-6);
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let case = planar(&[0.0, 1.9, 4.0], 0.4, [0.0, 0.0, 0.0]);
        let (fp, e, cones) = (case.particular(), case.basis(), case.cones());
        let bad = |r: Result<GripOptimum, GripFailure>| matches!(r, Err(GripFailure::BadInput(_)));
        assert!(bad(max_margin_internal_force(&fp, &e, &cones, 0.0)));
        assert!(bad(max_margin_internal_force(&fp, &e, &cones, f64::NAN)));
        assert!(bad(max_margin_internal_force(&fp, &e, &[], 1.0)));
        assert!(bad(max_margin_internal_force(&fp.rows(0, 4).into_owned(), &e, &cones, 1.0)));
        let mut nan = fp.clone();
        nan[2] = f64::NAN;
        assert!(bad(max_margin_internal_force(&nan, &e, &cones, 1.0)));
        // A basis whose forces exert no net normal force cannot reach the grip force: tangential
        // pairs only (each column pushes contact 0 along its tangent).
        let tangent_only = DMatrix::from_fn(6, 1, |r, _| if r == 1 { 1.0 } else { 0.0 });
        assert!(matches!(
            max_margin_internal_force(&fp, &tangent_only, &cones, 1.0),
            Err(GripFailure::GripUnreachable { .. })
        ));
        // A huge but finite problem: whatever the solver says, no panic and no NaN in an optimum.
        let huge = &e * 1e300;
        if let Ok(o) = max_margin_internal_force(&fp, &huge, &cones, 1.0) {
            assert!(o.best_margin_n.is_finite());
        }
    }
}
