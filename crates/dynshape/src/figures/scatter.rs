//! The task-point scatter (the paper's Fig. 3(b), 4(b), 7(b)-10(b)).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::grasp::SingularDirections;
use super::util::{self, Bounds, Mark};
use super::{Figure, FigureError, FigurePaths, write_figure};

/// Metres to millimetres.
const MM: f64 = 1000.0;
/// Length of a task-frame arrow of unit projection, as a fraction of the plot's smaller half-side.
const FRAME_FRACTION: f64 = 0.45;
/// Task-frame axes whose projection on the plot plane is shorter than this (nearly normal to it)
/// are not drawn.
const MIN_PROJECTION: f64 = 0.05;

/// The task frame's axes at the nominal task point, drawn as arrows from it (the arrows of the
/// paper's Fig. 7(b)-10(b), "the task frame of the initial grasp configuration").
///
/// The directions are those of the frame at the analysed (undisturbed) object pose: the columns of
/// the object rotation times the task rotation, in the hand frame. Only their hand-frame x-y
/// components are kept, the plane the scatter shows: unit vectors in a planar scene, shorter in a
/// spatial one where an axis tilts out of that plane (drawn foreshortened).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskFrameAxes {
    /// The task frame's x axis, hand frame x-y components, dimensionless (length at most 1; a
    /// longer vector is drawn as a unit one).
    pub x_axis: [f64; 2],
    /// The task frame's y axis, hand frame x-y components, dimensionless (as `x_axis`).
    pub y_axis: [f64; 2],
    /// The task-frame axis that needs positional precision: 0 = x, 1 = y, 2 = z (the numbering of
    /// `system::TaskFrame::precision_axis`). Its arrow is drawn heavier (x or y) and the panel
    /// names it. `None`: not stated.
    pub precision_axis: Option<usize>,
}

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
    /// The task frame at the nominal point, drawn as two labelled arrows (`x_T`, `y_T`) from the
    /// plot's origin, 0.45 of the plot's smaller half-side long for a unit axis, so they show at
    /// any scatter size (their length is not a displacement).
    pub task_frame: Option<TaskFrameAxes>,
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
            task_frame: None,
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
        let px = util::plot_px(&area)?;
        let (x, y) = util::equalize(x, y, px);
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
        if let Some(tf) = &self.task_frame {
            // Over the samples, from the nominal point (the origin of the displacement plot).
            let per_px = (x.end - x.start) / px.0;
            let len = FRAME_FRACTION * (0.5 * (x.end - x.start)).min(0.5 * (y.end - y.start));
            let mut drawn = false;
            for (k, (axis, name)) in [(tf.x_axis, "x_T"), (tf.y_axis, "y_T")].into_iter().enumerate() {
                let n = axis[0].hypot(axis[1]);
                let Some(d) = util::unit(axis).filter(|_| n >= MIN_PROJECTION) else { continue };
                let l = len * n.min(1.0);
                let width = if tf.precision_axis == Some(k) { 5 } else { 3 };
                util::draw_arrow(&mut chart, zero, d, l, per_px, util::TASK_FRAME, width, false)?;
                let at = [(l + 28.0 * per_px) * d[0], (l + 28.0 * per_px) * d[1]];
                let style =
                    util::font(util::LEGEND_FONT).color(&util::TASK_FRAME).pos(Pos::new(HPos::Center, VPos::Center));
                chart.draw_series(std::iter::once(Text::new(name, (at[0], at[1]), style)))?;
                drawn = true;
            }
            if drawn {
                legend.push((Mark::Line { color: util::TASK_FRAME, width: 3, dashed: false }, "task frame x_T, y_T"));
            }
        }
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
        if let Some(tf) = &self.task_frame {
            let fmt = |a: [f64; 2]| format!("({:.3}, {:.3})", a[0], a[1]);
            notes.push("task frame (hand x-y):".to_string());
            notes.push(format!("  x_T = {}", fmt(tf.x_axis)));
            notes.push(format!("  y_T = {}", fmt(tf.y_axis)));
            if let Some(name) = tf.precision_axis.and_then(|k| ["x_T", "y_T", "z_T"].get(k)) {
                notes.push(format!("  precision along {name}"));
            }
        }
        util::draw_notes(&panel, y + 16, &notes)?;
        Ok(())
    }
}
