//! The spatial grasp figure: the hand, the object's surface, the contacts with
//! their friction cones and the singular vectors of `N` at the task point, in three orthographic
//! views of the hand frame (front x-z, side y-z, top x-y) and one oblique (axonometric) view.
//!
//! Every view is a parallel projection: a point `p` (hand frame, m) lands at
//! `(right . p, up . p)` on the panel, and `toward_viewer . p` is its depth. The solids (object
//! triangles, finger links, joints, fingertip spheres) are drawn in painter's order, farthest
//! first, with the object's back faces culled and its faces flat-shaded by their normal; the
//! annotations (friction cones, contacts, task point, singular vectors, precision axis) are drawn
//! over the solids so that a contact behind the object stays visible. All four views share one
//! scale (mm per pixel) and every view has equal aspect, so lengths compare across views.
//!
//! Large meshes: at most [`MAX_DRAWN_TRIANGLES`] front-facing triangles are drawn per view; above
//! that the surface is first simplified by vertex clustering (see [`cluster_triangles`]).

use std::collections::HashMap;
use std::ops::Range;
use std::path::Path;

use nalgebra::Vector3;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::util::{self, Chart2, Mark};
use super::{Figure, FigureError, FigurePaths, write_figure_sized};

/// Size of the spatial grasp figure, pixels (width, height): four scene panels and two close-up
/// panels need more room than the planar figures' [`super::FIGURE_SIZE_PX`].
pub const SPATIAL_FIGURE_SIZE_PX: (u32, u32) = (2400, 1400);
/// Margin around the close-up panels' frame (the object's bounding box, the contacts and their
/// cones), as a fraction of the frame's larger side.
const CLOSE_UP_MARGIN: f64 = 0.12;
/// Smallest side of the close-up frame, mm (a point-sized object still gets a readable panel).
const CLOSE_UP_MIN_SIDE_MM: f64 = 1.0;

/// Metres to millimetres.
const MM: f64 = 1000.0;
/// Front-facing triangles drawn per view at most; a larger surface is simplified by vertex
/// clustering before drawing. The YCB sugar box scan (16384 triangles, drawn as 10240) gives an
/// SVG of 4.3 MB and a PNG of 0.3 MB (its drawing time: docs/performance.md); a 600-pixel panel
/// cannot resolve more.
pub const MAX_DRAWN_TRIANGLES: usize = 6000;
/// Two neighbouring triangles whose normals differ by more than this are separated by a drawn
/// edge (a crease of the object); flatter neighbours (a polygon face's triangulation, a scanned
/// mesh's smooth patches) are not, rad.
const CREASE_ANGLE_RAD: f64 = 0.6;
/// Panel caption font size, px.
const CAPTION_FONT: f64 = 28.0;
/// Azimuth and elevation of the oblique view's viewer, rad: in front (-y), to the right (+x)
/// and above (+z) of the hand frame's origin.
const OBLIQUE_AZIMUTH_RAD: f64 = -55.0 * std::f64::consts::PI / 180.0;
const OBLIQUE_ELEVATION_RAD: f64 = 25.0 * std::f64::consts::PI / 180.0;

/// One finger as drawn: its joints and fingertip.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FingerDrawing {
    /// Base joint, further joints, then the fingertip point, hand frame, m. Drawn as thick links
    /// from point to point with a dot at every joint (the base one filled).
    pub points: Vec<[f64; 3]>,
    /// Radius of the fingertip sphere centred at the last point, m; 0 = a point tip (a small dot).
    pub tip_radius_m: f64,
}

/// A contact with its friction cone.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactMark3 {
    /// Contact point, hand frame, m.
    pub point: [f64; 3],
    /// Inward surface normal (`-n`, the direction of a purely normal finger force on the object),
    /// hand frame; any length, normalised when drawn.
    pub inward_normal: [f64; 3],
    /// Friction coefficient `mu` (dimensionless): the cone's half-angle is `atan(mu)` (eq. (8)).
    pub mu: f64,
}

/// One left singular vector of the output controllability matrix `N` (eq. (12)) at the task point.
#[derive(Debug, Clone, PartialEq)]
pub struct SingularArrow {
    /// The singular vector, hand frame (unit; any length is normalised); its sign is arbitrary.
    pub direction: [f64; 3],
    /// Its singular value over the largest one, in [0, 1]: the arrow is this fraction of
    /// [`SpatialScene::arrow_length_m`] long.
    pub relative_value: f64,
    /// The singular value itself, in the unit of `N` (stated in the notes).
    pub value: f64,
}

/// A spatial grasp scene in the hand frame. All coordinates in metres.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SpatialScene {
    /// Figure title, e.g. the scenario name.
    pub title: String,
    /// Condition number `c` of eq. (13); if given and finite it is appended to the title and
    /// stated in the legend.
    pub condition_number: Option<f64>,
    /// The fingers.
    pub fingers: Vec<FingerDrawing>,
    /// The object's surface as triangles, hand frame, m, each counter-clockwise seen from outside
    /// (so that `(b - a) x (c - a)` is the outward normal; back faces are culled by it).
    pub object_triangles: Vec<[[f64; 3]; 3]>,
    /// The contacts with their friction cones.
    pub contacts: Vec<ContactMark3>,
    /// Slant length of the friction cones (apex to rim), m.
    pub cone_length_m: f64,
    /// The task point, hand frame, m: where the singular-vector arrows start.
    pub task_point: [f64; 3],
    /// The singular vectors, largest singular value first (labelled σ1, σ2, ...).
    pub singular: Vec<SingularArrow>,
    /// The task frame's precision axis (one) or the two axes spanning its precision plane, hand
    /// frame (any length), each drawn as a dashed line through the task point.
    pub precision_axes: Vec<[f64; 3]>,
    /// Length of the σ1 arrow, m.
    pub arrow_length_m: f64,
    /// Extra lines for the notes under the legend (e.g. the unit of `N`).
    pub notes: Vec<String>,
}

/// Draws the spatial grasp figure into `<dir>/<stem>.svg` and `<dir>/<stem>.png`,
/// [`SPATIAL_FIGURE_SIZE_PX`] in size: four views of the whole scene in a 2 x 2 grid with one
/// scale, a column of two close-up views (oblique and front) framed on the object and its
/// contacts with their own scale, axes in mm, and a legend.
pub fn spatial_grasp_figure(scene: &SpatialScene, dir: &Path, stem: &str) -> Result<FigurePaths, FigureError> {
    write_figure_sized(scene, dir, stem, SPATIAL_FIGURE_SIZE_PX)
}

/// A parallel projection of the hand frame: an orthonormal, right-handed screen basis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Panel caption.
    pub name: &'static str,
    /// Hand-frame direction drawn to the right.
    pub right: Vector3<f64>,
    /// Hand-frame direction drawn upwards.
    pub up: Vector3<f64>,
    /// Hand-frame direction toward the viewer, `right x up`: larger depth is nearer.
    pub toward_viewer: Vector3<f64>,
    /// Horizontal axis description with its unit.
    pub x_label: &'static str,
    /// Vertical axis description with its unit.
    pub y_label: &'static str,
}

impl View {
    /// Front view: x to the right, z up, seen from -y.
    pub fn front() -> View {
        View {
            name: "front: x-z, seen from -y",
            right: Vector3::x(),
            up: Vector3::z(),
            toward_viewer: -Vector3::y(),
            x_label: "x [mm]",
            y_label: "z [mm]",
        }
    }

    /// Side view: y to the right, z up, seen from +x.
    pub fn side() -> View {
        View {
            name: "side: y-z, seen from +x",
            right: Vector3::y(),
            up: Vector3::z(),
            toward_viewer: Vector3::x(),
            x_label: "y [mm]",
            y_label: "z [mm]",
        }
    }

