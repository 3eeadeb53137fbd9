//! What a front end shows of a result: the provenance every JSON result records, and the readable
//! text summaries of an analysis, a plan, a Monte Carlo simulation and a map. The summaries are
//! [`std::fmt::Display`] values, so a caller prints them, renders them to a `String`
//! (`to_string()`) or writes them into any [`std::fmt::Write`]; the `dynshape` command prints
//! them unchanged.

use std::fmt::{self, Display, Formatter};

use serde::Serialize;

use crate::analysis::Analysis;
use crate::planner::refine::Refinement;
use crate::planner::spatial::SpatialPlan;
use crate::planner::{GraspSolution, Plan};
use crate::scenario::{BuiltScenario, LoadedScenario, Scenario};
use crate::simulation::monte_carlo::MonteCarlo;
use crate::sweep::{MapNode, SweepAxis};

pub mod finite;

pub use finite::{NonFiniteOutput, check_finite};

/// Why a JSON result could not be assembled.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The result holds a NaN or an infinity (a bug; the CLI's exit status 70).
    #[error(transparent)]
    NonFinite(#[from] NonFiniteOutput),
    /// `serde_json` refused a value.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

/// The program that produced a result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Program {
    /// `"dynshape"`.
    pub name: &'static str,
    /// The crate version.
    pub version: &'static str,
}

/// This program.
pub const PROGRAM: Program = Program { name: "dynshape", version: env!("CARGO_PKG_VERSION") };

/// Where a result came from: the program, the scenario's origin (file path or built-in), the
/// overrides as given, and the scenario resolved with every default filled in, so that a result
/// can be reproduced from its JSON alone.
#[derive(Debug, Clone, Serialize)]
pub struct Provenance {
    /// The program and its version.
    pub program: Program,
    /// The file path or `built-in <name>`.
    pub scenario_origin: String,
    /// The `--set` overrides (and the flags that set fields), in the order given.
    pub overrides: Vec<String>,
    /// The scenario as built.
    pub scenario: Scenario,
}

impl Provenance {
    /// The provenance of a result computed on `built`, loaded as `loaded`.
    pub fn new(loaded: &LoadedScenario, built: &BuiltScenario) -> Self {
        Provenance {
            program: PROGRAM,
            scenario_origin: loaded.origin.clone(),
            overrides: loaded.overrides.clone(),
            scenario: built.resolved.clone(),
        }
    }

    /// The provenance of a plan: as [`Provenance::new`], with the `[plan]` section that ran
    /// (the defaults when the file has none) in the resolved scenario.
    pub fn for_plan(loaded: &LoadedScenario, built: &BuiltScenario) -> Self {
        let mut p = Provenance::new(loaded, built);
        p.scenario.plan = Some(loaded.scenario.plan.clone().unwrap_or_default());
        p
    }

    /// The provenance as the fields of a JSON object (`program`, `scenario_origin`, `overrides`,
    /// `scenario`), to which a result adds its own.
    ///
    /// # Errors
    /// A scenario that cannot be represented in JSON (not possible for a scenario read from TOML).
    pub fn to_json(&self) -> Result<serde_json::Map<String, serde_json::Value>, serde_json::Error> {
        match serde_json::to_value(self)? {
            serde_json::Value::Object(map) => Ok(map),
            _ => unreachable!("a struct serialises to a JSON object"),
        }
    }
}

/// The JSON results of the front ends (`dynshape analyze/simulate/map/plan --json`, and the Python
/// package's `to_dict()`): the provenance's fields and the result's own, in one object. Both front
/// ends call these, so their JSON is the same by construction.
pub mod json {
    use serde_json::{Value, json};

    use super::{Provenance, ReportError, check_finite};
    use crate::analysis::Analysis;
    use crate::planner::Plan;
    use crate::simulation::monte_carlo::MonteCarlo;
    use crate::sweep::{MapNode, SweepAxis};

