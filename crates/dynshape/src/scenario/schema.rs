//! The scenario file schema (TOML). Every field, its unit and its default are documented here and
//! in `docs/scenario.md`; [`Scenario::resolve`] fills in every default so that a resolved scenario
//! written to a result file reproduces the run exactly.
//!
//! Vectors have 2 components in a planar scenario (the hand frame's x-y plane) and 3 in a spatial
//! one. Points fixed on the object (contacts, task point, centre of mass) are in the *shape frame*,
//! the frame in which the shape's vertices are given; the object frame of the paper has its origin
//! at the centre of mass and the axes of the shape frame.

use serde::{Deserialize, Serialize};

use crate::accuracy::output_controllability::NConvention;
use crate::analysis::{DEFAULT_SAMPLE_PERIOD_S, PAPER_DISTURBANCE_VARIANCE_N2M2, PAPER_HORIZON_S};
use crate::hand::ElbowBranch;
use crate::planner::planar::space::paper;
use crate::planner::refine::DEFAULT_REFINE_EVALUATIONS;
use crate::simulation::disturbance::{DEFAULT_SEED, PAPER_RUNS};
use crate::simulation::dynamics::DEFAULT_STEP_S;
use crate::space::Dimension;
use crate::system::StiffnessModel;

/// How the disturbance is drawn: the simulation's own kind, which the file names in snake case.
pub use crate::simulation::disturbance::DisturbanceKind;

/// A whole scenario: hand, object, grasp, task, analysis and disturbance settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A short name for reports.
    #[serde(default)]
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// `"planar"` (default) or `"spatial"`.
    #[serde(default)]
    pub dimension: Dimension,
    /// Gravitational acceleration in the hand frame, m/s^2. Default: zero (the paper's examples lie
    /// in a horizontal plane).
    #[serde(default)]
    pub gravity: Option<Vec<f64>>,
    /// Spatial only: restrict the motions and forces to a plane, a planar scene written in 3-D
    /// (fingers whose joint axes are normal to the plane, a prism or mesh object): roll, pitch,
    /// yaw (rad) of a frame whose x-y plane, through the hand frame's origin, is the plane of
    /// motion; `[0, 0, 0]` is the hand frame's x-y plane, as a planar scenario's. The analysis
    /// then keeps the in-plane forces and motions only ([`crate::space::Restriction::plane`]).
    /// Default: absent (motion in space).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion_plane: Option<Vec<f64>>,
    /// The hand.
    pub hand: HandSpec,
    /// The object.
    pub object: ObjectSpec,
    /// The contacts and the internal force.
    pub grasp: GraspSpec,
    /// The task frame.
    pub task: TaskSpec,
    /// Analysis settings.
    #[serde(default)]
    pub analysis: AnalysisSpec,
    /// Disturbance model.
    #[serde(default)]
    pub disturbance: DisturbanceSpec,
    /// The grasp planner's search space and criterion (`dynshape plan`); absent: the defaults of
    /// [`PlanSpec`] (the paper's Section V).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<PlanSpec>,
    /// Nonlinear simulation settings.
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// The model's uncertainty (`dynshape robustness`, `plan.robust`): standard deviations of
    /// the object's and the hand's parameters. Absent: no uncertainty. Not written out when
    /// absent, so scenarios without it print as before.
    #[serde(default, skip_serializing_if = "UncertaintySpec::is_default")]
    pub uncertainty: UncertaintySpec,
    /// Limits of the work and memory a run may take (see [`crate::budget`]); absent: the
    /// defaults. Not written out when absent, so scenarios without it print as before.
    #[serde(default, skip_serializing_if = "LimitsSpec::is_default")]
    pub limits: LimitsSpec,
    /// `true`: the files the scenario names (`hand.urdf`, `object.shape.file`,
    /// `disturbance.series_file`) are the library's built-in files (`dynshape scenarios --export`
    /// writes them out), not paths on disk. A built-in scenario's resolved form (the `scenario`
    /// of a result's JSON) has it, so that the JSON reruns from a file. Default `false`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub builtin_files: bool,
    /// Where the files the scenario names (URDF, meshes, time series) are read from: set by
    /// [`super::load`] (the scenario file's directory, or the built-in files); not part of the file.
    #[serde(skip)]
    pub assets: super::assets::AssetRoot,
}

/// Limits of a run's work and memory, checked before anything is allocated (see
/// [`crate::budget`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LimitsSpec {
    /// Largest accepted work estimate, work units (about nanoseconds of one core). Default
    /// [`crate::budget::DEFAULT_MAX_WORK`] (1e12).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_work: Option<u64>,
    /// Largest accepted memory estimate, bytes. Default
    /// [`crate::budget::DEFAULT_MAX_MEMORY_BYTES`] (4 GiB).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_memory_bytes: Option<u64>,
}

impl LimitsSpec {
    /// Whether no limit is given (then a resolved scenario does not write the section).
    pub fn is_default(&self) -> bool {
        *self == LimitsSpec::default()
    }

    /// The budget these limits set.
    pub fn budget(&self) -> crate::budget::WorkBudget {
        let d = crate::budget::WorkBudget::default();
        crate::budget::WorkBudget {
            max_work: self.max_work.unwrap_or(d.max_work),
            max_memory_bytes: self.max_memory_bytes.unwrap_or(d.max_memory_bytes),
        }
    }
}

