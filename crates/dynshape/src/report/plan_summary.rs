//! The readable summary of a plan (`dynshape plan`), planar or 3-D, and of its continuous
//! refinement.

use std::fmt::{self, Display, Formatter};

use super::provenance::PROGRAM;
use super::summary::AnalysisSummary;
use crate::analysis::Analysis;
use crate::planner::planar::refine::Refinement;
use crate::planner::planar::{GraspSolution, Plan};
use crate::planner::spatial::SpatialPlan;

/// The `x/mm y/mm phi/rad (face, s/mm) (face, s/mm)` columns of a grasp row: `d` decimals of a
/// millimetre, `d + 2` of a radian.
fn pose_and_contacts(g: &GraspSolution, d: usize) -> String {
    let (p, c) = (&g.object_pose, &g.contacts);
    let (pd, w, gap) = (d + 2, 4 + d, " ".repeat(14 - d));
    format!(
        "{:>6.d$} {:>6.d$} {:>8.pd$}  ({}, {:>w$.d$}){gap}({}, {:>w$.d$})",
        p.x * 1e3,
        p.y * 1e3,
        p.phi,
        c[0].face,
        c[0].s * 1e3,
        c[1].face,
        c[1].s * 1e3
    )
}

/// The plan a [`PlanSummary`] shows: the planar planner's or the 3-D planner's.
#[derive(Debug, Clone, Copy)]
pub enum PlanView<'a> {
    /// A plan of the planar two-finger planner ([`crate::planner::planar::plan`]).
    Planar(&'a Plan),
    /// A plan of the 3-D planner ([`crate::planner::spatial::plan_spatial`]).
    Spatial(&'a SpatialPlan),
}

/// The readable summary of a plan (`dynshape plan`): the search, the candidates left after every
/// stage, the top grasps, the best one analysed, the refinement if any, and the figures written.
#[derive(Debug, Clone, Copy)]
pub struct PlanSummary<'a> {
    /// The scenario origin.
    pub origin: &'a str,
    /// The plan.
    pub plan: PlanView<'a>,
    /// Wall-clock time of the command, s.
    pub elapsed_s: f64,
    /// Figure files written for the best grasp (none: no line).
    pub figures: &'a [String],
}

impl Display for PlanSummary<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let origin = self.origin;
        let best = match self.plan {
            PlanView::Planar(p) => {
                writeln!(f, "dynshape {} — grasp plan for {origin}", PROGRAM.version)?;
                planar_search(f, p)?;
                p.best().map(|b| (&b.grasp.analyze_overrides, &b.grasp.analysis))
            }
            PlanView::Spatial(p) => {
                writeln!(f, "dynshape {} — 3-D grasp plan for {origin}", PROGRAM.version)?;
                spatial_search(f, p)?;
                p.best().map(|b| (&b.analyze_overrides, &b.analysis))
            }
        };
        match best {
            None => {
                writeln!(f, "  no grasp passes every stage: see the counts above for where the candidates fell out")?
            }
            Some((overrides, analysis)) => {
                match self.plan {
                    PlanView::Planar(p) => {
                        planar_top(f, p)?;
                        let top = p.top.iter().map(|g| (g.rank, g.grasp.condition_number, &g.grasp.analysis));
                        metrics_table(f, "rank", top)?;
                    }
                    PlanView::Spatial(p) => {
                        spatial_top(f, p)?;
                        metrics_table(f, "rank", p.top.iter().map(|g| (g.rank, g.condition_number, &g.analysis)))?;
                    }
                }
                analyse_hint(f, "best grasp", overrides)?;
                write!(f, "{}", AnalysisSummary { origin: "the best grasp", analysis, elapsed_s: self.elapsed_s })?;
                match self.plan {
                    PlanView::Planar(Plan { refined: Some(r), .. }) => write!(f, "{}", RefinementSummary(r))?,
                    PlanView::Spatial(SpatialPlan { refined: Some(r), .. }) => {
                        write!(f, "{}", SpatialRefinementSummary(r))?
                    }
                    _ => {}
                }
            }
        }
        if !self.figures.is_empty() {
            writeln!(f, "  figures: {}", self.figures.join(", "))?;
        }
        Ok(())
    }
}

