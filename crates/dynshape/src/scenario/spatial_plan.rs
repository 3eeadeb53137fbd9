//! The 3-D planner's settings from a scenario's `[plan]` section: the search space
//! ([`SpatialPlanSettings`]: positions, orientations, finger subsets, contact regions), the
//! refinement and the criterion's limits, each checked with the field named.

use nalgebra::{Matrix3, Vector3};
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

use super::built::BuiltScenario;
use super::schema::{ContactRegionSpec, OrientationSpec, PlanSpec, PositionSpec, WithinSpec};
use crate::budget::{self, Estimate};
use crate::error::Error;
use crate::object::Shape;
use crate::planner::planar::space::grid_nodes;
use crate::planner::refine::{MAX_REFINE_EVALUATIONS, RefineSettings};
use crate::planner::spatial::space::{
    ConeAxis, DEFAULT_BUDGET_EVALUATIONS, DEFAULT_MAX_CANDIDATES, DEFAULT_NORMAL_CONE_DEG, DEFAULT_SEED, ListedContact,
    MAX_POSES, Orientation, OrientationFreedom, PositionFreedom, SpatialPlanSettings, default_sets_per_sampled_pose,
};
use crate::rotation::axis_angle;
use crate::system::{ObjectPose, SystemModel};

fn finite_positive(v: f64, field: &str, unit: &str) -> Result<f64, Error> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(
            field,
            format!("must be finite and positive, got {v} {unit}"),
            format!("give a value > 0 {unit}"),
        ))
    }
}

fn vec3(v: &[f64], field: &str, unit: &str) -> Result<[f64; 3], Error> {
    match v {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(Error::invalid(field, "needs three finite numbers", format!("write `[x, y, z]` in {unit}"))),
    }
}

fn unit_axis(v: &[f64], field: &str) -> Result<Vector3<f64>, Error> {
    let a = Vector3::from(vec3(v, field, "(a direction)")?);
    let n = a.norm();
    if n > 0.0 {
        Ok(a / n)
    } else {
        Err(Error::invalid(field, "is the zero vector", "give a non-zero direction, e.g. `[0, 0, 1]`"))
    }
}

fn positions(spec: Option<&PositionSpec>, nominal: [f64; 3]) -> Result<(Vec<[f64; 3]>, PositionFreedom), Error> {
    let Some(p) = spec else { return Ok((vec![nominal], PositionFreedom::Fixed)) };
    match (&p.range_box, p.step, &p.list) {
        (Some(b), step, None) => {
            let [bx, by, bz] = b.as_slice() else {
                return Err(Error::invalid(
                    "plan.position.box",
                    format!("needs three ranges, got {}", b.len()),
                    "write `box = [[x0, x1], [y0, y1], [z0, z1]]` in m",
                ));
            };
            let step = step.unwrap_or(0.0);
            let axes = [("x", bx), ("y", by), ("z", bz)]
                .iter()
                .map(|(a, r)| grid_nodes(r, step, &format!("plan.position.box.{a}"), "plan.position.step", "m"))
                .collect::<Result<Vec<_>, _>>()?;
            let count = axes.iter().try_fold(1usize, |acc, a| acc.checked_mul(a.len()));
            if count.is_none_or(|c| c > MAX_POSES) {
                return Err(Error::invalid(
                    "plan.position.step",
                    format!("the box has more than {MAX_POSES} positions"),
                    "give a larger step or a smaller box",
                ));
            }
            let mut out = Vec::new();
            for &x in &axes[0] {
                for &y in &axes[1] {
                    for &z in &axes[2] {
                        out.push([x, y, z]);
                    }
                }
            }
            let lower = std::array::from_fn(|k| axes[k][0]);
            let upper = std::array::from_fn(|k| axes[k][axes[k].len() - 1]);
            Ok((out, PositionFreedom::Box { lower, upper, step }))
        }
        (None, None, Some(list)) if !list.is_empty() => {
            let out = list
                .iter()
                .enumerate()
                .map(|(k, v)| vec3(v, &format!("plan.position.list.{k}"), "m"))
                .collect::<Result<Vec<_>, _>>()?;
            Ok((out, PositionFreedom::Fixed))
        }
        (None, _, Some(_)) => Err(Error::invalid(
            "plan.position.list",
            "is empty, or comes with a `step`",
            "give at least one `[x, y, z]` (m) and no step",
        )),
        (Some(_), _, Some(_)) => {
            Err(Error::invalid("plan.position", "gives both `box` and `list`", "keep one of them"))
        }
        (None, _, None) => Err(Error::invalid(
            "plan.position",
            "gives neither `box` nor `list`",
            "write `position = { box = [[x0, x1], [y0, y1], [z0, z1]], step = 0.005 }` or `{ list = [[x, y, z]] }`",
        )),
    }
}

