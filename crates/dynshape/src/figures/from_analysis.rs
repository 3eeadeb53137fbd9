//! Figure inputs from analysis, simulation and sweep results: the one place where the figures
//! meet the model. Spatial scenes are drawn in their projection on the hand frame's x-y plane.

use nalgebra::Vector3;

use super::{ContactMark, GraspScene, MapData, MapNode, ScatterData, SingularDirections, TaskFrame2, TaskFrameAxes};
use crate::analysis::AnalysisData;
use crate::object::Shape;
use crate::simulation::monte_carlo::MonteCarlo;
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

#[cfg(test)]
mod tests {
    use nalgebra::Matrix3;

    use super::*;
    use crate::analysis::analysis_data;
    use crate::scenario;
    use crate::simulation::monte_carlo::monte_carlo;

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