    /// The provenance's fields with `fields` (a JSON object) added.
    ///
    /// # Errors
    /// A value that cannot be represented in JSON (not possible for the library's results).
    pub fn with_provenance(provenance: &Provenance, fields: Value) -> Result<Value, serde_json::Error> {
        let mut object = provenance.to_json()?;
        if let Value::Object(extra) = fields {
            object.extend(extra);
        }
        Ok(Value::Object(object))
    }

    /// `dynshape analyze --json`: the analysis's fields, the provenance's, `elapsed_s` (wall-clock
    /// time, s) and, when figures were asked for, `figures` (the files written).
    ///
    /// # Errors
    /// As [`with_provenance`]; [`ReportError::NonFinite`] when the analysis holds a NaN or an
    /// infinity (checked before the conversion, which would write it as `null`). The same holds
    /// for every result below; the provenance (the scenario as given) is not checked.
    pub fn analysis(
        provenance: &Provenance,
        analysis: &Analysis,
        elapsed_s: f64,
        figures: Option<&[String]>,
    ) -> Result<Value, ReportError> {
        check_finite("analysis", analysis)?;
        let mut v = serde_json::to_value(analysis)?;
        if let Some(obj) = v.as_object_mut() {
            obj.extend(provenance.to_json()?);
            obj.insert("elapsed_s".into(), json!(elapsed_s));
            if let Some(f) = figures {
                obj.insert("figures".into(), json!(f));
            }
        }
        Ok(v)
    }

    /// `dynshape simulate --json`: the provenance, `monte_carlo`, `figures` and `runs_index` when
    /// written, and `elapsed_s` (s).
    ///
    /// # Errors
    /// As [`with_provenance`].
    pub fn simulation(
        provenance: &Provenance,
        monte_carlo: &MonteCarlo,
        figures: Option<&[String]>,
        runs_index: Option<&str>,
        elapsed_s: f64,
    ) -> Result<Value, ReportError> {
        check_finite("simulation", monte_carlo)?;
        let mut v = with_provenance(provenance, json!({ "monte_carlo": monte_carlo }))?;
        if let Some(f) = figures {
            v["figures"] = json!(f);
        }
        if let Some(p) = runs_index {
            v["runs_index"] = json!(p);
        }
        v["elapsed_s"] = json!(elapsed_s);
        Ok(v)
    }

    /// `dynshape map --json`: the provenance, the two axes, the nodes (row-major, `y` outer),
    /// `figures` when written, and `elapsed_s` (s).
    ///
    /// # Errors
    /// As [`with_provenance`].
    pub fn map(
        provenance: &Provenance,
        axes: [&SweepAxis; 2],
        nodes: &[MapNode],
        figures: Option<&[String]>,
        elapsed_s: f64,
    ) -> Result<Value, ReportError> {
        check_finite("map", nodes)?;
        let mut v = with_provenance(provenance, json!({ "x_axis": axes[0], "y_axis": axes[1], "nodes": nodes }))?;
        if let Some(f) = figures {
            v["figures"] = json!(f);
        }
        v["elapsed_s"] = json!(elapsed_s);
        Ok(v)
    }