    /// Top view: x to the right, y up, seen from +z.
    pub fn top() -> View {
        View {
            name: "top: x-y, seen from +z",
            right: Vector3::x(),
            up: Vector3::y(),
            toward_viewer: Vector3::z(),
            x_label: "x [mm]",
            y_label: "y [mm]",
        }
    }

    /// An axonometric view from the direction of azimuth `azimuth_rad` (from +x toward +y) and
    /// elevation `elevation_rad` (above the x-y plane), with the hand's z axis drawn upwards.
    /// Screen coordinates `u` (right) and `v` (up) are lengths in the view plane.
    pub fn oblique(azimuth_rad: f64, elevation_rad: f64) -> View {
        let (sa, ca) = azimuth_rad.sin_cos();
        let (se, ce) = elevation_rad.sin_cos();
        let toward = Vector3::new(ce * ca, ce * sa, se);
        // Horizontal screen axis; the elevation is kept below 90 degrees, so it is never zero.
        let right = Vector3::z().cross(&toward).try_normalize(1e-12).unwrap_or_else(Vector3::x);
        let up = toward.cross(&right);
        View {
            name: "oblique (axonometric)",
            right,
            up,
            toward_viewer: toward,
            x_label: "u [mm] (view plane)",
            y_label: "v [mm] (view plane)",
        }
    }

    /// The four views of the figure, in panel order (front, side, top, oblique).
    pub fn standard() -> [View; 4] {
        [View::front(), View::side(), View::top(), View::oblique(OBLIQUE_AZIMUTH_RAD, OBLIQUE_ELEVATION_RAD)]
    }

    /// Screen coordinates of a hand-frame point, m: `(right . p, up . p)`.
    pub fn project(&self, p: &Vector3<f64>) -> [f64; 2] {
        [self.right.dot(p), self.up.dot(p)]
    }

    /// Depth of a hand-frame point toward the viewer, m (larger is nearer).
    pub fn depth(&self, p: &Vector3<f64>) -> f64 {
        self.toward_viewer.dot(p)
    }

    /// Whether a triangle (counter-clockwise from outside) faces the viewer: its outward normal
    /// has a positive component toward the viewer. Degenerate triangles face nobody.
    pub fn faces_viewer(&self, t: &[Vector3<f64>; 3]) -> bool {
        (t[1] - t[0]).cross(&(t[2] - t[0])).dot(&self.toward_viewer) > 0.0
    }
}

fn v3(p: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

fn finite3(p: &Vector3<f64>) -> bool {
    p.iter().all(|c| util::ok(*c))
}

/// Unit vector along `d`, if it is finite and not (nearly) zero.
fn unit3(d: &Vector3<f64>) -> Option<Vector3<f64>> {
    if !finite3(d) {
        return None;
    }
    d.try_normalize(1e-300)
}

/// Two unit vectors completing the unit `a` to an orthonormal basis.
fn perpendiculars(a: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if a.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let e1 = a.cross(&helper).normalize();
    (e1, a.cross(&e1))
}

/// Points in the hand frame, m.
type Polyline3 = Vec<Vector3<f64>>;

/// Points of a friction cone (eq. (8)): the rim circle (`rim`, closed) and the generator lines'
/// far ends (`generators`), for a cone with apex at the contact, axis along the inward normal,
/// half-angle `atan(mu)` and slant length `length`, m. `None` if the contact cannot be drawn.
fn cone_points(c: &ContactMark3, length: f64) -> Option<(Polyline3, Polyline3)> {
    let apex = v3(&c.point);
    let a = unit3(&v3(&c.inward_normal))?;
    if !(finite3(&apex) && util::ok(c.mu) && c.mu >= 0.0 && length > 0.0) {
        return None;
    }
    let half = c.mu.atan();
    let (e1, e2) = perpendiculars(&a);
    let at = |t: f64| apex + length * (half.cos() * a + half.sin() * (t.cos() * e1 + t.sin() * e2));
    let rim = (0..=48).map(|k| at(std::f64::consts::TAU * f64::from(k) / 48.0)).collect();
    let generators = (0..6).map(|k| at(std::f64::consts::TAU * f64::from(k) / 6.0)).collect();
    Some((rim, generators))
}

/// The object's surface prepared once for all views: finite triangles (possibly simplified), their
/// outward unit normals and which of their edges are creases.
struct Surface {
    triangles: Vec<[Vector3<f64>; 3]>,
    normals: Vec<Vector3<f64>>,
    /// `creases[t][k]`: edge `k` (vertex `k` to vertex `k + 1`) of triangle `t` is drawn.
    creases: Vec<[bool; 3]>,
    /// Triangles given (finite ones) before simplification.
    given: usize,
}

/// Quantised position: vertices closer than 1e-9 m are welded.
fn weld_key(p: &Vector3<f64>, cell: f64) -> [i64; 3] {
    [(p.x / cell).round() as i64, (p.y / cell).round() as i64, (p.z / cell).round() as i64]
}

/// Simplifies a triangle surface by vertex clustering (Rossignac and Borrel): every vertex moves to
/// the mean of the vertices in its cubic cell of side `cell` m, triangles that collapse (two
/// corners in one cell) are dropped and duplicates are removed. Deterministic; the orientation of
/// the kept triangles is preserved.
pub fn cluster_triangles(triangles: &[[Vector3<f64>; 3]], cell: f64) -> Vec<[Vector3<f64>; 3]> {
    let mut sums: HashMap<[i64; 3], (Vector3<f64>, f64)> = HashMap::new();
    for t in triangles {
        for p in t {
            let e = sums.entry(weld_key(p, cell)).or_insert((Vector3::zeros(), 0.0));
            e.0 += p;
            e.1 += 1.0;
        }
    }
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::new();
    for t in triangles {
        let keys = [weld_key(&t[0], cell), weld_key(&t[1], cell), weld_key(&t[2], cell)];
        if keys[0] == keys[1] || keys[1] == keys[2] || keys[0] == keys[2] {
            continue;
        }
        // The same cell triple in any rotation is the same triangle.
        let r = (0..3).min_by_key(|&i| keys[i]).unwrap_or(0);
        let canon = [keys[r], keys[(r + 1) % 3], keys[(r + 2) % 3]];
        if !seen.insert(canon) {
            continue;
        }
        let mean = |k: &[i64; 3]| sums.get(k).map(|(s, n)| s / *n).unwrap_or_else(Vector3::zeros);
        out.push([mean(&keys[0]), mean(&keys[1]), mean(&keys[2])]);
    }
    out
}

impl Surface {
    fn new(given: &[[[f64; 3]; 3]]) -> Surface {
        let finite: Vec<[Vector3<f64>; 3]> =
            given.iter().map(|t| [v3(&t[0]), v3(&t[1]), v3(&t[2])]).filter(|t| t.iter().all(finite3)).collect();
        let count = finite.len();
        // About half of a closed surface faces any viewer: simplify when that half is too many.
        let mut triangles = finite.clone();
        if count / 2 > MAX_DRAWN_TRIANGLES {
            let size = bounding_size(&finite);
            // Cells halve until the count fits (a cell of size/2^k leaves about 4^k * 6
            // triangles on a box-like surface); start coarse, keep the finest that fits.
            let mut best = Vec::new();
            for k in 3..12 {
                let simplified = cluster_triangles(&finite, size / f64::from(1u32 << k));
                if simplified.len() / 2 > MAX_DRAWN_TRIANGLES {
                    break;
                }
                best = simplified;
            }
            if !best.is_empty() {
                triangles = best;
            }
        }
        let normals: Vec<Vector3<f64>> = triangles
            .iter()
            .map(|t| (t[1] - t[0]).cross(&(t[2] - t[0])).try_normalize(0.0).unwrap_or_default())
            .collect();
        let cell = 1e-9;
        let mut edges: HashMap<([i64; 3], [i64; 3]), Vec<usize>> = HashMap::new();
        for (i, t) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (weld_key(&t[k], cell), weld_key(&t[(k + 1) % 3], cell));
                edges.entry(if a < b { (a, b) } else { (b, a) }).or_default().push(i);
            }
        }
        let cos_crease = CREASE_ANGLE_RAD.cos();
        let creases = triangles
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let mut c = [false; 3];
                for (k, ck) in c.iter_mut().enumerate() {
                    let (a, b) = (weld_key(&t[k], cell), weld_key(&t[(k + 1) % 3], cell));
                    let users = edges.get(&if a < b { (a, b) } else { (b, a) }).map_or(&[][..], |v| v.as_slice());
                    *ck = match users {
                        [p, q] => {
                            let other = if *p == i { *q } else { *p };
                            normals[i].dot(&normals[other]) < cos_crease
                        }
                        // An open edge or a non-manifold one: always drawn.
                        _ => true,
                    };
                }
                c
            })
            .collect();
        Surface { triangles, normals, creases, given: count }
    }
}

