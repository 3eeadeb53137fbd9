//! Errors (bad input) and infeasibilities (a configuration that cannot be realised, which is a
//! reported outcome, not a failure of the program).

use serde::Serialize;

/// Bad input: a description that cannot be turned into a model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A field has a value outside its domain.
    #[error("field `{field}`: {reason}; fix: {fix}")]
    InvalidField {
        /// Dotted path of the field, e.g. `hand.fingers.0.links.1.length`.
        field: String,
        /// What is wrong with the value.
        reason: String,
        /// What would fix it.
        fix: String,
    },
    /// A geometric construction failed (degenerate polygon, non-convex hull, ...).
    #[error("geometry `{field}`: {reason}")]
    Geometry {
        /// Dotted path of the field that holds the geometry.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

impl Error {
    /// Shorthand for [`Error::InvalidField`].
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>, fix: impl Into<String>) -> Self {
        Error::InvalidField { field: field.into(), reason: reason.into(), fix: fix.into() }
    }

    /// Shorthand for [`Error::Geometry`].
    pub fn geometry(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Geometry { field: field.into(), reason: reason.into() }
    }
}

/// A number for a message: as written (`0.01`, `50`) when of ordinary size, else in scientific
/// notation (`1e300`, `3e-9`), so that a huge value never prints as hundreds of digits.
pub fn num(v: f64) -> String {
    let a = v.abs();
    if v == 0.0 || (1e-4..1e7).contains(&a) || !v.is_finite() { format!("{v}") } else { format!("{v:e}") }
}

/// The most characters of a file's content a message quotes ([`quoted_number`], [`quoted_name`]).
pub const EXCERPT_CHARS: usize = 40;

/// A word read from a file where a number was expected, quoted for a message (`` `1.2.3` ``) when
/// it is short and made only of the characters of numbers (digits, `+ - . e E /`, `inf`, `nan`),
/// else described by its length only: an unknown word from an unknown file is never printed.
pub fn quoted_number(word: &str) -> String {
    let numeric = word.len() <= 24
        && (word.chars().all(|c| c.is_ascii_digit() || "+-.eE/".contains(c))
            || ["inf", "+inf", "-inf", "infinity", "nan", "+nan", "-nan"]
                .contains(&word.to_ascii_lowercase().as_str()));
    if numeric && !word.is_empty() {
        format!("`{word}`")
    } else {
        format!("a word of {} characters", word.chars().count())
    }
}

/// A name read from a file (a column, a link), quoted for a message when it looks like one: at
/// most [`EXCERPT_CHARS`] letters, digits and `_ - . : /`, no `=`; `None` otherwise (the message
/// then names it by position only).
pub fn quoted_name(name: &str) -> Option<String> {
    let plain = !name.is_empty()
        && name.len() <= EXCERPT_CHARS
        && name.chars().all(|c| c.is_ascii_alphanumeric() || "_-.:/".contains(c));
    plain.then(|| format!("`{name}`"))
}

