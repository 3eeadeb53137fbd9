//! From a scenario description to the constant models: validation with field names, defaults,
//! and the construction of the hand, object, contacts and task frame.

mod checks;
mod contacts;
mod hand;
mod object;
mod uncertainty;

use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};

use super::built::BuiltScenario;
use super::schema::{Scenario, ShapeSpec, TaskSpec};
use super::settings::MAX_FORCE_N;
use crate::accuracy::output_controllability::NConvention;
use crate::collision::{CollisionSettings, collision_margin_m, min_clearance_m};
use crate::error::{Error, num};
use crate::hand::HandModel;
use crate::hand::collision::{CollisionOptions, HandCollisionGeometry};
pub use crate::linalg::inertia_tensor;

use crate::object::Shape;
use crate::object::mesh;
use crate::space::{Dimension, Restriction};
use crate::system::{ContactModel, ObjectPose, SystemModel, TaskFrame, TaskOutput};
use checks::*;
pub use checks::{
    MAX_DENSITY_KG_M3, MAX_FRICTION_COEFFICIENT, MAX_INERTIA_KG_M2, MAX_LENGTH_M, MAX_LINE_DENSITY_KG_M, MAX_MASS_KG,
    MAX_TORQUE_NM,
};
pub use contacts::CONTACT_SURFACE_TOLERANCE;
pub(crate) use contacts::resolve_contact_list;
use contacts::*;
use hand::*;
pub use object::mesh_edge_clearance_m;
use object::*;

/// Largest accepted `|gravity|`, m/s^2 (about 100 g): a plausibility bound that also keeps the
/// gravity torques far from overflow.
pub const MAX_GRAVITY_M_S2: f64 = 1e3;

/// Accepted range of `analysis.convention.time_unit_s`, s: block `k` of N (eq. (12)) carries
/// `time_unit^(2k)`, so a unit far from the grasp's time scales overflows or vanishes.
pub const TIME_UNIT_RANGE_S: [f64; 2] = [1e-6, 1e3];

impl Scenario {
    /// Fill in every default that does not need the geometry (the centre of mass and inertia of
    /// the object are filled in by [`build`]).
    pub fn resolve(&mut self) {
        let dim = self.dimension;
        let n = dim.point_dim();
        self.gravity.get_or_insert_with(|| vec![0.0; n]);
        let density = self.hand.line_density;
        for (i, f) in self.hand.fingers.iter_mut().enumerate() {
            f.name.get_or_insert_with(|| format!("finger{i}"));
            if f.tip_link.is_none() {
                f.base_rotation.get_or_insert_with(|| zero_rotation(dim));
            }
            for l in f.links.iter_mut() {
                if dim == Dimension::Planar {
                    l.axis.get_or_insert_with(|| vec![0.0, 0.0, 1.0]);
                }
                let mass = *l.mass.get_or_insert(density * l.length);
                l.com.get_or_insert_with(|| vec![0.5 * l.length, 0.0, 0.0]);
                let i_rod = mass * l.length * l.length / 12.0;
                l.inertia.get_or_insert_with(|| vec![0.0, i_rod, i_rod]);
                l.limits.get_or_insert_with(|| vec![-PI, PI]);
            }
        }
        self.object.pose.rotation.get_or_insert_with(|| zero_rotation(dim));
        let mu = self.grasp.mu;
        for c in self.grasp.contacts.iter_mut() {
            c.mu.get_or_insert(mu);
        }
        self.task.rotation.get_or_insert_with(|| zero_rotation(dim));
        if self.task.precision_plane.is_none() {
            self.task.precision_axis.get_or_insert_with(|| "x".to_string());
        }
        if let ShapeSpec::Mesh { units, scale, sharp_edge_deg, edge_clearance_m, contact_tolerance_m, weld, .. } =
            &mut self.object.shape
        {
            weld.get_or_insert_with(|| "auto".to_string());
            if scale.is_none() {
                units.get_or_insert_with(|| "m".to_string());
            }
            sharp_edge_deg.get_or_insert(mesh::DEFAULT_SHARP_EDGE_DEG);
            edge_clearance_m.get_or_insert(mesh::DEFAULT_EDGE_CLEARANCE_M);
            contact_tolerance_m.get_or_insert(mesh::DEFAULT_CONTACT_TOLERANCE_M);
        }
    }
}

