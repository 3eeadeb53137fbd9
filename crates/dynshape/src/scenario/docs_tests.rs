//! The defaults `docs/scenario.md` states are the code's: every numeric default of the sections
//! below is read from the document's tables and compared with the constant the code uses, and a
//! numeric default the table below does not check fails the test (so a new field's default is
//! checked from the start).

use std::collections::BTreeMap;

use crate::budget::{DEFAULT_MAX_MEMORY_BYTES, DEFAULT_MAX_WORK};
use crate::object::mesh::{DEFAULT_CONTACT_TOLERANCE_M, DEFAULT_EDGE_CLEARANCE_M, DEFAULT_SHARP_EDGE_DEG};
use crate::planner::planar::space::paper;
use crate::planner::refine::DEFAULT_REFINE_EVALUATIONS;
use crate::planner::spatial::space::{
    DEFAULT_BUDGET_EVALUATIONS, DEFAULT_MAX_CANDIDATES, DEFAULT_SEED, DEFAULT_SETS_PER_SAMPLED_POSE,
};
use crate::simulation::disturbance::DisturbanceModel;
use crate::simulation::dynamics::DEFAULT_STEP_S;

const SCENARIO_DOC: &str = include_str!("../../../../docs/scenario.md");

/// Sections whose numeric defaults are all checked.
const CHECKED: [&str; 8] =
    ["object (mesh)", "analysis", "disturbance", "limits", "simulation", "plan", "plan (spatial)", "uncertainty"];

/// The section a heading opens: the bracketed table name, with the heading's qualifier for the
/// two sections that share one.
fn section_of(heading: &str) -> String {
    let name = heading.split('`').nth(1).map(|s| s.trim_matches(['[', ']'])).unwrap_or(heading);
    if heading.starts_with("Mesh objects") {
        "object (mesh)".into()
    } else if heading.contains("in a spatial scenario") {
        format!("{name} (spatial)")
    } else {
        name.into()
    }
}