/// Largest side of the bounding box of the triangles' vertices, m (1 if empty or degenerate).
fn bounding_size(triangles: &[[Vector3<f64>; 3]]) -> f64 {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in triangles.iter().flatten() {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let s = (hi - lo).max();
    if s.is_finite() && s > 0.0 { s } else { 1.0 }
}

/// Every point whose projection must fit in the views, hand frame, m: the close-ups' points,
/// the fingers (their tips' spheres included) and the precision axes.
fn extent_points(scene: &SpatialScene, surface: &Surface) -> Vec<Vector3<f64>> {
    let mut pts = close_up_points(scene, surface);
    for f in &scene.fingers {
        let r = util::positive_or(f.tip_radius_m, 0.0);
        pts.extend(f.points.iter().map(v3).filter(finite3));
        if let Some(tip) = f.points.last().map(v3).filter(finite3) {
            for d in [Vector3::x(), Vector3::y(), Vector3::z()] {
                pts.push(tip + r * d);
                pts.push(tip - r * d);
            }
        }
    }
    let task = v3(&scene.task_point);
    if finite3(&task) {
        pts.push(task);
        let len = util::positive_or(scene.arrow_length_m, 0.0);
        for a in scene.precision_axes.iter().filter_map(|a| unit3(&v3(a))) {
            pts.push(task + PRECISION_AXIS_FRACTION * len * a);
            pts.push(task - PRECISION_AXIS_FRACTION * len * a);
        }
    }
    pts
}

/// Every point the close-up views frame, hand frame, m: the object's vertices, the contacts,
/// their friction cones' rims, and the task point with its singular arrows (when there is
/// anything else to frame).
fn close_up_points(scene: &SpatialScene, surface: &Surface) -> Vec<Vector3<f64>> {
    let mut pts: Vec<Vector3<f64>> = surface.triangles.iter().flatten().copied().collect();
    let cone_len = util::positive_or(scene.cone_length_m, 0.0);
    for c in &scene.contacts {
        let p = v3(&c.point);
        if finite3(&p) {
            pts.push(p);
        }
        if let Some((rim, _)) = cone_points(c, cone_len) {
            pts.extend(rim);
        }
    }
    let task = v3(&scene.task_point);
    if finite3(&task) && !pts.is_empty() {
        pts.push(task);
        let len = util::positive_or(scene.arrow_length_m, 0.0);
        for s in &scene.singular {
            if let Some(d) = unit3(&v3(&s.direction)) {
                pts.push(task + len * relative(s) * d);
            }
        }
    }
    pts
}

/// The precision axis is drawn this multiple of the arrow length to both sides of the task point.
const PRECISION_AXIS_FRACTION: f64 = 1.15;

/// A singular arrow's drawn length as a fraction of the σ1 arrow, in [0, 1].
fn relative(s: &SingularArrow) -> f64 {
    if util::ok(s.relative_value) { s.relative_value.clamp(0.0, 1.0) } else { 0.0 }
}

/// Where a view is drawn: its data ranges (mm) and its plotting rectangle (pixels of the root).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PanelLayout {
    pub(super) view: View,
    /// A close-up panel (framed on the object and contacts) rather than a whole-scene panel.
    pub(super) close_up: bool,
    pub(super) x: Range<f64>,
    pub(super) y: Range<f64>,
    /// Pixel columns and rows of the plotting rectangle (absolute, on the root area).
    pub(super) px: (Range<i32>, Range<i32>),
}

#[cfg(test)]
impl PanelLayout {
    /// The pixel where a hand-frame point (m) is drawn, as plotters maps it (linear in each axis,
    /// y downwards), before rounding.
    pub(super) fn pixel(&self, p: &Vector3<f64>) -> (f64, f64) {
        let [u, v] = self.view.project(p);
        let (u, v) = (MM * u, MM * v);
        let (cols, rows) = &self.px;
        let fx = (u - self.x.start) / (self.x.end - self.x.start);
        let fy = (self.y.end - v) / (self.y.end - self.y.start);
        // Plotters maps a range onto the first to the last pixel of the rectangle.
        (f64::from(cols.start) + fx * span_px(cols), f64::from(rows.start) + fy * span_px(rows))
    }
}

/// Pixels spanned by a chart's range on a plotting rectangle's columns or rows: plotters maps the
/// range's ends onto the first and the last pixel.
fn span_px(r: &Range<i32>) -> f64 {
    f64::from((r.end - r.start - 1).max(1))
}

/// The chart of one panel with the figure's margins and label areas.
fn panel_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: Range<f64>,
    y: Range<f64>,
) -> Result<Chart2<'a, DB>, FigureError> {
    let chart = ChartBuilder::on(area)
        .caption(caption, util::font(CAPTION_FONT))
        .margin(10)
        .margin_right(26)
        .x_label_area_size(74)
        .y_label_area_size(104)
        .build_cartesian_2d(x, y)?;
    Ok(chart)
}

/// The view panels with their layouts, and the legend panel.
type Panels<DB> = (Vec<(DrawingArea<DB, Shift>, PanelLayout)>, DrawingArea<DB, Shift>);

/// The caption of a panel.
fn caption(view: &View, close_up: bool) -> String {
    if close_up { format!("close-up, {}", view.name) } else { view.name.to_string() }
}

/// Fits `points` in the panels of `views` with one shared scale (mm per pixel) and equal aspect:
/// each panel's data ranges, mm.
fn fit(
    points: &[Vector3<f64>],
    views: &[View],
    rects: &[(Range<i32>, Range<i32>)],
    pad: f64,
    min_side: f64,
) -> Vec<(Range<f64>, Range<f64>)> {
    let mut bounds = Vec::new();
    let mut scale: f64 = 0.0;
    for (view, (cols, rows)) in views.iter().zip(rects) {
        let mut b = util::Bounds::default();
        for p in points {
            let [u, v] = view.project(p);
            b.add([MM * u, MM * v]);
        }
        let (x, y) = b.ranges(pad, min_side, [-100.0..100.0, -100.0..100.0]);
        let (w, h) = (span_px(cols), span_px(rows));
        scale = scale.max((x.end - x.start) / w).max((y.end - y.start) / h);
        bounds.push((x, y, w, h));
    }
    bounds
        .into_iter()
        .map(|(x, y, w, h)| {
            let widen = |r: &Range<f64>, n: f64| {
                let c = 0.5 * (r.start + r.end);
                (c - 0.5 * scale * n)..(c + 0.5 * scale * n)
            };
            let (xw, yw) = (widen(&x, w), widen(&y, h));
            if util::usable_range(&xw) && util::usable_range(&yw) { (xw, yw) } else { (x, y) }
        })
        .collect()
}

