//! Figure inputs from analysis, simulation and sweep results: the one place where the figures
//! meet the model. The planar figures ([`grasp_scene`], [`scatter_data`]) draw a spatial scene in
//! its projection on the hand frame's x-y plane; the spatial ones ([`spatial_scene`],
//! [`scatter3_data`]) draw it in 3-D.

use nalgebra::Vector3;

use super::{
    ContactMark, ContactMark3, FingerDrawing, GraspScene, MapData, MapNode, Scatter3Data, ScatterData, SingularArrow,
    SingularDirections, SpatialScene, TaskFrame2, TaskFrameAxes,
};
use crate::accuracy::output_controllability::NConvention;
use crate::analysis::AnalysisData;
use crate::object::polygon::triangulate_polygon;
use crate::object::{ObjectModel, Polyhedron, Shape};
use crate::simulation::monte_carlo::MonteCarlo;
use crate::space::Dimension;
use crate::sweep::{MapNode as SweepNode, SweepAxis};
use crate::system::{ObjectPose, SystemModel};

fn xy(v: &Vector3<f64>) -> [f64; 2] {
    [v.x, v.y]
}

fn xy_of(v: &[f64]) -> [f64; 2] {
    [v.first().copied().unwrap_or(0.0), v.get(1).copied().unwrap_or(0.0)]
}

/// The hand-frame singular directions of an analysis (max, min).
fn singular_directions(model: &SystemModel, data: &AnalysisData) -> Option<SingularDirections> {
    let u = &data.controllability.left_singular_vectors;
    if u.ncols() < 2 {
        return None;
    }
    // The translational rows only (a pose output appends `L dtheta` rows).
    let d = model.restriction.point_dim();
    let max = model.restriction.embed_point(&u.column(0).rows(0, d).into_owned());
    let min = model.restriction.embed_point(&u.column(u.ncols() - 1).rows(0, d).into_owned());
    Some(SingularDirections { max: xy(&max), min: xy(&min) })
}

/// The task frame's x and y axes with the object at `pose` (the object rotation times the task
/// rotation, columns 0 and 1), hand-frame x-y components, with the model's precision axis.
fn task_frame_axes(model: &SystemModel, pose: &ObjectPose) -> TaskFrameAxes {
    let axes = pose.rotation * model.task.rotation;
    TaskFrameAxes {
        x_axis: xy(&axes.column(0).into()),
        y_axis: xy(&axes.column(1).into()),
        precision_axis: Some(model.task.precision_axis),
    }
}

/// The grasp drawing of Fig. 3(a)/4(a): fingers, object, contacts with friction cones, task frame
/// and the singular directions at the task point.
pub fn grasp_scene(model: &SystemModel, data: &AnalysisData, title: &str) -> GraspScene {
    let pose = &data.config.pose;
    let fingers = data
        .config
        .finger_kinematics
        .iter()
        .map(|k| k.joint_origins.iter().chain(std::iter::once(&k.tip)).map(xy).collect())
        .collect();
    let object = match &model.object.shape {
        Shape::Polygon(p) => {
            p.vertices().iter().map(|v| xy(&pose.transform_point(&Vector3::new(v.x, v.y, 0.0)))).collect()
        }
        Shape::Polyhedron(p) => p.vertices().iter().map(|v| xy(&pose.transform_point(v))).collect(),
        Shape::Mesh(m) => m.vertices().iter().map(|v| xy(&pose.transform_point(v))).collect(),
    };
    let contacts = data
        .config
        .contact_points
        .iter()
        .zip(&data.config.normals)
        .zip(&model.contacts)
        .map(|((p, n), c)| ContactMark { point: xy(p), normal: xy(&(-n)), mu: c.mu })
        .collect();
    let task_point = pose.transform_point(&model.task.point);
    let axes = pose.rotation * model.task.rotation;
    let size = match &model.object.shape {
        Shape::Polygon(p) => p.vertices().iter().map(|v| v.norm()).fold(0.0, f64::max),
        Shape::Polyhedron(p) => p.vertices().iter().map(|v| v.norm()).fold(0.0, f64::max),
        Shape::Mesh(m) => m.vertices().iter().map(|v| v.norm()).fold(0.0, f64::max),
    };
    GraspScene {
        title: title.to_string(),
        condition_number: data.controllability.condition_number,
        fingers,
        object,
        contacts,
        cone_length_m: 0.4 * size,
        task_point: xy(&task_point),
        task_frame: Some(TaskFrame2 { origin: xy(&task_point), x_axis: xy(&axes.column(0).into()) }),
        singular: singular_directions(model, data),
        arrow_length_m: 0.6 * size,
    }
}

