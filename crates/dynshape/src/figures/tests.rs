//! Figures from synthetic data: files exist, SVG text, PNG signature, size and content.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use plotters::style::RGBColor;

use super::util;
use super::*;

/// A fresh, empty directory under the system temp dir.
fn temp_dir(name: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("dynshape-figures-{}-{n}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Reads the SVG, checks it looks like one and contains every expected text.
fn check_svg(path: &Path, expected: &[&str]) {
    let svg = std::fs::read_to_string(path).expect("svg readable");
    assert!(svg.trim_start().starts_with("<svg"), "{} does not start with <svg", path.display());
    assert!(svg.trim_end().ends_with("</svg>"), "{} is not closed", path.display());
    for text in expected {
        assert!(svg.contains(text), "{} lacks {text:?}", path.display());
    }
}

/// Checks the PNG signature and IHDR size, decodes it and returns the pixels.
fn check_png(path: &Path) -> image::RgbImage {
    let bytes = std::fs::read(path).expect("png readable");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]);
    let h = u32::from_be_bytes([bytes[20], bytes[21], bytes[22], bytes[23]]);
    assert_eq!((w, h), FIGURE_SIZE_PX);
    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png).expect("png decodes").to_rgb8();
    assert_eq!(img.dimensions(), FIGURE_SIZE_PX);
    img
}

/// Number of pixels of exactly `color`.
fn count(img: &image::RgbImage, color: RGBColor) -> usize {
    img.pixels().filter(|p| p.0 == [color.0, color.1, color.2]).count()
}

fn hexagon(center: [f64; 2], r: f64) -> Vec<[f64; 2]> {
    (0..6)
        .map(|k| {
            let a = std::f64::consts::FRAC_PI_2 + f64::from(k) * std::f64::consts::FRAC_PI_3;
            [center[0] + r * a.cos(), center[1] + r * a.sin()]
        })
        .collect()
}

fn scene() -> GraspScene {
    let r = 0.025;
    let side = r * 30f64.to_radians().cos();
    GraspScene {
        title: "hexagon, yc1 = 1.8 cm, yc2 = 2.3 cm".into(),
        condition_number: Some(2.0),
        fingers: vec![
            vec![[-0.04, 0.0], [-0.075, 0.055], [-side, 0.088]],
            vec![[0.04, 0.0], [0.075, 0.055], [side, 0.093]],
        ],
        object: hexagon([0.0, 0.07], r),
        contacts: vec![
            ContactMark { point: [-side, 0.088], normal: [1.0, 0.0], mu: 0.5 },
            ContactMark { point: [side, 0.093], normal: [-1.0, 0.0], mu: 0.5 },
        ],
        cone_length_m: 0.012,
        task_point: [0.0, 0.095],
        task_frame: Some(TaskFrame2 { origin: [0.0, 0.095], x_axis: [1.0, 0.0] }),
        singular: Some(SingularDirections { max: [0.8, 0.6], min: [-0.6, 0.8] }),
        arrow_length_m: 0.02,
    }
}

/// A deterministic pseudo-random stream in (-1, 1) (no RNG dependency needed for shapes).
fn wobble(i: usize, k: f64) -> f64 {
    ((i as f64 + 1.0) * k).sin() * ((i as f64 * 0.37 + 0.5) * k * 1.7).cos()
}

fn scatter() -> ScatterData {
    let nominal = [0.0, 0.105];
    let (u, v) = ([0.8, 0.6], [-0.6, 0.8]);
    let samples = (0..50)
        .map(|i| {
            let (a, b) = (1.5e-4 * wobble(i, 1.3), 0.4e-4 * wobble(i, 2.9));
            [nominal[0] + a * u[0] + b * v[0], nominal[1] + a * u[1] + b * v[1]]
        })
        .collect();
    let (s1, s2) = (1e-4f64.powi(2), 0.3e-4f64.powi(2));
    let cov = [[s1 * u[0] * u[0] + s2 * v[0] * v[0], s1 * u[0] * u[1] + s2 * v[0] * v[1]], [0.0, 0.0]];
    let cov = [cov[0], [cov[0][1], s1 * u[1] * u[1] + s2 * v[1] * v[1]]];
    ScatterData {
        title: "hexagon, task point displacement".into(),
        condition_number: Some(2.0),
        nominal,
        samples,
        singular: Some(SingularDirections { max: u, min: v }),
        predicted_covariance: Some(cov),
        show_sample_ellipse: true,
        sigma_level: 2.0,
        task_frame: None,
    }
}

