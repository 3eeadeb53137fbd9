//! The staged search of the 3-D planner (see the module documentation of [`super`]).

use std::collections::BTreeSet;
use std::time::Instant;

use nalgebra::{Matrix3, Vector3};
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::kernel::{FingerContactTable, MAX_FINGERS, PoseTerms, SQUARE_FINGER_JOINTS, Screened, general_criterion};
use super::space::{ConeAxis, MAX_CONTACT_SETS, SpatialPlanSettings};
use crate::analysis::AnalysisOptions;
use crate::error::{Error, Infeasibility};
use crate::grasp::force_closure::force_closure;
use crate::grasp::friction::ContactFrame;
use crate::grasp::grip::InternalForceRule;
use crate::hand::FingerModel;
use crate::hand::ik::{check_joint_limits, inverse_kinematics, nearest_posture, rest_posture};
use crate::hand::kinematics::{forward_kinematics, tip_jacobian};
use crate::object::{ObjectModel, Shape, SurfacePoint};
use crate::planner::Isa;
use crate::planner::part::Part;
use crate::progress::{Cancel, Progress, ProgressUpdate};
use crate::space::{Dimension, Restriction};
use crate::system::configuration::contact_finger;
use crate::system::{ContactModel, ObjectPose, StiffnessModel, SystemModel};

/// A contact candidate on the mesh, object frame (origin at the centre of mass).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// The surface point (face = triangle), exactly as `analyze` builds it from `face` and `uv`.
    pub surface: SurfacePoint,
    /// Face coordinates along the triangle's frame from its centroid, m.
    pub uv: [f64; 2],
    /// Distance to the nearest sharp edge, m.
    pub edge_clearance_m: f64,
}

/// The contact candidates of `settings` on the mesh of `object`: the explicit list
/// (`plan.contacts.list`) in its order, else the Poisson-disk samples in the order of
/// `TriMesh::sample_surface`; each point is rebuilt from its triangle and face coordinates, so
/// that `grasp.contacts = [{ face, uv }]` gives `analyze` the same bits.
pub fn contact_candidates(object: &ObjectModel, settings: &SpatialPlanSettings) -> Result<Vec<Candidate>, Error> {
    let Shape::Mesh(mesh) = &object.shape else {
        return Err(Error::invalid("object.shape", "the 3-D planner needs a mesh", "give a mesh object"));
    };
    if let Some(list) = &settings.contact_list {
        // Resolved (on the surface, clear of the sharp edges) by the scenario: kept, in order.
        let mut out = Vec::with_capacity(list.len());
        for (k, c) in list.iter().enumerate() {
            let field = format!("plan.contacts.list.{k}");
            let Some((o, u, v)) = mesh.triangle_frame(c.face) else {
                return Err(Error::invalid(
                    &field,
                    format!("triangle {} does not exist or is degenerate", c.face),
                    "list points on the object's surface",
                ));
            };
            let d = Vector3::from(c.point) - o;
            let uv = [d.dot(&u), d.dot(&v)];
            let surface = object.surface_point_on_face(c.face, &uv, &field)?;
            out.push(Candidate { surface, uv, edge_clearance_m: object.vertex_clearance(&surface) });
        }
        return Ok(out);
    }
    let Some(spacing) = settings.contact_spacing_m else {
        return Err(Error::invalid(
            "plan.contacts.spacing",
            "is missing: give the candidates' spacing or their list",
            "write `contacts = { spacing = 0.004 }` (m)",
        ));
    };
    let samples = mesh.sample_surface(spacing, settings.edge_clearance_m).map_err(|e| {
        crate::error::Error::invalid("plan.contacts", e.to_string(), "give a larger spacing or a smaller clearance")
    })?;
    let mut out = Vec::with_capacity(samples.len());
    for s in samples {
        let Some((o, u, v)) = mesh.triangle_frame(s.triangle) else { continue };
        let d = s.point - o;
        let uv = [d.dot(&u), d.dot(&v)];
        let Ok(surface) = object.surface_point_on_face(s.triangle, &uv, "plan.contacts") else { continue };
        let clearance = object.vertex_clearance(&surface);
        if clearance >= settings.edge_clearance_m {
            out.push(Candidate { surface, uv, edge_clearance_m: clearance });
        }
    }
    Ok(out)
}

/// Per finger (model order), the candidates (indices) whose outward normal lies within the normal
/// cone about the finger's direction: from the nominal centre of mass towards the finger's base,
/// or the normal at its nominal contact; with `plan.contacts.within_m`, only those within that
/// distance of the finger's nominal contact (object frame).
///
/// # Errors
/// A finger of some subset with no candidate: the field that emptied its region is named.
pub fn finger_regions(
    model: &SystemModel,
    settings: &SpatialPlanSettings,
    candidates: &[Candidate],
) -> Result<Vec<Vec<u32>>, Error> {
    let mut out = Vec::with_capacity(model.hand.fingers.len());
    for (i, f) in model.hand.fingers.iter().enumerate() {
        let r = FingerRegion::new(model, settings, i);
        let facing: Vec<u32> = (0..candidates.len() as u32).filter(|&k| r.faces(&candidates[k as usize])).collect();
        let region: Vec<u32> = facing.iter().copied().filter(|&k| r.near(&candidates[k as usize])).collect();
        let used = settings.finger_subsets.iter().any(|s| s.contains(&i));
        if used && region.is_empty() {
            let (field, fix) = if facing.is_empty() {
                ("plan.contacts.normal_cone_deg", "widen normal_cone_deg, or give a smaller spacing")
            } else {
                ("plan.contacts.within_m", "give a larger within_m, or a smaller spacing")
            };
            return Err(Error::invalid(
                field,
                format!(
                    "leaves finger `{}` no contact candidate ({} candidates on the mesh, {} facing it)",
                    f.name,
                    candidates.len(),
                    facing.len()
                ),
                fix,
            ));
        }
        out.push(region);
    }
    Ok(out)
}

/// The part of the surface a finger may touch (object frame): the outward normal within
/// `plan.contacts.normal_cone_deg` of the finger's direction and, with `plan.contacts.within_m`,
/// within that distance of its nominal contact. [`finger_regions`] keeps the candidates in it; the
/// continuous refinement keeps its sliding contacts in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerRegion {
    /// The cone's axis: from the nominal centre of mass towards the finger's base, or the normal
    /// at its nominal contact (`plan.contacts.towards`), object frame, unit.
    pub direction: Vector3<f64>,
    /// Cosine of the cone's half-angle.
    pub cos_cone: f64,
    /// The nominal contact (object frame, m) and the largest distance from it (m).
    pub within: Option<(Vector3<f64>, f64)>,
}

