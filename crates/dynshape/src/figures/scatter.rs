//! The task-point scatter (the paper's Fig. 3(b), 4(b), 7(b)).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::grasp::SingularDirections;
use super::util::{self, Bounds, Mark};
use super::{Figure, FigureError, FigurePaths, write_figure};

/// Metres to millimetres.
const MM: f64 = 1000.0;

/// Task-point positions after disturbances, with the linear model's prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterData {
    /// Figure title, e.g. the scenario name.
    pub title: String,
    /// Condition number `c` of eq. (13); if given and finite it is appended to the title.
    pub condition_number: Option<f64>,
    /// Nominal (undisturbed) task point, hand frame, m. The plot shows displacements from it.
    pub nominal: [f64; 2],
    /// Task-point positions after each disturbance sample, hand frame, m (absolute positions).
    /// Non-finite samples are skipped.
    pub samples: Vec<[f64; 2]>,
    /// Singular directions, drawn as lines through the nominal point (maximum solid and heavy,
    /// minimum dashed).
    pub singular: Option<SingularDirections>,
    /// Predicted covariance of the task point, hand frame, m^2 (symmetric 2x2), drawn as an
    /// ellipse of `sigma_level` standard deviations about the nominal point.
    pub predicted_covariance: Option<[[f64; 2]; 2]>,
    /// Also draw the samples' own covariance ellipse (about their mean; needs 3 finite samples).
    pub show_sample_ellipse: bool,
    /// Ellipse size in standard deviations, e.g. 2.0.
    pub sigma_level: f64,
}

impl Default for ScatterData {
    fn default() -> Self {
        ScatterData {
            title: String::new(),
            condition_number: None,
            nominal: [0.0, 0.0],
            samples: Vec::new(),
            singular: None,
            predicted_covariance: None,
            show_sample_ellipse: false,
            sigma_level: 2.0,
        }
    }
}

/// Draws the scatter of task-point displacements (Fig. 3(b)) into `<dir>/<stem>.svg` and
/// `<dir>/<stem>.png`: displacement from the nominal point in mm, equal axes.
pub fn scatter_figure(data: &ScatterData, dir: &Path, stem: &str) -> Result<FigurePaths, FigureError> {
    write_figure(data, dir, stem)
}

/// Mean and covariance (n - 1 normalisation) of finite points; `None` below 3 points.
fn sample_stats(points: &[[f64; 2]]) -> Option<([f64; 2], [[f64; 2]; 2])> {
    let pts: Vec<[f64; 2]> = points.iter().copied().filter(|p| util::finite(*p).is_some()).collect();
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let mean = [pts.iter().map(|p| p[0]).sum::<f64>() / n, pts.iter().map(|p| p[1]).sum::<f64>() / n];
    let mut c = [[0.0; 2]; 2];
    for p in &pts {
        let d = [p[0] - mean[0], p[1] - mean[1]];
        for i in 0..2 {
            for j in 0..2 {
                c[i][j] += d[i] * d[j] / (n - 1.0);
            }
        }
    }
    Some((mean, c))
}

impl Figure for ScatterData {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let title = util::title_with_c(&self.title, self.condition_number);
        let (area, panel) = util::layout(root, &title)?;
        let k = util::positive_or(self.sigma_level, 2.0);
        let nominal_ok = util::finite(self.nominal).is_some();
        let disp = |p: [f64; 2]| [MM * (p[0] - self.nominal[0]), MM * (p[1] - self.nominal[1])];
        let points: Vec<(f64, f64)> =
            if nominal_ok { self.samples.iter().filter_map(|p| util::finite(disp(*p))).collect() } else { Vec::new() };
        let zero = [0.0, 0.0];
        let predicted = self.predicted_covariance.and_then(|c| util::ellipse(zero, c, k, MM));
        let stats = if self.show_sample_ellipse && nominal_ok { sample_stats(&self.samples) } else { None };
        let sampled =
            stats.and_then(|(m, c)| util::ellipse([m[0] - self.nominal[0], m[1] - self.nominal[1]], c, k, MM));