/// Splits the root into the title band, a 2 x 3 grid and the legend panel. The left 2 x 2 block
/// holds the four whole-scene views (one shared scale, equal aspect); the right column the
/// close-up oblique and front views, framed on the object's bounding box, the contacts and their
/// cones plus a margin (their own shared scale).
fn layout<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    scene: &SpatialScene,
    surface: &Surface,
) -> Result<Panels<DB>, FigureError> {
    let title = util::title_with_c(&scene.title, scene.condition_number);
    let (area, legend) = util::layout(root, &title)?;
    // Row-major: scene panels at 0, 1, 3, 4; close-ups at 2 and 5.
    let mut grid: Vec<Option<DrawingArea<DB, Shift>>> = area.split_evenly((2, 3)).into_iter().map(Some).collect();
    let mut take = |i: usize| grid.get_mut(i).and_then(Option::take);
    let scene_panels: Vec<_> = [0, 1, 3, 4].into_iter().filter_map(&mut take).collect();
    let close_panels: Vec<_> = [2, 5].into_iter().filter_map(&mut take).collect();
    let scene_views = View::standard();
    let close_views = [scene_views[3], scene_views[0]];
    let mut out = Vec::new();
    for (panels, views, close_up) in [(scene_panels, &scene_views[..], false), (close_panels, &close_views[..], true)] {
        // Plotting-rectangle sizes (the panels are equal but their pixel counts may differ by one).
        let mut rects = Vec::new();
        for (panel, view) in panels.iter().zip(views) {
            let probe = panel_chart(panel, &caption(view, close_up), 0.0..1.0, 0.0..1.0)?;
            rects.push(probe.plotting_area().get_pixel_range());
        }
        let ranges = if close_up {
            fit(&close_up_points(scene, surface), views, &rects, CLOSE_UP_MARGIN, CLOSE_UP_MIN_SIDE_MM)
        } else {
            fit(&extent_points(scene, surface), views, &rects, 0.06, 10.0)
        };
        for ((panel, view), ((x, y), px)) in panels.into_iter().zip(views).zip(ranges.into_iter().zip(rects)) {
            out.push((panel, PanelLayout { view: *view, close_up, x, y, px }));
        }
    }
    Ok((out, legend))
}

/// The panel layouts of `scene` on a root of `size` pixels (for the tests' pixel checks).
#[cfg(test)]
pub(super) fn panel_layouts(scene: &SpatialScene, size: (u32, u32)) -> Vec<PanelLayout> {
    let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
    let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
    let _ = super::ensure_font();
    let surface = Surface::new(&scene.object_triangles);
    layout(&root, scene, &surface).map(|(p, _)| p.into_iter().map(|(_, l)| l).collect()).unwrap_or_default()
}

/// A solid, drawn in painter's order.
enum Solid {
    /// A shaded object triangle, with its crease edges.
    Triangle { pts: [(f64, f64); 3], fill: RGBColor, creases: [bool; 3] },
    /// A finger link.
    Link { a: (f64, f64), b: (f64, f64) },
    /// A joint dot (`base`: the finger's first joint, filled).
    Joint { at: (f64, f64), base: bool },
    /// A fingertip sphere (radius in pixels) or, radius 0, a point tip.
    Tip { at: (f64, f64), radius_px: f64 },
}

/// Base colour of the object's faces, shaded by the light's incidence.
const OBJECT_BASE: (f64, f64, f64) = (150.0, 186.0, 226.0);

/// Flat shading: ambient plus Lambert's diffuse term for a light over the viewer's left shoulder.
fn shade(view: &View, n: &Vector3<f64>) -> RGBColor {
    let light = (view.toward_viewer + 0.6 * view.up - 0.4 * view.right).normalize();
    let k = 0.5 + 0.5 * n.dot(&light).max(0.0);
    let c = |v: f64| (v * k).round().clamp(0.0, 255.0) as u8;
    RGBColor(c(OBJECT_BASE.0), c(OBJECT_BASE.1), c(OBJECT_BASE.2))
}

/// The solids of a view, farthest first.
fn solids(scene: &SpatialScene, surface: &Surface, view: &View, mm_per_px: f64) -> Vec<Solid> {
    let to2 = |p: &Vector3<f64>| {
        let [u, v] = view.project(p);
        (MM * u, MM * v)
    };
    let mut items: Vec<(f64, Solid)> = Vec::new();
    for ((t, n), creases) in surface.triangles.iter().zip(&surface.normals).zip(&surface.creases) {
        if !view.faces_viewer(t) {
            continue;
        }
        let depth = (view.depth(&t[0]) + view.depth(&t[1]) + view.depth(&t[2])) / 3.0;
        let pts = [to2(&t[0]), to2(&t[1]), to2(&t[2])];
        items.push((depth, Solid::Triangle { pts, fill: shade(view, n), creases: *creases }));
    }
    for f in &scene.fingers {
        let pts: Vec<Option<Vector3<f64>>> = f.points.iter().map(|p| Some(v3(p)).filter(finite3)).collect();
        let mut link_depth = vec![f64::NEG_INFINITY; pts.len()];
        for (i, pair) in pts.windows(2).enumerate() {
            if let [Some(a), Some(b)] = pair {
                let d = 0.5 * (view.depth(a) + view.depth(b));
                items.push((d, Solid::Link { a: to2(a), b: to2(b) }));
                link_depth[i] = link_depth[i].max(d);
                link_depth[i + 1] = link_depth[i + 1].max(d);
            }
        }
        // Joints and the tip over the links that meet there.
        let last = pts.len().saturating_sub(1);
        for (i, p) in pts.iter().enumerate() {
            let Some(p) = p else { continue };
            let depth = view.depth(p).max(link_depth[i]) + 1e-9;
            if i == last {
                let r = util::positive_or(f.tip_radius_m, 0.0);
                items.push((depth + r, Solid::Tip { at: to2(p), radius_px: MM * r / mm_per_px }));
            } else {
                items.push((depth, Solid::Joint { at: to2(p), base: i == 0 }));
            }
        }
    }
    // Stable: ties keep the order above (triangles, then links, then joints).
    items.sort_by(|a, b| a.0.total_cmp(&b.0));
    items.into_iter().map(|(_, s)| s).collect()
}

/// Colour of singular arrow `k` of `d`: σ1 blue, σ_d magenta, between them green.
fn singular_color(k: usize, d: usize) -> RGBColor {
    if k == 0 {
        util::SV_MAX
    } else if k + 1 == d {
        util::SV_MIN
    } else {
        util::ELLIPSE_PRED
    }
}

const TIP_FILL: RGBColor = RGBColor(232, 226, 214);