impl FingerRegion {
    /// The region of finger `i` of `model` under `settings`.
    pub fn new(model: &SystemModel, settings: &SpatialPlanSettings, i: usize) -> Self {
        let r0 = settings.nominal_orientation.rotation();
        let p0 = Vector3::from(settings.nominal_position);
        let f = &model.hand.fingers[i];
        let direction = match (settings.towards, model.contacts.get(i)) {
            (ConeAxis::NominalContact, Some(c)) => c.surface.normal,
            _ => (r0.transpose() * (f.base_position - p0)).normalize(),
        };
        let within =
            settings.contact_within_m.as_ref().and_then(|w| Some((model.contacts.get(i)?.surface.point, *w.get(i)?)));
        FingerRegion { direction, cos_cone: settings.normal_cone_deg.to_radians().cos(), within }
    }

    /// Whether `c`'s outward normal lies in the finger's normal cone.
    pub fn faces(&self, c: &Candidate) -> bool {
        c.surface.normal.dot(&self.direction) >= self.cos_cone - 1e-12
    }

    /// Whether `c` lies within `within_m` of the nominal contact (always, without a limit).
    pub fn near(&self, c: &Candidate) -> bool {
        self.within.is_none_or(|(p, radius)| (c.surface.point - p).norm() <= radius)
    }

    /// Whether `c` lies in the region.
    pub fn contains(&self, c: &Candidate) -> bool {
        self.faces(c) && self.near(c)
    }
}

/// A cheap necessary test of force closure (forces alone): if one direction `d` has
/// `d . f >= 0` for every force `f` in every friction cone, the forces cannot cancel with each
/// strictly inside its cone (Gordan's alternative), so the set is not force closure. The trial
/// directions are the inward normals and their sum.
pub fn surely_not_force_closure(inward: &[Vector3<f64>], mu: f64) -> bool {
    // d . f >= 0 on the cone of axis a and half-angle atan(mu) iff angle(d, a) <= 90 deg - atan(mu).
    let sin_half = mu / (1.0 + mu * mu).sqrt();
    let sum: Vector3<f64> = inward.iter().sum();
    let trials = inward.iter().copied().chain((sum.norm() > 1e-12).then(|| sum.normalize()));
    for d in trials {
        if inward.iter().all(|a| a.dot(&d) >= sin_half) {
            return true;
        }
    }
    false
}

/// How the force closure of one contact set was decided (each outcome is a counted stage).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClosureDecision {
    /// A necessary condition fails: not force closure, no cone program.
    NecessaryRejects,
    /// A sufficient condition holds: force closure, no cone program.
    SufficientAccepts,
    /// The cheap tests left it open; the cone program ([`force_closure`]) decided this verdict.
    ConeProgram(bool),
}

impl ClosureDecision {
    /// Whether the set is force closure.
    pub fn force_closure(self) -> bool {
        matches!(self, ClosureDecision::SufficientAccepts | ClosureDecision::ConeProgram(true))
    }
}

/// Force closure of `frames` (object frame), the cheap tests first. Two contacts in a plane (a
/// planar restriction): the exact test of [`two_finger_planar`] (Nguyen), with the planar
/// planner's rule ([`closure_pairs`](crate::planner::planar::space::closure_pairs)): closure when
/// its margin exceeds [`FORCE_CLOSURE_MARGIN_RAD`], so that pairs on the boundary of the cones,
/// which a grid produces, are decided by geometry and not by rounding, as the planar planner
/// decides them (accepted: the sufficient test; refused: the necessary test). Three contacts in
/// space: the exact margin [`crate::grasp::force_closure::three_contact_margin`] rejects
/// (necessary test) below `-THREE_CONTACT_BAND` and accepts (sufficient test) above
/// `+THREE_CONTACT_BAND`; otherwise, or with another number of contacts,
/// [`surely_not_force_closure`] may reject, and the cone program decides the rest.
pub fn decide_force_closure(frames: &[ContactFrame], restriction: &crate::space::Restriction) -> ClosureDecision {
    use crate::grasp::force_closure::{THREE_CONTACT_BAND, three_contact_margin, two_finger_planar};
    use crate::planner::planar::space::FORCE_CLOSURE_MARGIN_RAD;
    if let [a, b] = frames
        && restriction.point_dim() == 2
    {
        let fc = two_finger_planar(a, b, restriction);
        return if fc.force_closure && fc.margin > FORCE_CLOSURE_MARGIN_RAD {
            ClosureDecision::SufficientAccepts
        } else {
            ClosureDecision::NecessaryRejects
        };
    }
    if frames.len() == 3
        && restriction.point_dim() == 3
        && let Some(m) = three_contact_margin(frames)
    {
        if m <= -THREE_CONTACT_BAND {
            return ClosureDecision::NecessaryRejects;
        }
        if m >= THREE_CONTACT_BAND {
            return ClosureDecision::SufficientAccepts;
        }
    }
    let inward: Vec<Vector3<f64>> = frames.iter().map(|c| -c.normal).collect();
    let mu = frames.iter().map(|c| c.mu).fold(0.0, f64::max);
    if surely_not_force_closure(&inward, mu) {
        return ClosureDecision::NecessaryRejects;
    }
    ClosureDecision::ConeProgram(force_closure(frames, &Vector3::zeros(), restriction).force_closure)
}

/// The contact sets of one finger subset: the product of the fingers' regions, mixed radix (the
/// first finger's index varies slowest), and which of them are force closure.
#[derive(Debug, Clone)]
pub struct SubsetSets {
    /// Finger indices (model order).
    pub fingers: Vec<usize>,
    /// Per finger of the subset, its candidate indices.
    pub regions: Vec<Vec<u32>>,
    /// Sets with distinct contacts that are force closure, by set index, ascending.
    pub closed: Vec<u64>,
    /// Sets in the product.
    pub sets: u64,
    /// Sets with distinct contacts.
    pub distinct: u64,
    /// Distinct sets that pass the cheap necessary tests (`distinct` minus the necessary rejects).
    pub necessary: u64,
    /// Sets accepted by the cheap sufficient test (force closure without the cone program).
    pub sufficient: u64,
    /// Sets decided by the cone program.
    pub cone_program: u64,
}

impl SubsetSets {
    /// The candidate indices of set `index`, one per finger of the subset.
    pub fn decode(&self, mut index: u64) -> Vec<u32> {
        let mut out = vec![0; self.regions.len()];
        for (slot, r) in out.iter_mut().zip(&self.regions).rev() {
            let n = r.len() as u64;
            *slot = r[(index % n) as usize];
            index /= n;
        }
        out
    }
}

/// The restriction of `model` in the object frame at the nominal orientation `nominal` (object
/// to hand frame), under which force closure is decided once for every pose: a spatial
/// restriction is the same in every frame; a plane of motion is turned into the object frame
/// (the same plane at every pose of the search, whose orientations keep the plane, see
/// the conversion of a scenario's `[plan]` section).
pub fn object_frame_restriction(model: &SystemModel, nominal: &Matrix3<f64>) -> Restriction {
    let r = &model.restriction;
    if r.dimension == Dimension::Spatial {
        return r.clone();
    }
    let rt = nominal.transpose();
    let mut twist = r.twist_basis.clone();
    for mut c in twist.column_iter_mut() {
        let v: Vector3<f64> = rt * Vector3::new(c[0], c[1], c[2]);
        let w: Vector3<f64> = rt * Vector3::new(c[3], c[4], c[5]);
        c.copy_from_slice(&[v.x, v.y, v.z, w.x, w.y, w.z]);
    }
    Restriction { dimension: r.dimension, point_basis: rt * &r.point_basis, twist_basis: twist }
}

