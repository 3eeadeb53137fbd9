//! The spatial Monte Carlo scatter: the task point's final displacements
//! projected on the three principal planes of the covariance the linear model predicts, with the
//! predicted and the measured 1-sigma and 2-sigma ellipses.
//!
//! The principal frame `(e1, e2, e3)` is the predicted covariance's eigenvectors, largest variance
//! first; panel `(ei, ej)` shows each run's displacement `d` at `(d . ei, d . ej)`. There the
//! prediction is the axis-aligned ellipse of the variances `lambda_i`, `lambda_j`, and the
//! measured ellipse is the samples' own 2 x 2 covariance in that plane, about their mean.

use std::ops::Range;
use std::path::Path;

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::util::{self, Mark};
use super::{Figure, FigureError, FigurePaths, write_figure_sized};

/// Size of the scatter figure, pixels (width, height): three panels and the legend in a row.
pub const SCATTER3_FIGURE_SIZE_PX: (u32, u32) = (1950, 820);

/// Metres to millimetres.
const MM: f64 = 1000.0;
/// The principal planes drawn, as pairs of principal-axis indices (0 = e1, the largest).
pub const PRINCIPAL_PLANES: [(usize, usize); 3] = [(0, 1), (0, 2), (1, 2)];

/// Task-point displacements in space with the linear model's predicted covariance.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scatter3Data {
    /// Figure title.
    pub title: String,
    /// Condition number `c` of eq. (13); if given and finite it is appended to the title.
    pub condition_number: Option<f64>,
    /// Final task-point displacement of each run from the nominal point, hand frame, m.
    /// Non-finite samples are skipped.
    pub displacements_m: Vec<[f64; 3]>,
    /// Predicted covariance of the displacement, hand frame, m^2 (symmetric 3 x 3).
    pub predicted_covariance_m2: [[f64; 3]; 3],
}

/// The principal axes of a 3 x 3 covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrincipalFrame {
    /// Unit eigenvectors `e1, e2, e3` (hand frame), variances descending; each with its
    /// largest-magnitude component positive, so the frame is deterministic.
    pub axes: [Vector3<f64>; 3],
    /// The variances along them, m^2 (eigenvalues, clamped at zero).
    pub variances_m2: [f64; 3],
}

impl PrincipalFrame {
    /// The principal frame of a symmetric covariance (its symmetric part is used); `None` if an
    /// entry is not finite.
    pub fn of(cov: &[[f64; 3]; 3]) -> Option<PrincipalFrame> {
        let m = Matrix3::from_fn(|i, j| 0.5 * (cov[i][j] + cov[j][i]));
        if !m.iter().all(|v| util::ok(*v)) {
            return None;
        }
        let eig = SymmetricEigen::new(m);
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let axis = |k: usize| {
            let v: Vector3<f64> = eig.eigenvectors.column(k).into();
            let big = (0..3).max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs())).unwrap_or(0);
            if v[big] < 0.0 { -v } else { v }
        };
        let axes = [axis(order[0]), axis(order[1]), axis(order[2])];
        let variances_m2 = [0, 1, 2].map(|k| eig.eigenvalues[order[k]].max(0.0));
        Some(PrincipalFrame { axes, variances_m2 })
    }

    /// Coordinates of a hand-frame vector along `e1, e2, e3`.
    pub fn coordinates(&self, d: &Vector3<f64>) -> [f64; 3] {
        [self.axes[0].dot(d), self.axes[1].dot(d), self.axes[2].dot(d)]
    }
}

/// Draws the three-panel scatter into `<dir>/<stem>.svg` and `<dir>/<stem>.png`,
/// [`SCATTER3_FIGURE_SIZE_PX`] in size, displacements in mm, equal aspect, one scale.
pub fn scatter3d_figure(data: &Scatter3Data, dir: &Path, stem: &str) -> Result<FigurePaths, FigureError> {
    if PrincipalFrame::of(&data.predicted_covariance_m2).is_none() {
        return Err(FigureError::InvalidInput { reason: "the predicted covariance has a non-finite entry".into() });
    }
    write_figure_sized(data, dir, stem, SCATTER3_FIGURE_SIZE_PX)
}