/// Settings of the nonlinear simulation of eq. (7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Fixed step of the 4th-order Runge-Kutta integrator, s. Default 1e-5. The white-noise sample
    /// period must be a whole multiple of it.
    #[serde(default = "default_step")]
    pub step_s: f64,
}

fn default_step() -> f64 {
    DEFAULT_STEP_S
}

impl Default for SimulationSpec {
    fn default() -> Self {
        SimulationSpec { step_s: default_step() }
    }
}

/// The hand: fingers on a fixed palm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandSpec {
    /// Line density of uniform links, kg/m, used for every link whose mass is not given. Default
    /// 1.0 kg/m (the paper's 10 g/cm).
    #[serde(default = "default_line_density")]
    pub line_density: f64,
    /// The fingers; finger `i` touches contact `i`.
    pub fingers: Vec<FingerSpec>,
    /// A URDF file describing the hand (path relative to the scenario file's directory; built-in
    /// scenarios name built-in files such as `hands/trifingerpro/trifingerpro.urdf`). With it,
    /// every finger is cut out of the file by its `tip_link` and has no `base` or `links`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub urdf: Option<String>,
    /// An MJCF (MuJoCo XML) file describing the hand, instead of `urdf` (exactly one of the two):
    /// its bodies are the links `root_link` and each finger's `tip_link` name, the world body
    /// included as `world` (built-in scenarios name built-in files such as
    /// `hands/leap_hand_right/right_hand.xml`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mjcf: Option<String>,
    /// The URDF link whose frame is the hand frame's reference (required with `urdf`); links
    /// rigidly attached to it are the palm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root_link: Option<String>,
    /// Pose of `root_link`'s frame in the hand frame: `position` (m) and `rotation` (roll, pitch,
    /// yaw, rad). Default: the identity (the hand frame is the root link's frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root_pose: Option<PoseSpec>,
    /// What a finger link of the URDF without `<inertial>` means: `"error"` (default: the URDF is
    /// refused, naming the link) or `"zero"` (the link is massless).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub missing_inertia: Option<crate::hand::urdf::MissingInertia>,
}

fn default_line_density() -> f64 {
    1.0
}

/// One finger.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FingerSpec {
    /// A name for reports. Default: `finger<i>`.
    #[serde(default)]
    pub name: Option<String>,
    /// Position of the base frame (the first joint, unless the first link has an `origin_xyz`) in
    /// the hand frame, m. Required without `hand.urdf`, absent with it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub base: Vec<f64>,
    /// Planar: rotation of the base frame about z, rad (default 0: the links point along x at zero
    /// joint angles). Spatial: roll, pitch, yaw of the base frame, rad (default 0, 0, 0).
    #[serde(default)]
    pub base_rotation: Option<Vec<f64>>,
    /// Inverse-kinematics branch: the sign of the last joint's angle, `"positive"` or `"negative"`,
    /// or `"auto"` (the solution within the limits nearest to their middle; not for the planar
    /// planner).
    pub elbow: ElbowBranch,
    /// Links from the base outwards. Required without `hand.urdf`, absent with it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub links: Vec<LinkSpec>,
    /// Given joint angles at the nominal grasp, rad, one per link, instead of inverse kinematics:
    /// the fingertip must then touch its contact (within 1e-6 m, else the grasp is infeasible with
    /// the distance reported). For a redundant finger (more joints than the contact force has
    /// components) they are also the rest posture of the posture rule. Default: none (inverse
    /// kinematics; redundant fingers rest at the middle of their joint limits). Not written out
    /// when absent, so that scenarios without it print as before.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_angles: Option<Vec<f64>>,
    /// With `hand.urdf`: the URDF link that carries the fingertip (required); the finger is the
    /// chain of joints from `hand.root_link` down to it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip_link: Option<String>,
    /// The fingertip point, m, in the tip link's frame (URDF) or the last link's frame beyond its
    /// end point `(length, 0, 0)` (hand-written). Default `[0, 0, 0]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip_offset: Option<Vec<f64>>,
    /// Radius of the fingertip sphere centred at the tip point, m; 0 (default) for a point tip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tip_radius: Option<f64>,
}

/// One link and the revolute joint that drives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// Length to the next joint (or the fingertip) along the link's x axis, m. Must be positive,
    /// or zero for a link that gives `origin_xyz`/`origin_rpy` (URDF style: offsets in the next
    /// link's origin).
    pub length: f64,
    /// Joint axis in the parent link's frame (unit after normalisation). Planar: must be z
    /// (the default); spatial: required.
    #[serde(default)]
    pub axis: Option<Vec<f64>>,
    /// Mass, kg. Default: `hand.line_density * length`.
    #[serde(default)]
    pub mass: Option<f64>,
    /// Centre of mass along the link (link frame, m). Default `[length / 2, 0, 0]`.
    #[serde(default)]
    pub com: Option<Vec<f64>>,
    /// Inertia about the centre of mass in the link frame, kg m^2: principal moments
    /// `[ixx, iyy, izz]` or the full tensor `[ixx, iyy, izz, ixy, ixz, iyz]` (URDF's entries).
    /// Default: a uniform thin rod, `[0, m l^2/12, m l^2/12]`.
    #[serde(default)]
    pub inertia: Option<Vec<f64>>,
    /// Joint limits `[lower, upper]`, rad. Default `[-pi, pi]`.
    #[serde(default)]
    pub limits: Option<Vec<f64>>,
    /// The joint's name (for reports). Default `<finger>_joint<j>`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Position of the joint frame in the parent link's end frame (the base frame for the first
    /// link), m, as URDF's `<origin xyz>`. Default zero. Planar: the z component must be 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin_xyz: Option<Vec<f64>>,
    /// Orientation of the joint frame in the parent link's end frame, roll, pitch, yaw (rad), as
    /// URDF's `<origin rpy>`; `axis` is then in the joint frame. Default zero. Planar: only yaw.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin_rpy: Option<Vec<f64>>,
    /// Largest joint torque, N m (URDF's `<limit effort>`). Default: unlimited.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub effort: Option<f64>,
}

