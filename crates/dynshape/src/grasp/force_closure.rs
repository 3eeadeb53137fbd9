//! Force closure of frictional point-contact grasps: the premise of the paper's Section II ("the
//! robot hand can exert arbitrary internal forces which satisfy the friction constraint (8)").
//!
//! Two tests:
//! - [`two_finger_planar`]: the exact geometric test for two contacts in a plane (Nguyen 1988):
//!   closure iff the segment between the contacts lies strictly inside both friction cones.
//! - [`force_closure_socp`]: the general test (Murray, Li & Sastry 1994, Prop. 5.2): closure iff the
//!   restricted grasp matrix `W` has full row rank and some internal force (`W f = 0`) lies strictly
//!   inside every friction cone, decided by a second-order-cone program solved with Clarabel.
//!
//! [`force_closure`] picks the exact test when it applies. Friction cones are those of
//! [`restricted_cone`] (the spatial cone intersected with the plane of motion when planar).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector, Vector3};
use serde::Serialize;

use super::friction::{ContactFrame, RestrictedCone, restricted_cone};
use super::grasp_matrix::{grasp_matrix, grasp_rank};
use crate::space::Restriction;

/// Name of the exact planar two-contact method in [`ForceClosure::method`].
pub const METHOD_TWO_FINGER_PLANAR: &str = "two_finger_planar_exact";
/// Name of the second-order-cone method in [`ForceClosure::method`].
pub const METHOD_SOCP: &str = "socp";

/// Threshold on the SOCP's optimal margin `t*` (dimensionless: the normal forces sum to 1) above
/// which the grasp is force closure. It sits above Clarabel's 1e-8 feasibility tolerance: a
/// smaller `t*` is the solver's rounding of a zero margin. With 1e-9, 12 contact sets of
/// trifinger_peg's plan space with t* = 1.0e-9 to 1.4e-9 passed, each with a friction cone that
/// meets the contacts' plane only at its apex (no internal force strictly inside it; the exact
/// test [`three_contact_margin`] rejects them).
pub const SOCP_MARGIN_TOLERANCE: f64 = 1e-7;

/// The verdict of a force-closure test.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ForceClosure {
    /// Whether the grasp is force closure.
    pub force_closure: bool,
    /// Which test decided: [`METHOD_TWO_FINGER_PLANAR`] or [`METHOD_SOCP`].
    pub method: String,
    /// The method's own measure of how far inside closure the grasp is (positive iff closure):
    /// - `two_finger_planar_exact`: the smallest, over the two contacts, of the cone half-angle
    ///   minus the angle between the contact-to-contact segment and the cone axis, rad.
    /// - `socp`: the optimal `t*` of `max t` s.t. `W f = 0`, `mu_i f_n,i - |f_t,i| >= t`,
    ///   `sum_i f_n,i = 1`, `t <= 1`: the friction margin of the best internal force whose normal
    ///   components sum to one (dimensionless, a fraction of the total normal force).
    ///
    /// Zero when the test could not be carried out (see `reason`) or, for `socp`, when no internal
    /// force has a positive total normal force (the program is infeasible).
    pub margin: f64,
    /// Why the grasp is not force closure (or why the test could not decide); `None` when it is.
    pub reason: Option<String>,
}

impl ForceClosure {
    fn closure(method: &str, margin: f64) -> Self {
        ForceClosure { force_closure: true, method: method.to_owned(), margin, reason: None }
    }

    fn not_closure(method: &str, margin: f64, reason: impl Into<String>) -> Self {
        ForceClosure { force_closure: false, method: method.to_owned(), margin, reason: Some(reason.into()) }
    }
}

/// Force closure of `contacts` on an object with centre of mass `centre_of_mass` (hand frame, m)
/// under `restriction`: the exact test [`two_finger_planar`] for two contacts in a plane, the SOCP
/// [`force_closure_socp`] otherwise.
pub fn force_closure(
    contacts: &[ContactFrame],
    centre_of_mass: &Vector3<f64>,
    restriction: &Restriction,
) -> ForceClosure {
    match contacts {
        [c1, c2] if restriction.point_dim() == 2 => two_finger_planar(c1, c2, restriction),
        _ => force_closure_socp(contacts, centre_of_mass, restriction),
    }
}