fn range_deg(v: &Option<Vec<f64>>, field: &str, default: [f64; 2]) -> Result<[f64; 2], Error> {
    match v.as_deref() {
        None => Ok(default),
        Some([lo, hi]) if lo.is_finite() && hi.is_finite() && lo <= hi => Ok([*lo, *hi]),
        Some(_) => Err(Error::invalid(
            field,
            "is not a finite `[lower, upper]` with lower <= upper",
            "write e.g. `[-30, 30]` in degrees",
        )),
    }
}

/// The orientations of a search, their continuous set and each one's coordinates in it.
type Orientations = (Vec<Orientation>, OrientationFreedom, Vec<[f64; 3]>);
/// [`Orientations`] as rotation matrices.
type OrientationMatrices = (Vec<Matrix3<f64>>, OrientationFreedom, Vec<[f64; 3]>);

fn orientations(spec: Option<&OrientationSpec>, nominal: &Matrix3<f64>, seed: u64) -> Result<Orientations, Error> {
    let Some(o) = spec else {
        return Ok((vec![Orientation::of_matrix(nominal)], OrientationFreedom::Fixed, vec![[0.0; 3]]));
    };
    let only = |allowed: &[&str]| -> Result<(), Error> {
        let given = [
            ("axis", o.axis.is_some()),
            ("range_deg", o.range_deg.is_some()),
            ("step_deg", o.step_deg.is_some()),
            ("cone_deg", o.cone_deg.is_some()),
            ("resolution_deg", o.resolution_deg.is_some()),
            ("spin_deg", o.spin_deg.is_some()),
            ("sampling", o.sampling.is_some()),
            ("samples", o.samples.is_some()),
        ];
        match given.iter().find(|(name, set)| *set && !allowed.contains(name)) {
            Some((name, _)) => Err(Error::invalid(
                format!("plan.orientation.{name}"),
                format!("does not apply to kind = \"{}\"", o.kind),
                format!(
                    "drop it; kind \"{}\" takes {}",
                    o.kind,
                    if allowed.is_empty() { "no other field".into() } else { allowed.join(", ") }
                ),
            )),
            None => Ok(()),
        }
    };
    let (out, freedom, coordinates): OrientationMatrices = match o.kind.as_str() {
        "fixed" => {
            only(&[])?;
            (vec![*nominal], OrientationFreedom::Fixed, vec![[0.0; 3]])
        }
        "axis" => {
            only(&["axis", "range_deg", "step_deg"])?;
            let axis = unit_axis(o.axis.as_deref().unwrap_or(&[0.0, 0.0, 1.0]), "plan.orientation.axis")?;
            let range = range_deg(&o.range_deg, "plan.orientation.range_deg", [0.0, 0.0])?;
            let step = o.step_deg.unwrap_or(0.0);
            let angles = grid_nodes(&range, step, "plan.orientation.range_deg", "plan.orientation.step_deg", "deg")?;
            let (lo, hi) = (angles[0].to_radians(), angles[angles.len() - 1].to_radians());
            let freedom = OrientationFreedom::Axis {
                axis: [axis.x, axis.y, axis.z],
                nominal: *nominal,
                range_rad: [lo, hi],
                step_rad: if hi > lo { step.to_radians() } else { 0.0 },
            };
            (
                angles.iter().map(|a| axis_angle(&axis, a.to_radians()) * nominal).collect(),
                freedom,
                angles.iter().map(|a| [a.to_radians(), 0.0, 0.0]).collect(),
            )
        }
        "cone" => {
            only(&["axis", "cone_deg", "resolution_deg", "spin_deg", "sampling", "samples"])?;
            let axis = unit_axis(o.axis.as_deref().unwrap_or(&[0.0, 0.0, 1.0]), "plan.orientation.axis")?;
            let cone = o.cone_deg.unwrap_or(0.0);
            if !(cone.is_finite() && (0.0..=180.0).contains(&cone)) {
                return Err(Error::invalid(
                    "plan.orientation.cone_deg",
                    format!("must lie in [0, 180] degrees, got {cone}"),
                    "give the cone's half-angle, e.g. 20",
                ));
            }
            let spin = range_deg(&o.spin_deg, "plan.orientation.spin_deg", [0.0, 0.0])?;
            cone_orientations(o, nominal, &axis, cone, spin, seed)?
        }
        other => {
            return Err(Error::invalid(
                "plan.orientation.kind",
                format!("unknown kind \"{other}\""),
                "use \"fixed\", \"axis\" or \"cone\"",
            ));
        }
    };
    Ok((out.iter().map(Orientation::of_matrix).collect(), freedom, coordinates))
}