/// The object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Mass, kg. Required, positive (a `mesh` object takes `mass` or `density`).
    pub mass: Option<f64>,
    /// The shape, in the shape frame.
    pub shape: ShapeSpec,
    /// Centre of mass in the shape frame, m. Default: the centroid (uniform density).
    #[serde(default)]
    pub com: Option<Vec<f64>>,
    /// Planar: moment of inertia about the centre of mass, about z, kg m^2. Spatial: principal
    /// moments `[ixx, iyy, izz]` about the centre of mass in the shape frame's axes (a `mesh`
    /// object also takes the full tensor `[ixx, iyy, izz, ixy, ixz, iyz]`, tensor entries with
    /// `ixy = -∫ x y dm`). Default: uniform density.
    #[serde(default)]
    pub inertia: Option<Vec<f64>>,
    /// Pose of the object frame (origin at the centre of mass) in the hand frame.
    pub pose: PoseSpec,
    /// Uniform density, kg/m^3, instead of `mass` (`mesh` objects only): mass = density x the
    /// mesh's volume. Exactly one of `mass` and `density`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
}

/// A shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// Planar: a simple polygon (convex or not), vertices `[[x, y], ...]` in m, either orientation.
    Polygon {
        /// Vertices, m.
        vertices: Vec<Vec<f64>>,
    },
    /// Planar: a regular polygon centred on the shape frame's origin.
    RegularPolygon {
        /// Number of sides (>= 3).
        sides: usize,
        /// Distance from centre to vertex, m.
        circumradius: f64,
        /// Angle of the first vertex from the x axis, rad (pi/2 puts a vertex on top).
        #[serde(default)]
        first_vertex_angle: f64,
    },
    /// Spatial: a box centred on the origin with edges along the axes.
    Box {
        /// Edge lengths `[x, y, z]`, m.
        size: Vec<f64>,
    },
    /// Spatial: a polygon in the x-y plane extruded along z, centred on z = 0.
    Prism {
        /// Vertices `[[x, y], ...]`, m.
        vertices: Vec<Vec<f64>>,
        /// Extrusion depth along z, m.
        depth: f64,
    },
    /// Spatial: the convex hull of points `[[x, y, z], ...]`, m.
    ConvexPolyhedron {
        /// Points, m.
        vertices: Vec<Vec<f64>>,
    },
    /// Spatial: a closed triangle mesh from an OBJ or STL file (the shape frame is the file's
    /// frame). See `docs/scenario.md` for the checks (closed, manifold, outward).
    Mesh {
        /// The file, `.obj` or `.stl` (any case), relative to the scenario file's directory.
        file: String,
        /// Length unit of the file's coordinates: `"m"` (default), `"cm"` or `"mm"`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        units: Option<String>,
        /// Instead of `units`: the factor that turns file coordinates into metres (e.g. 0.0254
        /// for inches). At most one of `units` and `scale`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        scale: Option<f64>,
        /// Dihedral angle above which a mesh edge is sharp, degrees, in (0, 180). Default 20.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        sharp_edge_deg: Option<f64>,
        /// Smallest distance from a contact to a sharp edge, m. Default 0.005 (the paper's 5 mm
        /// from vertices). 0 disables the check.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        edge_clearance_m: Option<f64>,
        /// Largest distance from a contact given as a `point` to the mesh surface, m (the point
        /// is projected onto the surface). Default 0.001.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        contact_tolerance_m: Option<f64>,
        /// How the file's vertices are merged: `"auto"` (default: the file's own indexing when it
        /// already closes the surface, else welded by position), `"position"` (always welded by
        /// position) or `"none"` (the file's indexing as it is).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        weld: Option<String>,
    },
}

/// An object pose in the hand frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Position of the centre of mass, m.
    pub position: Vec<f64>,
    /// Planar: `[phi]`, rotation about z, rad. Spatial: roll, pitch, yaw, rad. Default zero.
    #[serde(default)]
    pub rotation: Option<Vec<f64>>,
}