/// Why a grasp configuration cannot be realised. Reported as `feasible: false` with this reason.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum Infeasibility {
    /// A contact point lies out of reach of its finger.
    #[error(
        "contact {finger} is out of reach: distance {distance_m:.4} m from the finger base, reach [{min_reach_m:.4}, {max_reach_m:.4}] m"
    )]
    Unreachable {
        /// Finger index.
        finger: usize,
        /// Distance from the finger's first joint to the contact, m.
        distance_m: f64,
        /// Smallest reachable distance, m.
        min_reach_m: f64,
        /// Largest reachable distance, m.
        max_reach_m: f64,
    },
    /// Numerical inverse kinematics did not reach the contact.
    #[error("inverse kinematics of finger {finger} did not converge: residual {residual_m:.3e} m")]
    IkNotConverged {
        /// Finger index.
        finger: usize,
        /// Remaining distance between fingertip and contact, m.
        residual_m: f64,
    },
    /// The contact point leaves the finger's plane of motion.
    #[error("contact {finger} lies {offset_m:.3e} m off the plane of motion of its finger")]
    OffPlane {
        /// Finger index.
        finger: usize,
        /// Distance from the plane, m.
        offset_m: f64,
    },
    /// A joint angle lies outside its limits.
    #[error(
        "finger {finger} joint {joint} at {angle_rad:.4} rad is outside its limits [{lower_rad:.4}, {upper_rad:.4}] rad"
    )]
    JointLimit {
        /// Finger index.
        finger: usize,
        /// Joint index within the finger.
        joint: usize,
        /// Joint angle, rad.
        angle_rad: f64,
        /// Lower limit, rad.
        lower_rad: f64,
        /// Upper limit, rad.
        upper_rad: f64,
    },
    /// The finger Jacobian is (near) singular.
    #[error("finger {finger} is at a singular configuration: Jacobian sigma_min/sigma_max = {ratio:.3e}")]
    SingularJacobian {
        /// Finger index.
        finger: usize,
        /// Ratio of smallest to largest singular value of the (restricted) tip Jacobian.
        ratio: f64,
    },
    /// The grasp matrix does not have full row rank (e.g. two point contacts in space).
    #[error(
        "the grasp matrix W has rank {rank}, not {expected}: the contacts cannot resist every object wrench (in space, use three or more point contacts)"
    )]
    RankDeficientGrasp {
        /// Numerical rank of W.
        rank: usize,
        /// Required rank (3 planar, 6 spatial).
        expected: usize,
    },
    /// The grasp is not force closure.
    #[error("the grasp is not force closure: {reason}")]
    NotForceClosure {
        /// Why.
        reason: String,
    },
    /// The whole-system inertia matrix of eq. (7) is singular.
    #[error("the whole-system inertia matrix M_sys of eq. (7) is singular: reciprocal condition {rcond:.3e}")]
    SingularSystem {
        /// Smallest over largest singular value of M_sys.
        rcond: f64,
    },
    /// The number of joints does not match the contact-force dimension (redundant or deficient fingers).
    #[error(
        "finger {finger} has {joints} joints but its contact force has {force_dim} components: a finger needs at least as many joints as its contact force has components"
    )]
    NonSquareJacobian {
        /// Finger index.
        finger: usize,
        /// Joints of the finger.
        joints: usize,
        /// Contact force components (2 planar, 3 spatial).
        force_dim: usize,
    },
    /// A contact force at rest lies outside its friction cone (eq. (8)): the grasp slips before
    /// any disturbance acts.
    #[error("contact {contact} slips at rest: its force lies outside the friction cone by {excess_n:.3} N")]
    SlipsAtRest {
        /// Contact index.
        contact: usize,
        /// How far the force lies outside the cone, N (positive).
        excess_n: f64,
    },
    /// The output controllability matrix `N` of eq. (12) is rank deficient, so the condition
    /// number `c` of eq. (13) is undefined.
    #[error("N is rank deficient: the task point is not output controllable")]
    RankDeficientN {
        /// Singular values of `N`, descending (units of the convention).
        singular_values: Vec<f64>,
    },
    /// `N` of eq. (12) could not be decomposed (non-finite entries: its block k carries the
    /// power 2k of the time unit, so a huge time unit overflows).
    #[error("N cannot be decomposed: {reason}")]
    UndecomposableN {
        /// What the SVD reported.
        reason: String,
    },
    /// The posture rule of a redundant finger did not converge (see `hand::ik::nearest_posture`).
    #[error(
        "the posture of redundant finger {finger} did not converge: contact residual {residual_m:.3e} m{}",
        stationarity_rad.map_or(" (the contact was never reached, so no self-motion step was taken)".to_string(), |s| format!(", self-motion distance to rest {s:.3e} rad"))
    )]
    PostureNotConverged {
        /// Finger index.
        finger: usize,
        /// Remaining distance between the contact point and the contact, m.
        residual_m: f64,
        /// Component of `q_rest - q` along the self-motion when it stopped, rad; absent when the
        /// iteration stopped before its first step (the contact was not reached).
        #[serde(skip_serializing_if = "Option::is_none")]
        stationarity_rad: Option<f64>,
    },
    /// Given joint angles (`hand.fingers.<i>.joint_angles`) do not put the finger on its contact.
    #[error(
        "the given joint angles of finger {finger} put its contact point {distance_m:.3e} m from contact {finger} (at most 1e-6 m is accepted)"
    )]
    GivenAnglesOffContact {
        /// Finger index.
        finger: usize,
        /// Distance between the fingertip's contact point (sphere: the centre minus r n) and the contact, m.
        distance_m: f64,
    },
    /// Under `grasp.internal_force_rule = "max_margin"`: even the best internal force with the
    /// given grip force leaves a contact outside its friction cone at rest (the optimal smallest
    /// margin of [`crate::grasp::grip`] is negative).
    #[error(
        "no internal force with a grip force of {grip_force_n} N holds the object at rest: the best smallest friction margin is {best_margin_n:.4} N, at contact {contact}"
    )]
    GripCannotHold {
        /// Grip force (sum of the normal forces), N.
        grip_force_n: f64,
        /// The optimal smallest friction margin `mu f_n - |f_t|`, N (negative).
        best_margin_n: f64,
        /// The contact with that margin.
        contact: usize,
    },
    /// The grip-force program of [`crate::grasp::grip`] could not be solved (no optimum, or a
    /// grip force the internal forces cannot reach); the paper's pairwise squeeze is used instead.
    #[error("the max-margin internal force could not be computed: {reason}")]
    GripProgramFailed {
        /// Why.
        reason: String,
    },
    /// The linear model's predicted covariance of the task point overflows over the horizon (an
    /// unstable linearised grasp grows like `e^(sqrt(-k) t)`, or the horizon is far too long).
    #[error(
        "the linear model's predicted scatter of the task point over the horizon {} s is not finite (the linearised grasp diverges)",
        num(*horizon_s)
    )]
    PredictionOverflow {
        /// The horizon, s.
        horizon_s: f64,
    },
    /// A joint torque at rest exceeds the joint's effort limit (the URDF's `<limit effort>`).
    #[error(
        "finger {finger} joint {joint} (`{joint_name}`) needs {torque_nm:.4} N m at rest, beyond its effort limit of {limit_nm:.4} N m"
    )]
    TorqueLimit {
        /// Finger index.
        finger: usize,
        /// Joint index within the finger.
        joint: usize,
        /// The joint's name.
        joint_name: String,
        /// Torque at rest `tau_0`, N m (signed).
        torque_nm: f64,
        /// Effort limit, N m (positive).
        limit_nm: f64,
    },
}

