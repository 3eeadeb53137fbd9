//! Robustness to model error: the analysis of one grasp ([`crate::analysis::analyze`]) repeated
//! over models perturbed by the scenario's `[uncertainty]`, and the distributions of what it
//! decides (the condition number `c` of eq. (13), the angle between the precision axis or plane
//! and the least sensitive directions, the task success probability of
//! [`crate::accuracy::success`]) and the share of perturbed models whose grasp stays feasible.
//!
//! Draw `k` of seed `s` perturbs the nominal model with random numbers from streams that depend
//! on `(s, k)` and the perturbed quantity alone (one ChaCha8 stream each, as the Monte Carlo
//! runs'), so a draw is the same whatever the thread count, the number of draws and the other
//! quantities' standard deviations. Each quantity is drawn from a normal distribution about its
//! nominal value; a value outside the physical range (a mass or a relative factor not positive, a
//! friction coefficient below 0) is drawn again from the same stream, so the distributions are
//! normal truncated to the physical range (each redraw is accepted with probability above 1/2).
//! A quantity whose standard deviation is 0 is not touched: with no uncertainty every draw is the
//! nominal model, bit for bit.
//!
//! What a draw changes (object frame = the shape frame's axes at the centre of mass):
//! - the object's mass (kg) and its inertia tensor about the centre of mass (scaled as a whole
//!   by a relative factor);
//! - the centre of mass, moved by `delta` in the object frame: the object frame moves with it,
//!   so the shape, the contacts and the task point move by `-delta` in it and the pose's
//!   position by `R delta` (the object stays where it is in the hand; the inertia about the
//!   centre of mass is kept);
//! - each contact: its friction coefficient, and its position, moved along the surface's
//!   tangent directions (two in space, one in a plane) and by the fingertip displacement the
//!   finger's joint encoder offsets cause (`FK(q + dq) - FK(q)` at the nominal posture `q`), then
//!   projected onto the object's surface (the nearest surface point, as a scenario contact given
//!   by `point`; the normal is that of the face it lands on, which may be another face);
//!   fingers with given `joint_angles` keep their contact under encoder offsets (their posture
//!   is not solved, so it has no offset to follow);
//! - each finger link's mass and its inertia, scaled by one relative factor per link.
//!
//! The perturbed model is then analysed as the nominal one (inverse kinematics at the moved
//! contacts, the grip, the limits, the collision tests of `analysis.check_collisions`); an
//! infeasible draw is counted with its reasons, never an error.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::Vector3;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::Serialize;

use crate::analysis::{Analysis, AnalysisOptions};
use crate::collision::{CollisionSettings, ObjectCollision, PLANAR_COLLISION_THICKNESS_M};
use crate::error::Error;
use crate::hand::kinematics::forward_kinematics;
use crate::object::Shape;
use crate::progress::{Cancel, Progress, ProgressUpdate};
use crate::space::Dimension;
use crate::system::{ObjectPose, SystemModel};

/// Default number of perturbed models (`uncertainty.draws`): enough for the 5 % and 95 %
/// quantiles to within about 1.5 percentage points of probability (the binomial standard error
/// of a 5 % quantile over 200 draws).
pub const DEFAULT_DRAWS: usize = 200;
/// Default seed of the draws (`uncertainty.seed`).
pub const DEFAULT_SEED: u64 = 1;
/// Default quantile of `c` that `plan.robust` ranks by: the `c` that 90 % of the draws exceed.
pub const DEFAULT_RANK_QUANTILE: f64 = 0.1;
/// Largest accepted number of draws (`uncertainty.draws`, `plan.robust.draws`).
pub const MAX_DRAWS: usize = 10_000_000;
/// The reported quantiles of every distribution.
pub const QUANTILES: [f64; 5] = [0.05, 0.25, 0.5, 0.75, 0.95];
/// Redraws of a truncated normal before its nominal value is taken: each is accepted with
/// probability above 1/2, so this is never reached in practice (probability below 2^-64).
const MAX_REDRAWS: usize = 64;

