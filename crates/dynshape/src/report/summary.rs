//! The readable summaries of an analysis (`dynshape analyze`), a Monte Carlo simulation
//! (`dynshape simulate`) and a map (`dynshape map`).

use std::fmt::{self, Display, Formatter};

use super::provenance::PROGRAM;
use crate::analysis::Analysis;
use crate::simulation::monte_carlo::MonteCarlo;
use crate::sweep::{MapNode, SweepAxis};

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
        for w in &a.warnings {
            writeln!(f, "  warning: {} (field `{}`; fix: {})", w.message, w.field, w.fix)?;
        }
        writeln!(
            f,
            "  force closure:       {} ({}, margin {:.4})",
            a.force_closure.force_closure, a.force_closure.method, a.force_closure.margin
        )?;
        writeln!(f, "  object mass:         {:.6} kg", a.object_mass_kg)?;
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
        if let Some(g) = &a.grasp_matrix_metrics {
            writeln!(
                f,
                "  grasp matrix (moments / {:.2} mm): smallest singular value {:.4}, isotropy {:.4}",
                g.torque_length_m * 1e3,
                g.min_singular_value,
                g.isotropy
            )?;
        }
        if let Some(w) = &a.wrench_space_metrics {
            writeln!(
                f,
                "  wrench space (friction pyramids of {} edges, unit normal forces, moments / {:.2} mm): epsilon L1 {:.4}, L-infinity {:.4}; L1 volume {:.4e}",
                w.friction_pyramid_edges,
                w.torque_length_m * 1e3,
                w.epsilon_l1,
                w.epsilon_linf,
                w.volume_l1
            )?;
        }
        if let Some(m) = &a.manipulability {
            writeln!(
                f,
                "  hand-object manipulability sqrt(det(H H^T)): {:.4e} (m/rad)^{} (angular rates times {:.2} mm)",
                m.manipulability,
                m.singular_values.len(),
                m.torque_length_m * 1e3
            )?;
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
            for (label, s) in [("white noise", &p.white_noise.success), ("one held draw", &p.held.success)] {
                let Some(s) = s else { continue };
                let within = match (s.clearance_m, s.probability) {
                    (Some(r), Some(pr)) => format!("P(error within {:.4} mm) = {pr:.6}; ", r * 1e3),
                    _ => String::new(),
                };
                writeln!(
                    f,
                    "  task success ({label}, {}): {within}{:.4} mm holds it with P = {}",
                    s.region.name(),
                    s.clearance_for_target_m * 1e3,
                    s.target_probability
                )?;
            }
        }
        writeln!(f, "  elapsed:             {elapsed:.3} s")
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
        if let Some(first) =
            mc.friction_events.iter().flat_map(|r| &r.events).min_by(|a, b| a.time_s.total_cmp(&b.time_s))
        {
            let worst =
                mc.friction_events.iter().flat_map(|r| &r.events).map(|e| e.margin_n).fold(f64::INFINITY, f64::min);
            writeln!(
                f,
                "  friction: in {} of {} runs a contact force leaves its friction cone (first at t = {:.3} ms, contact {}; \
                 worst margin {:.3} N). The simulation keeps the contacts fixed (the paper's model), so these runs' \
                 scatter assumes a grip that holds: raise the grip (grasp.grip_force or grasp.internal_force) or lower the disturbance for \
                 runs the real hand would follow",
                mc.friction_events.len(),
                mc.completed_runs + mc.failed_runs.len(),
                first.time_s * 1e3,
                first.contact,
                worst
            )?;
        }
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
            if let Some(s) = &p.success {
                writeln!(
                    f,
                    "    within {:.4} mm: predicted {:.4}, runs {}/{} = {:.4} (Wilson 95 % [{:.4}, {:.4}]): {}",
                    s.clearance_m * 1e3,
                    s.predicted_probability,
                    s.runs_within,
                    s.runs,
                    s.fraction,
                    s.wilson_interval[0],
                    s.wilson_interval[1],
                    if s.agrees { "agree" } else { "disagree" }
                )?;
            }
        }
        if let Some(d) = &mc.deterministic {
            if let Some(nl) = &d.nonlinear_displacement_m {
                writeln!(f, "  final task displacement (nonlinear): {} mm", fmt_vec(nl, 1e3, 6))?;
            }
            for l in &d.linear {
                let rel = l
                    .relative_difference
                    .map(|r| format!("{r:.3e}"))
                    .unwrap_or_else(|| "- (the run did not move measurably)".into());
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::analyze;
    use crate::scenario;

    #[test]
    fn a_simulation_with_friction_events_says_what_they_mean() {
        let loaded = scenario::load("trifinger_peg", &[]).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        let spec = crate::simulation::disturbance::DisturbanceModel {
            runs: 1,
            horizon_s: 1e-4,
            ..crate::simulation::disturbance::DisturbanceModel::default()
        };
        let opts = crate::simulation::dynamics::SimulationOptions::new(1e-5, 0);
        let mc = crate::simulation::monte_carlo::monte_carlo(&built.model, &built.pose, &spec, &opts, &|_| {}).unwrap();
        assert!(!mc.friction_events.is_empty(), "the test needs a run with friction events");
        let text = MonteCarloSummary { origin: "here", monte_carlo: &mc, step_s: 1e-5, figures: None, elapsed_s: 0.1 }
            .to_string();
        assert!(text.contains("leaves its friction cone") && text.contains("keeps the contacts fixed"), "{text}");
        // Without events, no such line.
        let quiet = crate::simulation::disturbance::DisturbanceModel { variance: 0.0, ..spec };
        let mc =
            crate::simulation::monte_carlo::monte_carlo(&built.model, &built.pose, &quiet, &opts, &|_| {}).unwrap();
        assert!(mc.friction_events.is_empty(), "{:?}", mc.friction_events);
        let text = MonteCarloSummary { origin: "here", monte_carlo: &mc, step_s: 1e-5, figures: None, elapsed_s: 0.1 }
            .to_string();
        assert!(!text.contains("friction cone"), "{text}");
    }

    #[test]
    fn vectors_print_rounded_zeros_without_sign() {
        assert_eq!(fmt_vec(&[-1e-9, 0.5, -0.25], 1.0, 2), "[0.00, 0.50, -0.25]");
        assert_eq!(fmt_vec(&[0.001, -0.00004], 1e3, 1), "[1.0, 0.0]");
        assert_eq!(fmt_vec(&[], 1.0, 3), "[]");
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