    /// `dynshape plan --json` of a spatial scenario (the 3-D planner,
    /// [`crate::planner::spatial::plan_spatial`]): the provenance
    /// ([`super::Provenance::for_plan`]), the best grasp, the top grasps, the stage counts,
    /// whether the time budget stopped the search, the settings, the timings, `elapsed_s` (s) and
    /// the figures written (empty when none); when a cancellation (Ctrl-C) stopped the search,
    /// `interrupted`: how far it came ([`crate::planner::spatial::SearchProgress`]: batches,
    /// poses and candidates done out of how many), the grasps and counts being those of the
    /// batches done; with `plan.refine_starts > 0`, `refined`: the continuous refinement
    /// ([`crate::planner::spatial::refine`]).
    ///
    /// # Errors
    /// As [`analysis`].
    pub fn spatial_plan(
        provenance: &Provenance,
        plan: &crate::planner::spatial::SpatialPlan,
        elapsed_s: f64,
        figures: &[String],
    ) -> Result<Value, ReportError> {
        check_finite("spatial plan", plan)?;
        let mut v = with_provenance(
            provenance,
            json!({
                "best": plan.best(),
                "top": plan.top,
                "counts": plan.counts,
                "stopped_by_time": plan.stopped_by_time,
                "settings": plan.settings,
                "timings": plan.timings,
                "elapsed_s": elapsed_s,
                "figures": figures,
            }),
        )?;
        // Only when interrupted, or asked for, so that a complete plan without refinement keeps
        // the JSON it always had.
        if plan.interrupted {
            v["interrupted"] = json!(plan.progress);
        }
        if let Some(r) = &plan.refined {
            v["refined"] = json!(r);
        }
        Ok(v)
    }

    /// `dynshape plan --json`: the provenance ([`super::Provenance::for_plan`]), the best grasp, the top
    /// grasps, the refinement, the stage counts, the settings, the timings, `elapsed_s` (s) and the
    /// figures written (empty when none).
    ///
    /// # Errors
    /// As [`with_provenance`].
    pub fn plan(
        provenance: &Provenance,
        plan: &Plan,
        elapsed_s: f64,
        figures: &[String],
    ) -> Result<Value, ReportError> {
        check_finite("plan", plan)?;
        Ok(with_provenance(
            provenance,
            json!({
                "best": plan.best(),
                "top": plan.top,
                "refined": plan.refined,
                "counts": plan.counts,
                "settings": plan.settings,
                "timings": plan.timings,
                "elapsed_s": elapsed_s,
                "figures": figures,
            }),
        )?)
    }
}

/// `v` scaled by `scale`, `prec` decimals, as `[a, b, c]`; values that round to zero print as 0,
/// not -0.
pub fn fmt_vec(v: &[f64], scale: f64, prec: usize) -> String {
    let tiny = 0.5 * 10f64.powi(-(prec as i32));
    let parts: Vec<String> =
        v.iter().map(|x| x * scale).map(|x| format!("{:.*}", prec, if x.abs() < tiny { 0.0 } else { x })).collect();
    format!("[{}]", parts.join(", "))
}

/// The readable summary of one analysis (`dynshape analyze`).
#[derive(Debug, Clone, Copy)]
pub struct AnalysisSummary<'a> {
    /// What was analysed (the scenario origin, or e.g. "the best grasp").
    pub origin: &'a str,
    /// The analysis.
    pub analysis: &'a Analysis,
    /// Wall-clock time of the command, s.
    pub elapsed_s: f64,
}