/// The grasp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspSpec {
    /// Squeeze between every pair of contacts, N. Default 10 N (the paper's `f_I`).
    #[serde(default = "default_internal_force")]
    pub internal_force: f64,
    /// Friction coefficient of contacts that do not give their own. Default 0.5 (Table I).
    #[serde(default = "default_mu")]
    pub mu: f64,
    /// One contact per finger, in finger order.
    pub contacts: Vec<ContactSpec>,
    /// How the internal force at rest is chosen: `"pairwise_squeeze"` (default, the paper: the
    /// squeeze `internal_force` between every contact pair) or `"max_margin"` (the internal force
    /// with the largest smallest friction margin for the grip force `grip_force`).
    #[serde(default, skip_serializing_if = "InternalForceRuleName::is_pairwise_squeeze")]
    pub internal_force_rule: InternalForceRuleName,
    /// Grip force for `"max_margin"`: the sum of the contacts' normal forces, N. Required by
    /// `"max_margin"`, refused otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grip_force: Option<f64>,
    /// The fingers that touch the object, by name (`hand.fingers.*.name`), in the order of
    /// `contacts`; the others are left out of the model (held at rest, away from the object).
    /// Default: every finger, in hand order. The 3-D planner writes it for a finger subset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingers: Option<Vec<String>>,
}

/// The names of the internal-force rules in `grasp.internal_force_rule`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InternalForceRuleName {
    /// The paper's squeeze between every contact pair.
    #[default]
    PairwiseSqueeze,
    /// The largest smallest friction margin for a grip force.
    MaxMargin,
}

impl InternalForceRuleName {
    /// Whether this is the default (then a resolved scenario does not write it, so the paper's
    /// outputs stay as they were).
    pub fn is_pairwise_squeeze(&self) -> bool {
        *self == InternalForceRuleName::PairwiseSqueeze
    }
}

fn default_internal_force() -> f64 {
    10.0
}

fn default_mu() -> f64 {
    0.5
}

/// A contact point on the object's surface: either `point` (shape frame, must lie on the surface
/// within 1 micrometre) or `face` with `s` (planar: m from the face's start vertex) or `uv`
/// (spatial: m along the face's tangent axes from its centroid).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// A point on the surface, shape frame, m.
    #[serde(default)]
    pub point: Option<Vec<f64>>,
    /// Face (planar: edge `k` from vertex `k` to vertex `k+1`) index.
    #[serde(default)]
    pub face: Option<usize>,
    /// Planar: distance along the face from its start vertex, m.
    #[serde(default)]
    pub s: Option<f64>,
    /// Spatial: coordinates along the face's tangent axes from its centroid, m.
    #[serde(default)]
    pub uv: Option<Vec<f64>>,
    /// Friction coefficient. Default `grasp.mu`.
    #[serde(default)]
    pub mu: Option<f64>,
}

/// The task frame fixed on the object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// The task point (a peg tip), shape frame, m.
    pub point: Vec<f64>,
    /// Planar: `[angle]` of the task frame's x axis from the shape frame's x axis, rad. Spatial:
    /// roll, pitch, yaw. Default zero.
    #[serde(default)]
    pub rotation: Option<Vec<f64>>,
    /// The task-frame axis that needs precision: `"x"` (default when no `precision_plane` is
    /// given), `"y"` or `"z"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precision_axis: Option<String>,
    /// Spatial only, instead of `precision_axis`: the two task-frame axes spanning the plane that
    /// needs precision, `"xy"`, `"yz"` or `"xz"` (a peg inserted along z needs `"xy"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precision_plane: Option<String>,
    /// Largest accepted angle between the precision axis or plane and the span of the
    /// corresponding smallest singular vectors of `N`, degrees, in (0, 90]. Default 5.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_tolerance_deg: Option<f64>,
    /// What the accuracy measures: `"position"` (default, the paper: the task point's
    /// displacement) or `"pose"` (the displacement and the task frame's rotation times
    /// `characteristic_length_m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output: Option<String>,
    /// The characteristic length `L` of the pose output, m (> 0); required with `output = "pose"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub characteristic_length_m: Option<f64>,
    /// The task's clearance, m (> 0): a hole's radial clearance for a precision plane, the
    /// half-width of the accepted interval for a precision axis. Default: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clearance_m: Option<f64>,
    /// The probability whose clearance is reported, in (0, 1). Default 0.99.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_probability: Option<f64>,
}

/// Analysis settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSpec {
    /// Weighting of the blocks of N (eq. (12)) when `K != 0`: `{ kind = "paper_si" }` (default),
    /// `{ kind = "time_scaled", time_unit_s = 0.01 }` or `{ kind = "acceleration" }`.
    #[serde(default)]
    pub convention: NConvention,
    /// `"paper"` (default: `G = d g_sys / d x_O` only) or `"with_internal_force"` (adds the
    /// geometric stiffness of the internal force).
    #[serde(default)]
    pub stiffness: StiffnessModel,
    /// `true`: `analyze` also tests the grasp for collisions (finger links against the object,
    /// the other fingers and the palm, the palm against the object; see
    /// [`crate::collision`]) and reports a penetration beyond
    /// `collision_margin` as an infeasibility. Default: `true` for a spatial scenario (its
    /// fingers can cross each other on a wrong elbow branch), `false` for a planar one (the
    /// paper's grasps, whose links lie on the object's faces).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub check_collisions: Option<bool>,
    /// With `check_collisions`: the penetration accepted, m, in [-0.1, 0.1] (a clearance below
    /// `-collision_margin` is a collision; a negative margin demands that much gap). Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collision_margin: Option<f64>,
    /// With `check_collisions`: the least clearance between bodies, m, in [0, 0.1], below which
    /// the analysis warns (the grasp stays feasible unless it collides). Default 0.001.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_clearance_m: Option<f64>,
    /// The least friction margin `mu f_n - |f_t|` every contact keeps, N, >= 0, below which the
    /// analysis warns. Default: 1 % of the sum of the contacts' normal forces.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_friction_margin_n: Option<f64>,
    /// With `check_collisions`: what the last link of a finger may touch on the object, as
    /// `plan.distal_link` (`"clear_of_object_but_tip"`, default, or `"may_lie_on_contact_face"`);
    /// give both the same value so that a planned grasp re-analyses to the plan's verdict.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distal_link: Option<crate::collision::DistalLinkRule>,
}