/// The validated standard deviations of `[uncertainty]` (SI units; `_rel`: relative).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Uncertainty {
    /// Object mass, kg.
    pub object_mass_kg: f64,
    /// Centre of mass along each object-frame axis, m (the third is 0 in a plane).
    pub object_com_m: [f64; 3],
    /// Object inertia tensor, relative.
    pub object_inertia_rel: f64,
    /// Friction coefficient of every contact.
    pub mu: f64,
    /// Contact position along each tangent direction of the surface, m.
    pub contact_position_m: f64,
    /// Joint encoder offset of every joint, rad.
    pub joint_offset_rad: f64,
    /// Mass (and inertia) of every finger link, relative.
    pub link_mass_rel: f64,
}

impl Uncertainty {
    /// Whether every standard deviation is 0 (every draw is then the nominal model).
    pub fn is_zero(&self) -> bool {
        *self == Uncertainty::default()
    }
}

/// `plan.robust`: rank the reported grasps by the `quantile` of `c` over `draws` perturbed
/// models of seed `seed` ([`robust_condition_number`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RobustRanking {
    /// Perturbed models per grasp.
    pub draws: usize,
    /// The quantile of `c`, in [0, 1].
    pub quantile: f64,
    /// The seed of the draws (`uncertainty.seed`).
    pub seed: u64,
}

/// The quantities a draw perturbs, each from its own stream.
#[derive(Debug, Clone, Copy)]
enum Quantity {
    ObjectMass = 0,
    ObjectInertia = 1,
    ObjectCom = 2,
    Links = 3,
    Friction = 4,
    ContactPosition = 5,
    JointOffsets = 6,
}

/// The random stream of `quantity` in draw `draw` of `seed`.
fn stream(seed: u64, draw: usize, quantity: Quantity) -> ChaCha8Rng {
    let key = seed.wrapping_add((quantity as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    crate::simulation::disturbance::run_rng(key, draw)
}

/// A standard normal variate.
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// `mean + sd z`, drawn again until `accept` holds (a normal truncated to the accepted range);
/// `mean` itself when `sd` is 0.
fn truncated(rng: &mut ChaCha8Rng, mean: f64, sd: f64, accept: impl Fn(f64) -> bool) -> f64 {
    if sd == 0.0 {
        return mean;
    }
    (0..MAX_REDRAWS).map(|_| mean + sd * normal(rng)).find(|x| accept(*x)).unwrap_or(mean)
}

/// The nominal grasp whose model is perturbed.
#[derive(Debug, Clone, Copy)]
pub struct Nominal<'a> {
    /// The nominal model.
    pub model: &'a SystemModel,
    /// The object's pose.
    pub pose: &'a ObjectPose,
    /// The analysis settings (with the collision tests of the nominal model, if any).
    pub options: &'a AnalysisOptions,
    /// The nominal posture per finger, rad (from the nominal analysis), for the encoder offsets;
    /// `None` when the nominal grasp cannot be placed (then no offset applies).
    pub joint_angles: Option<&'a [Vec<f64>]>,
}

/// What one draw changed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Perturbation {
    /// The object's mass, kg.
    pub object_mass_kg: f64,
    /// The factor on the object's inertia tensor.
    pub object_inertia_factor: f64,
    /// The move of the centre of mass, object frame (shape axes), m.
    pub object_com_shift_m: Vec<f64>,
    /// Each contact's friction coefficient.
    pub mu: Vec<f64>,
    /// How far each contact moved on the surface, m.
    pub contact_shift_m: Vec<f64>,
}

/// A perturbed model, its pose and the analysis settings that go with it.
#[derive(Debug, Clone)]
pub struct PerturbedModel {
    /// The perturbed model.
    pub model: SystemModel,
    /// The object's pose (the centre of mass moved with the perturbed one).
    pub pose: ObjectPose,
    /// The analysis settings (the object's collision surface moved with its frame).
    pub options: AnalysisOptions,
    /// What was drawn.
    pub perturbation: Perturbation,
}

