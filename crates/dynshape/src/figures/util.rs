//! Layout, styles and small geometry shared by the figures.

use std::ops::Range;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{FONT_FAMILY, FigureError};

/// Height of the title band, px.
const TITLE_H: u32 = 64;
/// Width of the right-hand panel (legend, colour bar, notes), px.
pub(super) const PANEL_W: u32 = 350;
/// Chart margin, px.
const MARGIN: u32 = 18;
/// Space below the plot for tick labels and the x description, px.
const X_LABEL_AREA: u32 = 86;
/// Space left of the plot for tick labels and the y description, px.
const Y_LABEL_AREA: u32 = 124;

/// Font sizes, px: chosen so that a 1200 px wide figure shrunk to a journal column stays readable.
pub(super) const TITLE_FONT: f64 = 34.0;
pub(super) const DESC_FONT: f64 = 30.0;
pub(super) const TICK_FONT: f64 = 24.0;
pub(super) const LEGEND_FONT: f64 = 24.0;

/// Palette (colour-blind-safe Okabe–Ito hues plus greys).
pub(super) const INK: RGBColor = RGBColor(30, 30, 30);
pub(super) const GREY: RGBColor = RGBColor(120, 120, 120);
pub(super) const LINK: RGBColor = RGBColor(70, 78, 92);
pub(super) const OBJECT_FILL: RGBColor = RGBColor(204, 222, 242);
pub(super) const OBJECT_EDGE: RGBColor = RGBColor(40, 70, 120);
pub(super) const CONTACT: RGBColor = RGBColor(213, 94, 0);
pub(super) const CONE: RGBColor = RGBColor(230, 159, 0);
pub(super) const SV_MAX: RGBColor = RGBColor(0, 90, 170);
pub(super) const SV_MIN: RGBColor = RGBColor(204, 50, 140);
pub(super) const AXIS_X: RGBColor = RGBColor(200, 30, 30);
pub(super) const AXIS_Y: RGBColor = RGBColor(0, 140, 70);
pub(super) const ELLIPSE_PRED: RGBColor = RGBColor(0, 150, 115);
pub(super) const ELLIPSE_SAMPLE: RGBColor = RGBColor(230, 159, 0);
/// The task-frame arrows of the scatter: a brown, apart from the singular-vector and ellipse hues.
pub(super) const TASK_FRAME: RGBColor = RGBColor(140, 80, 20);

/// The chart type every figure uses.
pub(super) type Chart2<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

pub(super) fn font(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT_FAMILY, size).into_font()).color(&INK)
}

/// Largest coordinate magnitude drawn; beyond it a value counts as non-finite. Keeps every range
/// width representable, so every drawn point lies inside the chart (plotters' pixel mapping
/// overflows i32 for points far outside it).
const MAX_ABS: f64 = 1e100;

/// `v` is finite and at most [`MAX_ABS`] in magnitude.
pub(super) fn ok(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_ABS
}

/// `v` if it is a usable positive length (or size), else `fallback`.
pub(super) fn positive_or(v: f64, fallback: f64) -> f64 {
    if ok(v) && v > 0.0 { v } else { fallback }
}

/// `p` as a plotters coordinate if both components are finite (see [`ok`]).
pub(super) fn finite(p: [f64; 2]) -> Option<(f64, f64)> {
    (ok(p[0]) && ok(p[1])).then_some((p[0], p[1]))
}

/// Splits a polyline at its non-finite points into finite runs of at least one point.
pub(super) fn finite_runs(points: &[[f64; 2]]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut run = Vec::new();
    for p in points {
        match finite(*p) {
            Some(q) => run.push(q),
            None if !run.is_empty() => runs.push(std::mem::take(&mut run)),
            None => {}
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

/// Unit vector along `d`, if `d` is finite and not (nearly) zero.
pub(super) fn unit(d: [f64; 2]) -> Option<[f64; 2]> {
    let n = d[0].hypot(d[1]);
    (n.is_finite() && n > 1e-300).then(|| [d[0] / n, d[1] / n])
}

/// A pixel-addressed drawing area.
pub(super) type Area<DB> = DrawingArea<DB, Shift>;

/// Splits the root into the title band (drawn), the chart area and the right-hand panel.
pub(super) fn layout<DB: DrawingBackend>(root: &Area<DB>, title: &str) -> Result<(Area<DB>, Area<DB>), FigureError> {
    let (w, _) = root.dim_in_pixel();
    let (top, body) = root.split_vertically(TITLE_H);
    let style = font(TITLE_FONT).pos(Pos::new(HPos::Center, VPos::Center));
    top.draw(&Text::new(title.to_string(), (w as i32 / 2, TITLE_H as i32 / 2 + 4), style))?;
    let (chart, panel) = body.split_horizontally(w.saturating_sub(PANEL_W));
    Ok((chart, panel))
}

/// Builds the chart on `area` with the shared margins and label areas.
pub(super) fn build_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x: Range<f64>,
    y: Range<f64>,
) -> Result<Chart2<'_, DB>, FigureError> {
    let chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .margin_right(MARGIN + 12)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x, y)?;
    Ok(chart)
}