/// The linear prediction of the white-noise scatter sums one term per sample period over the
/// horizon, by doubling (one step per binary digit of the count): check that the count is
/// representable (a huge horizon or a tiny period would otherwise saturate it) and its cost
/// against the scenario's budget.
fn check_prediction_periods(s: &Scenario) -> Result<(), Error> {
    use crate::budget::{Estimate, cost};
    let d = &s.disturbance;
    if !(d.horizon_s.is_finite() && d.sample_period_s.is_finite() && d.sample_period_s > 0.0) {
        // Refused with its own message by the disturbance model's validation.
        return Ok(());
    }
    let periods = crate::budget::count_of((d.horizon_s / d.sample_period_s).round());
    let doublings = periods.map(|n| u64::from(u64::BITS - n.leading_zeros()));
    s.limits.budget().check(
        "disturbance.horizon_s",
        Estimate::items(doublings, cost::PREDICTION_DOUBLING, 0),
        &format!(
            "give a shorter disturbance.horizon_s (now {} s) or a longer disturbance.sample_period_s (now {} s)",
            num(d.horizon_s),
            num(d.sample_period_s)
        ),
    )
}

/// Validate a (resolved) scenario and build its models.
pub fn build(s: &Scenario) -> Result<BuiltScenario, Error> {
    let dim = s.dimension;
    let restriction = match (dim, &s.motion_plane) {
        (Dimension::Planar, None) => Restriction::planar(),
        (Dimension::Spatial, None) => Restriction::spatial(),
        (Dimension::Spatial, Some(rpy)) => Restriction::plane(&rotation(rpy, Dimension::Spatial, "motion_plane")?),
        (Dimension::Planar, Some(_)) => {
            return Err(Error::invalid(
                "motion_plane",
                "applies to spatial scenarios: a planar scenario already moves in the x-y plane",
                "drop it, or set `dimension = \"spatial\"`",
            ));
        }
    };
    let gravity = point(s.gravity.as_deref().unwrap_or(&[0.0, 0.0, 0.0][..dim.point_dim()]), dim, "gravity")?;
    // The largest component when the norm itself overflows.
    let magnitude = if gravity.norm().is_finite() { gravity.norm() } else { gravity.amax() };
    if magnitude > MAX_GRAVITY_M_S2 {
        return Err(Error::invalid(
            "gravity",
            format!(
                "|gravity| = {} m/s^2 is past {} m/s^2 (about 100 g): no hand holds an object there, and the torques overflow",
                num(magnitude),
                num(MAX_GRAVITY_M_S2)
            ),
            "give the gravitational acceleration in m/s^2, e.g. [0.0, 0.0, -9.81]",
        ));
    }
    let density = at_most(
        non_negative(s.hand.line_density, "hand.line_density", "kg/m")?,
        MAX_LINE_DENSITY_KG_M,
        "hand.line_density",
        "kg/m",
    )?;
    if s.hand.fingers.is_empty() {
        return Err(Error::invalid("hand.fingers", "the hand has no fingers", "add `[[hand.fingers]]` tables"));
    }
    let hand_file = match (&s.hand.urdf, &s.hand.mjcf) {
        (Some(_), Some(_)) => {
            return Err(Error::invalid(
                "hand.mjcf",
                "both `urdf` and `mjcf` are given",
                "describe the hand by one file: drop one of them",
            ));
        }
        (Some(path), None) => Some((path, "hand.urdf")),
        (None, Some(path)) => Some((path, "hand.mjcf")),
        (None, None) => None,
    };
    let (fingers, urdf) = match hand_file {
        Some((path, field)) => {
            let (fingers, tree, spec) = build_file_fingers(s, path, field)?;
            (fingers, Some((tree, spec)))
        }
        None => (
            s.hand
                .fingers
                .iter()
                .enumerate()
                .map(|(i, f)| build_finger(f, i, dim, density))
                .collect::<Result<Vec<_>, _>>()?,
            None,
        ),
    };
    if hand_file.is_none() && (s.hand.root_link.is_some() || s.hand.root_pose.is_some()) {
        return Err(Error::invalid(
            "hand.root_link",
            "`root_link` and `root_pose` place a URDF or MJCF hand, and there is neither `hand.urdf` nor `hand.mjcf`",
            "add `urdf = \"<file>\"` (or `mjcf`) or drop them",
        ));
    }
    let fingers = match &s.grasp.fingers {
        Some(names) => touching_fingers(fingers, names)?,
        None => fingers,
    };
    check_prediction_periods(s)?;
    let uncertainty = uncertainty::uncertainty_of(&s.uncertainty, dim)?;
    let (object, com) = build_object(s)?;
    if s.grasp.contacts.len() != fingers.len() {
        return Err(Error::invalid(
            "grasp.contacts",
            format!("{} contacts for {} fingers", s.grasp.contacts.len(), fingers.len()),
            "give exactly one contact per finger, in finger order",
        ));
    }
    let (contacts, contact_projection_m): (Vec<ContactModel>, Vec<f64>) = s
        .grasp
        .contacts
        .iter()
        .enumerate()
        .map(|(k, c)| build_contact(c, &format!("grasp.contacts.{k}"), s, &object, &com))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .unzip();
    let internal_force_n = at_most(
        non_negative(s.grasp.internal_force, "grasp.internal_force", "N")?,
        MAX_FORCE_N,
        "grasp.internal_force",
        "N",
    )?;
    let internal_force_rule = super::settings::internal_force_rule(&s.grasp)?;
    let task_point = position(&s.task.point, dim, "task.point")? - com;
    let task_rotation = rotation(s.task.rotation.as_deref().unwrap_or(&zero_rotation(dim)), dim, "task.rotation")?;
    let task = build_task(&s.task, dim, task_point, task_rotation)?;
    let pose = ObjectPose {
        position: position(&s.object.pose.position, dim, "object.pose.position")?,
        rotation: rotation(
            s.object.pose.rotation.as_deref().unwrap_or(&zero_rotation(dim)),
            dim,
            "object.pose.rotation",
        )?,
    };
    let n_joints: usize = fingers.iter().map(|f| f.dof()).sum();
    if let Some(path) = &s.disturbance.series_file {
        checks::check_file_budget(
            s,
            path,
            "disturbance.series_file",
            crate::budget::cost::SERIES_FILE_BYTE,
            crate::budget::cost::SERIES_BYTES_PER_FILE_BYTE,
        )?;
    }
    let disturbance = super::settings::validated_disturbance_of(&s.disturbance, &s.assets, n_joints)?;
    positive(s.simulation.step_s, "simulation.step_s", "s")?;
    let periods = s.disturbance.sample_period_s / s.simulation.step_s;
    if (periods - periods.round()).abs() > 1e-6 * periods.max(1.0) || periods < 1.0 - 1e-9 {
        return Err(Error::invalid(
            "disturbance.sample_period_s",
            format!(
                "the sample period {} s is not a whole multiple of the integration step simulation.step_s = {} s",
                s.disturbance.sample_period_s, s.simulation.step_s
            ),
            "make the sample period a multiple of the step",
        ));
    }
    if let NConvention::TimeScaled { time_unit_s } = s.analysis.convention {
        positive(time_unit_s, "analysis.convention.time_unit_s", "s")?;
        let [lo, hi] = TIME_UNIT_RANGE_S;
        if !(lo..=hi).contains(&time_unit_s) {
            return Err(Error::invalid(
                "analysis.convention.time_unit_s",
                format!(
                    "{} s lies outside [{}, {}] s: block k of N carries time_unit^(2k), which then overflows or vanishes",
                    num(time_unit_s),
                    num(lo),
                    num(hi)
                ),
                "give the time scale of the grasp's motion, e.g. 0.01 s",
            ));
        }
    }

    let mut resolved = s.clone();
    resolved.resolve();
    let n = dim.point_dim();
    resolved.object.com = Some(com.as_slice()[..n].to_vec());
    let off_diagonal = object.inertia[(0, 1)].abs() + object.inertia[(0, 2)].abs() + object.inertia[(1, 2)].abs();
    let i = &object.inertia;
    resolved.object.inertia = match dim {
        Dimension::Planar => Some(vec![object.inertia[(2, 2)]]),
        // A mesh object's full tensor, `[ixx, iyy, izz, ixy, ixz, iyz]` (tensor entries).
        Dimension::Spatial if matches!(object.shape, Shape::Mesh(_)) => {
            Some(vec![i[(0, 0)], i[(1, 1)], i[(2, 2)], i[(0, 1)], i[(0, 2)], i[(1, 2)]])
        }
        // Only principal moments along the shape axes can be written back; a tensor with products
        // of inertia stays implied by the shape (uniform density).
        Dimension::Spatial if off_diagonal <= 1e-12 * object.inertia.norm() => {
            Some((0..3).map(|k| object.inertia[(k, k)]).collect())
        }
        Dimension::Spatial => s.object.inertia.clone(),
    };
    let hand = HandModel { fingers };
    let collision_options = CollisionOptions::default();
    let collision_geometry = match &urdf {
        Some((tree, spec)) => tree.collision_geometry(spec, &hand, &collision_options),
        None => HandCollisionGeometry::segment_capsules(&hand, &collision_options),
    };
    let model =
        SystemModel { hand, object, contacts, task, restriction, gravity, internal_force_n, internal_force_rule };
    let margin_m = collision_margin_m(s.analysis.collision_margin, "analysis.collision_margin")?;
    min_clearance_m(s.analysis.min_clearance_m, "analysis.min_clearance_m")?;
    crate::analysis::min_friction_margin_n(s.analysis.min_friction_margin_n, "analysis.min_friction_margin_n")?;
    let analysis_collisions = match s.analysis.check_collisions.unwrap_or(dim == Dimension::Spatial) {
        true => Some(CollisionSettings::new(
            &model,
            &collision_geometry,
            margin_m,
            s.analysis.distal_link.unwrap_or_default(),
        )?),
        false => None,
    };
    Ok(BuiltScenario {
        model,
        pose,
        com_in_shape: com,
        resolved,
        contact_projection_m,
        disturbance_series: disturbance.series,
        collision_geometry,
        analysis_collisions,
        uncertainty,
    })
}