        // Symmetric extent about the nominal point.
        let mut b = Bounds::default();
        let all = points.iter().chain(predicted.iter().flatten()).chain(sampled.iter().flatten());
        for &(x, y) in all {
            b.add([x, y]);
            b.add([-x, -y]);
        }
        let (x, y) = b.ranges(0.08, 1e-6, [-0.1..0.1, -0.1..0.1]);
        let (x, y) = util::equalize(x, y, util::plot_px(&area)?);
        let mut chart = util::build_chart(&area, x.clone(), y.clone())?;
        util::draw_mesh(&mut chart, "Δx [mm]", "Δy [mm]")?;

        let mut legend = Vec::new();
        if let Some(sv) = &self.singular {
            let lines = [
                (sv.max, util::SV_MAX, 5, false, "max singular vector"),
                (sv.min, util::SV_MIN, 4, true, "min singular vector"),
            ];
            for (d, color, width, dashed, label) in lines {
                let Some(seg) = util::unit(d).and_then(|d| util::clip_line(zero, d, &x, &y)) else { continue };
                if dashed {
                    chart.plotting_area().draw(&plotters::element::DashedPathElement::new(
                        seg.to_vec(),
                        16,
                        10,
                        color.stroke_width(width),
                    ))?;
                } else {
                    chart.draw_series(std::iter::once(PathElement::new(seg.to_vec(), color.stroke_width(width))))?;
                }
                legend.push((Mark::Line { color, width, dashed }, label));
            }
        }
        let pred_label = format!("predicted {k}σ ellipse");
        if let Some(e) = predicted {
            chart.draw_series(std::iter::once(PathElement::new(e, util::ELLIPSE_PRED.stroke_width(3))))?;
            legend.push((Mark::Line { color: util::ELLIPSE_PRED, width: 3, dashed: false }, pred_label.as_str()));
        }
        let sample_label = format!("sample {k}σ ellipse");
        if let Some(e) = sampled {
            chart.plotting_area().draw(&plotters::element::DashedPathElement::new(
                e,
                8,
                6,
                util::ELLIPSE_SAMPLE.stroke_width(3),
            ))?;
            legend.push((Mark::Line { color: util::ELLIPSE_SAMPLE, width: 3, dashed: true }, sample_label.as_str()));
        }
        chart.draw_series(points.iter().map(|p| Cross::new(*p, 7, util::INK.stroke_width(2))))?;
        legend.push((Mark::Cross { color: util::INK }, "task point samples"));
        if nominal_ok {
            chart.draw_series(std::iter::once(Circle::new((0.0, 0.0), 7, util::AXIS_X.filled())))?;
            legend.push((Mark::Dot { color: util::AXIS_X }, "nominal task point"));
        }

        let y = util::draw_legend(&panel, 24, &legend)?;
        let mut notes = vec![format!("{} samples", points.len()), "nominal (hand frame):".to_string()];
        if nominal_ok {
            notes.push(format!("  x = {:.5} m", self.nominal[0]));
            notes.push(format!("  y = {:.5} m", self.nominal[1]));
        } else {
            notes.push("  not finite".to_string());
        }
        if let (Some(sv), Some((_, c))) = (&self.singular, stats) {
            let sd = |d: [f64; 2]| {
                util::unit(d).map(|u| {
                    let v = u[0] * (c[0][0] * u[0] + c[0][1] * u[1]) + u[1] * (c[1][0] * u[0] + c[1][1] * u[1]);
                    MM * v.max(0.0).sqrt()
                })
            };
            if let (Some(a), Some(b)) = (sd(sv.max), sd(sv.min)) {
                notes.push("sample std along".to_string());
                notes.push(format!("  max sv: {a:.3} mm"));
                notes.push(format!("  min sv: {b:.3} mm"));
            }
        }
        util::draw_notes(&panel, y + 16, &notes)?;
        Ok(())
    }
}
