//! The grasp scene (the paper's Fig. 3(a), 4(a), 7(a)).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::util::{self, Bounds, Mark};
use super::{Figure, FigureError, FigurePaths, write_figure};

/// A contact point with its friction cone.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactMark {
    /// Contact point, hand frame, m.
    pub point: [f64; 2],
    /// Inward surface normal at the contact, hand frame (the direction of a purely normal finger
    /// force on the object); any length, normalised when drawn.
    pub normal: [f64; 2],
    /// Friction coefficient `mu` (dimensionless): the cone's half-angle is `atan(mu)`.
    pub mu: f64,
}

/// A planar task frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskFrame2 {
    /// Origin, hand frame, m.
    pub origin: [f64; 2],
    /// Direction of the frame's x axis, hand frame; any length, normalised when drawn. The y axis
    /// is the x axis turned by +90 degrees (right-handed).
    pub x_axis: [f64; 2],
}

/// The task-space directions of the largest and smallest sensitivity to disturbances (the left
/// singular vectors of the output controllability matrix `N`, eq. (12)); signs are arbitrary.
#[derive(Debug, Clone, PartialEq)]
pub struct SingularDirections {
    /// Maximum singular vector, hand frame; any length, normalised when drawn.
    pub max: [f64; 2],
    /// Minimum singular vector, hand frame; any length, normalised when drawn.
    pub min: [f64; 2],
}

/// A planar grasp scene in the hand frame. All coordinates in metres.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GraspScene {
    /// Figure title, e.g. the scenario name and contact positions.
    pub title: String,
    /// Condition number `c` of eq. (13); if given and finite it is appended to the title.
    pub condition_number: Option<f64>,
    /// Each finger as a polyline of joint positions, hand frame, m: base joint, further joints,
    /// fingertip. Drawn as thick links with a circle at every joint.
    pub fingers: Vec<Vec<[f64; 2]>>,
    /// The object's outline (polygon vertices in order, not repeated at the end), hand frame, m.
    pub object: Vec<[f64; 2]>,
    /// Contacts with their friction cones.
    pub contacts: Vec<ContactMark>,
    /// Length of the friction cones' edge rays, m.
    pub cone_length_m: f64,
    /// The task point, hand frame, m: where the singular-vector arrows start.
    pub task_point: [f64; 2],
    /// The task frame, drawn as two thin labelled axis arrows.
    pub task_frame: Option<TaskFrame2>,
    /// Singular directions, drawn from the task point as arrows (maximum solid, minimum dashed).
    pub singular: Option<SingularDirections>,
    /// Length of the singular-vector arrows, m (the task-frame axes are 0.7 of it).
    pub arrow_length_m: f64,
}

/// Draws a grasp scene (Fig. 3(a)) into `<dir>/<stem>.svg` and `<dir>/<stem>.png`, with equal
/// axis scaling in metres.
pub fn grasp_figure(scene: &GraspScene, dir: &Path, stem: &str) -> Result<FigurePaths, FigureError> {
    write_figure(scene, dir, stem)
}

fn rotate(d: [f64; 2], angle: f64) -> [f64; 2] {
    let (s, c) = angle.sin_cos();
    [c * d[0] - s * d[1], s * d[0] + c * d[1]]
}

fn along(p: [f64; 2], d: [f64; 2], len: f64) -> [f64; 2] {
    [p[0] + len * d[0], p[1] + len * d[1]]
}

/// The two edge directions of a contact's friction cone, if the contact is drawable.
fn cone_edges(c: &ContactMark) -> Option<[[f64; 2]; 2]> {
    let n = util::unit(c.normal)?;
    let half = if util::ok(c.mu) && c.mu >= 0.0 { c.mu.atan() } else { return None };
    Some([rotate(n, half), rotate(n, -half)])
}

impl Figure for GraspScene {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), FigureError> {
        let title = util::title_with_c(&self.title, self.condition_number);
        let (area, panel) = util::layout(root, &title)?;
        let cone_len = util::positive_or(self.cone_length_m, 0.0);
        let arrow_len = util::positive_or(self.arrow_length_m, 0.0);
        let frame_len = 0.7 * arrow_len;

        // Extent of everything drawn.
        let mut b = Bounds::default();
        self.fingers.iter().flatten().chain(&self.object).for_each(|p| b.add(*p));
        for c in &self.contacts {
            b.add(c.point);
            if let Some(edges) = cone_edges(c) {
                edges.iter().for_each(|e| b.add(along(c.point, *e, cone_len)));
            }
        }
        if util::finite(self.task_point).is_some() {
            b.add(self.task_point);
            if let Some(sv) = &self.singular {
                for d in [sv.max, sv.min].into_iter().filter_map(util::unit) {
                    b.add(along(self.task_point, d, arrow_len));
                }
            }
        }
        if let Some((f, x)) = self.task_frame.as_ref().and_then(|f| Some((f, util::unit(f.x_axis)?))) {
            b.add(f.origin);
            b.add(along(f.origin, x, frame_len));
            b.add(along(f.origin, [-x[1], x[0]], frame_len));
        }
        let (x, y) = b.ranges(0.08, 0.01, [-0.1..0.1, -0.02..0.15]);
        let px = util::plot_px(&area)?;
        let (x, y) = util::equalize(x, y, px);
        let per_px = (x.end - x.start) / px.0;
        let mut chart = util::build_chart(&area, x, y)?;
        util::draw_mesh(&mut chart, "x [m]", "y [m]")?;