/// The part of the segment `a`-`b` inside the rectangle `x` x `y` (Liang-Barsky), or `None`.
/// Plotters moves points outside a chart onto its border, so a finger link leaving a close-up
/// panel is cut at the border instead.
fn clip_segment(a: (f64, f64), b: (f64, f64), x: &Range<f64>, y: &Range<f64>) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [(-dx, a.0 - x.start), (dx, x.end - a.0), (-dy, a.1 - y.start), (dy, y.end - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some(((a.0 + t0 * dx, a.1 + t0 * dy), (a.0 + t1 * dx, a.1 + t1 * dy)))
}

fn draw_solid<DB: DrawingBackend>(
    chart: &mut Chart2<'_, DB>,
    s: &Solid,
    x: &Range<f64>,
    y: &Range<f64>,
) -> Result<(), FigureError> {
    let area = chart.plotting_area();
    let inside = |p: &(f64, f64)| x.contains(&p.0) && y.contains(&p.1);
    match s {
        Solid::Triangle { pts, fill, creases } => {
            area.draw(&Polygon::new(pts.to_vec(), fill.filled()))?;
            // The outline in the fill colour closes the anti-aliasing seams between triangles.
            let mut ring = pts.to_vec();
            ring.push(pts[0]);
            area.draw(&PathElement::new(ring, fill.stroke_width(1)))?;
            for k in 0..3 {
                if creases[k] {
                    area.draw(&PathElement::new(vec![pts[k], pts[(k + 1) % 3]], util::OBJECT_EDGE.stroke_width(2)))?;
                }
            }
        }
        Solid::Link { a, b } => {
            if let Some((a, b)) = clip_segment(*a, *b, x, y) {
                area.draw(&PathElement::new(vec![a, b], util::LINK.stroke_width(10)))?;
            }
        }
        Solid::Joint { at, .. } | Solid::Tip { at, .. } if !inside(at) => {}
        Solid::Joint { at, base } => {
            let fill = if *base { util::LINK } else { WHITE };
            area.draw(&Circle::new(*at, 8, fill.filled()))?;
            area.draw(&Circle::new(*at, 8, util::INK.stroke_width(3)))?;
        }
        Solid::Tip { at, radius_px } => {
            if *radius_px >= 2.0 && util::ok(*radius_px) {
                let r = radius_px.min(1e5).round() as i32;
                area.draw(&Circle::new(*at, r, TIP_FILL.filled()))?;
                area.draw(&Circle::new(*at, r, util::INK.stroke_width(2)))?;
            } else {
                area.draw(&Circle::new(*at, 6, util::INK.filled()))?;
            }
        }
    }
    Ok(())
}

/// Draws one view: mesh, solids, then the annotations.
fn draw_view<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    layout: &PanelLayout,
    scene: &SpatialScene,
    surface: &Surface,
) -> Result<(), FigureError> {
    let view = &layout.view;
    let mut chart = panel_chart(panel, &caption(view, layout.close_up), layout.x.clone(), layout.y.clone())?;
    util::draw_mesh(&mut chart, view.x_label, view.y_label)?;
    let (cols, _) = &layout.px;
    let mm_per_px = (layout.x.end - layout.x.start) / span_px(cols);
    for s in solids(scene, surface, view, mm_per_px) {
        draw_solid(&mut chart, &s, &layout.x, &layout.y)?;
    }
    let to2 = |p: &Vector3<f64>| {
        let [u, v] = view.project(p);
        (MM * u, MM * v)
    };

    // Friction cones: a translucent rim disc, the rim and six generators.
    let cone_len = util::positive_or(scene.cone_length_m, 0.0);
    for c in &scene.contacts {
        let Some((rim, gens)) = cone_points(c, cone_len) else { continue };
        let apex = to2(&v3(&c.point));
        let ring: Vec<(f64, f64)> = rim.iter().map(to2).collect();
        chart.plotting_area().draw(&Polygon::new(ring.clone(), util::CONE.mix(0.22).filled()))?;
        chart.plotting_area().draw(&PathElement::new(ring, util::CONE.stroke_width(2)))?;
        for g in &gens {
            chart.plotting_area().draw(&PathElement::new(vec![apex, to2(g)], util::CONE.stroke_width(2)))?;
        }
    }
    for c in &scene.contacts {
        let p = v3(&c.point);
        if finite3(&p) {
            chart.plotting_area().draw(&Circle::new(to2(&p), 7, util::CONTACT.filled()))?;
        }
    }

    let task = v3(&scene.task_point);
    if finite3(&task) {
        let len = MM * util::positive_or(scene.arrow_length_m, 0.0);
        let t2 = to2(&task);
        for a in scene.precision_axes.iter().filter_map(|a| unit3(&v3(a))) {
            let ends = [
                to2(&(task + PRECISION_AXIS_FRACTION * len / MM * a)),
                to2(&(task - PRECISION_AXIS_FRACTION * len / MM * a)),
            ];
            chart.plotting_area().draw(&plotters::element::DashedPathElement::new(
                ends.to_vec(),
                12,
                8,
                util::TASK_FRAME.stroke_width(3),
            ))?;
        }
        let d = scene.singular.len();
        for (k, s) in scene.singular.iter().enumerate() {
            let Some(dir) = unit3(&v3(&s.direction)) else { continue };
            let end = to2(&(task + relative(s) * len / MM * dir));
            let (du, dv) = (end.0 - t2.0, end.1 - t2.1);
            let projected = du.hypot(dv);
            let color = singular_color(k, d);
            let width = if k == 0 { 6 } else { 4 };
            // An arrow seen end-on (shorter than 4 px) is drawn as a ring around the task point.
            if projected > 4.0 * mm_per_px {
                util::draw_arrow(
                    &mut chart,
                    [t2.0, t2.1],
                    [du, dv],
                    projected,
                    mm_per_px,
                    color,
                    width,
                    k + 1 == d && d > 1,
                )?;
                let at = (end.0 + 24.0 * mm_per_px * du / projected, end.1 + 24.0 * mm_per_px * dv / projected);
                let style = util::font(util::LEGEND_FONT).color(&color).pos(Pos::new(HPos::Center, VPos::Center));
                chart.draw_series(std::iter::once(Text::new(format!("σ{}", k + 1), at, style)))?;
            } else if relative(s) > 0.0 {
                chart.plotting_area().draw(&Circle::new(t2, 12 + 4 * k as i32, color.stroke_width(2)))?;
            }
        }
        chart.plotting_area().draw(&Circle::new(t2, 6, util::INK.filled()))?;
    }

    if view.name.starts_with("oblique") {
        draw_triad(&chart, view)?;
    }
    Ok(())
}

/// The hand frame's axes as a small labelled triad in the lower left corner of an oblique view.
fn draw_triad<DB: DrawingBackend>(chart: &Chart2<'_, DB>, view: &View) -> Result<(), FigureError> {
    let area = chart.plotting_area();
    let (cols, rows) = area.get_pixel_range();
    // Pixel coordinates relative to the plotting area's own origin.
    let o = (64, rows.end - rows.start - 64);
    let _ = cols;
    let axes =
        [(Vector3::x(), util::AXIS_X, "x"), (Vector3::y(), util::AXIS_Y, "y"), (Vector3::z(), util::SV_MAX, "z")];
    let root = area.strip_coord_spec();
    for (a, color, name) in axes {
        let [u, v] = view.project(&a);
        let end = (o.0 + (44.0 * u).round() as i32, o.1 - (44.0 * v).round() as i32);
        root.draw(&PathElement::new(vec![o, end], color.stroke_width(3)))?;
        let label = (o.0 + (62.0 * u).round() as i32, o.1 - (62.0 * v).round() as i32);
        let style = util::font(util::LEGEND_FONT).color(&color).pos(Pos::new(HPos::Center, VPos::Center));
        root.draw(&Text::new(name.to_string(), label, style))?;
    }
    Ok(())
}

/// Four significant digits, in scientific notation outside [1e-3, 1e5).
fn significant(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() {
        "not finite".to_string()
    } else if a > 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.3e}")
    } else {
        let decimals = if a == 0.0 { 0 } else { (3 - a.log10().floor() as i32).max(0) as usize };
        format!("{v:.decimals$}")
    }
}