/// Orientations keeping the object's `axis` (object frame) within `cone` degrees of `nominal axis`.
fn cone_orientations(
    o: &OrientationSpec,
    nominal: &Matrix3<f64>,
    axis: &Vector3<f64>,
    cone: f64,
    spin: [f64; 2],
    seed: u64,
) -> Result<OrientationMatrices, Error> {
    let d0 = nominal * axis;
    // Two unit vectors normal to d0: the tilt axes at azimuth 0 and 90 degrees.
    let helper = if d0.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let e1 = d0.cross(&helper).normalize();
    let e2 = d0.cross(&e1);
    let at = |tilt_deg: f64, azimuth_deg: f64, spin_deg: f64| {
        let (s, c) = azimuth_deg.to_radians().sin_cos();
        let tilt_axis = e1 * c + e2 * s;
        axis_angle(&tilt_axis, tilt_deg.to_radians()) * nominal * axis_angle(axis, spin_deg.to_radians())
    };
    // The same orientation's coordinates in the continuous set: w = tilt (c e1 + s e2), spin.
    let coordinates_at = |tilt_deg: f64, azimuth_deg: f64, spin_deg: f64| {
        let (s, c) = azimuth_deg.to_radians().sin_cos();
        let t = tilt_deg.to_radians();
        [t * c, t * s, spin_deg.to_radians()]
    };
    let freedom = |step_deg: f64| OrientationFreedom::Cone {
        axis: [axis.x, axis.y, axis.z],
        nominal: *nominal,
        tilt_axes: [[e1.x, e1.y, e1.z], [e2.x, e2.y, e2.z]],
        cone_rad: cone.to_radians(),
        spin_rad: [spin[0].to_radians(), spin[1].to_radians()],
        step_rad: step_deg.to_radians(),
    };
    match o.sampling.as_deref().unwrap_or("grid") {
        "grid" => {
            if o.samples.is_some() {
                return Err(Error::invalid(
                    "plan.orientation.samples",
                    "applies to sampling = \"seeded\"",
                    "drop it, or set sampling = \"seeded\"",
                ));
            }
            let res = finite_positive(o.resolution_deg.unwrap_or(f64::NAN), "plan.orientation.resolution_deg", "deg")?;
            let spins = grid_nodes(&spin, res, "plan.orientation.spin_deg", "plan.orientation.resolution_deg", "deg")?;
            let tilts = (cone / res + 1e-9).floor() as usize;
            if tilts > 10_000 {
                return Err(Error::invalid(
                    "plan.orientation.resolution_deg",
                    "gives more than 10000 tilts",
                    "give a coarser resolution",
                ));
            }
            let mut out = Vec::new();
            let mut coordinates = Vec::new();
            for k in 0..=tilts {
                let tilt = k as f64 * res;
                // Neighbouring azimuths about `res` apart on the circle of radius sin(tilt).
                let azimuths =
                    if k == 0 { 1 } else { ((360.0 * tilt.to_radians().sin() / res).round() as usize).max(1) };
                for a in 0..azimuths {
                    for &s in &spins {
                        out.push(at(tilt, 360.0 * a as f64 / azimuths as f64, s));
                        coordinates.push(coordinates_at(tilt, 360.0 * a as f64 / azimuths as f64, s));
                    }
                }
                if out.len() > MAX_POSES {
                    return Err(Error::invalid(
                        "plan.orientation.resolution_deg",
                        format!("gives more than {MAX_POSES} orientations"),
                        "give a coarser resolution",
                    ));
                }
            }
            Ok((out, freedom(res), coordinates))
        }
        "seeded" => {
            if o.resolution_deg.is_some() {
                return Err(Error::invalid(
                    "plan.orientation.resolution_deg",
                    "applies to sampling = \"grid\"",
                    "drop it, or set sampling = \"grid\"",
                ));
            }
            let n = o.samples.unwrap_or(0);
            if n == 0 || n > MAX_POSES {
                return Err(Error::invalid(
                    "plan.orientation.samples",
                    format!("must lie in [1, {MAX_POSES}], got {n}"),
                    "give the number of orientations to draw",
                ));
            }
            // Uniform on the spherical cap: cos(tilt) uniform in [cos(cone), 1].
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let cos_cone = cone.to_radians().cos();
            let (mut out, mut coordinates) = (Vec::with_capacity(n), Vec::with_capacity(n));
            for _ in 0..n {
                let ct: f64 = 1.0 - rng.random::<f64>() * (1.0 - cos_cone);
                let az: f64 = 360.0 * rng.random::<f64>();
                let sp: f64 = spin[0] + (spin[1] - spin[0]) * rng.random::<f64>();
                let tilt = ct.clamp(-1.0, 1.0).acos().to_degrees();
                out.push(at(tilt, az, sp));
                coordinates.push(coordinates_at(tilt, az, sp));
            }
            // The refinement's first step: the mean spacing of n points on the cap (area about
            // pi cone^2), at least a tenth of a degree.
            let spacing = (cone * (std::f64::consts::PI / n as f64).sqrt()).max(0.1);
            Ok((out, freedom(spacing), coordinates))
        }
        other => Err(Error::invalid(
            "plan.orientation.sampling",
            format!("unknown sampling \"{other}\""),
            "use \"grid\" or \"seeded\"",
        )),
    }
}