/// The index of a task-frame axis name.
fn axis_index(name: char) -> Option<usize> {
    match name {
        'x' => Some(0),
        'y' => Some(1),
        'z' => Some(2),
        _ => None,
    }
}

/// The `[task]` criterion and output: a precision axis or plane (mutually exclusive), the angle
/// tolerance (degrees) and the output (position, or pose with its characteristic length in m).
fn build_task(t: &TaskSpec, dim: Dimension, point: Vector3<f64>, rotation: Matrix3<f64>) -> Result<TaskFrame, Error> {
    let mut task = TaskFrame::with_axis(point, rotation, 0);
    match (&t.precision_axis, &t.precision_plane) {
        (Some(_), Some(_)) => {
            return Err(Error::invalid(
                "task.precision_plane",
                "both task.precision_axis and task.precision_plane are given; a task needs precision along one axis or in one plane",
                "remove one of the two (an override cannot remove a key: write the scenario out with `dynshape scenarios --show <name>` and edit the copy)",
            ));
        }
        (_, Some(plane)) => {
            if dim == Dimension::Planar {
                return Err(Error::invalid(
                    "task.precision_plane",
                    "a planar scenario's task point moves in its plane only, so a precision plane would be the whole plane and no criterion",
                    "use task.precision_axis = \"x\" or \"y\" in a planar scenario",
                ));
            }
            let axes: Vec<Option<usize>> = plane.chars().map(axis_index).collect();
            match axes.as_slice() {
                [Some(a), Some(b)] if a != b => {
                    task.precision_plane = Some([*a.min(b), *a.max(b)]);
                    task.precision_axis = *a.min(b);
                }
                _ => {
                    return Err(Error::invalid(
                        "task.precision_plane",
                        format!("`{plane}` does not name two different axes of the task frame"),
                        "use \"xy\", \"yz\" or \"xz\" (the plane normal to the insertion axis)",
                    ));
                }
            }
        }
        (axis, None) => {
            let name = axis.as_deref().unwrap_or("x");
            task.precision_axis = match (name, dim) {
                ("x", _) => 0,
                ("y", _) => 1,
                ("z", Dimension::Spatial) => 2,
                (other, _) => {
                    return Err(Error::invalid(
                        "task.precision_axis",
                        format!("`{other}` is not an axis of the task frame here"),
                        match dim {
                            Dimension::Planar => "use \"x\" or \"y\"",
                            Dimension::Spatial => "use \"x\", \"y\" or \"z\"",
                        },
                    ));
                }
            };
        }
    }
    if let Some(tol) = t.angle_tolerance_deg {
        finite(tol, "task.angle_tolerance_deg")?;
        if !(tol > 0.0 && tol <= 90.0) {
            return Err(Error::invalid(
                "task.angle_tolerance_deg",
                format!("must lie in (0, 90] degrees, got {tol}"),
                "give an angle in degrees, e.g. 5 (the paper's planner)",
            ));
        }
        task.angle_tolerance_deg = tol;
    }
    task.clearance_m = t.clearance_m.map(|c| positive(c, "task.clearance_m", "m")).transpose()?;
    if let Some(p) = t.target_probability {
        if !(p > 0.0 && p < 1.0) {
            return Err(Error::invalid(
                "task.target_probability",
                format!("must lie strictly between 0 and 1, got {p}"),
                "give a probability, e.g. 0.99",
            ));
        }
        task.target_probability = p;
    }
    task.output = match (t.output.as_deref().unwrap_or("position"), t.characteristic_length_m) {
        ("position", None) => TaskOutput::Position,
        ("position", Some(_)) => {
            return Err(Error::invalid(
                "task.characteristic_length_m",
                "a characteristic length only weighs the rotation of the pose output, and the output is the position",
                "set task.output = \"pose\" or remove task.characteristic_length_m",
            ));
        }
        ("pose", Some(l)) => {
            TaskOutput::Pose { characteristic_length_m: positive(l, "task.characteristic_length_m", "m")? }
        }
        ("pose", None) => {
            return Err(Error::invalid(
                "task.characteristic_length_m",
                "the pose output needs a characteristic length L that turns the rotation into a length (L dtheta)",
                "give task.characteristic_length_m in metres, e.g. the object's size",
            ));
        }
        (other, _) => {
            return Err(Error::invalid(
                "task.output",
                format!("`{other}` is not an output"),
                "use \"position\" (the paper) or \"pose\"",
            ));
        }
    };
    Ok(task)
}
