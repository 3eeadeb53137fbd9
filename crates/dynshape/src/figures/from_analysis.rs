//! Figure inputs from analysis, simulation and sweep results: the one place where the figures
//! meet the model. Spatial scenes are drawn in their projection on the hand frame's x-y plane.

use nalgebra::Vector3;

use super::{ContactMark, GraspScene, MapData, MapNode, ScatterData, SingularDirections, TaskFrame2};
use crate::analysis::AnalysisData;
use crate::object::Shape;
use crate::simulation::monte_carlo::MonteCarlo;
use crate::sweep::{MapNode as SweepNode, SweepAxis};
use crate::system::SystemModel;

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
    let max = model.restriction.embed_point(&u.column(0).into_owned());
    let min = model.restriction.embed_point(&u.column(u.ncols() - 1).into_owned());
    Some(SingularDirections { max: xy(&max), min: xy(&min) })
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

/// The scatter of Fig. 3(b)/4(b): final task-point positions of the Monte Carlo runs, the
/// singular-vector lines and the covariance the paper's linear model predicts.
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