fn finger_subsets(spec: &PlanSpec, names: &[String]) -> Result<Vec<Vec<usize>>, Error> {
    let nf = names.len();
    match (&spec.fingers, spec.finger_subsets) {
        (Some(_), Some(_)) => {
            Err(Error::invalid("plan.fingers", "is given with plan.finger_subsets", "keep one of them"))
        }
        (None, None) => Ok(vec![(0..nf).collect()]),
        (Some(list), None) => {
            let mut idx = Vec::with_capacity(list.len());
            for (k, n) in list.iter().enumerate() {
                let Some(i) = names.iter().position(|m| m == n) else {
                    return Err(Error::invalid(
                        format!("plan.fingers.{k}"),
                        format!("the hand has no finger `{n}`"),
                        format!("use one of {}", names.join(", ")),
                    ));
                };
                if idx.contains(&i) {
                    return Err(Error::invalid(
                        format!("plan.fingers.{k}"),
                        format!("finger `{n}` is named twice"),
                        "name each finger once",
                    ));
                }
                idx.push(i);
            }
            if idx.len() < 2 {
                return Err(Error::invalid(
                    "plan.fingers",
                    "names fewer than two fingers",
                    "name at least two fingers",
                ));
            }
            idx.sort_unstable();
            Ok(vec![idx])
        }
        (None, Some(k)) => {
            if !(2..=nf).contains(&k) {
                return Err(Error::invalid(
                    "plan.finger_subsets",
                    format!("must lie in [2, {nf}], got {k}"),
                    "give the number of fingers per subset",
                ));
            }
            // Every k-subset, in lexicographic order.
            let mut out = Vec::new();
            let mut s: Vec<usize> = (0..k).collect();
            loop {
                out.push(s.clone());
                let Some(i) = (0..k).rev().find(|&i| s[i] < nf - k + i) else { break };
                s[i] += 1;
                for j in i + 1..k {
                    s[j] = s[j - 1] + 1;
                }
            }
            Ok(out)
        }
    }
}

/// The candidates of `plan.contacts`: a spacing (m), or the resolved list (`listed`, which the
/// caller resolves from `plan.contacts.list` when given); the edge clearance (m), the normal
/// cone's half-angle (degrees) and its axis.
type ContactRegion = (Option<f64>, Option<Vec<ListedContact>>, f64, f64, ConeAxis);