impl Infeasibility {
    /// The scenario field a user would change to remove this infeasibility.
    pub fn field(&self) -> String {
        match self {
            Infeasibility::Unreachable { finger, .. }
            | Infeasibility::IkNotConverged { finger, .. }
            | Infeasibility::OffPlane { finger, .. } => format!("grasp.contacts.{finger}"),
            // The contact is what every hand lets the user move; a URDF hand's limits are its file's.
            Infeasibility::JointLimit { finger, .. } => format!("grasp.contacts.{finger}"),
            Infeasibility::SingularJacobian { finger, .. } => format!("grasp.contacts.{finger}"),
            Infeasibility::NonSquareJacobian { finger, .. } => format!("hand.fingers.{finger}.links"),
            Infeasibility::SlipsAtRest { contact, .. } => format!("grasp.contacts.{contact}"),
            Infeasibility::RankDeficientGrasp { .. }
            | Infeasibility::NotForceClosure { .. }
            | Infeasibility::SingularSystem { .. }
            | Infeasibility::RankDeficientN { .. } => "grasp.contacts".into(),
            Infeasibility::UndecomposableN { .. } => "analysis.convention".into(),
            Infeasibility::PostureNotConverged { finger, .. } => format!("hand.fingers.{finger}.joint_angles"),
            Infeasibility::GivenAnglesOffContact { finger, .. } => format!("hand.fingers.{finger}.joint_angles"),
            Infeasibility::GripCannotHold { .. } => "grasp.grip_force".into(),
            Infeasibility::GripProgramFailed { .. } => "grasp.internal_force_rule".into(),
            Infeasibility::TorqueLimit { finger, joint, .. } => format!("hand.fingers.{finger}.links.{joint}"),
            Infeasibility::PredictionOverflow { .. } => "disturbance.horizon_s".into(),
        }
    }