/// Exact force-closure test for two frictional point contacts in the plane of `restriction`
/// (Nguyen 1988): closure iff the direction `c2 - c1` lies strictly inside the friction cone at
/// `c1` and `c1 - c2` strictly inside the one at `c2`, using in-plane components. The margin is the
/// smaller of the two angular margins (half-angle minus angle to the axis), rad. A spatial
/// restriction, coincident contacts or an empty in-plane cone give `force_closure: false` with a
/// reason.
pub fn two_finger_planar(c1: &ContactFrame, c2: &ContactFrame, restriction: &Restriction) -> ForceClosure {
    let method = METHOD_TWO_FINGER_PLANAR;
    if restriction.point_dim() != 2 {
        return ForceClosure::not_closure(method, 0.0, "the exact two-finger test needs a planar restriction");
    }
    if let Some(reason) = invalid_contacts(&[c1.clone(), c2.clone()]) {
        return ForceClosure::not_closure(method, 0.0, reason);
    }
    let d = restriction.restrict_point(&(c2.position - c1.position));
    if d.norm() <= 1e-12 {
        return ForceClosure::not_closure(method, 0.0, "the two contacts coincide in the plane");
    }
    let mut margin = f64::INFINITY;
    let mut worst = 0;
    for (k, (contact, dir)) in [(c1, d.clone()), (c2, -d)].into_iter().enumerate() {
        let Some(cone) = restricted_cone(contact, restriction) else {
            return ForceClosure::not_closure(method, 0.0, empty_cone_reason(k));
        };
        let cross = cone.axis[0] * dir[1] - cone.axis[1] * dir[0];
        let angle = cross.abs().atan2(cone.axis.dot(&dir));
        let m = cone.half_angle - angle;
        if m < margin {
            margin = m;
            worst = k;
        }
    }
    if margin > 0.0 {
        ForceClosure::closure(method, margin)
    } else {
        ForceClosure::not_closure(
            method,
            margin,
            format!(
                "the segment between the contacts leaves the friction cone of contact {worst} by {:.3e} rad",
                -margin
            ),
        )
    }
}

/// General force-closure test for frictional point contacts (Murray, Li & Sastry, Prop. 5.2):
/// closure iff the restricted grasp matrix `W` (m x d n, from [`grasp_matrix`] with
/// `rho_i = position_i - centre_of_mass`) has rank m and the second-order-cone program
///
/// `max t  s.t.  W f = 0,  (mu_i f_n,i - t, f_t,i) in SOC,  sum_i f_n,i = 1,  t <= 1`
///
/// has `t* >` [`SOCP_MARGIN_TOLERANCE`]. `f` (d per contact, `restriction.point_basis`
/// coordinates) are the forces on the object; `f_n,i` and `f_t,i` are their components along and
/// across the axis of the restricted cone (see [`restricted_cone`]), `mu_i` its coefficient. The
/// margin is `t*`. Rank deficiency, an infeasible program, bad input and solver failures are
/// reported in `reason`; this function does not panic.
pub fn force_closure_socp(
    contacts: &[ContactFrame],
    centre_of_mass: &Vector3<f64>,
    restriction: &Restriction,
) -> ForceClosure {
    let method = METHOD_SOCP;
    if contacts.is_empty() {
        return ForceClosure::not_closure(method, 0.0, "no contacts");
    }
    if let Some(reason) = invalid_contacts(contacts) {
        return ForceClosure::not_closure(method, 0.0, reason);
    }
    if !centre_of_mass.iter().all(|v| v.is_finite()) {
        return ForceClosure::not_closure(method, 0.0, "the centre of mass is not finite");
    }
    let mut cones = Vec::with_capacity(contacts.len());
    for (k, c) in contacts.iter().enumerate() {
        match restricted_cone(c, restriction) {
            Some(cone) => cones.push(cone),
            None => return ForceClosure::not_closure(method, 0.0, empty_cone_reason(k)),
        }
    }
    let rho: Vec<Vector3<f64>> = contacts.iter().map(|c| c.position - centre_of_mass).collect();
    let w = grasp_matrix(&rho, restriction);
    let m = w.nrows();
    let rank = grasp_rank(&w);

    let t = match solve_internal_force_socp(&w, &cones) {
        Ok(SocpOutcome::Optimal(t)) => t,
        Ok(SocpOutcome::Infeasible) => {
            let reason = if rank < m {
                format!("grasp matrix has rank {rank} < {m}")
            } else {
                "no internal force pushes with a positive total normal force".to_owned()
            };
            return ForceClosure::not_closure(method, 0.0, reason);
        }
        Err(reason) => {
            let reason = if rank < m { format!("grasp matrix has rank {rank} < {m}; {reason}") } else { reason };
            return ForceClosure::not_closure(method, 0.0, reason);
        }
    };
    if rank < m {
        ForceClosure::not_closure(method, t, format!("grasp matrix has rank {rank} < {m}"))
    } else if t > SOCP_MARGIN_TOLERANCE {
        ForceClosure::closure(method, t)
    } else {
        ForceClosure::not_closure(
            method,
            t,
            format!("no internal force lies strictly inside every friction cone (best margin {t:.3e})"),
        )
    }
}