fn contact_region(
    spec: Option<&ContactRegionSpec>,
    listed: Option<Vec<ListedContact>>,
    mesh_edge_clearance_m: f64,
) -> Result<ContactRegion, Error> {
    let Some(c) = spec else {
        return Err(Error::invalid(
            "plan.contacts",
            "is missing: a spatial plan needs its contact candidates",
            "write `contacts = { spacing = 0.004 }` (m) in `[plan]`",
        ));
    };
    let (spacing, listed) = match (c.spacing, &c.list, listed) {
        (Some(s), None, _) => (Some(finite_positive(s, "plan.contacts.spacing", "m")?), None),
        (None, Some(list), Some(listed)) if !list.is_empty() && listed.len() == list.len() => {
            if c.edge_clearance.is_some() {
                return Err(Error::invalid(
                    "plan.contacts.edge_clearance",
                    "applies to `spacing`; listed contacts keep object.shape.edge_clearance_m",
                    "drop it, or lower object.shape.edge_clearance_m",
                ));
            }
            (None, Some(listed))
        }
        (None, Some(list), _) if list.is_empty() => {
            return Err(Error::invalid(
                "plan.contacts.list",
                "is empty",
                "list at least one contact per finger, e.g. `list = [{ point = [0.0, 0.02, 0.0] }]` (m)",
            ));
        }
        (None, Some(_), _) => {
            return Err(Error::invalid(
                "plan.contacts.list",
                "was not resolved onto the object's surface",
                "plan through `scenario::spatial_plan_settings`, which resolves the list",
            ));
        }
        (Some(_), Some(_), _) => {
            return Err(Error::invalid("plan.contacts", "gives both `spacing` and `list`", "keep one of them"));
        }
        (None, None, _) => {
            return Err(Error::invalid(
                "plan.contacts.spacing",
                "is missing: give the candidates' spacing or their list",
                "write `contacts = { spacing = 0.004 }` (m), or `contacts = { list = [{ point = [x, y, z] }] }`",
            ));
        }
    };
    let clearance = c.edge_clearance.unwrap_or(0.0);
    if !(clearance.is_finite() && clearance >= 0.0) {
        return Err(Error::invalid(
            "plan.contacts.edge_clearance",
            format!("must be finite and non-negative, got {clearance} m"),
            "give a clearance >= 0 m",
        ));
    }
    let cone = c.normal_cone_deg.unwrap_or(DEFAULT_NORMAL_CONE_DEG);
    if !(cone.is_finite() && cone > 0.0 && cone <= 180.0) {
        return Err(Error::invalid(
            "plan.contacts.normal_cone_deg",
            format!("must lie in (0, 180] degrees, got {cone}"),
            "give e.g. 40",
        ));
    }
    let towards = match c.towards.as_deref().unwrap_or("base") {
        "base" => ConeAxis::Base,
        "nominal_contact" => ConeAxis::NominalContact,
        other => {
            return Err(Error::invalid(
                "plan.contacts.towards",
                format!("unknown axis \"{other}\""),
                "use \"base\" or \"nominal_contact\"",
            ));
        }
    };
    Ok((spacing, listed, clearance.max(mesh_edge_clearance_m), cone, towards))
}

/// `plan.refine_starts` (at most `plan.top_k`) and `plan.refine_evaluations`, validated.
fn refine_settings(spec: &PlanSpec) -> Result<RefineSettings, Error> {
    if spec.refine_starts > spec.top_k {
        return Err(Error::invalid(
            "plan.refine_starts",
            format!("{} starts, but only plan.top_k = {} grasps are reported", spec.refine_starts, spec.top_k),
            "give at most plan.top_k starts, or raise plan.top_k",
        ));
    }
    let n = spec.refine_evaluations;
    if !(1..=MAX_REFINE_EVALUATIONS).contains(&n) {
        return Err(Error::invalid(
            "plan.refine_evaluations",
            format!("must lie in [1, {MAX_REFINE_EVALUATIONS}], got {n}"),
            "give the trial points allowed per refined grasp",
        ));
    }
    Ok(RefineSettings { starts: spec.refine_starts, max_evaluations: n })
}

/// `plan.contacts.within_m`, validated: one radius per finger (hand order), m.
fn within(spec: Option<&WithinSpec>, model: &SystemModel) -> Result<Option<Vec<f64>>, Error> {
    let field = "plan.contacts.within_m";
    let Some(w) = spec else { return Ok(None) };
    let nf = model.hand.fingers.len();
    let radii = match w {
        WithinSpec::All(r) => vec![*r; nf],
        WithinSpec::PerFinger(v) if v.len() == nf => v.clone(),
        WithinSpec::PerFinger(v) => {
            return Err(Error::invalid(
                field,
                format!("gives {} radii for {nf} fingers", v.len()),
                format!("give one radius (m) for every finger, or {nf} radii in hand order"),
            ));
        }
    };
    for (k, r) in radii.iter().enumerate() {
        finite_positive(*r, &format!("{field}.{k}"), "m")?;
    }
    if model.contacts.len() != nf {
        return Err(Error::invalid(
            field,
            format!(
                "limits each finger's candidates around its contact, but grasp.contacts gives {} for {nf} fingers",
                model.contacts.len()
            ),
            "give one nominal contact per finger in grasp.contacts, or drop within_m",
        ));
    }
    Ok(Some(radii))
}