        // Object.
        let outline: Vec<(f64, f64)> = self.object.iter().filter_map(|p| util::finite(*p)).collect();
        if outline.len() >= 3 {
            chart.draw_series(std::iter::once(Polygon::new(outline.clone(), util::OBJECT_FILL.filled())))?;
            let mut closed = outline.clone();
            closed.push(outline[0]);
            chart.draw_series(std::iter::once(PathElement::new(closed, util::OBJECT_EDGE.stroke_width(3))))?;
        }

        // Friction cones (wedges with an arc), under the fingers.
        for c in &self.contacts {
            let (Some(apex), Some(edges)) = (util::finite(c.point), cone_edges(c)) else { continue };
            if cone_len <= 0.0 {
                continue;
            }
            let half = c.mu.atan();
            let Some(n) = util::unit(c.normal) else { continue };
            let mut wedge = vec![apex];
            for i in 0..=24 {
                let a = -half + 2.0 * half * f64::from(i) / 24.0;
                let p = along(c.point, rotate(n, a), cone_len);
                wedge.push((p[0], p[1]));
            }
            chart.draw_series(std::iter::once(Polygon::new(wedge, util::CONE.mix(0.35).filled())))?;
            for e in edges {
                let end = along(c.point, e, cone_len);
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![apex, (end[0], end[1])],
                    util::CONE.stroke_width(3),
                )))?;
            }
        }

        // Fingers: links, then joints (base joints filled).
        for finger in &self.fingers {
            let runs = util::finite_runs(finger);
            for run in &runs {
                chart.draw_series(std::iter::once(PathElement::new(run.clone(), util::LINK.stroke_width(10))))?;
            }
            let joints: Vec<(f64, f64)> = runs.concat();
            // Every polyline point but the fingertip is a joint.
            let n_joints = if finger.last().and_then(|p| util::finite(*p)).is_some() {
                joints.len().saturating_sub(1)
            } else {
                joints.len()
            };
            for (i, j) in joints.iter().take(n_joints).enumerate() {
                let fill = if i == 0 { util::LINK } else { WHITE };
                chart.draw_series(std::iter::once(Circle::new(*j, 9, fill.filled())))?;
                chart.draw_series(std::iter::once(Circle::new(*j, 9, util::INK.stroke_width(3))))?;
            }
        }

        // Contacts.
        let dots = self.contacts.iter().filter_map(|c| util::finite(c.point));
        chart.draw_series(dots.map(|p| Circle::new(p, 8, util::CONTACT.filled())))?;

        // Task frame.
        let mut legend = vec![
            (Mark::Link, "finger links, joints"),
            (Mark::Patch { fill: util::OBJECT_FILL.to_rgba(), edge: util::OBJECT_EDGE }, "object"),
            (Mark::Dot { color: util::CONTACT }, "contact point"),
            (Mark::Patch { fill: util::CONE.mix(0.35), edge: util::CONE }, "friction cone"),
        ];
        if let Some((f, o, xa)) =
            self.task_frame.as_ref().and_then(|f| Some((f, util::finite(f.origin)?, util::unit(f.x_axis)?)))
        {
            let ya = [-xa[1], xa[0]];
            for (d, color, name) in [(xa, util::AXIS_X, "x_T"), (ya, util::AXIS_Y, "y_T")] {
                util::draw_arrow(&mut chart, f.origin, d, frame_len, per_px, color, 2, false)?;
                let at = along(f.origin, d, frame_len + 28.0 * per_px);
                let style = util::font(util::LEGEND_FONT).color(&color).pos(Pos::new(HPos::Center, VPos::Center));
                chart.draw_series(std::iter::once(Text::new(name, (at[0], at[1]), style)))?;
            }
            chart.draw_series(std::iter::once(Circle::new(o, 5, util::INK.filled())))?;
            legend.push((Mark::Line { color: util::AXIS_X, width: 2, dashed: false }, "task frame x_T, y_T"));
        }

        // Singular vectors from the task point.
        if let Some(sv) = self.singular.as_ref().filter(|_| util::finite(self.task_point).is_some()) {
            util::draw_arrow(&mut chart, self.task_point, sv.max, arrow_len, per_px, util::SV_MAX, 6, false)?;
            util::draw_arrow(&mut chart, self.task_point, sv.min, arrow_len, per_px, util::SV_MIN, 4, true)?;
            legend.push((Mark::Line { color: util::SV_MAX, width: 6, dashed: false }, "max singular vector"));
            legend.push((Mark::Line { color: util::SV_MIN, width: 4, dashed: true }, "min singular vector"));
        }
        if let Some(p) = util::finite(self.task_point) {
            chart.draw_series(std::iter::once(Circle::new(p, 6, util::INK.filled())))?;
            legend.push((Mark::Dot { color: util::INK }, "task point"));
        }

        let y = util::draw_legend(&panel, 24, &legend)?;
        let mut notes = vec!["hand frame, metres".to_string()];
        if let Some(mu) = self.contacts.first().map(|c| c.mu).filter(|m| m.is_finite()) {
            notes.push(format!("mu = {mu}"));
        }
        util::draw_notes(&panel, y + 16, &notes)?;
        Ok(())
    }
}