/// The scatter of Fig. 3(b)/4(b)/7(b)-10(b): final task-point positions of the Monte Carlo runs,
/// the singular-vector lines, the covariance the paper's linear model predicts and the task frame
/// at the analysed pose (`data.config.pose`, where the runs start).
pub fn scatter_data(model: &SystemModel, data: &AnalysisData, mc: &MonteCarlo, title: &str) -> ScatterData {
    let p0 = mc.start_task_point_m;
    let samples = mc
        .displacements_m
        .iter()
        .map(|d| [p0[0] + d.first().copied().unwrap_or(0.0), p0[1] + d.get(1).copied().unwrap_or(0.0)])
        .collect();
    // The prediction of the paper's model, rebuilt from its principal axes.
    let predicted_covariance = mc.predictions.first().map(|p| {
        let mut c = [[0.0; 2]; 2];
        for (s, a) in p.predicted.principal_std_m.iter().zip(&p.predicted.principal_axes) {
            let a = xy_of(a);
            for i in 0..2 {
                for j in 0..2 {
                    c[i][j] += s * s * a[i] * a[j];
                }
            }
        }
        c
    });
    ScatterData {
        title: title.to_string(),
        condition_number: mc.condition_number,
        nominal: [p0[0], p0[1]],
        samples,
        singular: singular_directions(model, data),
        predicted_covariance,
        show_sample_ellipse: true,
        sigma_level: 2.0,
        task_frame: Some(task_frame_axes(model, &data.config.pose)),
    }
}

/// The map of Fig. 5 from a sweep; axis values are multiplied by `scale` for display (e.g. 100
/// for metres shown in centimetres, with labels saying so).
pub fn map_data(
    nodes: &[SweepNode],
    x: &SweepAxis,
    y: &SweepAxis,
    labels: (&str, &str),
    scale: f64,
    title: &str,
) -> MapData {
    MapData {
        title: title.to_string(),
        x_label: labels.0.to_string(),
        y_label: labels.1.to_string(),
        x_values: x.values.iter().map(|v| v * scale).collect(),
        y_values: y.values.iter().map(|v| v * scale).collect(),
        nodes: nodes
            .iter()
            .map(|n| match (n.feasible, n.condition_number) {
                (true, Some(c)) if n.max_singular_vector.len() >= 2 => {
                    Some(MapNode { direction: xy_of(&n.max_singular_vector), condition_number: c })
                }
                _ => None,
            })
            .collect(),
        c_range: None,
    }
}

/// Twice the signed area of the triangle `a, b, c` (positive: counter-clockwise).
#[cfg(test)]
fn cross2(a: &nalgebra::Vector2<f64>, b: &nalgebra::Vector2<f64>, c: &nalgebra::Vector2<f64>) -> f64 {
    (b - a).perp(&(c - a))
}

/// The faces of a polyhedron as triangles, object frame, m, counter-clockwise seen from outside.
fn polyhedron_triangles(p: &Polyhedron) -> Vec<[Vector3<f64>; 3]> {
    let v = p.vertices();
    p.triangulated_faces().into_iter().map(|t| t.map(|i| v[i])).collect()
}