/// The joint-torque disturbance `d` of eq. (3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSpec {
    /// `"white_noise"` (default) or `"held"`.
    #[serde(default)]
    pub kind: DisturbanceKind,
    /// Variance per joint, N^2 m^2. Default 0.02 (the paper).
    #[serde(default = "default_variance")]
    pub variance: f64,
    /// Horizon, s. Default 0.01 (the paper's 10 ms).
    #[serde(default = "default_horizon")]
    pub horizon_s: f64,
    /// Period over which a white-noise draw is held, s. Default 1e-5, the default integration
    /// step (`simulation.step_s`), which gives the paper's Fig. 3(b) scale. The scatter grows with the
    /// square root of this period.
    #[serde(default = "default_period")]
    pub sample_period_s: f64,
    /// Monte Carlo runs. Default 50 (the paper).
    #[serde(default = "default_runs")]
    pub runs: usize,
    /// Seed of the random draws.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// `kind = "constant"`: the joint torque, N m, one entry per joint (all fingers stacked in
    /// finger order), held over the horizon.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque: Option<Vec<f64>>,
    /// `kind = "series"`: a CSV file (relative to the scenario file) with the header
    /// `time_s,<joint 0>,...` and the torques (N m) held from each line's time to the next.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub series_file: Option<String>,
}

fn default_variance() -> f64 {
    PAPER_DISTURBANCE_VARIANCE_N2M2
}
fn default_horizon() -> f64 {
    PAPER_HORIZON_S
}
fn default_period() -> f64 {
    DEFAULT_SAMPLE_PERIOD_S
}
fn default_runs() -> usize {
    PAPER_RUNS
}
fn default_seed() -> u64 {
    DEFAULT_SEED
}

impl Default for DisturbanceSpec {
    fn default() -> Self {
        DisturbanceSpec {
            kind: DisturbanceKind::default(),
            variance: default_variance(),
            horizon_s: default_horizon(),
            sample_period_s: default_period(),
            runs: default_runs(),
            seed: default_seed(),
            torque: None,
            series_file: None,
        }
    }
}