/// Force closure of every contact set of `fingers`, decided once, in the object frame (force
/// closure does not depend on the pose): the cheap tests first ([`decide_force_closure`]), the
/// exact cone program ([`force_closure`]) for the sets they leave open. For a spatial model;
/// [`subset_sets_in`] takes the restriction in the object frame.
pub fn subset_sets(
    model: &SystemModel,
    fingers: &[usize],
    regions: &[Vec<u32>],
    candidates: &[Candidate],
    mu: f64,
) -> Result<SubsetSets, Error> {
    subset_sets_in(&model.restriction, fingers, regions, candidates, mu)
}

/// [`subset_sets`] under `restriction`, the model's in the object frame
/// ([`object_frame_restriction`]).
pub fn subset_sets_in(
    restriction: &Restriction,
    fingers: &[usize],
    regions: &[Vec<u32>],
    candidates: &[Candidate],
    mu: f64,
) -> Result<SubsetSets, Error> {
    let regions: Vec<Vec<u32>> = fingers.iter().map(|&f| regions[f].clone()).collect();
    let sets = regions.iter().try_fold(1u64, |acc, r| acc.checked_mul(r.len() as u64));
    let sets = match sets {
        Some(s) if s <= MAX_CONTACT_SETS => s,
        _ => {
            return Err(Error::invalid(
                "plan.contacts.spacing",
                format!(
                    "the finger regions hold {} candidates: more than {MAX_CONTACT_SETS} contact sets",
                    regions.iter().map(|r| r.len().to_string()).collect::<Vec<_>>().join(" x ")
                ),
                "give a larger spacing, a narrower normal_cone_deg or a smaller within_m",
            ));
        }
    };
    let mut out = SubsetSets {
        fingers: fingers.to_vec(),
        regions,
        closed: Vec::new(),
        sets,
        distinct: 0,
        necessary: 0,
        sufficient: 0,
        cone_program: 0,
    };
    let decided: Vec<Option<ClosureDecision>> = (0..sets)
        .into_par_iter()
        .map(|i| {
            let idx = out.decode(i);
            let distinct = idx.iter().enumerate().all(|(k, a)| !idx[..k].contains(a));
            if !distinct {
                return None;
            }
            let frames: Vec<ContactFrame> = idx
                .iter()
                .map(|&k| {
                    let c = &candidates[k as usize].surface;
                    ContactFrame { position: c.point, normal: c.normal, mu }
                })
                .collect();
            Some(decide_force_closure(&frames, restriction))
        })
        .collect();
    for (i, d) in decided.into_iter().enumerate() {
        let Some(d) = d else { continue };
        out.distinct += 1;
        match d {
            ClosureDecision::NecessaryRejects => {}
            ClosureDecision::SufficientAccepts => {
                out.necessary += 1;
                out.sufficient += 1;
            }
            ClosureDecision::ConeProgram(_) => {
                out.necessary += 1;
                out.cone_program += 1;
            }
        }
        if d.force_closure() {
            out.closed.push(i as u64);
        }
    }
    Ok(out)
}

/// Where a finger on a contact at a pose fell out, in stage order (`Pass` passed every one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum FingerStage {
    /// The fingertip sphere's centre lies beyond the finger's reach (the sum of its link lengths).
    Unreachable = 0,
    /// Inverse kinematics found no solution.
    InverseKinematics = 1,
    /// A joint outside its limits.
    JointLimit = 2,
    /// The contact Jacobian's `sigma_min / sigma_max` below `plan.min_jacobian_ratio`.
    Singular = 3,
    /// Every finger test passed.
    Pass = 4,
}

/// Stages of [`FingerStage`] before `Pass`.
pub const FINGER_STAGES: usize = 4;

/// Upper bound of the distance from the first joint to the tip over every posture, m.
pub fn reach_m(finger: &FingerModel) -> f64 {
    let kin = forward_kinematics(finger, &vec![0.0; finger.dof()]);
    (0..finger.dof()).map(|j| kin.link_vector(j).norm()).sum()
}

/// The finger tests of `finger` (index `i` in the model) on `c` with the object at `pose`, as
/// [`crate::system::configuration::configure`] places a finger (sphere centre at `c + r n`,
/// square fingers by inverse kinematics, redundant ones by the posture rule).
pub fn finger_stage(
    model: &SystemModel,
    i: usize,
    reach: f64,
    c: &Candidate,
    pose: &ObjectPose,
    min_ratio: f64,
) -> FingerStage {
    finger_placement(model, i, reach, c, pose, min_ratio).0
}

/// [`finger_stage`] and, when every finger test passed, the joint angles (rad) that
/// [`crate::system::configuration::configure`] gives the finger on `c` (the criterion kernel's
/// tables are built at them).
pub fn finger_placement(
    model: &SystemModel,
    i: usize,
    reach: f64,
    c: &Candidate,
    pose: &ObjectPose,
    min_ratio: f64,
) -> (FingerStage, Option<Vec<f64>>) {
    let finger = &model.hand.fingers[i];
    let r = &model.restriction;
    let point = pose.transform_point(&c.surface.point);
    let normal = pose.rotation * c.surface.normal;
    let centre = if finger.tip_radius > 0.0 { point + finger.tip_radius * normal } else { point };
    let first = forward_kinematics(finger, &vec![0.0; finger.dof()]).joint_origins.first().copied();
    if first.is_some_and(|o| (centre - o).norm() > reach * (1.0 + 1e-9)) {
        return (FingerStage::Unreachable, None);
    }
    let solved = if finger.dof() == r.point_dim() {
        inverse_kinematics(finger, i, &centre, None)
    } else {
        nearest_posture(finger, i, &r.point_basis, &centre, &rest_posture(finger, None))
    };
    let angles = match solved {
        Ok(s) => s.q,
        Err(Infeasibility::Unreachable { .. }) => return (FingerStage::Unreachable, None),
        Err(_) => return (FingerStage::InverseKinematics, None),
    };
    if check_joint_limits(finger, i, &angles).is_err() {
        return (FingerStage::JointLimit, None);
    }
    let kin = forward_kinematics(finger, &angles);
    let u = if finger.tip_radius > 0.0 {
        let last = kin.link_rotations.last().copied().unwrap_or(finger.base_rotation);
        last.transpose() * (point - kin.tip)
    } else {
        Vector3::zeros()
    };
    let eff = contact_finger(finger, &u);
    let jac = r.point_basis.transpose() * tip_jacobian(&eff, &forward_kinematics(&eff, &angles));
    let ratio = crate::linalg::inverse_condition(&jac).unwrap_or(0.0);
    if ratio.is_nan() || ratio < min_ratio { (FingerStage::Singular, None) } else { (FingerStage::Pass, Some(angles)) }
}