impl Display for AnalysisSummary<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let (origin, a, elapsed) = (self.origin, self.analysis, self.elapsed_s);
        writeln!(f, "dynshape {} — analysis of {origin} ({:?})", PROGRAM.version, a.dimension)?;
        writeln!(f, "  feasible:            {}", a.feasible)?;
        for r in &a.reasons {
            writeln!(f, "    - {} (field `{}`)", r.message, r.field)?;
        }
        writeln!(
            f,
            "  force closure:       {} ({}, margin {:.4})",
            a.force_closure.force_closure, a.force_closure.method, a.force_closure.margin
        )?;
        writeln!(f, "  object position:     {} m", fmt_vec(&a.object_position, 1.0, 4))?;
        writeln!(f, "  task point:          {} m", fmt_vec(&a.task_point, 1.0, 4))?;
        if let Some(q) = &a.joint_angles {
            for (i, qi) in q.iter().enumerate() {
                let deg: Vec<f64> = qi.iter().map(|x| x.to_degrees()).collect();
                writeln!(f, "  finger {i} angles:     {} rad  ({} deg)", fmt_vec(qi, 1.0, 4), fmt_vec(&deg, 1.0, 1))?;
            }
        }
        if let Some(t) = &a.joint_torques {
            for (i, ti) in t.iter().enumerate() {
                writeln!(f, "  finger {i} torques:    {} N m", fmt_vec(ti, 1.0, 4))?;
            }
        }
        for (i, c) in a.contacts.iter().enumerate() {
            let fr = c
                .friction
                .as_ref()
                .map(|fr| {
                    format!(
                        "f_n {:.3} N, |f_t| {:.3} N, margin {:.3} N",
                        fr.normal_force_n, fr.tangential_force_n, fr.margin_n
                    )
                })
                .unwrap_or_default();
            writeln!(f, "  contact {i}:           at {} m, {fr}", fmt_vec(&c.position, 1.0, 4))?;
        }
        if let Some(g) = &a.grip {
            writeln!(
                f,
                "  grip (max margin):   {:.3} N total normal force, best smallest margin {:.4} N at contact {}",
                g.grip_force_n, g.best_margin_n, g.worst_contact
            )?;
        }
        if let Some(c) = &a.collisions {
            match &c.least {
                Some(l) => writeln!(
                    f,
                    "  collisions:          {} (least clearance {:.3} mm, {} - {}; margin {:.3} mm)",
                    if c.report.collision_free { "none" } else { "COLLIDING" },
                    l.min_clearance_m * 1e3,
                    l.between[0],
                    l.between[1],
                    l.margin_m * 1e3
                )?,
                None => writeln!(f, "  collisions:          none (no pair of bodies with collision geometry)")?,
            }
        }
        match a.condition_number {
            Some(c) => writeln!(f, "  condition number c:  {c:.4}   (eq. (13), N convention {:?})", a.n_convention)?,
            // An infeasible grasp never reaches N; otherwise the reasons say why N has no c.
            None if a.singular_values.is_empty() => writeln!(f, "  condition number c:  undefined (see the reasons)")?,
            None => writeln!(f, "  condition number c:  undefined (N is rank deficient)")?,
        }
        if let crate::system::TaskOutput::Pose { characteristic_length_m } = a.task_output {
            writeln!(f, "  output:              pose [dp; L dtheta], L = {characteristic_length_m} m")?;
        }
        if !a.singular_values.is_empty() {
            writeln!(f, "  singular values:     {}", fmt_vec(&a.singular_values, 1.0, 6))?;
            writeln!(f, "  max singular vector: {}", fmt_vec(&a.max_singular_vector, 1.0, 4))?;
            if let Some(w) = &a.max_singular_vector_rotation {
                writeln!(f, "    rotational part (L dtheta): {}", fmt_vec(w, 1.0, 4))?;
            }
            writeln!(f, "  min singular vector: {}", fmt_vec(&a.min_singular_vector, 1.0, 4))?;
            if let Some(w) = &a.min_singular_vector_rotation {
                writeln!(f, "    rotational part (L dtheta): {}", fmt_vec(w, 1.0, 4))?;
            }
        }
        if let Some(ang) = a.min_vector_to_precision_axis_deg {
            writeln!(f, "  min vector vs precision axis: {ang:.2} deg")?;
        }
        if let (Some(ang), Some(within), 2) =
            (a.precision_subspace_angle_deg, a.precision_within_tolerance, a.precision_subspace.len())
        {
            let verdict = if within { "within" } else { "outside" };
            writeln!(
                f,
                "  precision plane vs 2 smallest singular vectors: {ang:.2} deg ({verdict} the tolerance {} deg)",
                a.angle_tolerance_deg
            )?;
        }
        for fr in a.fingers.iter().flatten() {
            let rows: Vec<String> = fr.contact_jacobian.iter().map(|r| fmt_vec(r, 1.0, 5)).collect();
            writeln!(f, "  {} contact Jacobian (m/rad, hand frame): [{}]", fr.name, rows.join(", "))?;
        }
        if let Some(p) = &a.prediction {
            writeln!(
                f,
                "  predicted scatter after {} ms (variance {} N^2 m^2): white noise held {} ms: std {} mm; one held draw: std {} mm",
                p.horizon_s * 1e3,
                p.variance,
                p.sample_period_s * 1e3,
                fmt_vec(&p.white_noise.principal_std_m, 1e3, 4),
                fmt_vec(&p.held.principal_std_m, 1e3, 3)
            )?;
        }
        writeln!(f, "  elapsed:             {elapsed:.3} s")
    }
}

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