/// The classical metrics of a plan's grasps beside `c`, one row each (`label` names the first
/// column): the grasp matrix's smallest singular value and isotropy, the Ferrari-Canny epsilons,
/// the L1 volume, the manipulability; `-` where a metric could not be formed.
fn metrics_table<'a>(
    f: &mut Formatter<'_>,
    label: &str,
    rows: impl Iterator<Item = (usize, f64, &'a Analysis)>,
) -> fmt::Result {
    let rows: Vec<(usize, f64, &Analysis)> = rows.collect();
    let Some(w) = rows.iter().find_map(|r| r.2.wrench_space_metrics.as_ref()) else {
        return Ok(());
    };
    writeln!(
        f,
        "  classical metrics (moments / L, the largest contact distance; friction pyramids of {} edges, unit normal forces):",
        w.friction_pyramid_edges
    )?;
    writeln!(f, "  {label:>5}        c  sigma_min  isotropy   eps_L1  eps_Linf     vol_L1  manipulability")?;
    let opt = |v: Option<f64>, w: usize, d: usize| v.map_or(format!("{:>w$}", "-"), |v| format!("{v:>w$.d$}"));
    let sci = |v: Option<f64>, w: usize| v.map_or(format!("{:>w$}", "-"), |v| format!("{v:>w$.3e}"));
    for (rank, c, a) in rows {
        let g = a.grasp_matrix_metrics.as_ref();
        let ws = a.wrench_space_metrics.as_ref();
        writeln!(
            f,
            "  {rank:>5} {c:>8.4} {} {} {} {} {} {}",
            opt(g.map(|g| g.min_singular_value), 10, 4),
            opt(g.map(|g| g.isotropy), 9, 4),
            opt(ws.map(|w| w.epsilon_l1), 8, 4),
            opt(ws.map(|w| w.epsilon_linf), 9, 4),
            sci(ws.map(|w| w.volume_l1), 10),
            sci(a.manipulability.as_ref().map(|m| m.manipulability), 15),
        )?;
    }
    Ok(())
}

/// The command that analyses a grasp of the plan: `what` through its `overrides`.
fn analyse_hint(f: &mut Formatter<'_>, what: &str, overrides: &[String]) -> fmt::Result {
    writeln!(f, "  {what}, analysed: `dynshape analyze <scenario> --set '{}'`", overrides.join("' --set '"))
}

/// A table of stage counts under `title`, the names padded to `width`.
fn stage_table(f: &mut Formatter<'_>, title: &str, width: usize, rows: &[(&str, u64)]) -> fmt::Result {
    writeln!(f, "  {title}:")?;
    for (name, n) in rows {
        writeln!(f, "    {name:<width$} {n:>12}")?;
    }
    Ok(())
}

/// The planar search: the grid and the candidates left after every stage.
fn planar_search(f: &mut Formatter<'_>, p: &Plan) -> fmt::Result {
    let c = &p.counts;
    writeln!(
        f,
        "  search: {} poses x {} contact points ({} ordered pairs, {} force closure); collisions {}",
        c.poses,
        c.contact_points,
        c.pairs,
        c.pairs_force_closure,
        if c.collisions_checked { "checked" } else { "not checked (paper-literal)" }
    )?;
    stage_table(
        f,
        "candidates surviving each stage",
        36,
        &[
            ("all (poses x pairs)", c.candidates),
            ("1 force closure", c.force_closure),
            ("2 reachable", c.reachable),
            ("3 inverse kinematics", c.inverse_kinematics),
            ("4 joint limits", c.joint_limits),
            ("5 away from singularity", c.non_singular),
            ("6 no finger through object", c.object_collision_free),
            ("7 min vector along precision axis", c.precision_direction),
            ("8 fingers clear of each other", c.finger_collision_free),
            ("ranked by c", c.finger_collision_free),
        ],
    )
}