/// `model` with the fingers of `subset` on `contacts` (candidates, object frame) with friction
/// `mu`: the system that `analyze` builds from the grasp's overrides.
pub fn grasp_model(model: &SystemModel, subset: &[usize], contacts: &[&Candidate], mu: f64) -> SystemModel {
    let mut m = model.clone();
    m.hand.fingers = subset.iter().map(|&f| model.hand.fingers[f].clone()).collect();
    m.contacts = contacts.iter().map(|c| ContactModel { surface: c.surface, mu }).collect();
    m
}

/// The light model the criterion runs on: the grasp model without the mesh (the criterion needs
/// the mass and inertia only) and, under the paper's stiffness, the pairwise internal-force rule.
pub fn criterion_template(model: &SystemModel, subset: &[usize], options: &AnalysisOptions) -> SystemModel {
    let light = SystemModel {
        hand: crate::hand::HandModel { fingers: subset.iter().map(|&f| model.hand.fingers[f].clone()).collect() },
        object: ObjectModel {
            mass: model.object.mass,
            inertia: model.object.inertia,
            shape: Shape::Polyhedron(tiny_cube()),
        },
        contacts: Vec::new(),
        task: model.task.clone(),
        restriction: model.restriction.clone(),
        gravity: model.gravity,
        internal_force_n: model.internal_force_n,
        internal_force_rule: model.internal_force_rule,
    };
    if options.stiffness == StiffnessModel::Paper {
        SystemModel { internal_force_rule: InternalForceRule::PairwiseSqueeze, ..light }
    } else {
        light
    }
}

fn tiny_cube() -> crate::object::Polyhedron {
    // A placeholder shape: never read on the criterion's path.
    crate::object::Polyhedron::cuboid(&Vector3::repeat(1e-3), "plan").unwrap_or_else(|_| unreachable!("a valid cube"))
}

/// A candidate that passed the criterion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Survivor {
    /// `c`.
    pub condition_number: f64,
    /// Precision angle, degrees.
    pub angle_deg: f64,
    /// Pose index.
    pub pose: u32,
    /// Finger subset index.
    pub subset: u32,
    /// Contact set index within the subset.
    pub set: u64,
}

impl Survivor {
    /// The ranking: larger `c` first, ties by pose, subset and set index (a total order, so the
    /// result does not depend on the order of evaluation).
    pub fn rank_cmp(&self, other: &Self) -> std::cmp::Ordering {
        other
            .condition_number
            .total_cmp(&self.condition_number)
            .then(self.pose.cmp(&other.pose))
            .then(self.subset.cmp(&other.subset))
            .then(self.set.cmp(&other.set))
    }
}

/// Counts of one pose (or a sum of poses) through the per-candidate stages.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseCounts {
    /// Candidates evaluated (force-closure sets at the pose).
    pub evaluated: u64,
    /// Candidates whose fingers all passed stage `k` of [`FingerStage`].
    pub finger_pass: [u64; FINGER_STAGES],
    /// Candidates placed as a whole (grasp matrix of full rank, configuration found).
    pub configured: u64,
    /// Candidates with a full-rank `N`.
    pub full_rank: u64,
    /// Candidates with the precision angle within tolerance.
    pub precision_direction: u64,
    /// (pose, finger, contact) entries of the finger tables computed.
    pub finger_entries: u64,
    /// (pose, finger, contact) tables of the criterion kernel built.
    pub kernel_tables: u64,
    /// Candidates whose criterion the fast kernel computed.
    pub criterion_kernel: u64,
    /// Candidates whose criterion the general analysis computed (outside the kernel's scope).
    pub criterion_general: u64,
}

impl PoseCounts {
    /// Add the counts `o` (of other poses).
    pub fn add(&mut self, o: &PoseCounts) {
        self.evaluated += o.evaluated;
        for (a, b) in self.finger_pass.iter_mut().zip(&o.finger_pass) {
            *a += b;
        }
        self.configured += o.configured;
        self.full_rank += o.full_rank;
        self.precision_direction += o.precision_direction;
        self.finger_entries += o.finger_entries;
        self.kernel_tables += o.kernel_tables;
        self.criterion_kernel += o.criterion_kernel;
        self.criterion_general += o.criterion_general;
    }
}

/// Everything the search needs, pose-independent.
pub struct SearchInput<'a> {
    /// The model (full hand).
    pub model: &'a SystemModel,
    /// The settings.
    pub settings: &'a SpatialPlanSettings,
    /// Analysis options.
    pub options: &'a AnalysisOptions,
    /// Contact candidates.
    pub candidates: &'a [Candidate],
    /// Per subset, its contact sets.
    pub subsets: &'a [SubsetSets],
    /// Per finger, its reach, m.
    pub reach: &'a [f64],
    /// Whether the criterion may take the fast kernel (`false`: every candidate through the
    /// general path, for the tests and the benchmark's comparison).
    pub fast_kernel: bool,
    /// The kernel's instruction set (bit-identical results on every one, see `planner/isa.rs`).
    pub isa: Isa,
}

/// The candidates to evaluate at one pose: per subset, the indices into its `closed` list;
/// `None` means every one.
pub type PoseWork = Vec<Option<Vec<u32>>>;

/// One (finger, contact) entry of a pose's cache.
#[derive(Debug, Clone, Copy)]
enum FingerCell {
    /// Not yet tested.
    Untested,
    /// Fell out at this stage.
    Failed(FingerStage),
    /// Passed every finger test; the joint angles (rad) of a square finger whose kernel table is
    /// not yet built.
    Passed([f64; SQUARE_FINGER_JOINTS]),
    /// Passed; a finger outside the kernel (redundant): the general path only.
    PassedGeneral,
    /// Passed; its kernel table at this index of the pose's arena.
    Table(u32),
    /// Passed, but its contact Jacobian has no inverse: the candidates on it take the general path.
    NoTable,
}

impl FingerCell {
    fn stage(&self) -> Option<FingerStage> {
        match self {
            FingerCell::Untested => None,
            FingerCell::Failed(s) => Some(*s),
            _ => Some(FingerStage::Pass),
        }
    }
}

/// Bytes of one (finger, contact) entry of a pose's cache (the finger tests' verdict and the joint
/// angles), for the memory statement.
pub const FINGER_CELL_BYTES: usize = std::mem::size_of::<FingerCell>();

/// Bytes of one kernel table ([`FingerContactTable`]), built once per (pose, finger, contact)
/// that a candidate reaching the criterion uses.
pub const FINGER_TABLE_BYTES: usize = std::mem::size_of::<FingerContactTable>();

/// The finger tests of finger `f` on candidate `cand` at `pose`, as a cell of the pose's cache
/// (with the joint angles when the finger takes part in a kernel subset).
fn finger_cell(
    input: &SearchInput<'_>,
    kernel_fingers: &[bool],
    f: usize,
    cand: usize,
    pose: &ObjectPose,
) -> FingerCell {
    let (st, angles) = finger_placement(
        input.model,
        f,
        input.reach[f],
        &input.candidates[cand],
        pose,
        input.settings.min_jacobian_ratio,
    );
    match (st, angles) {
        (FingerStage::Pass, Some(q)) if kernel_fingers[f] && q.len() == SQUARE_FINGER_JOINTS => {
            FingerCell::Passed([q[0], q[1], q[2]])
        }
        (FingerStage::Pass, _) => FingerCell::PassedGeneral,
        (s, _) => FingerCell::Failed(s),
    }
}

