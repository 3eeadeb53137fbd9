//! Renders the three figure kinds from synthetic data into `out/figures-demo/`.
//!
//! `cargo run -p dynshape --example figures_demo`
//!
//! The numbers are made up to look like the paper's hexagon example (two 2-link fingers with
//! links of 6.5 cm and 3.5 cm); they do not come from the model.

use std::path::Path;

use dynshape::figures::{
    ContactMark, GraspScene, MapData, MapNode, ScatterData, SingularDirections, TaskFrame2, TaskFrameAxes,
    grasp_figure, map_figure, scatter_figure,
};

/// Elbow position of a planar 2-link finger from `base` reaching `tip`, elbow on the `outward` side.
fn elbow(base: [f64; 2], tip: [f64; 2], l1: f64, l2: f64, outward: f64) -> [f64; 2] {
    let (dx, dy) = (tip[0] - base[0], tip[1] - base[1]);
    let d2 = dx * dx + dy * dy;
    let c2 = ((d2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
    let q2 = -outward * c2.acos();
    let q1 = dy.atan2(dx) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
    [base[0] + l1 * q1.cos(), base[1] + l1 * q1.sin()]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = Path::new("out/figures-demo");
    let (l1, l2) = (0.065, 0.035);
    let (center, r) = ([0.0, 0.07], 0.025);
    let hexagon: Vec<[f64; 2]> = (0..6)
        .map(|k| {
            let a = std::f64::consts::FRAC_PI_2 + f64::from(k) * std::f64::consts::FRAC_PI_3;
            [center[0] + r * a.cos(), center[1] + r * a.sin()]
        })
        .collect();
    let side = r * 30f64.to_radians().cos();
    let (yc1, yc2) = (0.018 * 0.5, 0.023 * 0.5); // scaled into the side's half-height of 1.25 cm
    let left = [-side, center[1] + yc1];
    let right = [side, center[1] + yc2];
    let (bl, br) = ([-0.04, 0.0], [0.04, 0.0]);
    let task = [0.0, center[1] + r];
    let (u, v) = ([0.8, 0.6], [-0.6, 0.8]);
    let scene = GraspScene {
        title: "hexagon (synthetic)".into(),
        condition_number: Some(2.0),
        fingers: vec![vec![bl, elbow(bl, left, l1, l2, 1.0), left], vec![br, elbow(br, right, l1, l2, -1.0), right]],
        object: hexagon,
        contacts: vec![
            ContactMark { point: left, normal: [1.0, 0.0], mu: 0.5 },
            ContactMark { point: right, normal: [-1.0, 0.0], mu: 0.5 },
        ],
        cone_length_m: 0.012,
        task_point: task,
        task_frame: Some(TaskFrame2 { origin: task, x_axis: [1.0, 0.0] }),
        singular: Some(SingularDirections { max: u, min: v }),
        arrow_length_m: 0.025,
    };
    let p = grasp_figure(&scene, dir, "grasp")?;
    println!("{}\n{}", p.svg.display(), p.png.display());

    // 50 samples spread 2:1 along u and v (a deterministic low-discrepancy stand-in for noise).
    let samples: Vec<[f64; 2]> = (0..50)
        .map(|i| {
            let (s, t) = ((f64::from(i) * 0.618_034).fract(), (f64::from(i) * 0.414_214).fract());
            let g = (-2.0 * (1.0 - s).ln()).sqrt(); // Box-Muller radius
            let (a, b) =
                (1.0e-4 * g * (std::f64::consts::TAU * t).cos(), 0.5e-4 * g * (std::f64::consts::TAU * t).sin());
            [task[0] + a * u[0] + b * v[0], task[1] + a * u[1] + b * v[1]]
        })
        .collect();
    let (s1, s2) = (1.0e-4f64.powi(2), 0.5e-4f64.powi(2));
    let cross = s1 * u[0] * u[1] + s2 * v[0] * v[1];
    let cov = [[s1 * u[0] * u[0] + s2 * v[0] * v[0], cross], [cross, s1 * u[1] * u[1] + s2 * v[1] * v[1]]];
    let scatter = ScatterData {
        title: "hexagon (synthetic), task point".into(),
        condition_number: Some(2.0),
        nominal: task,
        samples,
        singular: Some(SingularDirections { max: u, min: v }),
        predicted_covariance: Some(cov),
        show_sample_ellipse: true,
        sigma_level: 2.0,
        task_frame: Some(TaskFrameAxes { x_axis: [1.0, 0.0], y_axis: [0.0, 1.0], precision_axis: Some(0) }),
    };
    let p = scatter_figure(&scatter, dir, "scatter")?;
    println!("{}\n{}", p.svg.display(), p.png.display());

    // A 20 x 20 grid over +-1.5 cm, as in Fig. 5; a corner is infeasible.
    let values: Vec<f64> = (0..20).map(|i| -1.5 + 0.15 * f64::from(i) + 0.075).collect();
    let mut nodes = Vec::new();
    for &y2 in &values {
        for &y1 in &values {
            if y1 + y2 > 2.2 {
                nodes.push(None);
                continue;
            }
            let angle = 0.9 + 0.5 * y1 - 0.7 * y2;
            let c = 1.0 + 0.4 * (y1 - y2).abs() + 0.1 * y1 * y1;
            nodes.push(Some(MapNode { direction: [angle.cos(), angle.sin()], condition_number: c }));
        }
    }
    let map = MapData {
        title: "max singular vector over contact heights (synthetic)".into(),
        x_label: "yc1 [cm]".into(),
        y_label: "yc2 [cm]".into(),
        x_values: values.clone(),
        y_values: values,
        nodes,
        c_range: None,
    };
    let p = map_figure(&map, dir, "map")?;
    println!("{}\n{}", p.svg.display(), p.png.display());
    Ok(())
}