fn map() -> MapData {
    let values: Vec<f64> = (0..8).map(|i| -1.5 + 3.0 * f64::from(i) / 7.0).collect();
    let mut nodes = Vec::new();
    for (iy, y) in values.iter().enumerate() {
        for (ix, x) in values.iter().enumerate() {
            if (ix + iy) % 7 == 3 {
                nodes.push(None);
            } else {
                let a = 0.6 * x - 0.4 * y;
                nodes
                    .push(Some(MapNode { direction: [a.cos(), a.sin()], condition_number: 1.0 + 0.3 * (x - y).abs() }));
            }
        }
    }
    MapData {
        title: "max singular vector vs contact heights".into(),
        x_label: "yc1 [cm]".into(),
        y_label: "yc2 [cm]".into(),
        x_values: values.clone(),
        y_values: values,
        nodes,
        c_range: None,
    }
}

#[test]
fn grasp_figure_writes_svg_and_png() {
    let dir = temp_dir("grasp");
    let paths = grasp_figure(&scene(), &dir, "grasp").expect("figure written");
    assert_eq!(paths.svg, dir.join("grasp.svg"));
    assert_eq!(paths.png, dir.join("grasp.png"));
    check_svg(
        &paths.svg,
        &["x [m]", "y [m]", "c = 2.00", "max singular vector", "min singular vector", "friction cone"],
    );
    let img = check_png(&paths.png);
    assert!(count(&img, util::SV_MAX) > 200, "max singular vector arrow drawn");
    assert!(count(&img, util::LINK) > 1000, "finger links drawn");
    assert!(count(&img, util::OBJECT_FILL) > 5000, "object filled");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scatter_figure_writes_svg_and_png() {
    let dir = temp_dir("scatter");
    let paths = scatter_figure(&scatter(), &dir, "scatter").expect("figure written");
    check_svg(&paths.svg, &["Δx [mm]", "Δy [mm]", "predicted 2σ ellipse", "sample 2σ ellipse", "50 samples"]);
    let img = check_png(&paths.png);
    assert!(count(&img, util::SV_MAX) > 200, "max singular vector line drawn");
    assert!(count(&img, util::ELLIPSE_PRED) > 200, "predicted ellipse drawn");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The SVG colour attribute plotters writes for `c`.
fn svg_color(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

#[test]
fn scatter_draws_the_task_frame_only_when_given() {
    let dir = temp_dir("scatter-frame");
    let bare = scatter_figure(&scatter(), &dir, "bare").expect("figure written");
    let svg = std::fs::read_to_string(&bare.svg).expect("svg readable");
    for absent in ["x_T", "y_T", "task frame", &svg_color(util::TASK_FRAME)] {
        assert!(!svg.contains(absent), "no task frame given, yet the SVG has {absent:?}");
    }
    let bare_png = check_png(&bare.png);
    assert_eq!(count(&bare_png, util::TASK_FRAME), 0, "no task-frame pixels without a frame");

    // The frame turned by 30 degrees, precision along its x axis.
    let (s, c) = 30f64.to_radians().sin_cos();
    let data = ScatterData {
        task_frame: Some(TaskFrameAxes { x_axis: [c, s], y_axis: [-s, c], precision_axis: Some(0) }),
        ..scatter()
    };
    let framed = scatter_figure(&data, &dir, "framed").expect("figure written");
    check_svg(
        &framed.svg,
        &[
            // The arrow labels are text elements of their own (plotters writes the text on a line
            // of its own; the panel's lines hold more than the name).
            "\nx_T\n",
            "\ny_T\n",
            "task frame x_T, y_T",
            "x_T = (0.866, 0.500)",
            "precision along x_T",
            &svg_color(util::TASK_FRAME),
        ],
    );
    let img = check_png(&framed.png);
    assert!(count(&img, util::TASK_FRAME) > 300, "task-frame arrows drawn");

    // An axis normal to the plot (a spatial frame seen edge-on) is left out; the other stays.
    let edge_on = ScatterData {
        task_frame: Some(TaskFrameAxes { x_axis: [1.0, 0.0], y_axis: [0.0, 0.01], precision_axis: None }),
        ..scatter()
    };
    let p = scatter_figure(&edge_on, &dir, "edge-on").expect("figure written");
    let svg = std::fs::read_to_string(&p.svg).expect("svg readable");
    assert!(svg.contains("\nx_T\n") && !svg.contains("\ny_T\n"), "only the in-plane axis is labelled");
    assert!(!svg.contains("precision along"), "no precision axis stated");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn map_figure_writes_svg_and_png() {
    let dir = temp_dir("map");
    let paths = map_figure(&map(), &dir, "map").expect("figure written");
    check_svg(&paths.svg, &["yc1 [cm]", "yc2 [cm]", "condition number c", "infeasible"]);
    let img = check_png(&paths.png);
    assert!(count(&img, util::GREY) > 20, "infeasible crosses drawn");
    // The colour bar's ends.
    assert!(count(&img, util::colormap(0.0)) > 50);
    assert!(count(&img, util::colormap(1.0)) > 50);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn map_with_wrong_node_count_is_invalid_input() {
    let mut data = map();
    data.nodes.pop();
    let err = map_figure(&data, &temp_dir("map-bad"), "map").expect_err("mismatch rejected");
    assert!(matches!(err, FigureError::InvalidInput { .. }), "{err}");
}

#[test]
fn unwritable_directory_is_an_error_not_a_panic() {
    let dir = temp_dir("blocked");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("a-file");
    std::fs::write(&file, b"x").expect("file");
    let err = grasp_figure(&scene(), &file.join("sub"), "grasp").expect_err("cannot create a dir under a file");
    assert!(matches!(err, FigureError::CreateDir { .. }), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_stem_is_invalid_input() {
    for stem in ["", "a/b", ".."] {
        let err = scatter_figure(&scatter(), &temp_dir("stem"), stem).expect_err("bad stem rejected");
        assert!(matches!(err, FigureError::InvalidInput { .. }), "{stem:?}: {err}");
    }
}

#[test]
fn non_finite_and_empty_inputs_are_drawn_without_panicking() {
    let dir = temp_dir("nonfinite");
    let mut g = scene();
    g.fingers[0][1] = [f64::NAN, 0.05];
    g.object.push([f64::INFINITY, 0.0]);
    g.contacts[1].mu = f64::NAN;
    g.contacts[0].normal = [0.0, 0.0];
    g.singular = Some(SingularDirections { max: [f64::NAN, 1.0], min: [0.0, 0.0] });
    g.condition_number = Some(f64::INFINITY);
    g.arrow_length_m = f64::NAN;
    grasp_figure(&g, &dir, "grasp").expect("non-finite grasp drawn");
    grasp_figure(&GraspScene::default(), &dir, "grasp-empty").expect("empty grasp drawn");

    let mut s = scatter();
    s.samples.push([f64::NAN, 0.1]);
    s.samples.push([f64::INFINITY, f64::NEG_INFINITY]);
    s.predicted_covariance = Some([[f64::NAN, 0.0], [0.0, 1.0]]);
    s.sigma_level = -1.0;
    s.task_frame = Some(TaskFrameAxes { x_axis: [f64::NAN, 1.0], y_axis: [0.0, 0.0], precision_axis: Some(7) });
    let p = scatter_figure(&s, &dir, "scatter").expect("non-finite scatter drawn");
    check_svg(&p.svg, &["50 samples"]);
    s.nominal = [f64::NAN, 0.0];
    scatter_figure(&s, &dir, "scatter-nan-nominal").expect("non-finite nominal drawn");
    scatter_figure(&ScatterData::default(), &dir, "scatter-empty").expect("empty scatter drawn");

    let mut m = map();
    m.x_values[2] = f64::NAN;
    m.nodes[0] = Some(MapNode { direction: [f64::NAN, 0.0], condition_number: 2.0 });
    m.nodes[1] = Some(MapNode { direction: [1.0, 0.0], condition_number: f64::INFINITY });
    m.c_range = Some((f64::NAN, 3.0));
    map_figure(&m, &dir, "map").expect("non-finite map drawn");
    let all_none = MapData { nodes: vec![None; 4], x_values: vec![0.0, 1.0], y_values: vec![0.0, 1.0], ..map() };
    map_figure(&all_none, &dir, "map-infeasible").expect("all-infeasible map drawn");
    map_figure(&MapData::default(), &dir, "map-empty").expect("empty map drawn");
    let single = MapData {
        x_values: vec![2.0],
        y_values: vec![3.0],
        nodes: vec![Some(MapNode { direction: [0.0, 1.0], condition_number: 1.5 })],
        ..map()
    };
    map_figure(&single, &dir, "map-single").expect("single-node map drawn");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn extreme_finite_inputs_are_drawn_without_panicking() {
    let dir = temp_dir("extreme");
    let mut g = scene();
    g.object.push([1e308, -1e308]);
    g.fingers.push(vec![[-1e308, 1e308], [0.0, 0.0]]);
    g.arrow_length_m = 1e308;
    g.cone_length_m = 1e300;
    grasp_figure(&g, &dir, "grasp").expect("extreme grasp drawn");
    let mut s = scatter();
    s.samples.push([1e300, -1e300]);
    s.predicted_covariance = Some([[1e308, 0.0], [0.0, 1e308]]);
    s.sigma_level = 1e300;
    s.task_frame = Some(TaskFrameAxes { x_axis: [1e308, 1e308], y_axis: [-1e300, 1e-300], precision_axis: Some(1) });
    scatter_figure(&s, &dir, "scatter").expect("extreme scatter drawn");
    let mut m = map();
    m.x_values[0] = -1e308;
    m.x_values[7] = 1e308;
    m.c_range = Some((1.0, 1e308));
    map_figure(&m, &dir, "map").expect("extreme map drawn");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn equal_axes_have_equal_pixel_scale() {
    let (x, y) = util::equalize(0.0..1.0, 0.0..4.0, (800.0, 400.0));
    let (sx, sy) = ((x.end - x.start) / 800.0, (y.end - y.start) / 400.0);
    assert!((sx - sy).abs() < 1e-12);
    assert!(x.start <= 0.0 && x.end >= 1.0 && y.start <= 0.0 && y.end >= 4.0);
    assert!((y.end - y.start - 4.0).abs() < 1e-12, "the binding axis is not widened");
}

#[test]
fn lines_are_clipped_to_the_plot() {
    let seg = util::clip_line([0.0, 0.0], [1.0, 1.0], &(-1.0..1.0), &(-2.0..2.0)).expect("crosses");
    assert_eq!(seg, [(-1.0, -1.0), (1.0, 1.0)]);
    let seg = util::clip_line([0.5, 0.0], [0.0, 1.0], &(-1.0..1.0), &(-2.0..2.0)).expect("vertical");
    assert_eq!(seg, [(0.5, -2.0), (0.5, 2.0)]);
    assert!(util::clip_line([5.0, 0.0], [0.0, 1.0], &(-1.0..1.0), &(-2.0..2.0)).is_none());
}

#[test]
fn ellipse_has_the_covariance_axes() {
    // Variances 4 and 1 along (1,1)/sqrt2 and (-1,1)/sqrt2; 1-sigma semi-axes 2 and 1.
    let cov = [[2.5, 1.5], [1.5, 2.5]];
    let pts = util::ellipse([1.0, -1.0], cov, 1.0, 1.0).expect("finite");
    let r: Vec<f64> = pts.iter().map(|(x, y)| (x - 1.0).hypot(y + 1.0)).collect();
    let (lo, hi) = r.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    assert!((hi - 2.0).abs() < 1e-9 && (lo - 1.0).abs() < 1e-3, "{lo} {hi}");
    let (x, y) = pts[0];
    assert!(((y + 1.0) - (x - 1.0)).abs() < 1e-9, "major axis along (1,1)");
    assert!(util::ellipse([0.0, 0.0], [[f64::NAN, 0.0], [0.0, 1.0]], 2.0, 1.0).is_none());
}

#[test]
fn tick_labels_are_short() {
    let f = util::tick_formatter(0.14);
    assert_eq!(f(&0.05), "0.05");
    assert_eq!(f(&-0.07), "-0.07");
    assert_eq!(f(&1e-18), "0");
    assert_eq!(f(&(0.1 + 0.2)), "0.3");
    let g = util::tick_formatter(40.0);
    assert_eq!(g(&20.0), "20");
}

#[test]
fn colormap_is_ordered_and_total() {
    assert_eq!(util::colormap(0.0), RGBColor(68, 1, 84));
    assert_eq!(util::colormap(1.0), RGBColor(253, 231, 37));
    assert_eq!(util::colormap(f64::NAN), util::colormap(0.0));
    assert_eq!(util::colormap(7.0), util::colormap(1.0));
    let lum = |c: RGBColor| 0.3 * f64::from(c.0) + 0.59 * f64::from(c.1) + 0.11 * f64::from(c.2);
    let l: Vec<f64> = (0..=10).map(|i| lum(util::colormap(f64::from(i) / 10.0))).collect();
    assert!(l.windows(2).all(|w| w[1] > w[0]), "luminance increases: {l:?}");
}