/// (finger, contact) cells per rayon task at one pose: a finger's inverse kinematics or table
/// costs some microseconds.
const CELLS_PER_TASK: usize = 4;
/// Candidates per rayon task at one pose: the kernel costs some microseconds a candidate.
const CANDIDATES_PER_TASK: usize = 32;
/// Candidates of one pose held at once (their subset, set and contacts: some 24 bytes each), so
/// that a pose of millions of contact sets is evaluated in parts of bounded memory.
const CANDIDATES_PER_PART: usize = 1 << 16;

/// The candidates of one pose: per candidate its subset, its contact set and, at `offset` in
/// `contacts`, one candidate index per finger of the subset.
struct PoseJobs {
    jobs: Vec<(u32, u64, u32)>,
    contacts: Vec<u32>,
}

impl PoseJobs {
    /// Candidates `range` of the pose's work (the subsets in order, each's chosen sets in order).
    fn new(input: &SearchInput<'_>, work: &PoseWork, range: std::ops::Range<usize>) -> Self {
        let mut out = PoseJobs { jobs: Vec::with_capacity(range.len()), contacts: Vec::new() };
        let mut start = 0;
        for (si, sub) in input.subsets.iter().enumerate() {
            let Some(selection) = work.get(si) else { continue };
            let n = selection.as_ref().map_or(sub.closed.len(), Vec::len);
            let (lo, hi) = (range.start.max(start), range.end.min(start + n));
            for j in lo..hi {
                let ci = selection.as_ref().map_or(j - start, |v| v[j - start] as usize);
                let set = sub.closed[ci];
                out.jobs.push((si as u32, set, out.contacts.len() as u32));
                out.contacts.extend(sub.decode(set));
            }
            start += n;
        }
        out
    }

    /// Candidates of the pose's work.
    fn count(input: &SearchInput<'_>, work: &PoseWork) -> usize {
        input.subsets.iter().zip(work).map(|(sub, w)| w.as_ref().map_or(sub.closed.len(), Vec::len)).sum::<usize>()
    }

    /// The subset, the set and the contacts (one per finger of the subset) of candidate `j`.
    fn get<'a>(&'a self, input: &'a SearchInput<'_>, j: usize) -> (usize, u64, &'a [usize], &'a [u32]) {
        let (si, set, at) = self.jobs[j];
        let fingers = &input.subsets[si as usize].fingers;
        (si as usize, set, fingers, &self.contacts[at as usize..at as usize + fingers.len()])
    }
}