/// The object's surface in the hand frame at `pose`, as triangles counter-clockwise seen from
/// outside (their normal `(b - a) x (c - a)` points out of the object), m. A polyhedron's planar
/// faces are triangulated, a mesh's triangles are taken as they are; a planar object is a plate of zero thickness, drawn from its outline's
/// vertices as two sheets back to back (one faces the viewer from either side).
pub fn object_triangles(object: &ObjectModel, pose: &ObjectPose) -> Vec<[Vector3<f64>; 3]> {
    let local = match &object.shape {
        Shape::Polyhedron(p) => polyhedron_triangles(p),
        // Outward-oriented already (the mesh's own check); drawn as given, simplified when drawn.
        Shape::Mesh(m) => {
            let v = m.vertices();
            m.triangles().iter().map(|t| t.map(|i| v.get(i).copied().unwrap_or_default())).collect()
        }
        Shape::Polygon(p) => {
            let corners: Vec<Vector3<f64>> = p.vertices().iter().map(|v| Vector3::new(v.x, v.y, 0.0)).collect();
            let front: Vec<[Vector3<f64>; 3]> = triangulate_polygon(p.vertices())
                .into_iter()
                .map(|[a, b, c]| [corners[a], corners[b], corners[c]])
                .collect();
            let back = front.iter().map(|t| [t[0], t[2], t[1]]);
            front.iter().copied().chain(back).collect()
        }
    };
    local.into_iter().map(|t| t.map(|p| pose.transform_point(&p))).collect()
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Slant length of a drawn friction cone as a fraction of the object's bounding size: the cone's
/// height is this times cos(atan(mu)) of it (0.54 of it for mu = 0.5, 0.42 for mu = 1).
pub const CONE_FRACTION_OF_OBJECT: f64 = 0.6;

/// The spatial grasp figure's scene: the fingers at the analysed configuration (joints and
/// fingertip from `hand::kinematics::forward_kinematics`, as the configuration holds them), the
/// object's triangles at the pose, the contacts with their friction cones, the left singular
/// vectors of `N` at the task point and the precision axis.
///
/// Sizes: the cones' slant length is [`CONE_FRACTION_OF_OBJECT`] of the object's bounding size
/// (largest side of the axis-aligned box of its surface at the pose, m), so a cone is as visible
/// next to a 16 mm peg as next to a 100 mm box; the σ1 arrow is 0.8 of the object's radius
/// (largest distance of a surface vertex from the centre of mass). Singular vectors are drawn when `N` has
/// one row per point coordinate (its rows are the task point's position); otherwise they are
/// left out and a note says so.
pub fn spatial_scene(model: &SystemModel, data: &AnalysisData, title: &str) -> SpatialScene {
    let pose = &data.config.pose;
    let fingers = data
        .config
        .finger_kinematics
        .iter()
        .zip(&model.hand.fingers)
        .map(|(k, f)| FingerDrawing {
            points: k.joint_origins.iter().chain(std::iter::once(&k.tip)).map(arr).collect(),
            tip_radius_m: f.tip_radius,
        })
        .collect();
    let triangles = object_triangles(&model.object, pose);
    let radius =
        triangles.iter().flatten().map(|p| (p - pose.position).norm()).filter(|r| r.is_finite()).fold(0.0, f64::max);
    let radius = if radius > 0.0 { radius } else { 0.05 };
    let (lo, hi) = triangles
        .iter()
        .flatten()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .fold((Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)), |(lo, hi), p| {
            (lo.inf(p), hi.sup(p))
        });
    let bounding = (hi - lo).max();
    let bounding = if bounding.is_finite() && bounding > 0.0 { bounding } else { 2.0 * radius };
    let contacts = data
        .config
        .contact_points
        .iter()
        .zip(&data.config.normals)
        .zip(&model.contacts)
        .map(|((p, n), c)| ContactMark3 { point: arr(p), inward_normal: arr(&(-n)), mu: c.mu })
        .collect();
    let oc = &data.controllability;
    let u = &oc.left_singular_vectors;
    let mut notes = match oc.convention {
        NConvention::PaperSi => vec!["N: eq. (12), SI units".to_string()],
        NConvention::TimeScaled { time_unit_s } => {
            vec!["N: eq. (12), time".to_string(), format!("  unit {time_unit_s} s")]
        }
        NConvention::Acceleration => vec!["N = P B_x, m/s^2 per N m".to_string()],
    };
    let sigma1 = oc.singular_values.first().copied().unwrap_or(0.0);
    // Position output: N's rows are the task point's coordinates. Pose output ([dp; L dtheta]):
    // the arrows are the singular vectors' position parts, as long as those parts are.
    let pd = model.restriction.point_dim();
    if u.nrows() > pd {
        notes.push("pose output: arrows are".to_string());
        notes.push("  the position parts".to_string());
    }
    let singular = if u.nrows() >= pd {
        (0..u.ncols().min(oc.singular_values.len()))
            .map(|k| {
                let s = oc.singular_values[k];
                let position = u.column(k).rows(0, pd).into_owned();
                // A position singular vector is a unit vector: its arrow is exactly s / sigma1.
                let part_length = if u.nrows() > pd { position.norm() } else { 1.0 };
                SingularArrow {
                    direction: arr(&model.restriction.embed_point(&position)),
                    relative_value: if sigma1 > 0.0 { s / sigma1 * part_length } else { 0.0 },
                    value: s,
                }
            })
            .collect()
    } else {
        notes.push(format!("N has {} rows: vectors not drawn", u.nrows()));
        Vec::new()
    };
    let axes = pose.rotation * model.task.rotation;
    let precision_axes =
        model.task.precision_axes().into_iter().filter(|&k| k < 3).map(|k| arr(&axes.column(k).into())).collect();
    SpatialScene {
        title: title.to_string(),
        condition_number: oc.condition_number,
        fingers,
        object_triangles: triangles.iter().map(|t| t.map(|p| arr(&p))).collect(),
        contacts,
        cone_length_m: CONE_FRACTION_OF_OBJECT * bounding,
        task_point: arr(&pose.transform_point(&model.task.point)),
        singular,
        precision_axes,
        arrow_length_m: 0.8 * radius,
        notes,
    }
}