impl Figure for SpatialScene {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let surface = Surface::new(&self.object_triangles);
        let (panels, legend_area) = layout(root, self, &surface)?;
        for (panel, layout) in &panels {
            draw_view(panel, layout, self, &surface)?;
        }

        let mut legend = vec![
            (Mark::Link, "finger links, joints"),
            (Mark::Patch { fill: util::OBJECT_FILL.to_rgba(), edge: util::OBJECT_EDGE }, "object"),
            (Mark::Dot { color: util::CONTACT }, "contact point"),
            (Mark::Patch { fill: util::CONE.mix(0.22), edge: util::CONE }, "friction cone"),
        ];
        let labels: Vec<String> = (0..self.singular.len()).map(|k| format!("σ{} singular vector", k + 1)).collect();
        let d = self.singular.len();
        for (k, label) in labels.iter().enumerate() {
            let (width, dashed) = if k == 0 { (6, false) } else { (4, k + 1 == d) };
            legend.push((Mark::Line { color: singular_color(k, d), width, dashed }, label.as_str()));
        }
        match self.precision_axes.len() {
            0 => {}
            1 => legend.push((Mark::Line { color: util::TASK_FRAME, width: 3, dashed: true }, "precision axis")),
            _ => legend.push((Mark::Line { color: util::TASK_FRAME, width: 3, dashed: true }, "precision plane axes")),
        }
        legend.push((Mark::Dot { color: util::INK }, "task point"));
        let y = util::draw_legend(&legend_area, 24, &legend)?;