/// Evaluate one pose: the finger tests (once per finger and contact that a candidate needs,
/// kept in the pose's cache), the kernel's per (finger, contact) tables (once each), then each
/// candidate's criterion: through the fast kernel ([`kernel::evaluate`]) when the subset's model
/// is inside [`kernel::fast_path_support`], else (a redundant finger, a planar restriction, the
/// internal-force stiffness, or a table that cannot be built) through the general analysis
/// ([`general_criterion`]); returns the survivors and the counts.
///
/// Each stage runs in parallel over its cells or candidates and computes exactly what a
/// candidate-by-candidate pass would: a candidate's fingers are tested in the subset's order up
/// to the first that is out of reach, and its tables built in that order up to the first that
/// cannot be, so the finger tests and tables are done in rounds, one finger position a round,
/// each cell once. Every cell is a function of its finger, contact and pose alone, and the
/// survivors and counts are collected in candidate order: the result does not depend on the
/// thread count.
pub fn evaluate_pose(input: &SearchInput<'_>, pose_index: usize, work: &PoseWork) -> (Vec<Survivor>, PoseCounts) {
    let s = input.settings;
    let pose = s.pose(pose_index);
    let nf = input.model.hand.fingers.len();
    let nc = input.candidates.len();
    let mut counts = PoseCounts::default();
    // The subsets' kernel terms at this pose (None: the general path), and the fingers that take
    // part in a kernel subset (their passing entries keep the joint angles for the tables).
    let mut templates = Vec::with_capacity(input.subsets.len());
    let mut terms: Vec<Option<PoseTerms>> = Vec::with_capacity(input.subsets.len());
    let mut kernel_fingers = vec![false; nf];
    for (si, sub) in input.subsets.iter().enumerate() {
        let template = criterion_template(input.model, &sub.fingers, input.options);
        let t = if input.fast_kernel && work.get(si).is_some() {
            PoseTerms::new(&template, &pose, input.options).ok()
        } else {
            None
        };
        if t.is_some() {
            for &f in &sub.fingers {
                kernel_fingers[f] = true;
            }
        }
        templates.push(template);
        terms.push(t);
    }
    let rounds = input.subsets.iter().map(|x| x.fingers.len()).max().unwrap_or(0);
    let mut cells = vec![FingerCell::Untested; nf * nc];
    let mut queued = vec![false; nf * nc];
    let mut tables: Vec<FingerContactTable> = Vec::new();
    let mut table_queued = vec![false; nf * nc];
    let passes = |fingers: &[usize], idx: &[u32], cells: &[FingerCell]| -> FingerStage {
        let mut worst = FingerStage::Pass;
        for (&f, &c) in fingers.iter().zip(idx) {
            // A candidate passes stage k when all its fingers do, so the other fingers are
            // tested after a failure too (their verdicts are kept per pose), unless none can
            // make it worse.
            worst = worst.min(cells[f * nc + c as usize].stage().unwrap_or(FingerStage::Unreachable));
            if worst == FingerStage::Unreachable {
                break;
            }
        }
        worst
    };
    let mut out = Vec::new();
    let total = PoseJobs::count(input, work);
    for start in (0..total).step_by(CANDIDATES_PER_PART) {
        let jobs = PoseJobs::new(input, work, start..(start + CANDIDATES_PER_PART).min(total));
        // The finger tests, round k: the k-th finger of every candidate whose earlier fingers are all
        // within reach.
        for k in 0..rounds {
            let mut needed: Vec<usize> = Vec::new();
            for j in 0..jobs.jobs.len() {
                let (_, _, fingers, idx) = jobs.get(input, j);
                if k >= fingers.len() {
                    continue;
                }
                let reachable =
                    (0..k).all(|i| cells[fingers[i] * nc + idx[i] as usize].stage() != Some(FingerStage::Unreachable));
                let at = fingers[k] * nc + idx[k] as usize;
                if reachable && !queued[at] {
                    queued[at] = true;
                    needed.push(at);
                }
            }
            let done: Vec<FingerCell> = needed
                .par_iter()
                .with_min_len(CELLS_PER_TASK)
                .map(|&at| finger_cell(input, &kernel_fingers, at / nc, at % nc, &pose))
                .collect();
            counts.finger_entries += needed.len() as u64;
            for (&at, cell) in needed.iter().zip(done) {
                cells[at] = cell;
            }
        }
        // The kernel tables, round k: the k-th finger's of every kernel candidate whose fingers all
        // passed and whose earlier tables exist.
        for k in 0..rounds {
            let mut needed: Vec<usize> = Vec::new();
            for j in 0..jobs.jobs.len() {
                let (si, _, fingers, idx) = jobs.get(input, j);
                if terms[si].is_none() || k >= fingers.len() || passes(fingers, idx, &cells) != FingerStage::Pass {
                    continue;
                }
                let built = (0..k).all(|i| matches!(cells[fingers[i] * nc + idx[i] as usize], FingerCell::Table(_)));
                let at = fingers[k] * nc + idx[k] as usize;
                if built && matches!(cells[at], FingerCell::Passed(_)) && !table_queued[at] {
                    table_queued[at] = true;
                    needed.push(at);
                }
            }
            let done: Vec<Option<FingerContactTable>> = needed
                .par_iter()
                .with_min_len(CELLS_PER_TASK)
                .map(|&at| {
                    let FingerCell::Passed(q) = cells[at] else { return None };
                    let contact = pose.transform_point(&input.candidates[at % nc].surface.point);
                    FingerContactTable::new(input.model, at / nc, &q, &contact, &pose.position).ok()
                })
                .collect();
            for (&at, t) in needed.iter().zip(done) {
                cells[at] = match t {
                    Some(t) => {
                        tables.push(t);
                        FingerCell::Table(tables.len() as u32 - 1)
                    }
                    None => FingerCell::NoTable,
                };
            }
        }
        // The criterion of every candidate, in order.
        let parts: Vec<(Vec<Survivor>, PoseCounts)> = (0..jobs.jobs.len())
            .into_par_iter()
            .with_min_len(CANDIDATES_PER_TASK)
            .fold(
                || (Vec::new(), PoseCounts::default(), vec![None::<SystemModel>; templates.len()]),
                |(mut out, mut counts, mut local), j| {
                    let (si, set, fingers, idx) = jobs.get(input, j);
                    counts.evaluated += 1;
                    let worst = passes(fingers, idx, &cells);
                    for (k, slot) in counts.finger_pass.iter_mut().enumerate() {
                        if worst as usize > k {
                            *slot += 1;
                        }
                    }
                    if worst != FingerStage::Pass {
                        return (out, counts, local);
                    }
                    // The kernel when the subset and every finger's table allow it.
                    let mut fast = None;
                    if let Some(t) = &terms[si]
                        && !fingers.is_empty()
                        && fingers.len() <= MAX_FINGERS
                    {
                        let mut refs: [Option<&FingerContactTable>; MAX_FINGERS] = [None; MAX_FINGERS];
                        let mut all = true;
                        for (r, (&f, &c)) in refs.iter_mut().zip(fingers.iter().zip(idx)) {
                            match cells[f * nc + c as usize] {
                                FingerCell::Table(i) => *r = Some(&tables[i as usize]),
                                _ => {
                                    all = false;
                                    break;
                                }
                            }
                        }
                        if all {
                            let first = refs[0].unwrap_or_else(|| unreachable!("a table per finger"));
                            let refs: [&FingerContactTable; MAX_FINGERS] = refs.map(|r| r.unwrap_or(first));
                            match input.isa.spatial_evaluate_screened(t, &refs[..fingers.len()]) {
                                Ok(Screened::Evaluated(c)) => fast = Some(c),
                                Ok(Screened::OutsideTolerance) => {
                                    // N N^T proves a finite c and an angle beyond the tolerance:
                                    // counted as the full kernel's result would be, without its
                                    // eigenvectors.
                                    counts.criterion_kernel += 1;
                                    counts.configured += 1;
                                    counts.full_rank += 1;
                                    return (out, counts, local);
                                }
                                Err(_) => {}
                            }
                        }
                    }
                    let result = match fast {
                        Some(c) => {
                            counts.criterion_kernel += 1;
                            Ok(c)
                        }
                        None => {
                            counts.criterion_general += 1;
                            let template = local[si].get_or_insert_with(|| templates[si].clone());
                            template.contacts = idx
                                .iter()
                                .map(|&k| ContactModel { surface: input.candidates[k as usize].surface, mu: s.mu })
                                .collect();
                            general_criterion(template, &pose, input.options)
                        }
                    };
                    match result {
                        Ok(c) => {
                            counts.configured += 1;
                            if let (Some(cn), Some(angle)) = (
                                c.condition_number.filter(|v| v.is_finite()),
                                c.precision_angle_deg.filter(|v| v.is_finite()),
                            ) {
                                counts.full_rank += 1;
                                if angle <= s.angle_tolerance_deg {
                                    counts.precision_direction += 1;
                                    out.push(Survivor {
                                        condition_number: cn,
                                        angle_deg: angle,
                                        pose: pose_index as u32,
                                        subset: si as u32,
                                        set,
                                    });
                                }
                            }
                        }
                        Err(Infeasibility::RankDeficientN { .. } | Infeasibility::UndecomposableN { .. }) => {
                            counts.configured += 1;
                        }
                        Err(_) => {}
                    }
                    (out, counts, local)
                },
            )
            .map(|(out, counts, _)| (out, counts))
            .collect();
        for (sv, c) in parts {
            out.extend(sv);
            counts.add(&c);
        }
    }
    counts.kernel_tables += tables.len() as u64;
    (out, counts)
}

/// The result of the search over the poses.
pub struct SearchOutcome {
    /// Every survivor of the criterion, ranked ([`Survivor::rank_cmp`]).
    pub survivors: Vec<Survivor>,
    /// Summed counts (of the batches done, those of a resumed checkpoint included).
    pub counts: PoseCounts,
    /// Poses visited.
    pub poses_visited: u64,
    /// Whether the whole space was enumerated.
    pub exhaustive: bool,
    /// Whether the time budget stopped the search early.
    pub stopped_by_time: bool,
    /// Whether the cancellation flag stopped the search early.
    pub interrupted: bool,
    /// Candidates in the space (poses x force-closure sets).
    pub space: u64,
    /// How far the search came: batches, poses and candidates done out of how many.
    pub progress: SearchProgress,
    /// Candidates evaluated by this call (without those of a resumed checkpoint), for the speed.
    pub evaluated_here: u64,
    /// When the search stopped before its last batch (interrupted or out of time): the state it
    /// resumes from ([`SearchControl::resume`]).
    pub state: Option<SearchState>,
}

/// How far a search over the poses came, in the units it stops between.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchProgress {
    /// Batches of [`POSE_BATCH`] poses done (the batches run in a fixed order).
    pub batches_done: u64,
    /// Batches in the whole search.
    pub batches: u64,
    /// Poses visited.
    pub poses_done: u64,
    /// Poses to visit: every pose of the space, or those holding a sampled candidate.
    pub poses: u64,
    /// Candidates evaluated.
    pub candidates_done: u64,
    /// Candidates to evaluate: the space when enumerated, else `plan.budget_evaluations`.
    pub candidates: u64,
}