/// Every `(section, field)` of the document's tables with its default cell (backticks kept).
fn documented_defaults() -> BTreeMap<(String, String), String> {
    let mut out = BTreeMap::new();
    let mut section = String::new();
    let mut default_column = None;
    let mut previous: Vec<&str> = Vec::new();
    for line in SCENARIO_DOC.lines() {
        if line.starts_with("## ") || line.starts_with("### ") {
            section = section_of(line.trim_start_matches('#').trim());
            default_column = None;
            continue;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() < 3 || !line.starts_with('|') {
            default_column = None;
            continue;
        }
        if cells[1].starts_with("---") {
            // The row above the separator is the table's header: a field table has `field` and
            // `default` columns; any other table is skipped.
            default_column =
                (previous.get(1) == Some(&"field")).then(|| previous.iter().position(|c| *c == "default")).flatten();
            continue;
        }
        previous = cells.clone();
        let (Some(col), Some(field)) = (default_column, cells[1].strip_prefix('`')) else { continue };
        let field = field.split('`').next().unwrap_or_default().to_string();
        out.insert((section.clone(), field), cells[col].to_string());
    }
    out
}

/// A default cell as a number: plain (`1e-5`, `50`) or in GiB (`4 GiB`).
fn number(cell: &str) -> Option<f64> {
    let cell = cell.trim_matches('`');
    if let Some(gib) = cell.strip_suffix(" GiB") {
        return gib.trim().parse::<f64>().ok().map(|g| g * (1u64 << 30) as f64);
    }
    cell.parse().ok()
}

#[test]
fn the_documented_defaults_are_the_codes() {
    let d = DisturbanceModel::default();
    let u = crate::scenario::schema::UncertaintySpec::default();
    let com = match u.object_com_m {
        crate::scenario::schema::ComUncertaintySpec::Isotropic(v) => v,
        crate::scenario::schema::ComUncertaintySpec::PerAxis(_) => f64::NAN,
    };
    let expected: Vec<(&str, &str, f64)> = vec![
        ("object (mesh)", "sharp_edge_deg", DEFAULT_SHARP_EDGE_DEG),
        ("object (mesh)", "edge_clearance_m", DEFAULT_EDGE_CLEARANCE_M),
        ("object (mesh)", "contact_tolerance_m", DEFAULT_CONTACT_TOLERANCE_M),
        ("analysis", "collision_margin", 0.0),
        ("analysis", "min_clearance_m", crate::analysis::DEFAULT_MIN_CLEARANCE_M),
        ("disturbance", "variance", d.variance),
        ("disturbance", "horizon_s", d.horizon_s),
        ("disturbance", "sample_period_s", d.sample_period_s),
        ("disturbance", "runs", d.runs as f64),
        ("disturbance", "seed", d.seed as f64),
        ("limits", "max_work", DEFAULT_MAX_WORK as f64),
        ("limits", "max_memory_bytes", DEFAULT_MAX_MEMORY_BYTES as f64),
        ("simulation", "step_s", DEFAULT_STEP_S),
        ("plan", "contact_step", paper::CONTACT_STEP_M),
        ("plan", "vertex_clearance", paper::VERTEX_CLEARANCE_M),
        ("plan", "angle_tolerance_deg", paper::ANGLE_TOLERANCE_DEG),
        ("plan", "top_k", paper::TOP_K as f64),
        ("task", "target_probability", crate::accuracy::success::DEFAULT_TARGET_PROBABILITY),
        ("plan", "link_radius", paper::LINK_RADIUS_M),
        ("plan", "min_jacobian_ratio", paper::MIN_JACOBIAN_RATIO),
        ("plan", "refine_starts", 0.0),
        ("plan", "refine_evaluations", DEFAULT_REFINE_EVALUATIONS as f64),
        ("plan (spatial)", "budget_evaluations", DEFAULT_BUDGET_EVALUATIONS as f64),
        ("plan (spatial)", "seed", DEFAULT_SEED as f64),
        ("plan (spatial)", "sets_per_sampled_pose", DEFAULT_SETS_PER_SAMPLED_POSE as f64),
        ("plan (spatial)", "max_candidates", DEFAULT_MAX_CANDIDATES as f64),
        ("plan (spatial)", "min_clearance_m", crate::analysis::DEFAULT_MIN_CLEARANCE_M),
        ("uncertainty", "object_mass_kg", u.object_mass_kg),
        ("uncertainty", "object_com_m", com),
        ("uncertainty", "object_inertia_rel", u.object_inertia_rel),
        ("uncertainty", "mu", u.mu),
        ("uncertainty", "contact_position_m", u.contact_position_m),
        ("uncertainty", "joint_offset_rad", u.joint_offset_rad),
        ("uncertainty", "link_mass_rel", u.link_mass_rel),
        ("uncertainty", "draws", u.draws as f64),
        ("uncertainty", "seed", u.seed as f64),
    ];
    let docs = documented_defaults();
    let mut wrong = Vec::new();
    for (section, field, value) in &expected {
        match docs.get(&(section.to_string(), field.to_string())).map(|c| (c, number(c))) {
            Some((_, Some(doc))) if doc == *value || (doc - value).abs() <= 1e-12 * value.abs() => {}
            Some((cell, _)) => wrong.push(format!("[{section}] {field}: the docs say {cell}, the code {value:e}")),
            None => wrong.push(format!("[{section}] {field}: not in the docs' table")),
        }
    }
    // The planar grid's ranges and steps share a cell per axis.
    let grid = |field: &str, range: [f64; 2], step: f64| {
        let cell = docs.get(&("plan".to_string(), field.to_string())).cloned().unwrap_or_default();
        let value = |t: &str| match t.trim() {
            "pi/2" => Some(std::f64::consts::FRAC_PI_2),
            "-pi/2" => Some(-std::f64::consts::FRAC_PI_2),
            t => t.parse::<f64>().ok(),
        };
        // The cell reads `[a, b]`, step.
        let parts: Vec<Option<f64>> = cell.replace(['`', '[', ']'], "").split(',').map(value).collect();
        let documented = (parts.len() == 3).then(|| (parts[0], parts[1], parts[2]));
        (documented != Some((Some(range[0]), Some(range[1]), Some(step))))
            .then(|| format!("[plan] {field}: the docs say {cell}, the code {range:?}, {step}"))
    };
    wrong.extend(grid("x", paper::X_RANGE_M, paper::XY_STEP_M));
    wrong.extend(grid("y", paper::Y_RANGE_M, paper::XY_STEP_M));
    wrong.extend(grid("phi", paper::PHI_RANGE_RAD, paper::PHI_STEP_RAD));
    // The least friction margin's default is a share of the normal forces.
    let share = format!("{} % of the normal forces", crate::analysis::DEFAULT_FRICTION_MARGIN_SHARE * 100.0);
    for section in ["analysis", "plan (spatial)"] {
        let cell = docs.get(&(section.to_string(), "min_friction_margin_n".to_string()));
        if cell != Some(&share) {
            wrong.push(format!("[{section}] min_friction_margin_n: the docs say {cell:?}, the code {share}"));
        }
    }
    // Every numeric default of the checked sections is in the list above.
    for ((section, field), cell) in &docs {
        let listed = expected.iter().any(|(s, f, _)| s == section && f == field);
        if CHECKED.contains(&section.as_str()) && number(cell).is_some() && !listed {
            wrong.push(format!("[{section}] {field}: the documented default {cell} is not checked against the code"));
        }
    }
    assert!(wrong.is_empty(), "docs/scenario.md and the code disagree:\n{}", wrong.join("\n"));
}

#[test]
fn the_parser_reads_the_tables() {
    let docs = documented_defaults();
    assert_eq!(docs.get(&("disturbance".into(), "kind".into())).map(String::as_str), Some("`\"white_noise\"`"));
    assert!(docs.len() > 60, "{} rows", docs.len());
    assert_eq!(number("4 GiB"), Some(4.0 * (1u64 << 30) as f64));
    assert_eq!(number("`1e-5`"), Some(1e-5));
    assert_eq!(number("none"), None);
}
