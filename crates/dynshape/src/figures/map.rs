//! The singular-vector map over a grid of two grasp parameters (the paper's Fig. 5).

use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::util::{self, Mark};
use super::{Figure, FigureError, FigurePaths, write_figure};

/// The result at one grid node.
#[derive(Debug, Clone, PartialEq)]
pub struct MapNode {
    /// Maximum singular vector, hand frame; any length and sign. It is drawn with its physical
    /// direction on screen (x right, y up), whatever the scales of the two parameter axes.
    pub direction: [f64; 2],
    /// Condition number `c` of eq. (13), dimensionless, >= 1.
    pub condition_number: f64,
}

/// Maximum singular vectors over a grid of two parameters.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MapData {
    /// Figure title.
    pub title: String,
    /// Horizontal axis description with its unit, e.g. `yc1 [cm]`.
    pub x_label: String,
    /// Vertical axis description with its unit, e.g. `yc2 [cm]`.
    pub y_label: String,
    /// Parameter values along the horizontal axis, in the caller's unit (ascending or not).
    pub x_values: Vec<f64>,
    /// Parameter values along the vertical axis, in the caller's unit.
    pub y_values: Vec<f64>,
    /// Results, row-major: `nodes[iy * x_values.len() + ix]`. `None` marks an infeasible node
    /// (drawn as a small grey cross); so does a node with a non-finite direction or `c`.
    pub nodes: Vec<Option<MapNode>>,
    /// Limits of the colour scale for `c`; `None` takes the feasible nodes' minimum and maximum.
    pub c_range: Option<(f64, f64)>,
}

/// Draws the map (Fig. 5) into `<dir>/<stem>.svg` and `<dir>/<stem>.png`: at each node a short
/// segment along the maximum singular vector, coloured by `c`, with a colour bar.
///
/// Errors with [`FigureError::InvalidInput`] if `nodes.len() != x_values.len() * y_values.len()`.
pub fn map_figure(data: &MapData, dir: &Path, stem: &str) -> Result<FigurePaths, FigureError> {
    let expected = data.x_values.len().checked_mul(data.y_values.len());
    if expected != Some(data.nodes.len()) {
        return Err(FigureError::InvalidInput {
            reason: format!(
                "map has {} nodes, expected x_values.len() * y_values.len() = {} * {}",
                data.nodes.len(),
                data.x_values.len(),
                data.y_values.len()
            ),
        });
    }
    write_figure(data, dir, stem)
}

/// Range covering the finite `values` with 0.6 of a grid step on each side, and that step.
fn axis_range(values: &[f64]) -> (Range<f64>, f64) {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| util::ok(*x)).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    let (Some(&lo), Some(&hi)) = (v.first(), v.last()) else { return (0.0..1.0, 1.0) };
    let step = v.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
    let step = if step.is_finite() && step > 0.0 {
        step
    } else if lo != 0.0 {
        0.2 * lo.abs()
    } else {
        1.0
    };
    let r = (lo - 0.6 * step)..(hi + 0.6 * step);
    if util::usable_range(&r) { (r, step) } else { (0.0..1.0, 1.0) }
}