/// The plotting area's size in pixels for a chart built by [`build_chart`] on `area`.
pub(super) fn plot_px<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>) -> Result<(f64, f64), FigureError> {
    let chart = build_chart(area, 0.0..1.0, 0.0..1.0)?;
    let (w, h) = chart.plotting_area().dim_in_pixel();
    Ok((f64::from(w.max(1)), f64::from(h.max(1))))
}

/// Draws the mesh (light grid, ticks, axis descriptions).
pub(super) fn draw_mesh<DB: DrawingBackend>(
    chart: &mut Chart2<'_, DB>,
    x_desc: &str,
    y_desc: &str,
) -> Result<(), FigureError> {
    let xr = chart.x_range();
    let yr = chart.y_range();
    let fx = tick_formatter(xr.end - xr.start);
    let fy = tick_formatter(yr.end - yr.start);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(7)
        .y_labels(7)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(font(TICK_FONT))
        .axis_desc_style(font(DESC_FONT))
        .bold_line_style(RGBColor(225, 225, 225).stroke_width(1))
        .light_line_style(TRANSPARENT)
        .axis_style(INK.stroke_width(2))
        .set_all_tick_mark_size(6)
        .draw()?;
    Ok(())
}

/// Tick labels with as many decimals as the span needs, trailing zeros trimmed.
pub(super) fn tick_formatter(span: f64) -> impl Fn(&f64) -> String {
    let span = if span.is_finite() && span > 0.0 { span } else { 1.0 };
    let decimals = (4.0 - span.log10().floor()).clamp(0.0, 12.0) as usize;
    move |v: &f64| {
        if v.abs() < span * 1e-9 {
            return "0".to_string();
        }
        let s = format!("{v:.decimals$}");
        if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
    }
}

/// Bounding box of finite points.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Bounds {
    min: [f64; 2],
    max: [f64; 2],
    any: bool,
}

impl Bounds {
    pub(super) fn add(&mut self, p: [f64; 2]) {
        if finite(p).is_none() {
            return;
        }
        if self.any {
            self.min = [self.min[0].min(p[0]), self.min[1].min(p[1])];
            self.max = [self.max[0].max(p[0]), self.max[1].max(p[1])];
        } else {
            self.min = p;
            self.max = p;
            self.any = true;
        }
    }

    /// The box grown by `pad` (a fraction of the larger side) on every side; `default` if empty.
    /// A degenerate box is widened to at least `min_side`.
    pub(super) fn ranges(&self, pad: f64, min_side: f64, default: [Range<f64>; 2]) -> (Range<f64>, Range<f64>) {
        if !self.any {
            let [x, y] = default;
            return (x, y);
        }
        let side = (self.max[0] - self.min[0]).max(self.max[1] - self.min[1]).max(min_side);
        let grow = |lo: f64, hi: f64| {
            let (mut lo, mut hi) = (lo, hi);
            if hi - lo < min_side {
                let c = 0.5 * (lo + hi);
                lo = c - 0.5 * min_side;
                hi = c + 0.5 * min_side;
            }
            (lo - pad * side)..(hi + pad * side)
        };
        let (x, y) = (grow(self.min[0], self.max[0]), grow(self.min[1], self.max[1]));
        if usable_range(&x) && usable_range(&y) {
            (x, y)
        } else {
            let [x, y] = default;
            (x, y)
        }
    }
}

/// A finite range of positive, representable width.
pub(super) fn usable_range(r: &Range<f64>) -> bool {
    let w = r.end - r.start;
    r.start.is_finite() && r.end.is_finite() && w.is_finite() && w > 0.0
}