/// Finite samples in principal coordinates, m.
fn principal_samples(data: &Scatter3Data, frame: &PrincipalFrame) -> Vec<[f64; 3]> {
    data.displacements_m
        .iter()
        .filter(|d| d.iter().all(|v| util::ok(*v)))
        .map(|d| frame.coordinates(&Vector3::new(d[0], d[1], d[2])))
        .filter(|c| c.iter().all(|v| util::ok(*v)))
        .collect()
}

/// Mean and sample covariance (`n - 1` in the denominator) of principal-coordinate samples;
/// `None` below 3 samples.
pub(super) fn sample_moments(samples: &[[f64; 3]]) -> Option<([f64; 3], [[f64; 3]; 3])> {
    if samples.len() < 3 {
        return None;
    }
    let n = samples.len() as f64;
    let mut mean = [0.0; 3];
    for s in samples {
        for k in 0..3 {
            mean[k] += s[k] / n;
        }
    }
    let mut cov = [[0.0; 3]; 3];
    for s in samples {
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] += (s[i] - mean[i]) * (s[j] - mean[j]) / (n - 1.0);
            }
        }
    }
    Some((mean, cov))
}

/// The measured variance along each predicted principal axis, m^2 (`None` below 3 samples).
#[cfg(test)]
pub(super) fn measured_principal_variances(data: &Scatter3Data) -> Option<[f64; 3]> {
    let frame = PrincipalFrame::of(&data.predicted_covariance_m2)?;
    let (_, cov) = sample_moments(&principal_samples(data, &frame))?;
    Some([cov[0][0], cov[1][1], cov[2][2]])
}

impl Figure for Scatter3Data {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let Some(frame) = PrincipalFrame::of(&self.predicted_covariance_m2) else {
            return Err(FigureError::InvalidInput { reason: "the predicted covariance has a non-finite entry".into() });
        };
        let title = util::title_with_c(&self.title, self.condition_number);
        let (area, legend_area) = util::layout(root, &title)?;
        let panels = area.split_evenly((1, 3));
        let samples = principal_samples(self, &frame);
        let moments = sample_moments(&samples);
        let zero = [0.0, 0.0];

        // Per plane: the points (mm), the predicted and the measured ellipses at 1 and 2 sigma.
        struct PlaneData {
            points: Vec<(f64, f64)>,
            predicted: Vec<Vec<(f64, f64)>>,
            measured: Vec<Vec<(f64, f64)>>,
        }
        let planes: Vec<PlaneData> = PRINCIPAL_PLANES
            .iter()
            .map(|&(i, j)| {
                let points = samples.iter().map(|s| (MM * s[i], MM * s[j])).collect();
                let pred_cov = [[frame.variances_m2[i], 0.0], [0.0, frame.variances_m2[j]]];
                let predicted = [1.0, 2.0].iter().filter_map(|&k| util::ellipse(zero, pred_cov, k, MM)).collect();
                let measured = moments
                    .map(|(m, c)| {
                        let c2 = [[c[i][i], c[i][j]], [c[j][i], c[j][j]]];
                        [1.0, 2.0].iter().filter_map(|&k| util::ellipse([m[i], m[j]], c2, k, MM)).collect()
                    })
                    .unwrap_or_default();
                PlaneData { points, predicted, measured }
            })
            .collect();