/// The validated spatial search of `spec` for `model` (whose nominal pose is `nominal`), with
/// the friction coefficient `mu` (`grasp.mu`), the mesh's edge clearance that `analyze`
/// enforces (`object.shape.edge_clearance_m`, m) and, when `spec` lists its contact candidates
/// (`plan.contacts.list`), that list resolved onto the mesh (`listed`, in the list's order; see
/// [`crate::scenario::spatial_plan_settings`]). Errors name the scenario field.
pub fn spatial_plan_settings_of_spec(
    spec: &PlanSpec,
    model: &SystemModel,
    nominal: &ObjectPose,
    mu: f64,
    mesh_edge_clearance_m: f64,
    listed: Option<Vec<ListedContact>>,
) -> Result<SpatialPlanSettings, Error> {
    if !matches!(model.object.shape, Shape::Mesh(_)) {
        return Err(Error::invalid(
            "object.shape",
            "the 3-D planner places contacts on a triangle mesh",
            "give the object as `shape = { kind = \"mesh\", file = \"...\" }`",
        ));
    }
    let planar = PlanSpec::default();
    let planar_only = [
        ("x", spec.x != planar.x || spec.x_step != planar.x_step),
        ("y", spec.y != planar.y || spec.y_step != planar.y_step),
        ("phi", spec.phi != planar.phi || spec.phi_step != planar.phi_step),
        ("contact_step", spec.contact_step != planar.contact_step),
        ("vertex_clearance", spec.vertex_clearance != planar.vertex_clearance),
        ("faces", spec.faces.is_some()),
        ("angle_tolerance_deg", spec.angle_tolerance_deg != planar.angle_tolerance_deg),
        ("link_radius", spec.link_radius != planar.link_radius),
        ("paper_literal", spec.paper_literal),
    ];
    if let Some((name, _)) = planar_only.iter().find(|(_, set)| *set) {
        return Err(Error::invalid(
            format!("plan.{name}"),
            "is a field of the planar planner; a spatial scenario's search is set by position, orientation, fingers, contacts",
            "drop it (the spatial criterion's tolerance is task.angle_tolerance_deg)",
        ));
    }
    if model.hand.fingers.iter().any(|f| f.joint_angles.is_some()) {
        return Err(Error::invalid(
            "hand.fingers.joint_angles",
            "a finger with given joint angles cannot move to a planned contact",
            "drop `joint_angles` to plan",
        ));
    }
    if spec.top_k == 0 {
        return Err(Error::invalid("plan.top_k", "must be at least 1", "give the number of grasps to report"));
    }
    let ratio = spec.min_jacobian_ratio;
    if !(ratio.is_finite() && (1e-6..1.0).contains(&ratio)) {
        return Err(Error::invalid(
            "plan.min_jacobian_ratio",
            format!("must lie in [1e-6, 1), got {ratio}"),
            "give e.g. 0.05",
        ));
    }
    if let Some(b) = spec.budget_s {
        finite_positive(b, "plan.budget_s", "s")?;
    }
    let budget_evaluations = spec.budget_evaluations.unwrap_or(DEFAULT_BUDGET_EVALUATIONS);
    if budget_evaluations == 0 {
        return Err(Error::invalid(
            "plan.budget_evaluations",
            "must be at least 1",
            "give the number of candidates to evaluate",
        ));
    }
    let max_candidates = spec.max_candidates.unwrap_or(DEFAULT_MAX_CANDIDATES);
    if max_candidates == 0 {
        return Err(Error::invalid(
            "plan.max_candidates",
            "must be at least 1",
            "give the largest accepted space size",
        ));
    }
    if spec.sets_per_sampled_pose == Some(0) {
        return Err(Error::invalid(
            "plan.sets_per_sampled_pose",
            "must be at least 1",
            "give the number of contact sets to draw at each sampled pose (e.g. 1000), or drop it",
        ));
    }
    let seed = spec.seed.unwrap_or(DEFAULT_SEED);
    let names: Vec<String> = model.hand.fingers.iter().map(|f| f.name.clone()).collect();
    let nominal_position = [nominal.position.x, nominal.position.y, nominal.position.z];
    let (contact_spacing_m, contact_list, edge_clearance_m, normal_cone_deg, towards) =
        contact_region(spec.contacts.as_ref(), listed, mesh_edge_clearance_m)?;
    let contact_within_m = within(spec.contacts.as_ref().and_then(|c| c.within_m.as_ref()), model)?;
    let (positions, position_freedom) = positions(spec.position.as_ref(), nominal_position)?;
    let (orientations, orientation_freedom, orientation_coordinates) =
        orientations(spec.orientation.as_ref(), &nominal.rotation, seed)?;
    let settings = SpatialPlanSettings {
        positions,
        orientations,
        finger_subsets: finger_subsets(spec, &names)?,
        finger_names: names,
        contact_spacing_m,
        contact_list,
        edge_clearance_m,
        normal_cone_deg,
        towards,
        contact_within_m,
        mu,
        top_k: spec.top_k,
        min_jacobian_ratio: ratio,
        angle_tolerance_deg: model.task.angle_tolerance_deg,
        budget_s: spec.budget_s,
        budget_evaluations,
        seed,
        sets_per_sampled_pose: Some(
            spec.sets_per_sampled_pose.unwrap_or_else(|| default_sets_per_sampled_pose(budget_evaluations)),
        ),
        max_candidates,
        nominal_position,
        nominal_orientation: Orientation::of_matrix(&nominal.rotation),
        collisions: spec.collisions.unwrap_or(true),
        collision_margin_m: plan_collision_margin_m(spec)?,
        min_friction_margin_n: crate::analysis::min_friction_margin_n(
            spec.min_friction_margin_n,
            "plan.min_friction_margin_n",
        )?,
        distal_link: spec.distal_link.unwrap_or_default(),
        refine: refine_settings(spec)?,
        position_freedom,
        orientation_freedom,
        orientation_coordinates,
        work_budget: crate::budget::WorkBudget::default(),
    };
    if let Some(n) = model.restriction.plane_normal() {
        // Force closure is decided once in the object frame, under the plane seen from the object
        // at the nominal orientation: every orientation must see the same plane.
        let n0 = settings.nominal_orientation.rotation().transpose() * n;
        if let Some(k) = settings.orientations.iter().position(|o| (o.rotation().transpose() * n - n0).norm() > 1e-9) {
            return Err(Error::invalid(
                "plan.orientation",
                format!("orientation {k} turns the object out of the plane of motion (motion_plane)"),
                "turn the object about the plane's normal only: `kind = \"axis\"` with `axis` the normal",
            ));
        }
    }
    if settings.pose_count() > MAX_POSES {
        return Err(Error::invalid(
            "plan.position",
            format!(
                "{} positions x {} orientations exceed {MAX_POSES} poses",
                settings.positions.len(),
                settings.orientations.len()
            ),
            "give a coarser position or orientation grid",
        ));
    }
    Ok(settings)
}