/// A survivor as a checkpoint stores it: `[pose, subset, set, c bits, angle bits]`, the two
/// numbers as the bits of their `f64` (`f64::to_bits`), so that a resumed search ranks exactly
/// the same values (a decimal text may not round-trip through every JSON reader).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SurvivorRecord(pub u32, pub u32, pub u64, pub u64, pub u64);

impl From<&Survivor> for SurvivorRecord {
    fn from(s: &Survivor) -> Self {
        SurvivorRecord(s.pose, s.subset, s.set, s.condition_number.to_bits(), s.angle_deg.to_bits())
    }
}

/// What a search stopped between two batches holds (the pose-independent work is not kept: it
/// is redone, deterministically, in a fraction of the search's time): how far it came, the
/// counts summed over the batches done, and every survivor of the criterion so far (stage 4
/// may need more than the top K of them, as it drops colliding and infeasible grasps).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchState {
    /// How far it came.
    pub progress: SearchProgress,
    /// Candidates in the space (checked on resume: a changed space is refused).
    pub space: u64,
    /// Counts of the batches done.
    pub counts: PoseCounts,
    /// The survivors of the criterion found in the batches done, ranked.
    pub survivors: Vec<SurvivorRecord>,
}

/// How a search may be stopped and where it starts.
#[derive(Clone, Copy)]
pub struct SearchControl<'a> {
    /// Checked before every batch of poses (as `plan.budget_s`): once set, the search stops with
    /// the batches done and reports them (`interrupted`).
    pub cancel: &'a Cancel,
    /// A state to continue from (a search of the same space stopped after some batches): its
    /// batches are skipped and its counts and survivors taken over, so that the result equals the
    /// search that was never stopped.
    pub resume: Option<&'a SearchState>,
}

impl SearchControl<'static> {
    /// Never stopped, from the start.
    pub fn none() -> Self {
        SearchControl { cancel: &crate::progress::NEVER, resume: None }
    }
}

/// Poses per batch between two looks at the clock and the cancellation flag (fixed, so the
/// batches do not depend on the thread count).
pub const POSE_BATCH: usize = 8;

/// The field of a checkpoint's search state that an error names.
const STATE_FIELD: &str = "checkpoint.search";

/// Check `state` against the search about to run (its space, poses and sets) and turn its
/// survivors back into [`Survivor`]s.
fn resume_from(
    state: &SearchState,
    expected: &SearchProgress,
    space: u64,
    input: &SearchInput<'_>,
) -> Result<Vec<Survivor>, Error> {
    let fix =
        "resume with the checkpoint that this scenario and these overrides wrote, or start afresh without --resume";
    let p = &state.progress;
    let mismatch = |what: String| Error::invalid(STATE_FIELD, what, fix);
    if state.space != space
        || p.batches != expected.batches
        || p.poses != expected.poses
        || p.candidates != expected.candidates
    {
        return Err(mismatch(format!(
            "the checkpoint's search has {} candidates, {} poses in {} batches; this one {space}, {} in {}",
            state.space, p.poses, p.batches, expected.poses, expected.batches
        )));
    }
    let poses_done = (p.batches_done * POSE_BATCH as u64).min(p.poses);
    if p.batches_done > p.batches || p.poses_done != poses_done || p.candidates_done != state.counts.evaluated {
        return Err(mismatch(format!(
            "inconsistent progress: {} of {} batches, {} poses (expected {poses_done}), {} candidates done but {} counted",
            p.batches_done, p.batches, p.poses_done, p.candidates_done, state.counts.evaluated
        )));
    }
    let mut out = Vec::with_capacity(state.survivors.len());
    for (k, r) in state.survivors.iter().enumerate() {
        let &SurvivorRecord(pose, subset, set, c, a) = r;
        let known = input.subsets.get(subset as usize).is_some_and(|s| s.closed.binary_search(&set).is_ok());
        let (c, a) = (f64::from_bits(c), f64::from_bits(a));
        if (pose as usize) >= input.settings.pose_count() || !known || !c.is_finite() || !a.is_finite() {
            return Err(mismatch(format!("survivor {k} is not a candidate of this search")));
        }
        out.push(Survivor { condition_number: c, angle_deg: a, pose, subset, set });
    }
    Ok(out)
}

/// `k` distinct integers of `[0, n)` drawn uniformly with `rng` (Floyd's algorithm: `k` draws
/// whatever `n`), ascending. `k <= n`.
fn floyd_sample(rng: &mut ChaCha8Rng, n: u64, k: u64) -> BTreeSet<u64> {
    let mut drawn = BTreeSet::new();
    for j in n - k..n {
        let t = rng.random_range(0..=j);
        if !drawn.insert(t) {
            drawn.insert(j);
        }
    }
    drawn
}

/// Search the poses: every candidate when the space fits `budget_evaluations`, else that many
/// drawn without replacement with `seed` (uniformly, or `sets_per_sampled_pose` at each of
/// fewer poses); the poses in a seeded order, rayon over the poses of a
/// batch, the batches in order. `control` may stop the search between two batches and may resume
/// it from a stopped search's [`SearchState`].
pub fn search(
    input: &SearchInput<'_>,
    progress: Progress<'_>,
    start: Instant,
    control: SearchControl<'_>,
) -> Result<SearchOutcome, Error> {
    search_part(input, progress, start, control, None)
}

/// The poses a search visits, in its order, and the candidates at each: fixed by the settings
/// and the seed (see [`search`]).
pub struct Schedule {
    /// The poses, in the order visited.
    pub poses: Vec<usize>,
    /// Per pose of `poses`, the sampled candidates (empty when exhaustive: every candidate).
    pub work: Vec<PoseWork>,
    /// Whether the whole space is enumerated.
    pub exhaustive: bool,
    /// Candidates in the space (poses x force-closure sets).
    pub space: u64,
}

impl Schedule {
    /// Batches of [`POSE_BATCH`] poses.
    pub fn batches(&self) -> usize {
        self.poses.len().div_ceil(POSE_BATCH)
    }

    /// Candidates to evaluate: the space when enumerated, else `plan.budget_evaluations`.
    pub fn candidates(&self, settings: &SpatialPlanSettings) -> u64 {
        if self.exhaustive { self.space } else { settings.budget_evaluations }
    }
}