/// Widens one of the ranges so that one data unit is the same number of pixels on both axes.
pub(super) fn equalize(x: Range<f64>, y: Range<f64>, (pw, ph): (f64, f64)) -> (Range<f64>, Range<f64>) {
    let scale = ((x.end - x.start) / pw).max((y.end - y.start) / ph);
    if !(scale.is_finite() && scale > 0.0) {
        return (x, y);
    }
    let widen = |r: Range<f64>, px: f64| {
        let c = 0.5 * (r.start + r.end);
        let half = 0.5 * scale * px;
        (c - half)..(c + half)
    };
    let (wx, wy) = (widen(x.clone(), pw), widen(y.clone(), ph));
    if usable_range(&wx) && usable_range(&wy) { (wx, wy) } else { (x, y) }
}

/// The part of the line `p + t d` inside the rectangle `x` x `y`.
pub(super) fn clip_line(p: [f64; 2], d: [f64; 2], x: &Range<f64>, y: &Range<f64>) -> Option<[(f64, f64); 2]> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for (k, r) in [x, y].into_iter().enumerate() {
        if d[k].abs() < 1e-300 {
            if p[k] < r.start || p[k] > r.end {
                return None;
            }
        } else {
            let a = (r.start - p[k]) / d[k];
            let b = (r.end - p[k]) / d[k];
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    (t0.is_finite() && t1.is_finite() && t0 < t1)
        .then(|| [(p[0] + t0 * d[0], p[1] + t0 * d[1]), (p[0] + t1 * d[0], p[1] + t1 * d[1])])
}

/// Points of the `k`-sigma ellipse of a 2x2 covariance `cov` about `center`, every point multiplied
/// by `scale` after the offset is formed (m -> mm: 1000). `None` if `cov` is not finite.
pub(super) fn ellipse(center: [f64; 2], cov: [[f64; 2]; 2], k: f64, scale: f64) -> Option<Vec<(f64, f64)>> {
    let (a, b, d) = (cov[0][0], 0.5 * (cov[0][1] + cov[1][0]), cov[1][1]);
    if ![a, b, d, k, center[0], center[1]].into_iter().all(ok) {
        return None;
    }
    let mean = 0.5 * (a + d);
    let rad = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (l1, l2) = ((mean + rad).max(0.0), (mean - rad).max(0.0));
    let e1 = if b.abs() > 1e-300 {
        unit([l1 - d, b]).unwrap_or([1.0, 0.0])
    } else if a >= d {
        [1.0, 0.0]
    } else {
        [0.0, 1.0]
    };
    let e2 = [-e1[1], e1[0]];
    let (r1, r2) = (k * l1.sqrt(), k * l2.sqrt());
    let n = 120;
    let pts: Vec<(f64, f64)> = (0..=n)
        .map(|i| {
            let t = std::f64::consts::TAU * f64::from(i) / f64::from(n);
            let (c, s) = (t.cos(), t.sin());
            (
                scale * (center[0] + r1 * c * e1[0] + r2 * s * e2[0]),
                scale * (center[1] + r1 * c * e1[1] + r2 * s * e2[1]),
            )
        })
        .collect();
    pts.iter().all(|&(x, y)| ok(x) && ok(y)).then_some(pts)
}

/// Draws an arrow from `from` along the unit vector `dir`, `len` data units long, on an
/// equal-scaled chart with `per_px` data units per pixel. The head is a filled triangle.
#[allow(clippy::too_many_arguments)]
pub(super) fn draw_arrow<DB: DrawingBackend>(
    chart: &mut Chart2<'_, DB>,
    from: [f64; 2],
    dir: [f64; 2],
    len: f64,
    per_px: f64,
    color: RGBColor,
    width: u32,
    dashed: bool,
) -> Result<(), FigureError> {
    let (Some(_), Some(d)) = (finite(from), unit(dir)) else { return Ok(()) };
    if !(ok(len) && len > 0.0 && ok(per_px) && per_px > 0.0) {
        return Ok(());
    }
    let head = (per_px * (14.0 + 3.0 * f64::from(width))).min(0.45 * len);
    let half_w = 0.45 * head;
    let tip = [from[0] + len * d[0], from[1] + len * d[1]];
    let base = [tip[0] - head * d[0], tip[1] - head * d[1]];
    let shaft = vec![(from[0], from[1]), (base[0], base[1])];
    let style = color.stroke_width(width);
    if dashed {
        chart.plotting_area().draw(&plotters::element::DashedPathElement::new(shaft, 14, 9, style))?;
    } else {
        chart.plotting_area().draw(&PathElement::new(shaft, style))?;
    }
    let n = [-d[1], d[0]];
    let tri = vec![
        (tip[0], tip[1]),
        (base[0] + half_w * n[0], base[1] + half_w * n[1]),
        (base[0] - half_w * n[0], base[1] - half_w * n[1]),
    ];
    chart.plotting_area().draw(&Polygon::new(tri, color.filled()))?;
    Ok(())
}

/// A legend sample.
#[derive(Debug, Clone, Copy)]
pub(super) enum Mark {
    /// A line segment; `dashed` draws it dashed.
    Line { color: RGBColor, width: u32, dashed: bool },
    /// A filled patch with an edge.
    Patch { fill: RGBAColor, edge: RGBColor },
    /// A filled dot.
    Dot { color: RGBColor },
    /// A cross.
    Cross { color: RGBColor },
    /// A finger link with a joint circle.
    Link,
}

/// Draws legend rows from pixel row `y` in the panel; returns the row below the last entry.
pub(super) fn draw_legend<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    y: i32,
    entries: &[(Mark, &str)],
) -> Result<i32, FigureError> {
    const ROW: i32 = 44;
    let (x0, x1, xt) = (8, 64, 78);
    let text = font(LEGEND_FONT).pos(Pos::new(HPos::Left, VPos::Center));
    let mut y = y;
    for (mark, label) in entries {
        let yc = y + ROW / 2;
        match *mark {
            Mark::Line { color, width, dashed } => {
                let pts = vec![(x0, yc), (x1, yc)];
                if dashed {
                    panel.draw(&plotters::element::DashedPathElement::new(pts, 12, 7, color.stroke_width(width)))?;
                } else {
                    panel.draw(&PathElement::new(pts, color.stroke_width(width)))?;
                }
            }
            Mark::Patch { fill, edge } => {
                panel.draw(&Rectangle::new([(x0, yc - 12), (x1, yc + 12)], fill.filled()))?;
                panel.draw(&Rectangle::new([(x0, yc - 12), (x1, yc + 12)], edge.stroke_width(2)))?;
            }
            Mark::Dot { color } => {
                panel.draw(&Circle::new(((x0 + x1) / 2, yc), 7, color.filled()))?;
            }
            Mark::Cross { color } => {
                panel.draw(&Cross::new(((x0 + x1) / 2, yc), 8, color.stroke_width(3)))?;
            }
            Mark::Link => {
                panel.draw(&PathElement::new(vec![(x0, yc), (x1, yc)], LINK.stroke_width(9)))?;
                panel.draw(&Circle::new((x1 - 10, yc), 8, WHITE.filled()))?;
                panel.draw(&Circle::new((x1 - 10, yc), 8, INK.stroke_width(3)))?;
            }
        }
        panel.draw(&Text::new(label.to_string(), (xt, yc), text.clone()))?;
        y += ROW;
    }
    Ok(y)
}