/// What the internal-force SOCP found.
enum SocpOutcome {
    /// Solved: the optimal margin `t*`.
    Optimal(f64),
    /// No internal force with `sum f_n = 1` exists.
    Infeasible,
}

/// Solve `max t` s.t. `W f = 0`, `sum a_i . f_i = 1`, `t <= 1`,
/// `(mu_i a_i . f_i - t, (I - a_i a_i^T) f_i) in SOC(d + 1)` with Clarabel
/// (`min 0.5 x'Px + q'x`, `A x + s = b`, `s in K`), variables `x = [f_1; ...; f_n; t]`.
fn solve_internal_force_socp(w: &DMatrix<f64>, cones: &[RestrictedCone]) -> Result<SocpOutcome, String> {
    let m = w.nrows();
    let n = cones.len();
    let d = w.ncols() / n.max(1);
    let nv = n * d + 1;
    let it = nv - 1;
    let rows = m + 1 + 1 + n * (d + 1);
    let mut a = DMatrix::<f64>::zeros(rows, nv);
    let mut b = DVector::<f64>::zeros(rows);

    // W f = 0, each row scaled to unit norm (the equation is homogeneous, so this only balances
    // force rows, N, against moment rows, N m).
    for r in 0..m {
        let row = w.row(r);
        let norm = row.norm();
        if norm > 0.0 {
            a.view_mut((r, 0), (1, n * d)).copy_from(&(row / norm));
        }
    }
    // sum_i f_n,i = 1.
    for (i, cone) in cones.iter().enumerate() {
        a.view_mut((m, i * d), (1, d)).copy_from(&cone.axis.transpose());
    }
    b[m] = 1.0;
    // t <= 1.
    a[(m + 1, it)] = 1.0;
    b[m + 1] = 1.0;
    // Friction cones.
    let mut cone_specs = vec![SupportedConeT::ZeroConeT(m + 1), SupportedConeT::NonnegativeConeT(1)];
    for (i, cone) in cones.iter().enumerate() {
        let r0 = m + 2 + i * (d + 1);
        let mu = cone.mu();
        a.view_mut((r0, i * d), (1, d)).copy_from(&(cone.axis.transpose() * -mu));
        a[(r0, it)] = 1.0;
        let tangential = DMatrix::<f64>::identity(d, d) - &cone.axis * cone.axis.transpose();
        a.view_mut((r0 + 1, i * d), (d, d)).copy_from(&(-tangential));
        cone_specs.push(SupportedConeT::SecondOrderConeT(d + 1));
    }
    if !a.iter().chain(b.iter()).all(|v| v.is_finite()) {
        return Err("the force-closure program has non-finite data".to_owned());
    }

    let p = CscMatrix::<f64>::zeros((nv, nv));
    let mut q = vec![0.0; nv];
    q[it] = -1.0;
    let settings = DefaultSettings::<f64> { verbose: false, ..DefaultSettings::default() };
    let mut solver = DefaultSolver::new(&p, &q, &dense_to_csc(&a), b.as_slice(), &cone_specs, settings)
        .map_err(|e| format!("the SOCP solver rejected the problem: {e}"))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => solver
            .solution
            .x
            .get(it)
            .copied()
            .filter(|t| t.is_finite())
            .map(SocpOutcome::Optimal)
            .ok_or_else(|| "the SOCP solver returned no finite margin".to_owned()),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => Ok(SocpOutcome::Infeasible),
        status => Err(format!("the SOCP solver stopped with status {status:?}")),
    }
}