/// The grasp planner's search (the paper's Section V): object poses on a grid, contact points along
/// the allowed faces, the feasibility tests and the criterion. Every field has a default (the
/// paper's values where it gives them). Grids are anchored at zero: the nodes are the multiples of
/// the step inside the range (so `phi = 0` is a node), and a range with lower = upper is that one
/// value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanSpec {
    /// Range of the object's centre-of-mass x in the hand frame, `[lower, upper]`, m. Default
    /// `[-0.05, 0.05]`.
    #[serde(default = "default_plan_x")]
    pub x: Vec<f64>,
    /// Step of x, m. Default 0.01.
    #[serde(default = "default_plan_xy_step")]
    pub x_step: f64,
    /// Range of the centre-of-mass y, m. Default `[0.05, 0.10]`.
    #[serde(default = "default_plan_y")]
    pub y: Vec<f64>,
    /// Step of y, m. Default 0.01.
    #[serde(default = "default_plan_xy_step")]
    pub y_step: f64,
    /// Range of the object's orientation phi, rad. Default `[-pi/2, pi/2]`.
    #[serde(default = "default_plan_phi")]
    pub phi: Vec<f64>,
    /// Step of phi, rad. Default 0.035.
    #[serde(default = "default_plan_phi_step")]
    pub phi_step: f64,
    /// Step of the contact points along a face, m, from the face's start vertex. Default 0.0005.
    #[serde(default = "default_plan_contact_step")]
    pub contact_step: f64,
    /// Contacts keep at least this distance (along the face) from both ends of their face, m
    /// (inclusive). Default 0.005.
    #[serde(default = "default_plan_clearance")]
    pub vertex_clearance: f64,
    /// Faces (edge `k` runs from vertex `k` to `k + 1` of the counter-clockwise outline) on which
    /// contacts may lie. Default: every face.
    #[serde(default)]
    pub faces: Option<Vec<usize>>,
    /// Largest angle between the min singular vector and the task frame's precision axis, as lines
    /// (sign ignored), degrees, in (0, 90]. Default 5.
    #[serde(default = "default_plan_tolerance")]
    pub angle_tolerance_deg: f64,
    /// Number of grasps reported, best first. Default 10.
    #[serde(default = "default_plan_top_k")]
    pub top_k: usize,
    /// Radius of every finger link for the collision checks, m. Default 0.004 (links 8 mm thick,
    /// below the 5 mm vertex clearance so that every allowed contact can be reached).
    #[serde(default = "default_plan_link_radius")]
    pub link_radius: f64,
    /// `true`: no collision checks, the paper's search literally (the best grasps can then have a
    /// finger passing through the object). Default `false`.
    #[serde(default)]
    pub paper_literal: bool,
    /// Smallest accepted `sigma_min / sigma_max` of each finger's tip Jacobian (distance from a
    /// singular configuration), at least 1e-6 (the analysis' own limit). Default 0.05.
    #[serde(default = "default_plan_min_ratio")]
    pub min_jacobian_ratio: f64,
    /// Continuous refinement beyond the grid ([`crate::planner::refine`]; spatial:
    /// [`crate::planner::spatial::refine`]): how many of the best grasps (best first, at most
    /// `top_k`) start a local search over the pose and the contacts (planar: along their faces;
    /// spatial: sliding on the mesh), under every feasibility test and the criterion. Default 0
    /// (no refinement).
    #[serde(default)]
    pub refine_starts: usize,
    /// Hard budget of the refinement: evaluations of candidate grasps per start, in [1, 1e6].
    /// Default 5000.
    #[serde(default = "default_plan_refine_evaluations")]
    pub refine_evaluations: usize,
    /// Spatial only: the object's centre-of-mass positions, hand frame (see [`PositionSpec`]).
    /// Default: the scenario's `object.pose.position` alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position: Option<PositionSpec>,
    /// Spatial only: the object's orientations (see [`OrientationSpec`]). Default: the scenario's
    /// `object.pose.rotation` alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation: Option<OrientationSpec>,
    /// Spatial only: the fingers that take part, by name (`hand.fingers.*.name`), in hand order.
    /// Default: every finger. Exclusive with `finger_subsets`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fingers: Option<Vec<String>>,
    /// Spatial only: search each subset of this many fingers in turn (e.g. 3 of the Allegro's 4),
    /// at least 2 and at most the hand's fingers. Exclusive with `fingers`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finger_subsets: Option<usize>,
    /// Spatial only: the contact candidates on the object's surface (see [`ContactRegionSpec`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contacts: Option<ContactRegionSpec>,
    /// Spatial only: wall-clock budget of the search, s (> 0). The search stops between batches of
    /// poses once it is spent (the result then depends on the machine's speed). Default: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget_s: Option<f64>,
    /// Spatial only: budget of candidates (pose, finger subset, contact set) to evaluate, >= 1.
    /// The whole space is enumerated when it fits, else this many candidates are drawn from it with
    /// `seed`. Default 20000.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub budget_evaluations: Option<u64>,
    /// Spatial only: seed of the sampling of orientations and candidates. Default 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Spatial only: largest accepted size of the search space (poses x contact sets), a guard
    /// against a typo in a step. Default 1e12.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_candidates: Option<u64>,
    /// Spatial only: test every grasp for collisions (finger links against the object, the other
    /// fingers and the palm, the palm against the object) before its grip. Default `true`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collisions: Option<bool>,
    /// Spatial only: the penetration accepted by the collision test, m, in [-0.1, 0.1] (a
    /// clearance below `-collision_margin` is a collision; a negative margin demands that much
    /// gap). Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collision_margin: Option<f64>,
    /// Spatial only: the least clearance a reported grasp keeps between bodies not in contact
    /// (finger links against the object beside the contact, the other fingers and the palm; the
    /// palm against the object), m, in [0, 0.1], honoured by the search and the refinement.
    /// Exclusive with `collision_margin`. Default 0.001.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_clearance_m: Option<f64>,
    /// Spatial only: the least friction margin `mu f_n - |f_t|` every contact of a reported grasp
    /// keeps, N, >= 0, honoured by the search and the refinement. Default: 1 % of the sum of the
    /// grasp's normal forces.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_friction_margin_n: Option<f64>,
    /// Spatial only: what the last link of a finger may touch on the object in the collision
    /// test ([`crate::collision::DistalLinkRule`]): `"clear_of_object_but_tip"`
    /// (default: the link keeps clear of the whole object but its last `max(tip radius, 2 link
    /// radii)`) or `"may_lie_on_contact_face"` (the planar planner's rule: it may lie on the
    /// contact's own face, keeps clear of every other face and starts strictly outside the
    /// contact's plane).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distal_link: Option<crate::collision::DistalLinkRule>,
    /// Spatial only: how a sampled search (a space beyond `budget_evaluations`) draws its
    /// candidates: this many contact sets at each of `ceil(budget / n)` poses drawn with `seed`
    /// (the candidates of one pose share its finger tests and tables, so a sample runs near the
    /// enumeration's speed), >= 1. Default:
    /// [`crate::planner::spatial::space::default_sets_per_sampled_pose`] (1000, fewer for a budget
    /// under 100,000 so that 100 poses are drawn); `1` spreads the sample
    /// over as many poses as the budget allows (one set a pose while the poses last).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sets_per_sampled_pose: Option<u64>,
    /// The order of the reported grasps: `"condition_number"` (default, the paper's `c`) or
    /// `"success_probability"` (the search's top K by `c`, re-ranked by the probability of
    /// staying within `task.clearance_m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub objective: Option<String>,
    /// Re-rank the reported grasps by a robust statistic: the `quantile` of `c` over `draws`
    /// models perturbed by `[uncertainty]` (see [`RobustSpec`]). Default: none (no re-ranking).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<RobustSpec>,
}