/// The spatial scatter figure's data: each completed run's final task-point displacement and the
/// covariance of the paper's linear model (the first prediction), hand frame. `None` for a planar
/// model or without a prediction.
pub fn scatter3_data(model: &SystemModel, mc: &MonteCarlo, title: &str) -> Option<Scatter3Data> {
    if model.restriction.dimension != Dimension::Spatial || model.restriction.point_dim() != 3 {
        return None;
    }
    let cov = &mc.predictions.first()?.predicted.covariance_m2;
    let entry = |i: usize, j: usize| cov.get(i).and_then(|r| r.get(j)).copied().unwrap_or(f64::NAN);
    let predicted_covariance_m2 = [0, 1, 2].map(|i| [0, 1, 2].map(|j| entry(i, j)));
    let displacements_m =
        mc.displacements_m.iter().map(|d| [0, 1, 2].map(|k| d.get(k).copied().unwrap_or(f64::NAN))).collect();
    Some(Scatter3Data {
        title: title.to_string(),
        condition_number: mc.condition_number,
        displacements_m,
        predicted_covariance_m2,
    })
}

#[cfg(test)]
mod tests {
    use nalgebra::Matrix3;

    use super::*;
    use crate::analysis::analysis_data;
    use crate::scenario;
    use crate::simulation::monte_carlo::monte_carlo;

    /// Area, volume (divergence theorem: sum of `p . n A / 3`) and the area-weighted normal sum of a
    /// closed triangle surface, from the triangles' own orientation.
    fn surface_integrals(tris: &[[Vector3<f64>; 3]]) -> (f64, f64, Vector3<f64>) {
        let (mut area, mut volume, mut normal_sum) = (0.0, 0.0, Vector3::zeros());
        for t in tris {
            let n2 = (t[1] - t[0]).cross(&(t[2] - t[0]));
            area += 0.5 * n2.norm();
            volume += t[0].dot(&n2) / 6.0;
            normal_sum += 0.5 * n2;
        }
        (area, volume, normal_sum)
    }

    #[test]
    fn a_polyhedron_is_triangulated_outward_with_its_area_and_volume() {
        let size = Vector3::new(0.04, 0.03, 0.02);
        let p = Polyhedron::cuboid(&size, "object.shape").unwrap();
        let object = ObjectModel::spatial(p, 0.2, None, None, "object").unwrap();
        // A turned and moved pose: the surface integrals are those of the box.
        let pose = ObjectPose {
            position: Vector3::new(0.01, -0.02, 0.1),
            rotation: crate::rotation::from_rpy(&Vector3::new(0.3, -0.2, 0.9)),
        };
        let tris = object_triangles(&object, &pose);
        assert_eq!(tris.len(), 12);
        let (area, volume, normal_sum) = surface_integrals(&tris);
        let (a, b, c) = (size.x, size.y, size.z);
        assert!((area - 2.0 * (a * b + b * c + a * c)).abs() < 1e-15, "{area}");
        // Positive volume: every face is counter-clockwise from outside.
        assert!((volume - a * b * c).abs() < 1e-17, "{volume}");
        assert!(normal_sum.norm() < 1e-15, "{normal_sum}");
    }