/// Draw `draw` of `seed`: the nominal model perturbed by `u` (see the module documentation).
///
/// # Errors
/// The object's collision surface cannot be rebuilt for a moved centre of mass (not expected:
/// the nominal one was built), or a moved contact cannot be projected onto the surface.
pub fn perturbed(nominal: &Nominal<'_>, u: &Uncertainty, seed: u64, draw: usize) -> Result<PerturbedModel, Error> {
    let mut model = nominal.model.clone();
    let mut pose = *nominal.pose;
    let mut options = nominal.options.clone();
    let planar = model.restriction.dimension == Dimension::Planar;

    let mut rng = stream(seed, draw, Quantity::ObjectMass);
    model.object.mass = truncated(&mut rng, model.object.mass, u.object_mass_kg, |m| m > 0.0);
    let mut rng = stream(seed, draw, Quantity::ObjectInertia);
    let inertia_factor = truncated(&mut rng, 1.0, u.object_inertia_rel, |f| f > 0.0);
    if inertia_factor != 1.0 {
        model.object.inertia *= inertia_factor;
    }

    let mut delta = Vector3::zeros();
    if u.object_com_m.iter().any(|s| *s != 0.0) {
        let mut rng = stream(seed, draw, Quantity::ObjectCom);
        for (k, sd) in u.object_com_m.iter().enumerate() {
            delta[k] = sd * normal(&mut rng);
        }
        if planar {
            delta.z = 0.0;
        }
        model.object.shape = translated(&model.object.shape, &-delta);
        for c in model.contacts.iter_mut() {
            c.surface.point -= delta;
        }
        model.task.point -= delta;
        pose.position += pose.rotation * delta;
        if let Some(settings) = &options.collisions {
            options.collisions = Some(CollisionSettings {
                hand: settings.hand.clone(),
                object: Arc::new(ObjectCollision::new(&model.object, PLANAR_COLLISION_THICKNESS_M)?),
                margin_m: settings.margin_m,
            });
        }
    }

    if u.link_mass_rel != 0.0 {
        let mut rng = stream(seed, draw, Quantity::Links);
        for link in model.hand.fingers.iter_mut().flat_map(|f| f.links.iter_mut()) {
            let f = truncated(&mut rng, 1.0, u.link_mass_rel, |f| f > 0.0);
            link.mass *= f;
            link.inertia *= f;
        }
    }

    // Fingertip displacements (hand frame) of the encoder offsets, per finger.
    let mut tip_moves: Vec<Option<Vector3<f64>>> = vec![None; model.contacts.len()];
    if let (true, Some(angles)) = (u.joint_offset_rad != 0.0, nominal.joint_angles) {
        let mut rng = stream(seed, draw, Quantity::JointOffsets);
        for (i, finger) in model.hand.fingers.iter().enumerate() {
            let Some(q) = angles.get(i) else { continue };
            // Drawn for every finger, so a finger's offsets do not depend on the others' kind.
            let offset: Vec<f64> = q.iter().map(|qj| qj + u.joint_offset_rad * normal(&mut rng)).collect();
            if finger.joint_angles.is_none() && i < tip_moves.len() {
                tip_moves[i] = Some(forward_kinematics(finger, &offset).tip - forward_kinematics(finger, q).tip);
            }
        }
    }

    let mut friction_rng = stream(seed, draw, Quantity::Friction);
    let mut position_rng = stream(seed, draw, Quantity::ContactPosition);
    let mut contact_shift_m = Vec::with_capacity(model.contacts.len());
    let mut mu = Vec::with_capacity(model.contacts.len());
    for (i, c) in model.contacts.iter_mut().enumerate() {
        c.mu = truncated(&mut friction_rng, c.mu, u.mu, |m| m >= 0.0);
        mu.push(c.mu);
        let mut p = c.surface.point;
        let mut moved = false;
        if u.contact_position_m != 0.0 {
            let n = c.surface.normal;
            let (t1, t2) = tangents(&n, planar);
            let (z1, z2) = (normal(&mut position_rng), normal(&mut position_rng));
            p += u.contact_position_m * (z1 * t1 + if planar { 0.0 } else { z2 } * t2);
            moved = true;
        }
        if let Some(d) = tip_moves[i] {
            p += pose.rotation.transpose() * d;
            moved = true;
        }
        let before = c.surface.point;
        if moved {
            c.surface = model.object.surface_point_near(&p, f64::MAX, &format!("grasp.contacts.{i}"))?;
        }
        contact_shift_m.push((c.surface.point - before).norm());
    }
    let perturbation = Perturbation {
        object_mass_kg: model.object.mass,
        object_inertia_factor: inertia_factor,
        object_com_shift_m: delta.as_slice()[..if planar { 2 } else { 3 }].to_vec(),
        mu,
        contact_shift_m,
    };
    Ok(PerturbedModel { model, pose, options, perturbation })
}