    /// What would fix it.
    pub fn fix(&self) -> String {
        match self {
            Infeasibility::Unreachable { finger, .. } | Infeasibility::IkNotConverged { finger, .. } => format!(
                "move contact {finger} or the object (object.pose) so the contact lies within finger {finger}'s reach, or mount the finger nearer: hand.fingers.{finger}.base for a hand of links, hand.root_pose for a URDF hand (whose fingers keep the file's bases)"
            ),
            Infeasibility::OffPlane { finger, .. } => {
                format!("put contact {finger} in the plane of motion of finger {finger}")
            }
            Infeasibility::JointLimit { finger, joint, .. } => format!(
                "move contact {finger} or the object (object.pose) so that finger {finger} reaches it with joint {joint} within its limits; or take the other elbow branch (hand.fingers.{finger}.elbow); or widen the limits (hand.fingers.{finger}.links.{joint}.limits for a hand of links, the joint's <limit> in a URDF hand's file)"
            ),
            Infeasibility::SingularJacobian { finger, .. } => format!(
                "move contact {finger} away from the posture where finger {finger} is fully stretched or folded"
            ),
            Infeasibility::NonSquareJacobian { .. } => {
                "give each finger at least as many joints as its contact force has components (2 planar, 3 spatial)"
                    .into()
            }
            Infeasibility::RankDeficientGrasp { .. } => {
                "use three or more non-collinear point contacts in space".into()
            }
            Infeasibility::NotForceClosure { .. } => {
                "move the contacts so the line between them lies inside both friction cones, or raise grasp.mu".into()
            }
            Infeasibility::SingularSystem { .. } => "move the contacts away from a degenerate placement".into(),
            Infeasibility::SlipsAtRest { .. } => {
                "move the contact, raise its friction coefficient (mu) or change the internal force".into()
            }
            Infeasibility::RankDeficientN { .. } => "move the contacts or the task point".into(),
            Infeasibility::UndecomposableN { .. } => {
                "use a smaller `time_unit_s` in `analysis.convention` (block k of N carries its power 2k)".into()
            }
            Infeasibility::PostureNotConverged { finger, .. } => format!(
                "give finger {finger} a rest posture near the contact (hand.fingers.{finger}.joint_angles) or move contact {finger}"
            ),
            Infeasibility::GivenAnglesOffContact { finger, .. } => format!(
                "correct hand.fingers.{finger}.joint_angles, or remove them to place finger {finger} by inverse kinematics"
            ),
            Infeasibility::GripCannotHold { contact, .. } => format!(
                "raise the friction coefficients (grasp.mu), move the contacts (grasp.contacts, contact {contact} first) so that the line between them lies inside the cones, or, when it is the object's weight that slips, raise grasp.grip_force (without a load every margin scales with the grip force, so raising it cannot help)"
            ),
            Infeasibility::GripProgramFailed { .. } => {
                "check the contacts (each friction cone must hold a pushing direction), or use grasp.internal_force_rule = \"pairwise_squeeze\"".into()
            }
            Infeasibility::TorqueLimit { .. } => {
                "lower the internal or grip force, move the contact so the finger holds it with shorter lever arms, or use a joint with a higher effort limit".into()
            }
            Infeasibility::PredictionOverflow { .. } => {
                "give a shorter disturbance.horizon_s (the paper's is 0.01 s), or a stable grasp".into()
            }
        }
    }
}