/// The validated settings of the 3-D planner for a spatial scenario (see
/// [`spatial_plan_settings_of_spec`]); a spatial scenario without a `[plan]`
/// section is refused, naming the section.
pub fn spatial_plan_settings(built: &BuiltScenario) -> Result<SpatialPlanSettings, Error> {
    let s = &built.resolved;
    let Some(spec) = &s.plan else {
        return Err(Error::invalid(
            "plan",
            "a spatial scenario needs a `[plan]` section to plan (its contact candidates at least)",
            "add `[plan]` with `contacts = { spacing = 0.004 }` (m), see docs/scenario.md",
        ));
    };
    let clearance = super::resolve::mesh_edge_clearance_m(s)?.unwrap_or(0.0);
    // An explicit candidate list, resolved onto the surface as `grasp.contacts` are.
    let listed = match spec.contacts.as_ref().and_then(|c| c.list.as_ref()) {
        Some(list) => Some(
            super::resolve::resolve_contact_list(
                list,
                "plan.contacts.list",
                s,
                &built.model.object,
                &built.com_in_shape,
            )?
            .iter()
            .map(|sp| crate::planner::spatial::space::ListedContact {
                face: sp.face,
                point: [sp.point.x, sp.point.y, sp.point.z],
            })
            .collect(),
        ),
        None => None,
    };
    let mut settings = spatial_plan_settings_of_spec(spec, &built.model, &built.pose, s.grasp.mu, clearance, listed)?;
    settings.work_budget = s.limits.budget();
    // The search's work: its evaluations (each a placement, inverse kinematics and the
    // criterion) and the refinement's trial points (the same work each, at most); its memory:
    // the poses times the finger subsets.
    let spaces = budget::product(&[settings.pose_count() as u64, settings.finger_subsets.len() as u64]);
    let trials = budget::product(&[settings.refine.starts as u64, settings.refine.max_evaluations as u64]);
    let evaluations = trials.and_then(|t| t.checked_add(settings.budget_evaluations));
    let estimate = Estimate {
        work: evaluations.and_then(|n| n.checked_mul(budget::cost::SPATIAL_EVALUATION)),
        bytes: spaces.and_then(|n| n.checked_mul(budget::cost::SPATIAL_POSE_BYTES)),
    };
    s.limits.budget().check(
        "plan.budget_evaluations",
        estimate,
        "give a smaller plan.budget_evaluations (or fewer plan.refine_starts x plan.refine_evaluations) or a coarser plan.position / plan.orientation grid",
    )?;
    Ok(settings)
}