/// The [`Schedule`] of the search of `input`.
///
/// # Errors
/// A space beyond `plan.max_candidates`.
pub fn schedule(input: &SearchInput<'_>) -> Result<Schedule, Error> {
    let s = input.settings;
    let poses = s.pose_count();
    let per_pose: u64 = input.subsets.iter().map(|x| x.closed.len() as u64).sum();
    let space = (poses as u64).checked_mul(per_pose).filter(|&n| n <= s.max_candidates).ok_or_else(|| {
        Error::invalid(
            "plan.max_candidates",
            format!(
                "the space of {poses} poses x {per_pose} force-closure contact sets exceeds plan.max_candidates = {}",
                s.max_candidates
            ),
            "give a coarser grid, or raise plan.max_candidates",
        )
    })?;
    let exhaustive = space <= s.budget_evaluations;
    // The work per pose: all, or the sampled candidates grouped by pose.
    let mut work: Vec<PoseWork> = Vec::new();
    let mut pose_list: Vec<usize> = Vec::new();
    if exhaustive {
        pose_list = (0..poses).collect();
    } else {
        let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
        let budget = s.budget_evaluations;
        // The set index `r` of a pose's candidates ([0, per_pose), the subsets in order) into its
        // subset's list of `w`.
        let place = |w: &mut PoseWork, mut r: u64| {
            for (si, sub) in input.subsets.iter().enumerate() {
                let n = sub.closed.len() as u64;
                if r < n {
                    if let Some(Some(v)) = w.get_mut(si) {
                        v.push(r as u32);
                    }
                    break;
                }
                r -= n;
            }
        };
        match s.sets_per_sampled_pose {
            None => {
                // `budget` distinct candidates of [0, space), uniformly, grouped by pose.
                let mut current: Option<(usize, PoseWork)> = None;
                for t in floyd_sample(&mut rng, space, budget) {
                    let p = (t / per_pose) as usize;
                    if current.as_ref().is_none_or(|(q, _)| *q != p) {
                        if let Some((q, w)) = current.take() {
                            pose_list.push(q);
                            work.push(w);
                        }
                        current = Some((p, vec![Some(Vec::new()); input.subsets.len()]));
                    }
                    if let Some((_, w)) = current.as_mut() {
                        place(w, t % per_pose);
                    }
                }
                if let Some((q, w)) = current {
                    pose_list.push(q);
                    work.push(w);
                }
            }
            Some(m) => {
                // Poses first, then `m` distinct sets at each (as many poses as the budget needs;
                // more sets a pose when the poses run out), `budget` candidates in all.
                let m = m.min(per_pose).max(budget.div_ceil(poses as u64));
                let visited = budget.div_ceil(m);
                let mut left = budget;
                for p in floyd_sample(&mut rng, poses as u64, visited) {
                    let n = m.min(left);
                    left -= n;
                    let mut w: PoseWork = vec![Some(Vec::new()); input.subsets.len()];
                    for r in floyd_sample(&mut rng, per_pose, n) {
                        place(&mut w, r);
                    }
                    pose_list.push(p as usize);
                    work.push(w);
                }
            }
        }
    }
    // Visit the poses in a seeded random order (Fisher-Yates), so that a search stopped by its
    // time budget has seen poses from the whole space, not its first corner. Without a stop the
    // order does not matter: the survivors are ranked by a total order.
    let mut order: Vec<usize> = (0..pose_list.len()).collect();
    let mut shuffle = ChaCha8Rng::seed_from_u64(s.seed.wrapping_add(1));
    for i in (1..order.len()).rev() {
        let j = shuffle.random_range(0..=i);
        order.swap(i, j);
    }
    let pose_list: Vec<usize> = order.iter().map(|&i| pose_list[i]).collect();
    if !exhaustive {
        work = order.iter().map(|&i| work[i].clone()).collect();
    }
    Ok(Schedule { poses: pose_list, work, exhaustive, space })
}

/// [`search`] of the batches of `part` only (all with `None`): a part visits the batches of its
/// range ([`Part::range`] of the batches) and is never resumed; the sum of the counts of the
/// parts of a search and the merged ranking of their survivors are those of the whole search.
///
/// # Errors
/// As [`search`], and a part with a resumed state (the field `shard` is named).
pub fn search_part(
    input: &SearchInput<'_>,
    progress: Progress<'_>,
    start: Instant,
    control: SearchControl<'_>,
    part: Option<Part>,
) -> Result<SearchOutcome, Error> {
    let s = input.settings;
    let Schedule { poses: pose_list, work, exhaustive, space } = schedule(input)?;
    let every: PoseWork = vec![None; input.subsets.len()];
    let total = pose_list.len() as u64;
    let batches = pose_list.len().div_ceil(POSE_BATCH);
    let mut progress_now = SearchProgress {
        batches_done: 0,
        batches: batches as u64,
        poses_done: 0,
        poses: total,
        candidates_done: 0,
        candidates: if exhaustive { space } else { s.budget_evaluations },
    };
    let (mut survivors, mut counts) = match control.resume {
        Some(state) => (resume_from(state, &progress_now, space, input)?, state.counts),
        None => (Vec::new(), PoseCounts::default()),
    };
    if part.is_some() && control.resume.is_some() {
        return Err(Error::invalid("shard", "a shard is searched whole, never resumed", "run the shard afresh"));
    }
    let range = part.map_or(0..batches, |p| p.range(batches));
    let first = control.resume.map_or(range.start, |st| st.progress.batches_done as usize);
    let resumed_evaluated = counts.evaluated;
    let mut visited = if part.is_some() { 0 } else { (first * POSE_BATCH).min(pose_list.len()) as u64 };
    let done = std::sync::atomic::AtomicU64::new(visited);
    // A part's progress counts its own poses.
    let total = match part {
        Some(_) => {
            ((range.end * POSE_BATCH).min(pose_list.len()) - (range.start * POSE_BATCH).min(pose_list.len())) as u64
        }
        None => total,
    };
    let (mut stopped_by_time, mut interrupted) = (false, false);
    let mut batches_done = first;
    for (b, chunk) in pose_list.chunks(POSE_BATCH).enumerate().take(range.end).skip(first) {
        if control.cancel.is_cancelled() {
            interrupted = true;
            break;
        }
        if let Some(limit) = s.budget_s
            && start.elapsed().as_secs_f64() >= limit
        {
            stopped_by_time = true;
            break;
        }
        let results: Vec<(Vec<Survivor>, PoseCounts)> = chunk
            .par_iter()
            .enumerate()
            .map(|(k, &p)| {
                let w = if exhaustive { &every } else { &work[b * POSE_BATCH + k] };
                let r = evaluate_pose(input, p, w);
                let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                progress(ProgressUpdate { stage: "planning", done: d, total });
                r
            })
            .collect();
        for (sv, c) in results {
            survivors.extend(sv);
            counts.add(&c);
            visited += 1;
        }
        batches_done = b + 1;
    }
    survivors.sort_by(Survivor::rank_cmp);
    progress_now.batches_done = batches_done as u64;
    progress_now.poses_done = visited;
    progress_now.candidates_done = counts.evaluated;
    let state = (part.is_none() && batches_done < range.end).then(|| SearchState {
        progress: progress_now,
        space,
        counts,
        survivors: survivors.iter().map(SurvivorRecord::from).collect(),
    });
    Ok(SearchOutcome {
        survivors,
        counts,
        poses_visited: visited,
        exhaustive,
        stopped_by_time,
        interrupted,
        space,
        progress: progress_now,
        evaluated_here: counts.evaluated - resumed_evaluated,
        state,
    })
}