/// The readable summary of a plan (`dynshape plan`): the search, the candidates left after every
/// stage, the top grasps, the best one analysed, the refinement if any, and the figures written.
#[derive(Debug, Clone, Copy)]
pub struct PlanSummary<'a> {
    /// The scenario origin.
    pub origin: &'a str,
    /// The plan.
    pub plan: &'a Plan,
    /// Wall-clock time of the command, s.
    pub elapsed_s: f64,
    /// Figure files written for the best grasp (none: no line).
    pub figures: &'a [String],
}

impl Display for PlanSummary<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let (origin, p) = (self.origin, self.plan);
        let c = &p.counts;
        writeln!(f, "dynshape {} — grasp plan for {origin}", PROGRAM.version)?;
        writeln!(
            f,
            "  search: {} poses x {} contact points ({} ordered pairs, {} force closure); collisions {}",
            c.poses,
            c.contact_points,
            c.pairs,
            c.pairs_force_closure,
            if c.collisions_checked { "checked" } else { "not checked (paper-literal)" }
        )?;
        writeln!(f, "  candidates surviving each stage:")?;
        let rows: [(&str, u64); 10] = [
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
        ];
        for (name, n) in rows {
            writeln!(f, "    {name:<36} {n:>12}")?;
        }
        match p.best() {
            None => {
                writeln!(f, "  no grasp passes every stage: see the counts above for where the candidates fell out")?
            }
            Some(b) => {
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
                writeln!(
                    f,
                    "  best grasp, analysed: `dynshape analyze <scenario> --set '{}'`",
                    b.grasp.analyze_overrides.join("' --set '")
                )?;
                let best = AnalysisSummary {
                    origin: "the best grasp",
                    analysis: &b.grasp.analysis,
                    elapsed_s: self.elapsed_s,
                };
                write!(f, "{best}")?;
                if let Some(r) = &p.refined {
                    write!(f, "{}", RefinementSummary(r))?;
                }
            }
        }
        if !self.figures.is_empty() {
            writeln!(f, "  figures: {}", self.figures.join(", "))?;
        }
        Ok(())
    }
}

/// The human summary of a 3-D plan (`dynshape plan` on a spatial scenario).
#[derive(Debug, Clone, Copy)]
pub struct SpatialPlanSummary<'a> {
    /// The scenario origin.
    pub origin: &'a str,
    /// The plan.
    pub plan: &'a SpatialPlan,
    /// Wall-clock time of the command, s.
    pub elapsed_s: f64,
    /// Figure files written for the best grasp (none: no line).
    pub figures: &'a [String],
}