/// Draws plain text lines from pixel row `y` in the panel; returns the row below the last line.
pub(super) fn draw_notes<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    y: i32,
    lines: &[String],
) -> Result<i32, FigureError> {
    let text = font(LEGEND_FONT - 2.0).color(&GREY).pos(Pos::new(HPos::Left, VPos::Center));
    let mut y = y;
    for line in lines {
        panel.draw(&Text::new(line.clone(), (10, y + 16), text.clone()))?;
        y += 32;
    }
    Ok(y)
}

/// A perceptually ordered colour map (dark violet -> blue -> green -> yellow) for `t` in [0, 1].
pub(super) fn colormap(t: f64) -> RGBColor {
    const ANCHORS: [(f64, f64, f64); 5] =
        [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (253.0, 231.0, 37.0)];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let s = t * (ANCHORS.len() - 1) as f64;
    let i = (s.floor() as usize).min(ANCHORS.len() - 2);
    let f = s - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round().clamp(0.0, 255.0) as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Title with an optional condition number appended.
pub(super) fn title_with_c(title: &str, c: Option<f64>) -> String {
    match c {
        Some(c) if c.is_finite() && title.is_empty() => format!("c = {c:.2}"),
        Some(c) if c.is_finite() => format!("{title}, c = {c:.2}"),
        _ => title.to_string(),
    }
}