/// Two unit tangents of the surface normal `n` (object frame): in a plane, the in-plane
/// direction and zero.
fn tangents(n: &Vector3<f64>, planar: bool) -> (Vector3<f64>, Vector3<f64>) {
    if planar {
        return (Vector3::new(-n.y, n.x, 0.0).normalize(), Vector3::zeros());
    }
    let helper = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let t1 = n.cross(&helper).normalize();
    (t1, n.cross(&t1))
}

/// The shape moved by `offset` (m).
fn translated(shape: &Shape, offset: &Vector3<f64>) -> Shape {
    match shape {
        Shape::Polygon(p) => Shape::Polygon(p.translated(&offset.xy())),
        Shape::Polyhedron(p) => Shape::Polyhedron(p.translated(offset)),
        Shape::Mesh(m) => Shape::Mesh(Box::new(m.translated(offset))),
    }
}

/// The result of one perturbed model's analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DrawResult {
    /// The draw's index.
    pub draw: usize,
    /// Whether the perturbed grasp is feasible (reachable, within the joint and torque limits,
    /// holding the object inside the friction cones, free of collisions when tested).
    pub feasible: bool,
    /// Its condition number `c` (eq. (13)); `None` when `N` is rank deficient or the grasp cannot
    /// be placed.
    pub condition_number: Option<f64>,
    /// The principal angle between the precision axis or plane and the least sensitive
    /// directions, degrees.
    pub precision_angle_deg: Option<f64>,
    /// The predicted probability of staying within `task.clearance_m` (with a clearance).
    pub success_probability: Option<f64>,
    /// The scenario fields the reasons of an infeasible draw name.
    pub reasons: Vec<String>,
    /// What the draw changed.
    pub perturbation: Perturbation,
}

/// The quantities of one analysis that a draw reports; `held`: the held-disturbance prediction's
/// success probability, else the white-noise one's.
pub fn draw_result(draw: usize, a: &Analysis, held: bool, perturbation: Perturbation) -> DrawResult {
    let scatter = a.prediction.as_ref().map(|p| if held { &p.held } else { &p.white_noise });
    let success = scatter.and_then(|s| s.success.as_ref());
    DrawResult {
        draw,
        feasible: a.feasible,
        condition_number: a.condition_number,
        precision_angle_deg: a.precision_subspace_angle_deg,
        success_probability: success.and_then(|s| s.probability),
        reasons: a.reasons.iter().map(|r| r.field.clone()).collect(),
        perturbation,
    }
}

/// What [`run`] needs besides the nominal grasp.
#[derive(Debug, Clone, Copy)]
pub struct RunSettings<'a> {
    /// The standard deviations.
    pub uncertainty: &'a Uncertainty,
    /// The seed of the draws.
    pub seed: u64,
    /// The number of draws.
    pub draws: usize,
    /// Report the held-disturbance prediction's success probability (else the white-noise one's).
    pub held: bool,
}

/// Analyse `settings.draws` perturbed models of `nominal` in parallel (rayon), in draw order;
/// `progress` counts the draws (stage `"robustness"`). `None` when `cancel` stopped the run.
pub fn run(
    nominal: &Nominal<'_>,
    settings: &RunSettings<'_>,
    progress: Progress<'_>,
    cancel: &Cancel,
) -> Option<Vec<DrawResult>> {
    let done = AtomicUsize::new(0);
    let total = settings.draws as u64;
    let results: Vec<Option<DrawResult>> = (0..settings.draws)
        .into_par_iter()
        .map(|k| {
            if cancel.is_cancelled() {
                return None;
            }
            let result = match perturbed(nominal, settings.uncertainty, settings.seed, k) {
                Ok(p) => {
                    let a = crate::analysis::analyze(&p.model, &p.pose, &p.options);
                    draw_result(k, &a, settings.held, p.perturbation)
                }
                Err(e) => DrawResult {
                    draw: k,
                    feasible: false,
                    condition_number: None,
                    precision_angle_deg: None,
                    success_probability: None,
                    reasons: vec![field_of(&e)],
                    perturbation: Perturbation {
                        object_mass_kg: nominal.model.object.mass,
                        object_inertia_factor: 1.0,
                        object_com_shift_m: Vec::new(),
                        mu: Vec::new(),
                        contact_shift_m: Vec::new(),
                    },
                },
            };
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            progress(ProgressUpdate { stage: "robustness", done: n as u64, total });
            Some(result)
        })
        .collect();
    if cancel.is_cancelled() {
        return None;
    }
    results.into_iter().collect()
}