impl Display for SpatialPlanSummary<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let (origin, p) = (self.origin, self.plan);
        let c = &p.counts;
        writeln!(f, "dynshape {} — 3-D grasp plan for {origin}", PROGRAM.version)?;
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
        writeln!(f, "  contact sets (pose-independent):")?;
        for (name, n) in [
            ("all", c.contact_sets),
            ("distinct contacts", c.distinct_sets),
            ("pass the necessary force-closure test", c.necessary_force_closure),
            ("  accepted by the sufficient test", c.sufficient_force_closure),
            ("  decided by the cone program", c.cone_program_force_closure),
            ("force closure", c.force_closure_sets),
        ] {
            writeln!(f, "    {name:<40} {n:>12}")?;
        }
        writeln!(f, "  candidates surviving each stage:")?;
        for (name, n) in [
            ("evaluated", c.evaluated),
            ("1 every finger within reach", c.reachable),
            ("2 inverse kinematics", c.inverse_kinematics),
            ("3 joint limits", c.joint_limits),
            ("4 away from singularity", c.non_singular),
            ("5 grasp configured, N of full rank", c.full_rank),
            ("6 precision within tolerance", c.precision_direction),
            ("7 grip holds (tested in rank order)", c.grip_holds),
            ("8 collision free", c.collision_free),
            ("reported", c.reported),
        ] {
            writeln!(f, "    {name:<40} {n:>12}")?;
        }
        writeln!(
            f,
            "  criterion: {} candidates through the fast kernel ({} finger tables), {} through the general path",
            c.criterion_kernel, c.kernel_tables, c.criterion_general
        )?;
        writeln!(
            f,
            "  time: setup {:.3} s, search {:.3} s ({:.0} candidates/s), report {:.3} s",
            p.timings.setup_s, p.timings.search_s, p.timings.candidates_per_s, p.timings.report_s
        )?;
        match p.best() {
            None => {
                writeln!(f, "  no grasp passes every stage: see the counts above for where the candidates fell out")?
            }
            Some(b) => {
                writeln!(f, "  rank        c  angle/deg  position/mm               fingers: contact (triangle)")?;
                for g in &p.top {
                    let pos = g.position.map(|v| format!("{:.1}", 1e3 * v)).join(", ");
                    let cs: Vec<String> = g.contacts.iter().map(|k| format!("{} ({})", k.finger, k.face)).collect();
                    writeln!(
                        f,
                        "  {:>4} {:>8.4} {:>10.3}  [{pos}]  {}",
                        g.rank,
                        g.condition_number,
                        g.angle_deg,
                        cs.join(", ")
                    )?;
                }
                writeln!(
                    f,
                    "  best grasp, analysed: `dynshape analyze <scenario> --set '{}'`",
                    b.analyze_overrides.join("' --set '")
                )?;
                let best =
                    AnalysisSummary { origin: "the best grasp", analysis: &b.analysis, elapsed_s: self.elapsed_s };
                write!(f, "{best}")?;
                if let Some(r) = &p.refined {
                    write!(f, "{}", SpatialRefinementSummary(r))?;
                }
            }
        }
        if !self.figures.is_empty() {
            writeln!(f, "  figures: {}", self.figures.join(", "))?;
        }
        Ok(())
    }
}

/// The table of a 3-D plan's refined grasps (part of [`SpatialPlanSummary`]).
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
        if let Some(b) = r.best_grasp() {
            writeln!(
                f,
                "  best refined grasp, analysed: `dynshape analyze <scenario> --set '{}'`",
                b.grasp.analyze_overrides.join("' --set '")
            )?;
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
        if let Some(b) = r.best_grasp() {
            writeln!(
                f,
                "  best refined grasp, analysed: `dynshape analyze <scenario> --set '{}'`",
                b.grasp.analyze_overrides.join("' --set '")
            )?;
        }
        Ok(())
    }
}

/// The figures line of the simulate and map summaries: the files as a JSON array.
fn figures_line(f: &mut Formatter<'_>, figures: Option<&[String]>) -> fmt::Result {
    match figures {
        Some(files) => writeln!(f, "  figures: {}", serde_json::to_string(files).map_err(|_| fmt::Error)?),
        None => Ok(()),
    }
}

/// The readable summary of a Monte Carlo simulation (`dynshape simulate`).
#[derive(Debug, Clone, Copy)]
pub struct MonteCarloSummary<'a> {
    /// The scenario origin.
    pub origin: &'a str,
    /// The simulation (its disturbance settings are printed).
    pub monte_carlo: &'a MonteCarlo,
    /// The integration step, s.
    pub step_s: f64,
    /// Figure files written (`None`: no figures line).
    pub figures: Option<&'a [String]>,
    /// Wall-clock time of the command, s.
    pub elapsed_s: f64,
}