        let mut notes = vec![
            "hand frame, mm; equal aspect;".to_string(),
            "one scale in the scene views,".to_string(),
            "another in the close-ups".to_string(),
        ];
        if let Some(c) = self.condition_number.filter(|c| c.is_finite()) {
            notes.push(format!("c = {c:.3} (eq. 13)"));
        }
        if !self.singular.is_empty() {
            notes.push("arrow = σk / σ1:".to_string());
            for (k, s) in self.singular.iter().enumerate() {
                notes.push(format!("  σ{} = {} ({:.3})", k + 1, significant(s.value), relative(s)));
            }
        }
        if let Some(mu) = self.contacts.first().map(|c| c.mu).filter(|m| m.is_finite()) {
            notes.push(format!("mu = {mu}; cone half-angle"));
            notes.push(format!("  atan(mu) = {:.1} deg", mu.atan().to_degrees()));
        }
        let drawn = surface.triangles.len();
        if drawn == surface.given {
            notes.push(format!("{drawn} object triangles"));
        } else {
            notes.push(format!("{} triangles, drawn as {drawn}", surface.given));
            notes.push("(vertex clustering)".to_string());
        }
        notes.extend(self.notes.iter().cloned());
        util::draw_notes(&legend_area, y + 16, &notes)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 12 outward triangles of the cube [-h, h]^3 about `c`.
    pub(crate) fn cube(c: [f64; 3], h: f64) -> Vec<[[f64; 3]; 3]> {
        let mut out = Vec::new();
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let corner = |a: f64, b: f64| {
                    let mut p = c;
                    p[axis] += sign * h;
                    p[u] += a * h;
                    p[v] += b * h;
                    p
                };
                // Counter-clockwise seen from outside: (u, v, axis) is right-handed, so the
                // order (-,-), (+,-), (+,+) is anticlockwise for the + face and reversed for -.
                let quad = [corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0)];
                let quad = if sign > 0.0 { quad } else { [quad[0], quad[3], quad[2], quad[1]] };
                out.push([quad[0], quad[1], quad[2]]);
                out.push([quad[0], quad[2], quad[3]]);
            }
        }
        out
    }

    fn tri(t: &[[f64; 3]; 3]) -> [Vector3<f64>; 3] {
        [v3(&t[0]), v3(&t[1]), v3(&t[2])]
    }

    #[test]
    fn views_are_right_handed_orthonormal_and_project_the_hand_axes() {
        for v in View::standard() {
            assert!((v.right.norm() - 1.0).abs() < 1e-15 && (v.up.norm() - 1.0).abs() < 1e-15, "{v:?}");
            assert!(v.right.dot(&v.up).abs() < 1e-15, "{v:?}");
            assert!((v.right.cross(&v.up) - v.toward_viewer).norm() < 1e-15, "{v:?}");
        }
        let p = Vector3::new(0.01, 0.02, 0.03);
        assert_eq!(View::front().project(&p), [0.01, 0.03]);
        assert_eq!(View::side().project(&p), [0.02, 0.03]);
        assert_eq!(View::top().project(&p), [0.01, 0.02]);
        // A point on the hand's z axis is on the vertical axis of front and side views, at the
        // origin of the top view, and straight above the origin in the oblique view (z is up).
        let z = Vector3::new(0.0, 0.0, 0.05);
        assert_eq!(View::front().project(&z), [0.0, 0.05]);
        assert_eq!(View::side().project(&z), [0.0, 0.05]);
        assert_eq!(View::top().project(&z), [0.0, 0.0]);
        let ob = View::oblique(OBLIQUE_AZIMUTH_RAD, OBLIQUE_ELEVATION_RAD).project(&z);
        assert!(ob[0].abs() < 1e-15 && (ob[1] - 0.05 * OBLIQUE_ELEVATION_RAD.cos()).abs() < 1e-15, "{ob:?}");
        // The oblique viewer sits at the stated azimuth and elevation.
        let t = View::oblique(0.3, 0.2).toward_viewer;
        assert!((t.z - 0.2f64.sin()).abs() < 1e-15 && (t.y.atan2(t.x) - 0.3).abs() < 1e-12, "{t}");
    }

    #[test]
    fn back_face_culling_keeps_the_faces_toward_the_viewer() {
        let c = cube([0.01, -0.02, 0.03], 0.02);
        for (i, view) in View::standard().into_iter().enumerate() {
            let kept: Vec<usize> = (0..c.len()).filter(|&k| view.faces_viewer(&tri(&c[k]))).collect();
            // An axis view sees one face (two triangles); the oblique view sees three.
            let expected = if i < 3 { 2 } else { 6 };
            assert_eq!(kept.len(), expected, "{}: {kept:?}", view.name);
            for k in kept {
                // The kept face is the one whose centre is toward the viewer from the cube's centre.
                let t = tri(&c[k]);
                let centre = (t[0] + t[1] + t[2]) / 3.0 - Vector3::new(0.01, -0.02, 0.03);
                let outward = centre.iter().map(|x| if x.abs() > 0.0199 * 2.0 / 3.0 { x.signum() } else { 0.0 });
                let outward = Vector3::from_iterator(outward);
                assert!(outward.dot(&view.toward_viewer) > 0.0, "{}: face {k} {outward}", view.name);
            }
        }
    }

    #[test]
    fn a_planar_face_is_not_a_crease_and_the_cube_edges_are() {
        let s = Surface::new(&cube([0.0; 3], 0.01));
        // 12 cube edges, each shared by two triangles, each drawn from both: 24 crease flags; the
        // six face diagonals are not creases.
        let flags: usize = s.creases.iter().map(|c| c.iter().filter(|b| **b).count()).sum();
        assert_eq!(flags, 24);
    }

    #[test]
    fn vertex_clustering_keeps_a_coarse_surface_and_its_orientation() {
        // A finely split cube face set: every triangle of the cube split into 4^4 pieces.
        let mut tris: Vec<[Vector3<f64>; 3]> = cube([0.0; 3], 0.01).iter().map(tri).collect();
        for _ in 0..4 {
            tris = tris
                .iter()
                .flat_map(|t| {
                    let m = [(t[0] + t[1]) / 2.0, (t[1] + t[2]) / 2.0, (t[2] + t[0]) / 2.0];
                    [[t[0], m[0], m[2]], [m[0], t[1], m[1]], [m[2], m[1], t[2]], [m[0], m[1], m[2]]]
                })
                .collect();
        }
        assert_eq!(tris.len(), 12 * 256);
        let coarse = cluster_triangles(&tris, 0.02 / 4.0);
        assert!(coarse.len() < tris.len() / 4 && !coarse.is_empty(), "{}", coarse.len());
        // Every kept triangle still faces outward (its normal points away from the centre).
        for t in &coarse {
            let n = (t[1] - t[0]).cross(&(t[2] - t[0]));
            assert!(n.dot(&((t[0] + t[1] + t[2]) / 3.0)) > 0.0, "{t:?}");
        }
        // Idempotent on its own output at the same cell size.
        assert_eq!(cluster_triangles(&coarse, 0.02 / 4.0).len(), coarse.len());
    }

    fn decode(path: &Path, size: (u32, u32)) -> image::RgbImage {
        let bytes = std::fs::read(path).expect("png readable");
        let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png).expect("decodes").to_rgb8();
        assert_eq!(img.dimensions(), size);
        img
    }

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("dynshape-spatial-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn known_points_land_on_the_predicted_pixels_with_one_scale_and_equal_aspect() {
        let points = [[0.01, 0.02, 0.03], [-0.02, 0.0, 0.05]];
        let scene = SpatialScene {
            title: "two contacts".into(),
            contacts: points
                .iter()
                .map(|p| ContactMark3 { point: *p, inward_normal: [0.0, 0.0, 1.0], mu: 0.5 })
                .collect(),
            task_point: [f64::NAN; 3],
            ..SpatialScene::default()
        };
        let dir = temp_dir("pixels");
        let paths = spatial_grasp_figure(&scene, &dir, "two").unwrap();
        let img = decode(&paths.png, SPATIAL_FIGURE_SIZE_PX);
        let svg = std::fs::read_to_string(&paths.svg).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(svg.contains("front: x-z") && svg.contains("oblique"), "captions");
        let layouts = panel_layouts(&scene, SPATIAL_FIGURE_SIZE_PX);
        assert_eq!(layouts.len(), 6);
        assert_eq!(layouts.iter().filter(|l| l.close_up).count(), 2);
        let layouts: Vec<PanelLayout> = layouts.into_iter().filter(|l| !l.close_up).collect();
        let scale = |l: &PanelLayout| {
            let (c, r) = &l.px;
            ((l.x.end - l.x.start) / span_px(c), (l.y.end - l.y.start) / span_px(r))
        };
        let (s0, _) = scale(&layouts[0]);
        for l in &layouts {
            let (sx, sy) = scale(l);
            assert!((sx - sy).abs() < 1e-9 * sx && (sx - s0).abs() < 1e-9 * s0, "{}: {sx} {sy} {s0}", l.view.name);
        }
        let c = util::CONTACT;
        for l in &layouts {
            let (cols, rows) = &l.px;
            for p in &points {
                let (px, py) = l.pixel(&v3(p));
                // The contact dot (radius 7 px) is centred there: the centroid of its colour within
                // 10 px is the predicted pixel.
                let (mut n, mut sx, mut sy) = (0.0, 0.0, 0.0);
                for y in (py as i32 - 10)..=(py as i32 + 10) {
                    for x in (px as i32 - 10)..=(px as i32 + 10) {
                        let inside = cols.contains(&x) && rows.contains(&y);
                        if inside && img.get_pixel(x as u32, y as u32).0 == [c.0, c.1, c.2] {
                            n += 1.0;
                            sx += f64::from(x);
                            sy += f64::from(y);
                        }
                    }
                }
                assert!(n > 50.0, "{}: no dot at ({px}, {py})", l.view.name);
                assert!(
                    (sx / n - px).abs() < 1.5 && (sy / n - py).abs() < 1.5,
                    "{}: {} {} vs {px} {py}",
                    l.view.name,
                    sx / n,
                    sy / n
                );
            }
        }
        // In the top view the two points are 30 mm apart in x and 20 mm in y on screen.
        let top = &layouts[2];
        let (a, b) = (top.pixel(&v3(&points[0])), top.pixel(&v3(&points[1])));
        let (sx, _) = scale(top);
        assert!(((a.0 - b.0) * sx - 30.0).abs() < 1e-9 && ((b.1 - a.1) * sx - 20.0).abs() < 1e-9, "{a:?} {b:?}");
    }

    #[test]
    fn a_full_scene_and_a_large_mesh_are_drawn_within_the_triangle_budget() {
        // A sphere of about 16k triangles (the YCB scans' size) around a finger with a tip sphere.
        let (n_lat, n_lon) = (64usize, 128usize);
        let r = 0.03;
        let at = |i: usize, j: usize| {
            let (th, ph) =
                (std::f64::consts::PI * i as f64 / n_lat as f64, std::f64::consts::TAU * j as f64 / n_lon as f64);
            [r * th.sin() * ph.cos(), r * th.sin() * ph.sin(), 0.1 + r * th.cos()]
        };
        let mut tris = Vec::new();
        for i in 0..n_lat {
            for j in 0..n_lon {
                let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                if i > 0 {
                    tris.push([a, b, d]);
                }
                if i + 1 < n_lat {
                    tris.push([b, c, d]);
                }
            }
        }
        assert!(tris.len() > 16_000, "{}", tris.len());
        let scene = SpatialScene {
            title: "sphere".into(),
            condition_number: Some(3.0),
            fingers: vec![FingerDrawing {
                points: vec![[0.05, 0.0, 0.0], [0.05, 0.0, 0.06], [0.038, 0.0, 0.1]],
                tip_radius_m: 0.008,
            }],
            object_triangles: tris.clone(),
            contacts: vec![ContactMark3 { point: [0.03, 0.0, 0.1], inward_normal: [-1.0, 0.0, 0.0], mu: 0.6 }],
            cone_length_m: 0.01,
            task_point: [0.0, 0.0, 0.13],
            singular: (0..3)
                .map(|k| {
                    let mut direction = [0.0; 3];
                    direction[k] = 1.0;
                    SingularArrow { direction, relative_value: 1.0 / (k + 1) as f64, value: 1.0 }
                })
                .collect(),
            precision_axes: vec![[0.0, 0.0, 1.0]],
            arrow_length_m: 0.03,
            notes: vec![],
        };
        // All of them would face some viewer: simplified to the budget, every kept one outward.
        let surface = Surface::new(&scene.object_triangles);
        assert_eq!(surface.given, tris.len());
        assert!(
            surface.triangles.len() / 2 <= MAX_DRAWN_TRIANGLES && surface.triangles.len() > 1000,
            "{}",
            surface.triangles.len()
        );
        for t in &surface.triangles {
            let n = (t[1] - t[0]).cross(&(t[2] - t[0]));
            assert!(n.dot(&((t[0] + t[1] + t[2]) / 3.0 - Vector3::new(0.0, 0.0, 0.1))) > 0.0);
        }
        let dir = temp_dir("sphere");
        let start = std::time::Instant::now();
        let paths = spatial_grasp_figure(&scene, &dir, "sphere").unwrap();
        let elapsed = start.elapsed().as_secs_f64();
        let img = decode(&paths.png, SPATIAL_FIGURE_SIZE_PX);
        let svg_bytes = std::fs::metadata(&paths.svg).unwrap().len();
        if std::env::var_os("DYNSHAPE_KEEP_FIGURES").is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        }
        eprintln!("16k-triangle sphere: {elapsed:.2} s, SVG {svg_bytes} bytes");
        assert!(svg_bytes < 12_000_000, "{svg_bytes}");
        // Shaded object pixels: the sphere covers a large part of every panel.
        let shaded = img.pixels().filter(|p| i32::from(p.0[2]) > i32::from(p.0[0]) + 40).count();
        assert!(shaded > 50_000, "{shaded}");
    }

    #[test]
    fn a_link_leaving_a_panel_is_cut_at_its_border() {
        let (x, y) = (0.0..10.0, 0.0..10.0);
        assert_eq!(clip_segment((5.0, 5.0), (15.0, 5.0), &x, &y), Some(((5.0, 5.0), (10.0, 5.0))));
        assert_eq!(clip_segment((-10.0, 5.0), (20.0, 5.0), &x, &y), Some(((0.0, 5.0), (10.0, 5.0))));
        assert_eq!(clip_segment((1.0, 1.0), (2.0, 3.0), &x, &y), Some(((1.0, 1.0), (2.0, 3.0))));
        assert_eq!(clip_segment((-1.0, 20.0), (20.0, 20.0), &x, &y), None);
        assert_eq!(clip_segment((-5.0, 5.0), (5.0, 15.0), &x, &y), Some(((0.0, 10.0), (0.0, 10.0))));
    }

    #[test]
    fn the_close_ups_frame_the_object_and_contacts_much_tighter_than_the_scene() {
        // A 16 mm cube held by two 300 mm fingers whose bases are 300 mm apart.
        let centre = [0.0, 0.0, 0.3];
        let contacts = vec![
            ContactMark3 { point: [0.008, 0.0, 0.3], inward_normal: [-1.0, 0.0, 0.0], mu: 0.8 },
            ContactMark3 { point: [-0.008, 0.002, 0.301], inward_normal: [1.0, 0.0, 0.0], mu: 0.8 },
        ];
        let fingers = [-1.0, 1.0]
            .map(|s: f64| FingerDrawing {
                points: vec![[0.15 * s, 0.0, 0.0], [0.15 * s, 0.0, 0.15], [0.013 * s, 0.0, 0.3]],
                tip_radius_m: 0.005,
            })
            .to_vec();
        let scene = SpatialScene {
            title: "small cube".into(),
            fingers,
            object_triangles: cube(centre, 0.008),
            contacts: contacts.clone(),
            cone_length_m: 0.012,
            task_point: centre,
            ..SpatialScene::default()
        };
        let layouts = panel_layouts(&scene, SPATIAL_FIGURE_SIZE_PX);
        let (close, whole): (Vec<_>, Vec<_>) = layouts.into_iter().partition(|l| l.close_up);
        assert_eq!((close.len(), whole.len()), (2, 4));
        assert_eq!(close.iter().map(|l| l.view.name).collect::<Vec<_>>(), [whole[3].view.name, whole[0].view.name]);
        let mm_per_px = |l: &PanelLayout| (l.x.end - l.x.start) / span_px(&l.px.0);
        let mut corners = Vec::new();
        for i in 0..8 {
            let c = |k: usize| centre[k] + if i >> k & 1 == 1 { 0.008 } else { -0.008 };
            corners.push(Vector3::new(c(0), c(1), c(2)));
        }
        for l in &close {
            // Every contact and every corner of the object's bounding box is inside the frame.
            for p in contacts.iter().map(|c| v3(&c.point)).chain(corners.iter().copied()) {
                let [u, v] = l.view.project(&p);
                assert!(l.x.contains(&(MM * u)) && l.y.contains(&(MM * v)), "{}: {p} outside", l.view.name);
            }
            // The frame is the object's size plus a margin, not the hand's: more than 5 times finer.
            let side = (l.x.end - l.x.start).max(l.y.end - l.y.start);
            assert!(side < 60.0, "{}: {side} mm", l.view.name);
            assert!(mm_per_px(l) * 5.0 < mm_per_px(&whole[0]), "{} vs {}", mm_per_px(l), mm_per_px(&whole[0]));
            // Equal aspect in the close-ups too, one scale for both.
            let sy = (l.y.end - l.y.start) / span_px(&l.px.1);
            assert!((sy - mm_per_px(l)).abs() < 1e-9 * sy && (mm_per_px(l) - mm_per_px(&close[0])).abs() < 1e-9 * sy);
        }
        // The figure names its close-ups.
        let dir = temp_dir("close-up");
        let paths = spatial_grasp_figure(&scene, &dir, "cube").unwrap();
        let svg = std::fs::read_to_string(&paths.svg).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(svg.contains("close-up, oblique") && svg.contains("close-up, front"));
    }

    #[test]
    fn empty_and_non_finite_scenes_are_drawn_without_panicking() {
        let dir = temp_dir("degenerate");
        let nan = [f64::NAN; 3];
        let scenes = [
            SpatialScene::default(),
            SpatialScene {
                title: "non-finite".into(),
                condition_number: Some(f64::INFINITY),
                fingers: vec![
                    FingerDrawing { points: vec![nan, [0.0, 0.0, 0.0], [0.0, 0.0, 0.05]], tip_radius_m: f64::NAN },
                    FingerDrawing { points: vec![[0.01, 0.0, 0.0], [0.01, 0.0, 0.02]], tip_radius_m: 1e12 },
                ],
                object_triangles: vec![[nan, [0.0; 3], [0.01, 0.0, 0.0]], [[0.0; 3], [0.0; 3], [0.0; 3]]],
                contacts: vec![ContactMark3 { point: nan, inward_normal: nan, mu: -1.0 }],
                cone_length_m: f64::NAN,
                task_point: [0.0, 0.0, 0.03],
                singular: vec![SingularArrow { direction: nan, relative_value: f64::NAN, value: f64::NAN }],
                precision_axes: vec![[0.0; 3], [f64::NAN; 3]],
                arrow_length_m: -1.0,
                notes: vec!["a note".into()],
            },
        ];
        for (k, scene) in scenes.iter().enumerate() {
            let paths = spatial_grasp_figure(scene, &dir, &format!("s{k}")).unwrap();
            decode(&paths.png, SPATIAL_FIGURE_SIZE_PX);
            let svg = std::fs::read_to_string(&paths.svg).unwrap();
            if let Some(at) = svg.find("NaN") {
                eprintln!("{}", &svg[at.saturating_sub(200)..(at + 50).min(svg.len())]);
            }
            assert!(!svg.contains("NaN") && svg.trim_end().ends_with("</svg>"), "scene {k}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_friction_cone_has_half_angle_atan_mu_about_the_inward_normal() {
        let c = ContactMark3 { point: [0.01, 0.0, 0.02], inward_normal: [0.0, 0.0, -2.0], mu: 0.5 };
        let (rim, gens) = cone_points(&c, 0.01).expect("drawable");
        let apex = v3(&c.point);
        for p in rim.iter().chain(&gens) {
            let d = p - apex;
            assert!((d.norm() - 0.01).abs() < 1e-15);
            let angle = d.angle(&Vector3::new(0.0, 0.0, -1.0));
            assert!((angle - 0.5f64.atan()).abs() < 1e-12, "{angle}");
        }
        assert!(cone_points(&ContactMark3 { mu: f64::NAN, ..c.clone() }, 0.01).is_none());
        assert!(cone_points(&ContactMark3 { inward_normal: [0.0; 3], ..c }, 0.01).is_none());
    }
}