/// Half-width of the band about zero in which [`three_contact_margin`] leaves the verdict to the
/// cone program (rounding and the SOCP's own tolerance decide there, not geometry).
pub const THREE_CONTACT_BAND: f64 = 1e-6;

/// The exact force-closure margin of three frictional point contacts in space, without a cone
/// program: positive iff the contacts are force closure (Murray, Li & Sastry, Prop. 5.2), up to
/// rounding. `None` when the contacts are (nearly) collinear, a contact's cone (nearly) touches
/// the contacts' plane only along its rim, or the data are degenerate: then decide by the SOCP.
///
/// Why it is exact: with the contacts `p_i` not collinear the grasp matrix has rank 6 and its
/// null space (the internal forces) is 3-dimensional, spanned by the three pairwise squeezes
/// `f_i = a_ij (p_j - p_i)`, `f_j = -a_ij (p_j - p_i)`. Every internal force therefore lies in
/// the contacts' plane, where each spatial friction cone (axis `-n_i`, half-angle `atan(mu_i)`)
/// meets the plane in a wedge of half-angle `beta_i`, `cos(beta_i) = cos(atan(mu_i)) / cos(phi_i)`
/// (`phi_i` the tilt of `-n_i` out of the plane; no wedge once `phi_i >= atan(mu_i)`). Strictly
/// inside the cone and in the plane is strictly inside the wedge: two linear inequalities per
/// contact on the squeezes `a = (a_01, a_02, a_12)`, six rows `g_k . a > 0`. With the rows of unit
/// length the margin is `max_{|a| = 1} min_k g_k . a`, which is the distance from the origin to the
/// convex hull of the rows when positive (Gordan's alternative); its maximiser is the nearest
/// point of the hull, the projection of the origin onto the affine hull of one, two or three rows,
/// so trying those 41 directions finds it. The margin is dimensionless.
pub fn three_contact_margin(contacts: &[ContactFrame]) -> Option<f64> {
    let [c0, c1, c2] = contacts else { return None };
    let p = [c0.position, c1.position, c2.position];
    if invalid_contacts(contacts).is_some() {
        return None;
    }
    let edge = |i: usize, j: usize| p[j] - p[i];
    let (d01, d02, d12) = (edge(0, 1), edge(0, 2), edge(1, 2));
    let longest = d01.norm_squared().max(d02.norm_squared()).max(d12.norm_squared());
    let cross = d01.cross(&d02);
    if longest <= 0.0 || cross.norm() <= 1e-6 * longest {
        return None;
    }
    let plane = cross.normalize();
    let (u01, u02, u12) = (d01.normalize(), d02.normalize(), d12.normalize());
    let mut rows: Vec<Vector3<f64>> = Vec::with_capacity(6);
    for (i, c) in contacts.iter().enumerate() {
        let axis = -c.normal.normalize();
        let in_plane = axis - plane * axis.dot(&plane);
        let cos_tilt = in_plane.norm();
        let cos_half = 1.0 / (1.0 + c.mu * c.mu).sqrt();
        // Wedge emptiness: the cone meets the plane only at the origin when cos_tilt < cos_half.
        let open = cos_tilt - cos_half;
        if open.abs() <= THREE_CONTACT_BAND {
            return None;
        }
        if open < 0.0 {
            return Some(open);
        }
        let cos_beta = (cos_half / cos_tilt).min(1.0);
        let sin_beta = (1.0 - cos_beta * cos_beta).max(0.0).sqrt();
        let u = in_plane / cos_tilt;
        let w = plane.cross(&u);
        for g in [u * sin_beta - w * cos_beta, u * sin_beta + w * cos_beta] {
            // f_i as a function of the squeezes: contact 0 gets +a01 u01 + a02 u02, contact 1
            // -a01 u01 + a12 u12, contact 2 -a02 u02 - a12 u12.
            let row = match i {
                0 => Vector3::new(g.dot(&u01), g.dot(&u02), 0.0),
                1 => Vector3::new(-g.dot(&u01), 0.0, g.dot(&u12)),
                _ => Vector3::new(0.0, -g.dot(&u02), -g.dot(&u12)),
            };
            let len = row.norm();
            if len <= 1e-9 {
                return None;
            }
            rows.push(row / len);
        }
    }
    let margin_of = |x: Vector3<f64>| -> Option<f64> {
        let len = x.norm();
        (len > 1e-12).then(|| rows.iter().map(|r| r.dot(&(x / len))).fold(f64::INFINITY, f64::min))
    };
    let mut best = f64::NEG_INFINITY;
    let k = rows.len();
    for i in 0..k {
        best = best.max(margin_of(rows[i]).unwrap_or(f64::NEG_INFINITY));
        for j in i + 1..k {
            let e = rows[j] - rows[i];
            let ee = e.norm_squared();
            if ee > 1e-24 {
                let x = rows[i] - e * (rows[i].dot(&e) / ee);
                best = best.max(margin_of(x).unwrap_or(f64::NEG_INFINITY));
            }
            for l in j + 1..k {
                let nn = e.cross(&(rows[l] - rows[i]));
                let n2 = nn.norm_squared();
                if n2 > 1e-24 {
                    let x = nn * (rows[i].dot(&nn) / n2);
                    best = best.max(margin_of(x).unwrap_or(f64::NEG_INFINITY));
                }
            }
        }
    }
    best.is_finite().then_some(best)
}

