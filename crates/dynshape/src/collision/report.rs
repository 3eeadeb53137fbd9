//! The collision report of one grasp: every signed clearance (m), the verdicts at a margin, and
//! the least clearance with the two bodies it is between.

use serde::Serialize;

use crate::system::SystemModel;

/// A clearance (m) in JSON: `null` when infinite (no geometry to test), which JSON cannot hold.
fn clearance_json<S: serde::Serializer>(c: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_some(&c.is_finite().then_some(*c))
}

/// [`clearance_json`] of each.
fn clearances_json<S: serde::Serializer>(cs: &[f64], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(cs.iter().map(|c| c.is_finite().then_some(*c)))
}

/// [`clearance_json`] of each pair's clearance.
fn pair_clearances_json<S: serde::Serializer>(ps: &[(usize, usize, f64)], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(ps.iter().map(|&(i, k, c)| (i, k, c.is_finite().then_some(c))))
}

/// Every collision test of one grasp: signed clearances (m) and which are collisions.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CollisionReport {
    /// Per finger: clearance of its links (fingertip exempt) to the object, m.
    #[serde(serialize_with = "clearances_json")]
    pub object_clearance_m: Vec<f64>,
    /// Per pair of fingers `(i, k)`, `i < k`: clearance between them, m.
    #[serde(serialize_with = "pair_clearances_json")]
    pub finger_pairs: Vec<(usize, usize, f64)>,
    /// Per finger: clearance between its non-adjacent links, m (infinite with fewer than 3 links;
    /// `null` in JSON, as every infinite clearance: there is nothing to test).
    #[serde(serialize_with = "clearances_json")]
    pub self_clearance_m: Vec<f64>,
    /// Per finger: clearance to the palm (first link exempt), m; infinite without palm geometry.
    #[serde(serialize_with = "clearances_json")]
    pub palm_clearance_m: Vec<f64>,
    /// Clearance between the palm and the object, m; infinite without palm geometry.
    #[serde(serialize_with = "clearance_json")]
    pub palm_object_clearance_m: f64,
    /// Per finger: whether it collides with the object (clearance below `-tolerance`).
    pub object: Vec<bool>,
    /// Pairs of fingers that collide.
    pub fingers: Vec<(usize, usize)>,
    /// Whether the palm collides with a finger or the object.
    pub palm: bool,
    /// Whether nothing collides.
    pub collision_free: bool,
    /// The tolerance of the verdicts, m: a clearance above `-tolerance` is no collision.
    pub tolerance_m: f64,
}

/// The least clearance of a grasp and the two bodies it is between.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraspClearance {
    /// The least signed clearance, m (negative: penetration).
    pub min_clearance_m: f64,
    /// The two bodies: finger names, `"palm"` or `"object"` (a finger twice: two of its links).
    pub between: [String; 2],
    /// Whether it is a collision (below `-margin_m`).
    pub colliding: bool,
    /// The penetration accepted, m (`plan.collision_margin` or `analysis.collision_margin`).
    pub margin_m: f64,
}

/// The least clearance of a [`CollisionReport`] of `model`'s hand (its fingers
/// in report order), with the bodies named, for a margin `margin_m` (m); `None` without any pair.
pub fn least_of_report(model: &SystemModel, report: &CollisionReport, margin_m: f64) -> Option<GraspClearance> {
    let finger = |i: usize| model.hand.fingers.get(i).map_or_else(|| format!("finger {i}"), |f| f.name.clone());
    let mut all: Vec<(f64, String, String)> =
        vec![(report.palm_object_clearance_m, "palm".to_string(), "object".to_string())];
    for (i, &c) in report.object_clearance_m.iter().enumerate() {
        all.push((c, finger(i), "object".into()));
    }
    for (i, &c) in report.self_clearance_m.iter().enumerate() {
        all.push((c, finger(i), finger(i)));
    }
    for (i, &c) in report.palm_clearance_m.iter().enumerate() {
        all.push((c, finger(i), "palm".into()));
    }
    for &(i, k, c) in &report.finger_pairs {
        all.push((c, finger(i), finger(k)));
    }
    all.into_iter()
        .filter(|(c, ..)| !c.is_nan() && *c < f64::INFINITY)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(c, a, b)| GraspClearance { min_clearance_m: c, between: [a, b], colliding: c < -margin_m, margin_m })
}