    #[test]
    fn a_mesh_is_drawn_from_its_own_outward_triangles() {
        // A 2 x 3 x 4 cm box as a triangle mesh (quads counter-clockwise from outside).
        let s = Vector3::new(0.02, 0.03, 0.04);
        let v: Vec<Vector3<f64>> = (0..8)
            .map(|i| Vector3::new(s.x * f64::from(i & 1), s.y * f64::from((i >> 1) & 1), s.z * f64::from(i >> 2)))
            .collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let t = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        let src = crate::object::mesh::MeshSource { field: "object.shape", file: "box" };
        let mesh = crate::object::mesh::TriMesh::new(v, t, src).unwrap();
        let object = ObjectModel::from_mesh(mesh, 0.3, None, None, "object").unwrap();
        let pose = ObjectPose {
            position: Vector3::new(0.0, 0.0, 0.1),
            rotation: crate::rotation::from_rpy(&Vector3::new(-0.5, 0.1, 0.4)),
        };
        let tris = object_triangles(&object, &pose);
        assert_eq!(tris.len(), 12);
        let (area, volume, _) = surface_integrals(&tris);
        assert!((area - 2.0 * (s.x * s.y + s.y * s.z + s.x * s.z)).abs() < 1e-15, "{area}");
        assert!((volume - s.x * s.y * s.z).abs() < 1e-17, "{volume}");
        // Centred on the pose: the vertices' mean is the position (the mesh is about its COM).
        let mean = tris.iter().flatten().sum::<Vector3<f64>>() / 36.0;
        assert!((mean - pose.position).norm() < 1e-15, "{mean}");
    }

    #[test]
    fn a_non_convex_outline_is_ear_clipped_and_a_plate_has_two_sides() {
        // An L-shape (counter-clockwise): a fan from vertex 0 would cover the notch.
        let l = [(0.0, 0.0), (0.04, 0.0), (0.04, 0.01), (0.01, 0.01), (0.01, 0.03), (0.0, 0.03)];
        let pts: Vec<nalgebra::Vector2<f64>> = l.iter().map(|&(x, y)| nalgebra::Vector2::new(x, y)).collect();
        let tris = triangulate_polygon(&pts);
        assert_eq!(tris.len(), 4);
        let areas: Vec<f64> = tris.iter().map(|[a, b, c]| 0.5 * cross2(&pts[*a], &pts[*b], &pts[*c])).collect();
        assert!(areas.iter().all(|a| *a > 0.0), "{areas:?}");
        assert!((areas.iter().sum::<f64>() - (0.04 * 0.01 + 0.01 * 0.02)).abs() < 1e-18);
        // Every triangle's centroid lies inside the L (not in the notch x > 0.01, y > 0.01).
        for [a, b, c] in &tris {
            let m = (pts[*a] + pts[*b] + pts[*c]) / 3.0;
            assert!(!(m.x > 0.01 && m.y > 0.01), "{m}");
        }
        let polygon = crate::object::Polygon::new(pts, "object.shape.vertices").unwrap();
        let object = ObjectModel::planar(polygon, 0.1, None, None, "object").unwrap();
        let pose = ObjectPose { position: Vector3::new(0.0, 0.07, 0.0), rotation: Matrix3::identity() };
        let plate = object_triangles(&object, &pose);
        assert_eq!(plate.len(), 8);
        let (area, volume, _) = surface_integrals(&plate);
        assert!((area - 2.0 * 6e-4).abs() < 1e-15 && volume.abs() < 1e-18, "{area} {volume}");
    }