        // Plotting-rectangle sizes, then one scale (mm per pixel) for all panels.
        let probe = |panel: &DrawingArea<DB, Shift>| -> Result<(f64, f64), FigureError> {
            let chart = panel_chart(panel, "", 0.0..1.0, 0.0..1.0)?;
            let (w, h) = chart.plotting_area().dim_in_pixel();
            Ok((f64::from(w.max(1)), f64::from(h.max(1))))
        };
        let mut scale: f64 = 0.0;
        let mut ranges = Vec::new();
        for (panel, plane) in panels.iter().zip(&planes) {
            let mut b = util::Bounds::default();
            let all =
                plane.points.iter().chain(plane.predicted.iter().flatten()).chain(plane.measured.iter().flatten());
            for &(x, y) in all {
                b.add([x, y]);
                b.add([-x, -y]);
            }
            let (x, y) = b.ranges(0.06, 1e-6, [-0.1..0.1, -0.1..0.1]);
            let (w, h) = probe(panel)?;
            scale = scale.max((x.end - x.start) / w).max((y.end - y.start) / h);
            ranges.push((w, h));
        }
        let names = ["e1", "e2", "e3"];
        for ((panel, plane), (&(i, j), (w, h))) in panels.iter().zip(&planes).zip(PRINCIPAL_PLANES.iter().zip(ranges)) {
            let half = |n: f64| (0.5 * scale * n).max(1e-9);
            let (x, y) = (-half(w)..half(w), -half(h)..half(h));
            let caption = format!("principal plane ({}, {})", names[i], names[j]);
            let mut chart = panel_chart(panel, &caption, x, y)?;
            util::draw_mesh(&mut chart, &format!("along {} [mm]", names[i]), &format!("along {} [mm]", names[j]))?;
            for (k, e) in plane.predicted.iter().enumerate() {
                chart.draw_series(std::iter::once(PathElement::new(
                    e.clone(),
                    util::ELLIPSE_PRED.stroke_width(3 - k as u32),
                )))?;
            }
            for (k, e) in plane.measured.iter().enumerate() {
                chart.plotting_area().draw(&plotters::element::DashedPathElement::new(
                    e.clone(),
                    8,
                    6,
                    util::ELLIPSE_SAMPLE.stroke_width(3 - k as u32),
                ))?;
            }
            chart.draw_series(plane.points.iter().map(|p| Cross::new(*p, 5, util::INK.stroke_width(1))))?;
            chart.draw_series(std::iter::once(Circle::new((0.0, 0.0), 6, util::AXIS_X.filled())))?;
        }

        let legend = [
            (Mark::Line { color: util::ELLIPSE_PRED, width: 3, dashed: false }, "predicted 1σ, 2σ"),
            (Mark::Line { color: util::ELLIPSE_SAMPLE, width: 3, dashed: true }, "measured 1σ, 2σ"),
            (Mark::Cross { color: util::INK }, "task point, one run"),
            (Mark::Dot { color: util::AXIS_X }, "nominal task point"),
        ];
        let y = util::draw_legend(&legend_area, 24, &legend)?;
        let mut notes = vec![
            format!("{} runs", samples.len()),
            "std along ek, mm".to_string(),
            "  predicted / measured".to_string(),
        ];
        for k in 0..3 {
            let measured = moments.map_or("-".to_string(), |(_, c)| format!("{:.4}", MM * c[k][k].max(0.0).sqrt()));
            notes.push(format!("  {}: {:.4} / {measured}", names[k], MM * frame.variances_m2[k].sqrt()));
        }
        notes.push("ek (hand frame):".to_string());
        for (k, e) in frame.axes.iter().enumerate() {
            notes.push(format!("  {} = ({:.3}, {:.3}, {:.3})", names[k], e.x, e.y, e.z));
        }
        util::draw_notes(&legend_area, y + 16, &notes)?;
        Ok(())
    }
}