impl Display for MonteCarloSummary<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let mc = self.monte_carlo;
        let spec = &mc.disturbance;
        writeln!(
            f,
            "dynshape {} — Monte Carlo of {} ({})",
            PROGRAM.version,
            self.origin,
            if spec.kind.is_deterministic() {
                "one run of a given disturbance".to_string()
            } else {
                format!("{} runs, seed {}", spec.runs, spec.seed)
            }
        )?;
        writeln!(
            f,
            "  disturbance: {:?}, variance {} N^2 m^2, horizon {} s, sample period {} s; step {} s",
            spec.kind, spec.variance, spec.horizon_s, spec.sample_period_s, self.step_s
        )?;
        writeln!(
            f,
            "  completed runs: {}, stopped: {}, with friction events: {}",
            mc.completed_runs,
            mc.failed_runs.len(),
            mc.friction_events.len()
        )?;
        if let Some(s) = &mc.sampled {
            writeln!(f, "  sampled std along principal axes: {} mm", fmt_vec(&s.principal_std_m, 1e3, 4))?;
            writeln!(f, "  major axis vs max singular vector: {:.2} deg", s.major_axis_to_max_singular_vector_deg)?;
            if let Some(r) = s.spread_ratio {
                writeln!(
                    f,
                    "  spread ratio: {r:.3} (c = {})",
                    mc.condition_number.map(|c| format!("{c:.3}")).unwrap_or_default()
                )?;
            }
        }
        for p in &mc.predictions {
            writeln!(
                f,
                "  linear prediction ({:?}): std {} mm, agrees within sampling error: {}",
                p.stiffness_model,
                fmt_vec(&p.predicted.principal_std_m, 1e3, 4),
                p.agrees
            )?;
        }
        if let Some(d) = &mc.deterministic {
            if let Some(nl) = &d.nonlinear_displacement_m {
                writeln!(f, "  final task displacement (nonlinear): {} mm", fmt_vec(nl, 1e3, 6))?;
            }
            for l in &d.linear {
                let rel = l.relative_difference.map(|r| format!("{r:.3e}")).unwrap_or_else(|| "-".into());
                writeln!(
                    f,
                    "  linear response ({:?}): {} mm, relative difference {rel}",
                    l.stiffness_model,
                    fmt_vec(&l.displacement_m, 1e3, 6)
                )?;
            }
        }
        figures_line(f, self.figures)?;
        writeln!(f, "  elapsed: {:.2} s", self.elapsed_s)
    }
}

/// The readable summary of a map (`dynshape map`).
#[derive(Debug, Clone, Copy)]
pub struct MapSummary<'a> {
    /// The scenario origin.
    pub origin: &'a str,
    /// The axes, x then y.
    pub axes: [&'a SweepAxis; 2],
    /// The nodes.
    pub nodes: &'a [MapNode],
    /// Figure files written (`None`: no figures line).
    pub figures: Option<&'a [String]>,
    /// Wall-clock time of the command, s.
    pub elapsed_s: f64,
}

impl Display for MapSummary<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let [xa, ya] = self.axes;
        let feasible: Vec<f64> = self.nodes.iter().filter(|n| n.feasible).filter_map(|n| n.condition_number).collect();
        let (lo, hi) = feasible.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &c| (a.min(c), b.max(c)));
        writeln!(f, "dynshape {} — map of {}", PROGRAM.version, self.origin)?;
        writeln!(f, "  x: {} ({} values), y: {} ({} values)", xa.field, xa.values.len(), ya.field, ya.values.len())?;
        writeln!(f, "  feasible nodes: {} of {}; c from {lo:.3} to {hi:.3}", feasible.len(), self.nodes.len())?;
        figures_line(f, self.figures)?;
        writeln!(f, "  elapsed: {:.2} s", self.elapsed_s)
    }
}