/// Round tick values (steps of 1, 2 or 5 times a power of ten) inside `[lo, hi]`, about 5 of them.
fn nice_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = hi - lo;
    if !(span.is_finite() && span > 0.0) {
        return Vec::new();
    }
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let count_error = |s: f64| (span / s - 5.0).abs();
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .min_by(|a, b| count_error(*a).total_cmp(&count_error(*b)))
        .unwrap_or(mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A feasible node's (unit direction, c).
fn usable(node: &Option<MapNode>) -> Option<([f64; 2], f64)> {
    let n = node.as_ref()?;
    let d = util::unit(n.direction)?;
    n.condition_number.is_finite().then_some((d, n.condition_number))
}

impl Figure for MapData {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let (area, panel) = util::layout(root, &self.title)?;
        let (x, step_x) = axis_range(&self.x_values);
        let (y, step_y) = axis_range(&self.y_values);
        let (pw, ph) = util::plot_px(&area)?;
        let (ux, uy) = ((x.end - x.start) / pw, (y.end - y.start) / ph); // data units per pixel
        let half_px = (0.4 * (step_x / ux).min(step_y / uy)).clamp(4.0, 40.0);

        // Colour scale.
        let cs: Vec<f64> = self.nodes.iter().filter_map(usable).map(|(_, c)| c).collect();
        let (mut c_lo, mut c_hi) = match self.c_range {
            Some((a, b)) if a.is_finite() && b.is_finite() => (a.min(b), a.max(b)),
            _ => {
                (cs.iter().copied().fold(f64::INFINITY, f64::min), cs.iter().copied().fold(f64::NEG_INFINITY, f64::max))
            }
        };
        if !(c_lo.is_finite() && c_hi.is_finite()) {
            (c_lo, c_hi) = (1.0, 2.0);
        }
        if c_hi - c_lo < 1e-9 * c_hi.abs().max(1.0) {
            (c_lo, c_hi) = (c_lo - 0.5, c_hi + 0.5);
        }
        let t_of = |c: f64| (c - c_lo) / (c_hi - c_lo);

        let mut chart = util::build_chart(&area, x, y)?;
        util::draw_mesh(&mut chart, &self.x_label, &self.y_label)?;
        let nx = self.x_values.len();
        let mut n_infeasible = 0;
        for (i, node) in self.nodes.iter().enumerate() {
            let (ix, iy) = (i % nx.max(1), i / nx.max(1));
            let (Some(&px), Some(&py)) = (self.x_values.get(ix), self.y_values.get(iy)) else { continue };
            if util::finite([px, py]).is_none() {
                continue;
            }
            match usable(node) {
                Some((d, c)) => {
                    let (dx, dy) = (half_px * d[0] * ux, half_px * d[1] * uy);
                    let seg = vec![(px - dx, py - dy), (px + dx, py + dy)];
                    chart
                        .draw_series(std::iter::once(PathElement::new(seg, util::colormap(t_of(c)).stroke_width(5))))?;
                }
                None => {
                    n_infeasible += 1;
                    chart.draw_series(std::iter::once(Cross::new((px, py), 6, util::GREY.stroke_width(2))))?;
                }
            }
        }

        // Legend, then the colour bar.
        let mut legend =
            vec![(Mark::Line { color: util::colormap(0.5), width: 5, dashed: false }, "max singular vector")];
        if n_infeasible > 0 {
            legend.push((Mark::Cross { color: util::GREY }, "infeasible"));
        }
        let top = util::draw_legend(&panel, 24, &legend)? + 24;
        let label = util::font(util::LEGEND_FONT).pos(Pos::new(HPos::Left, VPos::Center));
        panel.draw(&Text::new("condition number c", (10, top + 14), label))?;
        let (bar_x0, bar_x1, bar_top, bar_h) = (20, 60, top + 44, 400);
        let bands = 100;
        for b in 0..bands {
            let y0 = bar_top + bar_h * b / bands;
            let y1 = bar_top + bar_h * (b + 1) / bands;
            let t = 1.0 - (f64::from(b) + 0.5) / f64::from(bands);
            panel.draw(&Rectangle::new([(bar_x0, y0), (bar_x1, y1)], util::colormap(t).filled()))?;
        }
        panel.draw(&Rectangle::new([(bar_x0, bar_top), (bar_x1, bar_top + bar_h)], util::INK.stroke_width(2)))?;
        let fmt = util::tick_formatter(c_hi - c_lo);
        let tick = util::font(util::TICK_FONT).pos(Pos::new(HPos::Left, VPos::Center));
        for c in nice_ticks(c_lo, c_hi) {
            let yk = bar_top + bar_h - (f64::from(bar_h) * t_of(c)).round() as i32;
            panel.draw(&PathElement::new(vec![(bar_x1, yk), (bar_x1 + 8, yk)], util::INK.stroke_width(2)))?;
            panel.draw(&Text::new(fmt(&c), (bar_x1 + 14, yk), tick.clone()))?;
        }
        let notes = [format!("{} of {} nodes feasible", cs.len(), self.nodes.len())];
        util::draw_notes(&panel, bar_top + bar_h + 24, &notes)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_ticks_are_round_and_inside() {
        let close = |a: Vec<f64>, b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
        assert!(close(nice_ticks(1.0006, 2.3431), &[1.2, 1.4, 1.6, 1.8, 2.0, 2.2]));
        assert!(close(nice_ticks(0.0, 10.0), &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0]));
        assert!(nice_ticks(1.0, 1.0).is_empty());
        assert!(nice_ticks(f64::NAN, 1.0).is_empty());
    }

    #[test]
    fn axis_range_pads_by_a_step() {
        let (r, step) = axis_range(&[0.3, 0.0, 0.15, f64::NAN]);
        assert!((step - 0.15).abs() < 1e-12);
        assert!((r.start + 0.09).abs() < 1e-12 && (r.end - 0.39).abs() < 1e-12);
        assert_eq!(axis_range(&[]).0, 0.0..1.0);
    }
}