/// The chart of one panel.
fn panel_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: Range<f64>,
    y: Range<f64>,
) -> Result<util::Chart2<'a, DB>, FigureError> {
    let chart = ChartBuilder::on(area)
        .caption(caption, util::font(28.0))
        .margin(10)
        .margin_right(26)
        .x_label_area_size(74)
        .y_label_area_size(110)
        .build_cartesian_2d(x, y)?;
    Ok(chart)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::from_rpy;

    /// Six samples `+-s_k e_k` whose sample covariance (n - 1 = 5) is exactly `R diag(l) R^T`.
    fn synthetic(l: [f64; 3], r: &Matrix3<f64>) -> Scatter3Data {
        let mut displacements_m = Vec::new();
        for (k, lk) in l.iter().enumerate() {
            let e: Vector3<f64> = r.column(k).into();
            let s = (2.5 * lk).sqrt();
            for sign in [1.0, -1.0] {
                let d = sign * s * e;
                displacements_m.push([d.x, d.y, d.z]);
            }
        }
        let cov = r * Matrix3::from_diagonal(&Vector3::from(l)) * r.transpose();
        let predicted_covariance_m2 = [0, 1, 2].map(|i| [0, 1, 2].map(|j| cov[(i, j)]));
        Scatter3Data { title: "synthetic".into(), condition_number: None, displacements_m, predicted_covariance_m2 }
    }

    #[test]
    fn the_principal_frame_diagonalises_the_covariance_in_descending_order() {
        let r = from_rpy(&Vector3::new(0.3, -0.7, 1.1));
        let l = [4e-8, 9e-8, 1e-8];
        let data = synthetic(l, &r);
        let f = PrincipalFrame::of(&data.predicted_covariance_m2).unwrap();
        let sorted = [9e-8, 4e-8, 1e-8];
        for k in 0..3 {
            assert!((f.variances_m2[k] - sorted[k]).abs() < 1e-20, "{:?}", f.variances_m2);
            // e_k is a column of r up to sign, and orthonormal.
            let col = [1, 0, 2][k];
            let e: Vector3<f64> = r.column(col).into();
            assert!((f.axes[k].dot(&e).abs() - 1.0).abs() < 1e-12, "{k}");
        }
        assert!((f.axes[0].cross(&f.axes[1]).dot(&f.axes[2]).abs() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_variance_along_each_principal_axis_equals_its_eigenvalue() {
        let r = from_rpy(&Vector3::new(-0.4, 0.25, 2.0));
        let l = [2.5e-9, 1.6e-7, 4e-8];
        let data = synthetic(l, &r);
        let measured = measured_principal_variances(&data).unwrap();
        let f = PrincipalFrame::of(&data.predicted_covariance_m2).unwrap();
        for k in 0..3 {
            assert!((measured[k] - f.variances_m2[k]).abs() < 1e-12 * f.variances_m2[0], "{measured:?} vs {f:?}");
        }
        // The samples are uncorrelated in the principal frame (off-diagonal zero).
        let (_, c) = sample_moments(&principal_samples(&data, &f)).unwrap();
        assert!(c[0][1].abs() < 1e-20 && c[0][2].abs() < 1e-20 && c[1][2].abs() < 1e-20, "{c:?}");
        // A non-finite prediction is refused.
        let mut bad = data.clone();
        bad.predicted_covariance_m2[0][1] = f64::NAN;
        assert!(PrincipalFrame::of(&bad.predicted_covariance_m2).is_none());
    }

    #[test]
    fn the_figure_is_written_for_data_and_for_degenerate_data() {
        let dir = std::env::temp_dir().join(format!("dynshape-scatter3d-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut data = synthetic([4e-8, 9e-8, 1e-8], &from_rpy(&Vector3::new(0.1, 0.2, 0.3)));
        data.displacements_m.push([f64::NAN, 0.0, 0.0]);
        let degenerate =
            Scatter3Data { predicted_covariance_m2: [[0.0; 3]; 3], displacements_m: vec![], ..data.clone() };
        for (k, d) in [data, degenerate].iter().enumerate() {
            let paths = scatter3d_figure(d, &dir, &format!("s{k}")).unwrap();
            let bytes = std::fs::read(&paths.png).unwrap();
            let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png).unwrap();
            assert_eq!((img.width(), img.height()), SCATTER3_FIGURE_SIZE_PX);
            let svg = std::fs::read_to_string(&paths.svg).unwrap();
            assert!(svg.contains("principal plane (e1, e3)") && !svg.contains("NaN"), "{k}");
        }
        let bad = Scatter3Data { predicted_covariance_m2: [[f64::NAN; 3]; 3], ..Scatter3Data::default() };
        assert!(matches!(scatter3d_figure(&bad, &dir, "bad"), Err(FigureError::InvalidInput { .. })));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