/// The planar plan's top grasps, one row each.
fn planar_top(f: &mut Formatter<'_>, p: &Plan) -> fmt::Result {
    writeln!(f, "  rank        c  angle/deg   x/mm   y/mm  phi/rad  contact 0 (face, s/mm)  contact 1")?;
    for g in &p.top {
        writeln!(
            f,
            "  {:>4} {:>8.4} {:>10.3} {}{}",
            g.rank,
            g.grasp.condition_number,
            g.grasp.angle_deg,
            pose_and_contacts(&g.grasp, 1),
            if g.grasp.analysis.feasible { "" } else { "  [analysis: infeasible]" }
        )?;
    }
    Ok(())
}

/// The 3-D search: the space, the contact sets and the candidates left after every stage, the
/// kernel's share and the timings.
fn spatial_search(f: &mut Formatter<'_>, p: &SpatialPlan) -> fmt::Result {
    let c = &p.counts;
    writeln!(
        f,
        "  search: {} poses x {} finger subset(s); {} contact candidates ({} per finger region); {} contact sets, {} force closure",
        c.poses,
        c.finger_subsets,
        c.contact_candidates,
        c.finger_region_candidates.iter().map(u64::to_string).collect::<Vec<_>>().join("/"),
        c.contact_sets,
        c.force_closure_sets
    )?;
    writeln!(
        f,
        "  space: {} candidates, {}{}; collisions {}",
        c.space,
        if c.exhaustive { "enumerated" } else { "sampled" },
        if p.stopped_by_time { ", stopped by the time budget" } else { "" },
        if c.collisions_checked { "checked" } else { "not checked" }
    )?;
    if p.interrupted {
        let g = &p.progress;
        writeln!(
            f,
            "  INTERRUPTED: {} of {} batches, {} of {} poses, {} of {} candidates done; the grasps below are the best so far",
            g.batches_done, g.batches, g.poses_done, g.poses, g.candidates_done, g.candidates
        )?;
    }
    stage_table(
        f,
        "contact sets (pose-independent)",
        40,
        &[
            ("all", c.contact_sets),
            ("distinct contacts", c.distinct_sets),
            ("pass the necessary force-closure test", c.necessary_force_closure),
            ("  accepted by the sufficient test", c.sufficient_force_closure),
            ("  decided by the cone program", c.cone_program_force_closure),
            ("force closure", c.force_closure_sets),
        ],
    )?;
    stage_table(
        f,
        "candidates surviving each stage",
        40,
        &[
            ("evaluated", c.evaluated),
            ("1 every finger within reach", c.reachable),
            ("2 inverse kinematics", c.inverse_kinematics),
            ("3 joint limits", c.joint_limits),
            ("4 away from singularity", c.non_singular),
            ("5 grasp configured, N of full rank", c.full_rank),
            ("6 precision within tolerance", c.precision_direction),
            ("7 collision free (tested in rank order)", c.collision_free),
            ("8 grip holds", c.grip_holds),
            ("reported", c.reported),
        ],
    )?;
    writeln!(
        f,
        "  criterion: {} candidates through the fast kernel ({} finger tables), {} through the general path",
        c.criterion_kernel, c.kernel_tables, c.criterion_general
    )?;
    writeln!(
        f,
        "  time: setup {:.3} s, search {:.3} s ({:.0} candidates/s), report {:.3} s",
        p.timings.setup_s, p.timings.search_s, p.timings.candidates_per_s, p.timings.report_s
    )
}