/// `plan.robust`: re-rank the reported grasps by the `quantile` of `c` over `draws` perturbed
/// models (an infeasible draw counts as `c = 0`), largest first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustSpec {
    /// Perturbed models per reported grasp, >= 1. Default `uncertainty.draws`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub draws: Option<usize>,
    /// The quantile of `c` that ranks, in [0, 1]. Default
    /// [`crate::robustness::DEFAULT_RANK_QUANTILE`] (0.1: the `c` that 90 % of the draws exceed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quantile: Option<f64>,
}

/// `[uncertainty]`: standard deviations of the model's parameters, each drawn independently from
/// a normal distribution about its nominal value (SI units; `_rel` fields relative to the
/// nominal value). A draw outside the physical range (a mass or a relative factor not positive, a
/// negative friction coefficient) is drawn again: the distributions are normal truncated to the
/// physical range. Every field defaults to 0 (no uncertainty); see [`crate::robustness`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncertaintySpec {
    /// Standard deviation of the object's mass, kg.
    #[serde(default)]
    pub object_mass_kg: f64,
    /// Standard deviation of the object's centre of mass, m: one number for every axis of the
    /// shape frame, or one per axis (2 in a planar scenario, 3 in a spatial one). The inertia
    /// about the centre of mass is kept.
    #[serde(default = "default_com_sd")]
    pub object_com_m: ComUncertaintySpec,
    /// Relative standard deviation of the object's inertia tensor (scaled as a whole).
    #[serde(default)]
    pub object_inertia_rel: f64,
    /// Standard deviation of every contact's friction coefficient.
    #[serde(default)]
    pub mu: f64,
    /// Standard deviation of every contact's position along each tangent direction of the
    /// surface, m; the moved point is projected back onto the surface.
    #[serde(default)]
    pub contact_position_m: f64,
    /// Standard deviation of every joint encoder's offset, rad: the fingertip lands where the
    /// offset joint angles put it, projected onto the surface.
    #[serde(default)]
    pub joint_offset_rad: f64,
    /// Relative standard deviation of every finger link's mass (its inertia scaled with it).
    #[serde(default)]
    pub link_mass_rel: f64,
    /// Perturbed models drawn by `dynshape robustness` (and by default by `plan.robust`), >= 1.
    /// Default [`crate::robustness::DEFAULT_DRAWS`].
    #[serde(default = "default_uncertainty_draws")]
    pub draws: usize,
    /// Seed of the draws; draw `k` comes from its own stream of `(seed, k)`. Default 1.
    #[serde(default = "default_uncertainty_seed")]
    pub seed: u64,
}

/// `uncertainty.object_com_m`: one standard deviation for every axis, or one per axis, m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ComUncertaintySpec {
    /// The same standard deviation along every axis, m.
    Isotropic(f64),
    /// One standard deviation per shape-frame axis, m.
    PerAxis(Vec<f64>),
}

fn default_com_sd() -> ComUncertaintySpec {
    ComUncertaintySpec::Isotropic(0.0)
}
fn default_uncertainty_draws() -> usize {
    crate::robustness::DEFAULT_DRAWS
}
fn default_uncertainty_seed() -> u64 {
    crate::robustness::DEFAULT_SEED
}

impl Default for UncertaintySpec {
    fn default() -> Self {
        UncertaintySpec {
            object_mass_kg: 0.0,
            object_com_m: default_com_sd(),
            object_inertia_rel: 0.0,
            mu: 0.0,
            contact_position_m: 0.0,
            joint_offset_rad: 0.0,
            link_mass_rel: 0.0,
            draws: default_uncertainty_draws(),
            seed: default_uncertainty_seed(),
        }
    }
}

impl UncertaintySpec {
    /// Whether nothing is given (then a resolved scenario does not write the section).
    pub fn is_default(&self) -> bool {
        *self == UncertaintySpec::default()
    }
}

/// The object's centre-of-mass positions of a spatial search, hand frame, m: either `box` (three
/// `[lower, upper]` ranges, anchored at zero as the planar grids: the nodes are the multiples of
/// `step` inside each range) with `step`, or `list`, explicit positions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionSpec {
    /// `[[x0, x1], [y0, y1], [z0, z1]]`, m.
    #[serde(rename = "box", default, skip_serializing_if = "Option::is_none")]
    pub range_box: Option<Vec<Vec<f64>>>,
    /// Step of the box grid along each axis, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
    /// Explicit positions `[[x, y, z], ...]`, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub list: Option<Vec<Vec<f64>>>,
}

/// The object's orientations of a spatial search, each composed with the nominal orientation
/// `R0` (`object.pose.rotation`).
///
/// - `kind = "fixed"`: `R0` alone.
/// - `kind = "axis"`: `Rot(axis, a) R0` for the angles `a` of `range_deg` on a grid of `step_deg`
///   anchored at zero; `axis` in the hand frame.
/// - `kind = "cone"`: every orientation that keeps the object's `axis` (shape frame) within
///   `cone_deg` of its nominal direction `R0 axis`, turned about itself by `spin_deg` (default
///   `[0, 0]`): `sampling = "grid"` (default) takes tilts every `resolution_deg` and as many
///   azimuths as keep neighbours about `resolution_deg` apart (and spins every `resolution_deg`);
///   `sampling = "seeded"` draws `samples` orientations uniformly in the cone with `plan.seed`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrientationSpec {
    /// `"fixed"`, `"axis"` or `"cone"`.
    pub kind: String,
    /// `"axis"`: the rotation axis, hand frame. `"cone"`: the object's axis, shape frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<Vec<f64>>,
    /// `"axis"`: `[lower, upper]` angle about the axis, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range_deg: Option<Vec<f64>>,
    /// `"axis"`: angle step, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_deg: Option<f64>,
    /// `"cone"`: half-angle of the cone, degrees, in [0, 180].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cone_deg: Option<f64>,
    /// `"cone"`, grid: angular resolution, degrees (> 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resolution_deg: Option<f64>,
    /// `"cone"`: `[lower, upper]` turn of the object about its own axis, degrees. Default `[0, 0]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spin_deg: Option<Vec<f64>>,
    /// `"cone"`: `"grid"` (default) or `"seeded"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling: Option<String>,
    /// `"cone"`, seeded: number of orientations drawn (>= 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
}