/// A dense matrix in Clarabel's compressed-sparse-column form (exact zeros dropped).
pub(crate) fn dense_to_csc(a: &DMatrix<f64>) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(a.ncols() + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..a.ncols() {
        for (i, &v) in a.column(j).iter().enumerate() {
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(a.nrows(), a.ncols(), colptr, rowval, nzval)
}

/// A reason when some contact has non-finite data, a zero normal or a negative friction
/// coefficient.
fn invalid_contacts(contacts: &[ContactFrame]) -> Option<String> {
    contacts.iter().enumerate().find_map(|(k, c)| {
        let finite = c.position.iter().chain(c.normal.iter()).all(|v| v.is_finite()) && c.mu.is_finite();
        if !finite {
            Some(format!("contact {k} has non-finite data"))
        } else if c.normal.norm() == 0.0 {
            Some(format!("contact {k} has a zero normal"))
        } else if c.mu < 0.0 {
            Some(format!("contact {k} has a negative friction coefficient {}", c.mu))
        } else {
            None
        }
    })
}

fn empty_cone_reason(k: usize) -> String {
    format!(
        "the friction cone of contact {k} holds no pushing direction in the plane of motion (normal too far out of the plane)"
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::from_rpy;
    use nalgebra::Matrix3;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};
    use std::f64::consts::{PI, TAU};

    fn rng(seed: u64) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(seed)
    }

    fn random_rotation(rng: &mut ChaCha8Rng) -> Matrix3<f64> {
        from_rpy(&Vector3::new(rng.random_range(-PI..PI), rng.random_range(-PI..PI), rng.random_range(-PI..PI)))
    }

    /// A contact on a circle of radius `r` about the origin in the x-y plane, outward normal.
    fn on_circle(r: f64, angle: f64, mu: f64) -> ContactFrame {
        let n = Vector3::new(angle.cos(), angle.sin(), 0.0);
        ContactFrame { position: n * r, normal: n, mu }
    }

    /// A random contact on the boundary of a box `[-a, a] x [-b, b]` in the x-y plane.
    fn on_box(rng: &mut ChaCha8Rng, a: f64, b: f64, mu: f64) -> ContactFrame {
        let side: u32 = rng.random_range(0..4);
        let s: f64 = rng.random_range(-1.0..1.0);
        let (position, normal) = match side {
            0 => (Vector3::new(a, s * b, 0.0), Vector3::x()),
            1 => (Vector3::new(-a, s * b, 0.0), -Vector3::x()),
            2 => (Vector3::new(s * a, b, 0.0), Vector3::y()),
            _ => (Vector3::new(s * a, -b, 0.0), -Vector3::y()),
        };
        ContactFrame { position, normal, mu }
    }

    /// A contact on a sphere of radius `r` about the origin, outward normal along unit `dir`.
    fn on_sphere(r: f64, dir: Vector3<f64>, mu: f64) -> ContactFrame {
        let n = dir.normalize();
        ContactFrame { position: n * r, normal: n, mu }
    }

    fn rotated(c: &ContactFrame, r: &Matrix3<f64>) -> ContactFrame {
        ContactFrame { position: r * c.position, normal: r * c.normal, mu: c.mu }
    }

    /// Random planar two-contact grasps, on a circle and on a box, with a random centre of mass.
    fn random_planar_pairs(seed: u64, count: usize) -> Vec<([ContactFrame; 2], Vector3<f64>)> {
        let mut rng = rng(seed);
        (0..count)
            .map(|k| {
                let mu1 = rng.random_range(0.0..1.0);
                let mu2 = rng.random_range(0.0..1.0);
                let pair = if k % 2 == 0 {
                    let r = rng.random_range(0.01..0.05);
                    [on_circle(r, rng.random_range(0.0..TAU), mu1), on_circle(r, rng.random_range(0.0..TAU), mu2)]
                } else {
                    let a = rng.random_range(0.01..0.05);
                    let b = rng.random_range(0.01..0.05);
                    [on_box(&mut rng, a, b, mu1), on_box(&mut rng, a, b, mu2)]
                };
                let com = Vector3::new(rng.random_range(-0.01..0.01), rng.random_range(-0.01..0.01), 0.0);
                (pair, com)
            })
            .collect()
    }

    #[test]
    fn exact_and_socp_agree_on_random_planar_pairs() {
        let planar = Restriction::planar();
        let mut checked = 0;
        let mut closures = 0;
        for ([c1, c2], com) in random_planar_pairs(7, 600) {
            let exact = two_finger_planar(&c1, &c2, &planar);
            if exact.margin.abs() < 1e-6 {
                continue;
            }
            let socp = force_closure_socp(&[c1.clone(), c2.clone()], &com, &planar);
            assert_eq!(exact.force_closure, socp.force_closure, "exact {exact:?} socp {socp:?} for {c1:?} {c2:?}");
            checked += 1;
            closures += exact.force_closure as usize;
        }
        // Both verdicts occur often enough for the comparison to mean something.
        assert!(checked > 500, "checked {checked}");
        assert!(closures > 50 && closures < checked - 50, "closures {closures}");
    }

    #[test]
    fn antipodal_box_contacts_are_closure_same_side_are_not() {
        let planar = Restriction::planar();
        let com = Vector3::zeros();
        let left = ContactFrame { position: Vector3::new(-0.03, 0.005, 0.0), normal: -Vector3::x(), mu: 0.5 };
        let right = ContactFrame { position: Vector3::new(0.03, 0.004, 0.0), normal: Vector3::x(), mu: 0.5 };
        let right_low = ContactFrame { position: Vector3::new(0.03, -0.01, 0.0), ..right.clone() };
        let antipodal = [left.clone(), right.clone()];
        let same_side = [right.clone(), right_low];
        for fc in [
            two_finger_planar(&antipodal[0], &antipodal[1], &planar),
            force_closure_socp(&antipodal, &com, &planar),
            force_closure(&antipodal, &com, &planar),
        ] {
            assert!(fc.force_closure && fc.margin > 0.0 && fc.reason.is_none(), "{fc:?}");
        }
        for fc in
            [two_finger_planar(&same_side[0], &same_side[1], &planar), force_closure_socp(&same_side, &com, &planar)]
        {
            assert!(!fc.force_closure && fc.reason.is_some(), "{fc:?}");
        }
        // The exact margin of the antipodal pair: atan(mu) minus the tilt of the segment.
        let tilt = (0.001f64 / 0.06).atan();
        let exact = two_finger_planar(&left, &right, &planar);
        assert!((exact.margin - (0.5f64.atan() - tilt)).abs() < 1e-12);
        assert_eq!(exact.method, METHOD_TWO_FINGER_PLANAR);
        assert_eq!(force_closure(&antipodal, &com, &planar).method, METHOD_TWO_FINGER_PLANAR);
    }

    #[test]
    fn frictionless_two_fingers_are_never_closure() {
        let planar = Restriction::planar();
        let com = Vector3::zeros();
        let mut pairs = random_planar_pairs(11, 100);
        // Exactly antipodal, the best case.
        pairs.push(([on_circle(0.03, 0.3, 0.0), on_circle(0.03, 0.3 + PI, 0.0)], com));
        for ([mut c1, mut c2], com) in pairs {
            c1.mu = 0.0;
            c2.mu = 0.0;
            let exact = two_finger_planar(&c1, &c2, &planar);
            let socp = force_closure_socp(&[c1, c2], &com, &planar);
            assert!(!exact.force_closure, "{exact:?}");
            assert!(!socp.force_closure, "{socp:?}");
        }
    }

    #[test]
    fn three_equatorial_contacts_on_a_sphere_are_closure() {
        // Three contacts 120 degrees apart on a great circle through the centre of mass. W has
        // rank 6 (the points are not collinear) and the normal forces towards the centre form an
        // internal force strictly inside the cones: closure (friction lets the contacts resist
        // moments about in-plane axes). The best margin has equal normal forces 1/3, no
        // tangential force: t* = mu / 3.
        let mu = 0.5;
        let contacts: Vec<_> = (0..3)
            .map(|k| {
                let a = TAU * k as f64 / 3.0;
                on_sphere(0.03, Vector3::new(a.cos(), a.sin(), 0.0), mu)
            })
            .collect();
        let fc = force_closure(&contacts, &Vector3::zeros(), &Restriction::spatial());
        assert_eq!(fc.method, METHOD_SOCP);
        assert!(fc.force_closure, "{fc:?}");
        assert!((fc.margin - mu / 3.0).abs() < 1e-6, "{fc:?}");
        // The same contacts without friction cannot resist a moment about the centre.
        let frictionless: Vec<_> = contacts.iter().map(|c| ContactFrame { mu: 0.0, ..c.clone() }).collect();
        let fc = force_closure(&frictionless, &Vector3::zeros(), &Restriction::spatial());
        assert!(!fc.force_closure, "{fc:?}");
    }

    #[test]
    fn tetrahedral_contacts_on_a_sphere_are_closure() {
        let mu = 0.3;
        let dirs = [
            Vector3::new(1.0, 1.0, 1.0),
            Vector3::new(1.0, -1.0, -1.0),
            Vector3::new(-1.0, 1.0, -1.0),
            Vector3::new(-1.0, -1.0, 1.0),
        ];
        let contacts: Vec<_> = dirs.iter().map(|d| on_sphere(0.025, *d, mu)).collect();
        let fc = force_closure(&contacts, &Vector3::zeros(), &Restriction::spatial());
        assert!(fc.force_closure, "{fc:?}");
        assert!((fc.margin - mu / 4.0).abs() < 1e-6, "{fc:?}");
        // Frictionless, normals through the centre cannot resist a moment about it.
        let frictionless: Vec<_> = contacts.iter().map(|c| ContactFrame { mu: 0.0, ..c.clone() }).collect();
        let fc = force_closure(&frictionless, &Vector3::zeros(), &Restriction::spatial());
        assert!(!fc.force_closure, "{fc:?}");
    }

    #[test]
    fn two_contacts_in_space_are_rank_deficient() {
        let contacts = [on_sphere(0.03, Vector3::x(), 0.5), on_sphere(0.03, -Vector3::x(), 0.5)];
        let fc = force_closure(&contacts, &Vector3::zeros(), &Restriction::spatial());
        assert_eq!(fc.method, METHOD_SOCP);
        assert!(!fc.force_closure);
        assert_eq!(fc.reason.as_deref(), Some("grasp matrix has rank 5 < 6"));
        // The internal force itself is fine: the margin is that of the antipodal squeeze.
        assert!((fc.margin - 0.25).abs() < 1e-6, "{fc:?}");
    }

    #[test]
    fn planar_three_contacts_use_the_socp() {
        let contacts: Vec<_> = (0..3).map(|k| on_circle(0.03, 0.2 + TAU * k as f64 / 3.0, 0.2)).collect();
        let fc = force_closure(&contacts, &Vector3::zeros(), &Restriction::planar());
        assert_eq!(fc.method, METHOD_SOCP);
        assert!(fc.force_closure, "{fc:?}");
        assert!((fc.margin - 0.2 / 3.0).abs() < 1e-6, "{fc:?}");
    }

    #[test]
    fn verdict_and_margin_are_invariant_under_rotation() {
        let mut r = rng(23);
        // Planar pairs carried into a random plane of space.
        for ([c1, c2], com) in random_planar_pairs(29, 60) {
            let rot = random_rotation(&mut r);
            let plane = Restriction::plane(&rot);
            let (d1, d2) = (rotated(&c1, &rot), rotated(&c2, &rot));
            let e0 = two_finger_planar(&c1, &c2, &Restriction::planar());
            let e1 = two_finger_planar(&d1, &d2, &plane);
            assert_eq!(e0.force_closure, e1.force_closure);
            assert!((e0.margin - e1.margin).abs() < 1e-12);
            let s0 = force_closure_socp(&[c1, c2], &com, &Restriction::planar());
            let s1 = force_closure_socp(&[d1, d2], &(rot * com), &plane);
            assert_eq!(s0.force_closure, s1.force_closure, "{s0:?} {s1:?}");
            assert!((s0.margin - s1.margin).abs() < 1e-6, "{s0:?} {s1:?}");
        }
        // Random spatial grasps of three and four contacts on a sphere.
        for k in 0..40 {
            let count = 3 + k % 2;
            let contacts: Vec<_> = (0..count)
                .map(|_| {
                    let dir =
                        Vector3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
                    on_sphere(0.03, dir, r.random_range(0.1..0.8))
                })
                .collect();
            let com = Vector3::new(
                r.random_range(-0.005..0.005),
                r.random_range(-0.005..0.005),
                r.random_range(-0.005..0.005),
            );
            let rot = random_rotation(&mut r);
            let moved: Vec<_> = contacts.iter().map(|c| rotated(c, &rot)).collect();
            let f0 = force_closure(&contacts, &com, &Restriction::spatial());
            let f1 = force_closure(&moved, &(rot * com), &Restriction::spatial());
            if f0.margin.abs() < 1e-6 {
                continue;
            }
            assert_eq!(f0.force_closure, f1.force_closure, "{f0:?} {f1:?}");
            assert!((f0.margin - f1.margin).abs() < 1e-6, "{f0:?} {f1:?}");
        }
    }

    #[test]
    fn bad_input_is_reported_not_panicked() {
        let planar = Restriction::planar();
        let com = Vector3::zeros();
        assert!(!force_closure(&[], &com, &planar).force_closure);
        let good = on_circle(0.03, 0.0, 0.5);
        let nan = ContactFrame { mu: f64::NAN, ..on_circle(0.03, PI, 0.5) };
        let zero_normal = ContactFrame { normal: Vector3::zeros(), ..on_circle(0.03, PI, 0.5) };
        let out_of_plane = ContactFrame { normal: Vector3::z(), ..on_circle(0.03, PI, 0.5) };
        for bad in [nan, zero_normal, out_of_plane] {
            let pair = [good.clone(), bad.clone()];
            for fc in [
                force_closure(&pair, &com, &planar),
                force_closure_socp(&pair, &com, &planar),
                force_closure(&[good.clone(), bad.clone(), good.clone()], &com, &planar),
            ] {
                assert!(!fc.force_closure && fc.reason.is_some(), "{fc:?}");
            }
        }
        let coincident = two_finger_planar(&good, &good, &planar);
        assert!(!coincident.force_closure && coincident.reason.is_some());
        let spatial = two_finger_planar(&good, &good, &Restriction::spatial());
        assert!(!spatial.force_closure && spatial.reason.is_some());
        let nan_com = force_closure_socp(&[good.clone(), good], &Vector3::repeat(f64::NAN), &planar);
        assert!(!nan_com.force_closure && nan_com.reason.is_some());
    }

    #[test]
    fn serialises_to_json() {
        let fc = two_finger_planar(&on_circle(0.03, 0.0, 0.5), &on_circle(0.03, PI, 0.5), &Restriction::planar());
        let json = serde_json::to_string(&fc).unwrap();
        assert!(json.contains("\"method\":\"two_finger_planar_exact\""));
        assert!(json.contains("\"force_closure\":true"));
    }
}