/// The 3-D plan's top grasps, one row each.
fn spatial_top(f: &mut Formatter<'_>, p: &SpatialPlan) -> fmt::Result {
    writeln!(f, "  rank        c  angle/deg  position/mm               fingers: contact (triangle)")?;
    for g in &p.top {
        let pos = g.position.map(|v| format!("{:.1}", 1e3 * v)).join(", ");
        let cs: Vec<String> = g.contacts.iter().map(|k| format!("{} ({})", k.finger, k.face)).collect();
        writeln!(f, "  {:>4} {:>8.4} {:>10.3}  [{pos}]  {}", g.rank, g.condition_number, g.angle_deg, cs.join(", "))?;
    }
    Ok(())
}

/// The table of a 3-D plan's refined grasps (part of [`PlanSummary`]).
#[derive(Debug, Clone, Copy)]
pub struct SpatialRefinementSummary<'a>(pub &'a crate::planner::spatial::SpatialRefinement);

impl Display for SpatialRefinementSummary<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let r = self.0;
        writeln!(
            f,
            "  refined continuously: {} grasps (compass search over {} variables, at most {} trial points each) in {:.3} s",
            r.grasps.len(),
            r.grasps.first().map_or(0, |g| g.variables.len()),
            r.settings.max_evaluations,
            r.time_s
        )?;
        writeln!(
            f,
            "  start  start c  refined c  gain/%  angle/deg  shift: position/mm  rotation/deg  contacts/mm     tried  accepted"
        )?;
        for g in &r.grasps {
            let pos_mm = 1e3 * g.position_shift_m.iter().map(|v| v * v).sum::<f64>().sqrt();
            let cs = g.contact_shift_m.iter().map(|v| format!("{:.2}", 1e3 * v)).collect::<Vec<_>>().join("/");
            writeln!(
                f,
                "  {:>5} {:>8.4} {:>10.4} {:>7.3} {:>10.3} {:>19.2} {:>13.2}  {cs:<14} {:>6} {:>9}{}",
                g.start_rank,
                g.start_condition_number,
                g.condition_number,
                100.0 * g.improvement,
                g.grasp.angle_deg,
                pos_mm,
                g.rotation_change_deg,
                g.counts.tried,
                g.counts.accepted,
                if g.converged { "" } else { "  [budget spent]" }
            )?;
        }
        metrics_table(f, "start", r.grasps.iter().map(|g| (g.start_rank, g.condition_number, &g.grasp.analysis)))?;
        if let Some(b) = r.best_grasp() {
            analyse_hint(f, "best refined grasp", &b.grasp.analyze_overrides)?;
        }
        Ok(())
    }
}

/// The table of a plan's refined grasps (part of [`PlanSummary`]).
#[derive(Debug, Clone, Copy)]
pub struct RefinementSummary<'a>(pub &'a Refinement);

impl Display for RefinementSummary<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let r = self.0;
        writeln!(
            f,
            "  beyond the grid: {} starts refined (pattern search, at most {} evaluations each) in {:.3} s",
            r.grasps.len(),
            r.settings.max_evaluations,
            r.time_s
        )?;
        writeln!(
            f,
            "  start   grid c  refined c  gain/%  angle/deg   x/mm   y/mm  phi/rad  contact 0 (face, s/mm)  contact 1  evals"
        )?;
        for g in &r.grasps {
            writeln!(
                f,
                "  {:>5} {:>8.4} {:>10.4} {:>7.3} {:>10.3} {} {:>6}{}{}",
                g.start_rank,
                g.grid_condition_number,
                g.grasp.condition_number,
                100.0 * g.improvement,
                g.grasp.angle_deg,
                pose_and_contacts(&g.grasp, 2),
                g.evaluations,
                if g.converged { "" } else { "  [budget spent]" },
                if g.verified { "" } else { "  [analysis disagrees]" }
            )?;
        }
        metrics_table(
            f,
            "start",
            r.grasps.iter().map(|g| (g.start_rank, g.grasp.condition_number, &g.grasp.analysis)),
        )?;
        if let Some(b) = r.best_grasp() {
            analyse_hint(f, "best refined grasp", &b.grasp.analyze_overrides)?;
        }
        Ok(())
    }
}