/// The contact candidates of a spatial search on a mesh object: a Poisson-disk set of surface
/// points (`TriMesh::sample_surface`) `spacing` apart, kept away from the sharp edges, or an
/// explicit `list`; per finger only those whose outward normal faces that finger's base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactRegionSpec {
    /// Smallest distance between two candidates, m (> 0). Exactly one of `spacing` and `list`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spacing: Option<f64>,
    /// Explicit candidates instead of `spacing`, in this order, each written as an entry of
    /// `grasp.contacts` (`point`, shape frame, projected onto the surface within
    /// `object.shape.contact_tolerance_m`; or `face` with `uv`), each at least
    /// `object.shape.edge_clearance_m` from a sharp edge. Every finger may take every listed
    /// candidate that passes `normal_cone_deg` and `within_m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub list: Option<Vec<ContactSpec>>,
    /// With `spacing`: smallest distance from a sharp edge of the mesh, m (>= 0; raised to
    /// `object.shape.edge_clearance_m`, which `analyze` enforces).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge_clearance: Option<f64>,
    /// A finger's candidates have their outward normal within this angle, degrees, of the
    /// finger's direction (`towards`), at the nominal pose (`object.pose`). Default 90; in
    /// (0, 180].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal_cone_deg: Option<f64>,
    /// The axis of each finger's normal cone: `"base"` (default: the direction from the centre of
    /// mass towards the finger's base) or `"nominal_contact"` (the outward normal at the finger's
    /// contact of `grasp.contacts`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub towards: Option<String>,
    /// Position-limited regions: a finger's candidates lie within this distance, m, of its
    /// contact in `grasp.contacts` (object frame), so that a finger only tries the patch it can
    /// reach. One number for every finger, or one per finger (hand order). Default: no limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub within_m: Option<WithinSpec>,
}

/// `plan.contacts.within_m`: one radius for every finger, or one per finger, m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum WithinSpec {
    /// The same radius for every finger, m.
    All(f64),
    /// One radius per finger, hand order, m.
    PerFinger(Vec<f64>),
}

// The planner holds the paper's values; the file's defaults are those.
fn default_plan_x() -> Vec<f64> {
    paper::X_RANGE_M.to_vec()
}
fn default_plan_y() -> Vec<f64> {
    paper::Y_RANGE_M.to_vec()
}
fn default_plan_xy_step() -> f64 {
    paper::XY_STEP_M
}
fn default_plan_phi() -> Vec<f64> {
    paper::PHI_RANGE_RAD.to_vec()
}
fn default_plan_phi_step() -> f64 {
    paper::PHI_STEP_RAD
}
fn default_plan_contact_step() -> f64 {
    paper::CONTACT_STEP_M
}
fn default_plan_clearance() -> f64 {
    paper::VERTEX_CLEARANCE_M
}
fn default_plan_tolerance() -> f64 {
    paper::ANGLE_TOLERANCE_DEG
}
fn default_plan_top_k() -> usize {
    paper::TOP_K
}
fn default_plan_link_radius() -> f64 {
    paper::LINK_RADIUS_M
}
fn default_plan_refine_evaluations() -> usize {
    DEFAULT_REFINE_EVALUATIONS
}
fn default_plan_min_ratio() -> f64 {
    paper::MIN_JACOBIAN_RATIO
}

impl Default for PlanSpec {
    fn default() -> Self {
        PlanSpec {
            x: default_plan_x(),
            x_step: default_plan_xy_step(),
            y: default_plan_y(),
            y_step: default_plan_xy_step(),
            phi: default_plan_phi(),
            phi_step: default_plan_phi_step(),
            contact_step: default_plan_contact_step(),
            vertex_clearance: default_plan_clearance(),
            faces: None,
            angle_tolerance_deg: default_plan_tolerance(),
            top_k: default_plan_top_k(),
            link_radius: default_plan_link_radius(),
            paper_literal: false,
            min_jacobian_ratio: default_plan_min_ratio(),
            refine_starts: 0,
            refine_evaluations: default_plan_refine_evaluations(),
            position: None,
            orientation: None,
            fingers: None,
            finger_subsets: None,
            contacts: None,
            budget_s: None,
            budget_evaluations: None,
            seed: None,
            max_candidates: None,
            collisions: None,
            collision_margin: None,
            min_clearance_m: None,
            min_friction_margin_n: None,
            distal_link: None,
            sets_per_sampled_pose: None,
            objective: None,
            robust: None,
        }
    }
}