/// The field an error names.
fn field_of(e: &Error) -> String {
    match e {
        Error::InvalidField { field, .. } | Error::Geometry { field, .. } => field.clone(),
    }
}

/// The `q`-quantile (`q` in [0, 1]) of ascending `sorted` values, by linear interpolation between
/// the order statistics (`(n - 1) q` from the first; numpy's default, Hyndman and Fan's type 7);
/// `None` when there are none.
pub fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let h = (n - 1) as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// The distribution of one quantity over the draws that have it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spread {
    /// How many draws it is taken over.
    pub count: usize,
    /// The mean.
    pub mean: Option<f64>,
    /// The quantiles at [`QUANTILES`] (`quantile_levels`).
    pub quantiles: Vec<f64>,
    /// The levels of `quantiles`.
    pub quantile_levels: Vec<f64>,
    /// The smallest value.
    pub min: Option<f64>,
    /// The largest value.
    pub max: Option<f64>,
}

/// The spread of `values` (the finite ones).
pub fn spread(values: impl IntoIterator<Item = f64>) -> Spread {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let mean = (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    Spread {
        count: v.len(),
        mean,
        quantiles: QUANTILES.iter().filter_map(|q| quantile(&v, *q)).collect(),
        quantile_levels: QUANTILES.to_vec(),
        min: v.first().copied(),
        max: v.last().copied(),
    }
}

/// The distributions over a run's draws.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Distributions {
    /// How many draws.
    pub draws: usize,
    /// How many perturbed grasps are feasible.
    pub feasible: usize,
    /// `feasible / draws`.
    pub feasible_fraction: f64,
    /// `c` over the feasible draws.
    pub condition_number: Spread,
    /// The precision angle over the feasible draws, degrees.
    pub precision_angle_deg: Spread,
    /// The success probability over the feasible draws (`None` without `task.clearance_m`).
    pub success_probability: Option<Spread>,
    /// How many infeasible draws name each scenario field among their reasons.
    pub infeasible_reasons: BTreeMap<String, usize>,
}

/// The distributions of `draws` (over the feasible ones); `clearance`: whether the task has a
/// clearance (then the success probability's).
pub fn distributions(draws: &[DrawResult], clearance: bool) -> Distributions {
    let feasible: Vec<&DrawResult> = draws.iter().filter(|d| d.feasible).collect();
    let mut infeasible_reasons = BTreeMap::new();
    for d in draws.iter().filter(|d| !d.feasible) {
        let mut fields = d.reasons.clone();
        fields.sort();
        fields.dedup();
        for f in fields {
            *infeasible_reasons.entry(f).or_insert(0) += 1;
        }
    }
    Distributions {
        draws: draws.len(),
        feasible: feasible.len(),
        feasible_fraction: if draws.is_empty() { 0.0 } else { feasible.len() as f64 / draws.len() as f64 },
        condition_number: spread(feasible.iter().filter_map(|d| d.condition_number)),
        precision_angle_deg: spread(feasible.iter().filter_map(|d| d.precision_angle_deg)),
        success_probability: clearance.then(|| spread(feasible.iter().filter_map(|d| d.success_probability))),
        infeasible_reasons,
    }
}

/// The robust statistic of `plan.robust`: the `q`-quantile of `c` over every draw, an infeasible
/// draw (or one without `c`) counting as `c = 0`, the worst.
pub fn robust_condition_number(draws: &[DrawResult], q: f64) -> f64 {
    let mut c: Vec<f64> =
        draws.iter().map(|d| if d.feasible { d.condition_number.unwrap_or(0.0) } else { 0.0 }).collect();
    c.sort_by(f64::total_cmp);
    quantile(&c, q).unwrap_or(0.0)
}

#[cfg(test)]
#[path = "robustness_tests.rs"]
mod tests;