/// The readable summary of a reproduction (`dynshape reproduce`): the comparison rows and where
/// the reports are.
#[cfg(feature = "figures")]
#[derive(Debug, Clone, Copy)]
pub struct ReproduceSummary<'a> {
    /// The output directory.
    pub out: &'a std::path::Path,
    /// The reproduction.
    pub report: &'a crate::reproduce::ReproduceReport,
    /// Wall-clock time of the command, s.
    pub elapsed_s: f64,
}

#[cfg(feature = "figures")]
impl Display for ReproduceSummary<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let out = self.out;
        writeln!(f, "dynshape {} — reproduction of the paper's figures in {}", PROGRAM.version, out.display())?;
        for c in &self.report.comparison {
            writeln!(f, "  {:<7} {:<48} paper: {:<40} ours: {}", c.figure, c.quantity, c.paper, c.ours)?;
        }
        writeln!(f, "  report: {}, {}", out.join("report.md").display(), out.join("report.json").display())?;
        writeln!(f, "  elapsed: {:.1} s", self.elapsed_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::analyze;
    use crate::scenario;

    #[test]
    fn vectors_print_rounded_zeros_without_sign() {
        assert_eq!(fmt_vec(&[-1e-9, 0.5, -0.25], 1.0, 2), "[0.00, 0.50, -0.25]");
        assert_eq!(fmt_vec(&[0.001, -0.00004], 1e3, 1), "[1.0, 0.0]");
        assert_eq!(fmt_vec(&[], 1.0, 3), "[]");
    }

    #[test]
    fn provenance_records_origin_overrides_and_the_resolved_scenario() {
        let o = vec!["grasp.contacts.0.point.1=0.015".to_string()];
        let loaded = scenario::load("hexagon", &o).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        let j = Provenance::new(&loaded, &built).to_json().unwrap();
        let keys: Vec<&str> = j.keys().map(String::as_str).collect();
        assert_eq!(keys, ["overrides", "program", "scenario", "scenario_origin"]);
        assert_eq!(j["program"], serde_json::json!({ "name": "dynshape", "version": env!("CARGO_PKG_VERSION") }));
        assert_eq!(j["scenario_origin"], "built-in `hexagon`");
        assert_eq!(j["overrides"], serde_json::json!(o));
        assert_eq!(j["scenario"]["grasp"]["contacts"][0]["point"][1], 0.015);
        // A scenario without a [plan] section: the plan's provenance records the defaults that ran.
        assert!(j["scenario"]["plan"].is_null());
        let p = Provenance::for_plan(&loaded, &built).to_json().unwrap();
        assert_eq!(p["scenario"]["plan"], serde_json::to_value(crate::scenario::schema::PlanSpec::default()).unwrap());
    }

    #[test]
    fn the_analysis_summary_reports_the_numbers_of_the_analysis() {
        let loaded = scenario::load("hexagon", &[]).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        let a = analyze(&built.model, &built.pose, &built.analysis_options());
        let text = AnalysisSummary { origin: "here", analysis: &a, elapsed_s: 0.25 }.to_string();
        let c = a.condition_number.unwrap();
        assert!(text.starts_with("dynshape "), "{text}");
        assert!(text.contains(&format!("  condition number c:  {c:.4}   (eq. (13)")), "{text}");
        assert!(text.contains(&format!("  singular values:     {}", fmt_vec(&a.singular_values, 1.0, 6))), "{text}");
        assert!(text.ends_with("  elapsed:             0.250 s\n"), "{text}");
        // One line per finger for angles and torques, one per contact.
        let fingers = a.joint_angles.as_ref().unwrap().len();
        assert_eq!(text.matches(" angles:     ").count(), fingers);
        assert_eq!(text.matches(" torques:    ").count(), fingers);
        assert_eq!(text.lines().filter(|l| l.starts_with("  contact ")).count(), a.contacts.len());
    }
}