    #[test]
    fn the_cones_and_the_view_target_scale_with_a_small_object_in_a_large_hand() {
        let loaded = scenario::load("trifinger_peg", &[]).expect("built-in");
        let b = scenario::build(&loaded.scenario).expect("builds");
        let data = analysis_data(&b.model, &b.pose, &b.analysis_options()).expect("feasible");
        let scene = spatial_scene(&b.model, &data, "peg");
        let pts: Vec<Vector3<f64>> = scene.object_triangles.iter().flatten().map(|p| Vector3::from(*p)).collect();
        let lo = pts.iter().fold(Vector3::repeat(f64::INFINITY), |a, p| a.inf(p));
        let hi = pts.iter().fold(Vector3::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
        let size = (hi - lo).max();
        // The peg is far smaller than the hand: the fingers' joints span several times its size.
        let joints: Vec<Vector3<f64>> =
            scene.fingers.iter().flat_map(|f| f.points.iter().map(|p| Vector3::from(*p))).collect();
        let hand = (joints.iter().fold(Vector3::repeat(f64::INFINITY), |a, p| a.inf(p))
            - joints.iter().fold(Vector3::repeat(f64::NEG_INFINITY), |a, p| a.sup(p)))
        .abs()
        .max();
        assert!(hand > 3.0 * size, "hand {hand} m, object {size} m");
        // Each cone's height (slant length times cos atan mu) is 0.5 to 1 of the object's size
        // (the peg's mu is 0.5).
        for c in &scene.contacts {
            assert!(c.mu <= 0.5, "{}", c.mu);
            let height = scene.cone_length_m * c.mu.atan().cos();
            assert!((0.5 * size..=size).contains(&height), "cone height {height} m, object {size} m");
        }
        // The interactive view turns about the object: its bounding-box centre, at the peg's
        // (symmetric) centre of mass to within 1% of its size.
        let t = Vector3::from(crate::figures::html::view_target(&scene).expect("an object"));
        assert!((t - 0.5 * (lo + hi)).norm() < 1e-12);
        assert!((t - b.pose.position).norm() < 0.01 * size, "{t} vs {}", b.pose.position);
    }

    #[test]
    fn the_spatial_scene_of_the_prism_is_its_configuration() {
        let loaded = scenario::load("three_finger_prism", &[]).expect("built-in");
        let b = scenario::build(&loaded.scenario).expect("builds");
        let data = analysis_data(&b.model, &b.pose, &b.analysis_options()).expect("feasible");
        let scene = spatial_scene(&b.model, &data, "prism");
        assert_eq!(scene.fingers.len(), 3);
        let radii: Vec<f64> = b.model.hand.fingers.iter().map(|f| f.tip_radius).collect();
        assert_eq!(scene.fingers.iter().map(|f| f.tip_radius_m).collect::<Vec<_>>(), radii);
        for ((f, k), c) in scene.fingers.iter().zip(&data.config.finger_kinematics).zip(&scene.contacts) {
            // Joints then the tip (a sphere's centre): the sphere touches its contact.
            assert_eq!(f.points.len(), k.joint_origins.len() + 1);
            let tip = Vector3::from(*f.points.last().unwrap());
            assert!(((tip - Vector3::from(c.point)).norm() - f.tip_radius_m).abs() < 1e-9, "{tip} vs {:?}", c.point);
            // The inward normal points into the object: toward its centre of mass.
            assert!(Vector3::from(c.inward_normal).dot(&(b.pose.position - tip)) > 0.0);
        }
        // The prism's 2 triangles and 3 quads, triangulated.
        assert_eq!(scene.object_triangles.len(), 8);
        // One arrow per singular value, the largest full length, in descending order.
        let sv = &data.controllability.singular_values;
        assert_eq!(scene.singular.len(), sv.len());
        assert_eq!(scene.singular[0].relative_value, 1.0);
        for (s, v) in scene.singular.iter().zip(sv) {
            assert!((s.relative_value - v / sv[0]).abs() < 1e-15 && s.value == *v);
            assert!((Vector3::from(s.direction).norm() - 1.0).abs() < 1e-12);
        }
        assert_eq!(scene.condition_number, data.controllability.condition_number);
        let axes: Vec<Vector3<f64>> = scene.precision_axes.iter().map(|a| Vector3::from(*a)).collect();
        let expected: Vector3<f64> =
            (b.pose.rotation * b.model.task.rotation).column(b.model.task.precision_axis).into();
        assert_eq!(axes, [expected]);
    }

    #[test]
    fn a_precision_plane_and_the_pose_output_are_drawn() {
        let loaded = scenario::load("three_finger_prism", &[]).expect("built-in");
        let mut b = scenario::build(&loaded.scenario).expect("builds");
        b.model.task.precision_plane = Some([0, 1]);
        b.model.task.output = crate::system::TaskOutput::Pose { characteristic_length_m: 0.05 };
        let data = analysis_data(&b.model, &b.pose, &b.analysis_options()).expect("feasible");
        let scene = spatial_scene(&b.model, &data, "prism, pose output");
        let axes = b.pose.rotation * b.model.task.rotation;
        let expected: Vec<[f64; 3]> = (0..2).map(|k| arr(&axes.column(k).into())).collect();
        assert_eq!(scene.precision_axes, expected);
        // Six rows: each arrow is its singular vector's position part (first three rows), as long
        // as that part relative to the sigma_1 arrow.
        let u = &data.controllability.left_singular_vectors;
        let sv = &data.controllability.singular_values;
        assert_eq!(u.nrows(), 6);
        assert_eq!(scene.singular.len(), u.ncols());
        for (k, s) in scene.singular.iter().enumerate() {
            let part = u.column(k).rows(0, 3).into_owned();
            let d = Vector3::from(s.direction);
            assert!((d - Vector3::new(part[0], part[1], part[2])).norm() < 1e-15, "{k}");
            assert!((s.relative_value - sv[k] / sv[0] * part.norm()).abs() < 1e-15, "{k}");
            assert!(s.relative_value <= 1.0 + 1e-15);
        }
        assert!(scene.notes.iter().any(|n| n.contains("pose output")));
    }

    fn close(a: [f64; 2], b: [f64; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12
    }

    #[test]
    fn scatter_task_frame_is_the_object_rotation_times_the_task_rotation() {
        // The peg turned by 0.3 rad, its task frame by a further 0.4 rad on the object, precision
        // along the task y axis; a short Monte Carlo (the frame does not depend on the runs).
        let (phi, task) = (0.3f64, 0.4f64);
        let overrides = [
            format!("object.pose.rotation=[{phi}]"),
            format!("task.rotation=[{task}]"),
            "task.precision_axis=\"y\"".to_string(),
            "disturbance.runs=2".to_string(),
            "disturbance.horizon_s=0.0002".to_string(),
        ];
        let loaded = scenario::load("peg", &overrides).expect("built-in peg");
        let b = scenario::build(&loaded.scenario).expect("peg builds");
        let data = analysis_data(&b.model, &b.pose, &b.analysis_options()).expect("turned peg is feasible");
        let mc = monte_carlo(&b.model, &b.pose, &b.disturbance(), &b.simulation_options(), &|_| {})
            .expect("Monte Carlo runs");
        let frame = scatter_data(&b.model, &data, &mc, "peg").task_frame.expect("a task frame");

        let axes = b.pose.rotation * b.model.task.rotation;
        assert!(close(frame.x_axis, [axes[(0, 0)], axes[(1, 0)]]), "{frame:?} vs {axes}");
        assert!(close(frame.y_axis, [axes[(0, 1)], axes[(1, 1)]]), "{frame:?} vs {axes}");
        assert_eq!(frame.precision_axis, Some(1));
        // In the plane that is the task frame turned by phi + task from the hand's x axis.
        let a = phi + task;
        assert!(close(frame.x_axis, [a.cos(), a.sin()]), "{frame:?}");
        assert!(close(frame.y_axis, [-a.sin(), a.cos()]), "{frame:?}");
    }

    #[test]
    fn spatial_task_frame_is_projected_on_the_hand_x_y_plane() {
        let loaded = scenario::load("three_finger_prism", &[]).expect("built-in");
        let b = scenario::build(&loaded.scenario).expect("builds");
        // Tilt the object 60 degrees about the hand's x axis, then turn it 0.5 rad about the hand's
        // z axis: the task y axis leaves the plot plane.
        let (s, c) = 60f64.to_radians().sin_cos();
        let tilt = Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c);
        let (sz, cz) = 0.5f64.sin_cos();
        let turn = Matrix3::new(cz, -sz, 0.0, sz, cz, 0.0, 0.0, 0.0, 1.0);
        let pose = ObjectPose { rotation: turn * tilt * b.pose.rotation, ..b.pose };
        let frame = task_frame_axes(&b.model, &pose);
        let axes = pose.rotation * b.model.task.rotation;
        assert!(close(frame.x_axis, [axes[(0, 0)], axes[(1, 0)]]), "{frame:?} vs {axes}");
        assert!(close(frame.y_axis, [axes[(0, 1)], axes[(1, 1)]]), "{frame:?} vs {axes}");
        assert_eq!(frame.precision_axis, Some(b.model.task.precision_axis));
        // The built-in's object and task frames are both unturned: x stays in the plane, turned by
        // 0.5 rad; y is turned likewise and foreshortened to cos 60 degrees.
        assert_eq!((b.model.task.rotation, b.pose.rotation), (Matrix3::identity(), Matrix3::identity()));
        assert!(close(frame.x_axis, [cz, sz]) && close(frame.y_axis, [-c * sz, c * cz]), "{frame:?}");
    }
}