/// The collision stage's accepted penetration, m: `plan.collision_margin` as given, else minus
/// `plan.min_clearance_m` (its default keeps a gap of
/// [`crate::analysis::DEFAULT_MIN_CLEARANCE_M`]).
fn plan_collision_margin_m(spec: &PlanSpec) -> Result<f64, Error> {
    match (spec.collision_margin, spec.min_clearance_m) {
        (Some(_), Some(_)) => Err(Error::invalid(
            "plan.min_clearance_m",
            "plan.collision_margin and plan.min_clearance_m both set the collision stage's threshold",
            "keep one: min_clearance_m = g demands a gap of g m, collision_margin = p accepts a penetration of p m",
        )),
        (Some(m), None) => crate::collision::collision_margin_m(Some(m), "plan.collision_margin"),
        (None, c) => Ok(-crate::collision::min_clearance_m(c, "plan.min_clearance_m")?),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::from_rpy;

    #[test]
    fn a_cone_grid_keeps_the_axis_within_the_cone_and_covers_it() {
        let spec = OrientationSpec {
            kind: "cone".into(),
            axis: Some(vec![0.0, 0.0, 1.0]),
            range_deg: None,
            step_deg: None,
            cone_deg: Some(20.0),
            resolution_deg: Some(10.0),
            spin_deg: None,
            sampling: None,
            samples: None,
        };
        let nominal = from_rpy(&Vector3::new(0.1, 0.2, 0.3));
        let d0 = nominal * Vector3::z();
        let (all, freedom, coordinates) = orientations(Some(&spec), &nominal, 1).unwrap();
        // The continuous set's coordinates give back every orientation of the grid.
        for (o, x) in all.iter().zip(&coordinates) {
            assert!((freedom.rotation(x).unwrap() - o.rotation()).amax() < 1e-12, "{x:?}");
        }
        // 1 + round(360 sin 10 / 10) + round(360 sin 20 / 10) = 1 + 6 + 12.
        assert_eq!(all.len(), 19);
        let mut widest: f64 = 0.0;
        for o in &all {
            let d = o.rotation() * Vector3::z();
            let a = d.cross(&d0).norm().atan2(d.dot(&d0)).to_degrees();
            assert!(a <= 20.0 + 1e-9, "{a}");
            widest = widest.max(a);
        }
        assert!((widest - 20.0).abs() < 1e-9);
        let seeded =
            OrientationSpec { sampling: Some("seeded".into()), samples: Some(50), resolution_deg: None, ..spec };
        let (a, freedom, coordinates) = orientations(Some(&seeded), &nominal, 7).unwrap();
        assert_eq!(a, orientations(Some(&seeded), &nominal, 7).unwrap().0);
        assert_ne!(a, orientations(Some(&seeded), &nominal, 8).unwrap().0);
        for (o, x) in a.iter().zip(&coordinates) {
            assert!((freedom.rotation(x).unwrap() - o.rotation()).amax() < 1e-12, "{x:?}");
            assert!(x[0].hypot(x[1]) <= 20f64.to_radians() + 1e-12);
        }
        // About an axis: the angle is the coordinate.
        let about = OrientationSpec {
            kind: "axis".into(),
            axis: Some(vec![0.0, 1.0, 0.0]),
            range_deg: Some(vec![-30.0, 30.0]),
            step_deg: Some(15.0),
            cone_deg: None,
            resolution_deg: None,
            spin_deg: None,
            sampling: None,
            samples: None,
        };
        let (turns, freedom, coordinates) = orientations(Some(&about), &nominal, 1).unwrap();
        assert_eq!(turns.len(), 5);
        assert!(matches!(freedom, OrientationFreedom::Axis { step_rad, .. } if step_rad == 15f64.to_radians()));
        for (o, x) in turns.iter().zip(&coordinates) {
            assert!((freedom.rotation(x).unwrap() - o.rotation()).amax() < 1e-12, "{x:?}");
        }
        assert!(a.iter().all(|o| (o.rotation() * Vector3::z()).dot(&d0) >= 20f64.to_radians().cos() - 1e-12));
    }

    #[test]
    fn finger_subsets_are_every_k_subset_in_order() {
        let names: Vec<String> = ["a", "b", "c", "d"].iter().map(|s| s.to_string()).collect();
        let spec = PlanSpec { finger_subsets: Some(3), ..PlanSpec::default() };
        assert_eq!(
            finger_subsets(&spec, &names).unwrap(),
            vec![vec![0, 1, 2], vec![0, 1, 3], vec![0, 2, 3], vec![1, 2, 3]]
        );
        let spec = PlanSpec { fingers: Some(vec!["d".into(), "a".into()]), ..PlanSpec::default() };
        assert_eq!(finger_subsets(&spec, &names).unwrap(), vec![vec![0, 3]]);
        let spec = PlanSpec { fingers: Some(vec!["e".into(), "a".into()]), ..PlanSpec::default() };
        assert!(
            matches!(finger_subsets(&spec, &names), Err(Error::InvalidField { field, .. }) if field == "plan.fingers.0")
        );
    }
}
