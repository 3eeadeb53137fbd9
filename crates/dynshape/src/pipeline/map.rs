//! `dynshape map`: the map of Fig. 5, the analysis over a grid of two scenario fields, checked
//! against the work budget before any node; its figure, its JSON and its summary.

use std::path::PathBuf;
use std::time::Instant;

use super::command::{CommandError, CommandResult, EXIT_INFEASIBLE, Hooks, Input, Outcome, load, write_json};
use crate::report::{self, MapSummary, Provenance};
use crate::sweep::{MapNode, SweepAxis, check_map_budget, condition_map_cancellable};

/// The field on a map's x axis by default: the first contact's height yc1.
pub const DEFAULT_X: &str = "grasp.contacts.0.point.1";
/// The field on a map's y axis by default: the second contact's height yc2.
pub const DEFAULT_Y: &str = "grasp.contacts.1.point.1";
/// The range of both axes by default, `start:stop:step` (m): +-1.5 cm in 0.15 cm steps.
pub const DEFAULT_RANGE: &str = "-0.015:0.015:0.0015";

/// One axis of a map request.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AxisRequest {
    /// The dotted scenario field; `None`: the default of a planar scenario ([`DEFAULT_X`],
    /// [`DEFAULT_Y`], the contact heights). A 3-D scenario has no default axes.
    pub field: Option<String>,
    /// `start:stop:step`, in the field's unit.
    pub range: String,
    /// The name a bad range is reported under (the front end's flag, e.g. `--x-range`).
    pub flag: String,
}

/// A request of `dynshape map`.
#[derive(Debug, Clone)]
pub struct MapRequest {
    /// The scenario and its overrides (applied at every node, before the axis values).
    pub input: Input,
    /// The x axis, then the y axis.
    pub axes: [AxisRequest; 2],
    /// Write the map figure and `map.json` into this directory.
    pub out: Option<PathBuf>,
}

/// The nodes of a map and its axes.
#[derive(Debug, Clone)]
pub struct Map {
    /// The x axis, then the y axis.
    pub axes: [SweepAxis; 2],
    /// The nodes, row-major (`y` outer); empty when interrupted.
    pub nodes: Vec<MapNode>,
}

/// Map the request's scenario. Infeasible nodes are part of a map; a map with no feasible node
/// at all is an infeasible outcome, as `analyze` of an infeasible grasp.
///
/// # Errors
/// The scenario does not load, a bad range, a grid past the work budget (naming
/// `--x-range, --y-range`), or a file cannot be written.
pub fn map(request: &MapRequest, hooks: Hooks<'_>) -> Result<CommandResult<Map>, CommandError> {
    let start = Instant::now();
    let (loaded, built) = load(&request.input, &[])?;
    let origin = &loaded.origin;
    let mut fields = Vec::with_capacity(2);
    for (a, default) in request.axes.iter().zip([DEFAULT_X, DEFAULT_Y]) {
        let field = match (&a.field, built.resolved.dimension) {
            (Some(f), _) => f.clone(),
            (None, crate::space::Dimension::Planar) => default.to_string(),
            (None, crate::space::Dimension::Spatial) => {
                let flag = a.flag.trim_end_matches("-range").trim_end_matches("_range");
                return Err(CommandError::invalid(
                    origin,
                    crate::Error::invalid(
                        flag,
                        "a 3-D scenario's map has no default axes (the defaults are a planar two-finger scenario's contact heights)",
                        "name both axes: --x FIELD --y FIELD (Python: map(x=..., y=...)), e.g. --x object.pose.position.2 --y grasp.mu",
                    ),
                ));
            }
        };
        check_axis_field(&built.resolved, &field).map_err(|e| CommandError::invalid(origin, e))?;
        fields.push(field);
    }
    let axis = |a: &AxisRequest, field: &str| {
        SweepAxis::parse(field, &a.range, &a.flag).map_err(|e| CommandError::invalid(origin, e))
    };
    let axes = [axis(&request.axes[0], &fields[0])?, axis(&request.axes[1], &fields[1])?];
    let [xa, ya] = &axes;
    check_map_budget(&built.resolved.limits.budget(), xa, ya).map_err(|e| CommandError::invalid(origin, e))?;
    let Some(nodes) =
        condition_map_cancellable(origin, &loaded.text, &loaded.overrides, xa, ya, hooks.progress, hooks.cancel)?
    else {
        return Ok(CommandResult::interrupted(Map { axes, nodes: Vec::new() }));
    };
    let figures = match &request.out {
        Some(dir) => Some(super::draw::map_figures(&nodes, [xa, ya], &built.resolved.name, dir)?),
        None => None,
    };
    let provenance = Provenance::new(&loaded, &built);
    let v = report::json::map(&provenance, [xa, ya], &nodes, figures.as_deref(), start.elapsed().as_secs_f64())?;
    if let Some(dir) = &request.out {
        write_json(dir, "map.json", &v)?;
    }
    let summary = MapSummary {
        origin,
        axes: [xa, ya],
        nodes: &nodes,
        figures: figures.as_deref(),
        elapsed_s: start.elapsed().as_secs_f64(),
    }
    .to_string();
    let (outcome, notes) = if nodes.iter().any(|n| n.feasible) {
        (Outcome::Done, Vec::new())
    } else {
        let first = nodes.first().and_then(|n| n.reasons.first()).map_or("(none given)", String::as_str);
        let note = format!(
            "{origin}: no node of the map is feasible (exit status {EXIT_INFEASIBLE}); the first node's reason: {first}"
        );
        (Outcome::Infeasible, vec![note])
    };
    let figures = figures.unwrap_or_default();
    Ok(CommandResult { outcome, value: Map { axes, nodes }, json: Some(v), summary, figures, notes })
}

/// A map axis must vary a number inside a field the scenario has: an axis under a table or list
/// the scenario lacks (the planar default `grasp.contacts.0.point.1` on 3-D contacts given as
/// `{ face, uv }`) would add that field at every node and map nothing the user meant.
fn check_axis_field(resolved: &crate::scenario::schema::Scenario, field: &str) -> Result<(), crate::Error> {
    let Ok(mut at) = serde_json::to_value(resolved) else { return Ok(()) };
    let parts: Vec<&str> = field.split('.').collect();
    for (k, part) in parts.iter().enumerate().take(parts.len().saturating_sub(1)) {
        let next = match &at {
            serde_json::Value::Object(m) => m.get(*part).cloned(),
            serde_json::Value::Array(a) => part.parse::<usize>().ok().and_then(|i| a.get(i).cloned()),
            _ => None,
        };
        // A field serialised as null is one the scenario leaves out.
        match next.filter(|v| !v.is_null()) {
            Some(v) => at = v,
            None => {
                let parent = parts[..=k].join(".");
                return Err(crate::Error::invalid(
                    field,
                    format!("a map axis varies a field the scenario has, and the scenario has no `{parent}`"),
                    "give --x FIELD and --y FIELD (Python: map(x=..., y=...)) naming numbers the scenario gives, e.g. `grasp.contacts.0.uv.0` and `object.pose.position.2` for 3-D contacts given as { face, uv }",
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::command::Source;

    fn request(overrides: &[&str]) -> MapRequest {
        let axis = |field: &str, flag: &str| AxisRequest {
            field: Some(field.into()),
            range: DEFAULT_RANGE.into(),
            flag: flag.into(),
        };
        MapRequest {
            input: Input {
                source: Source::Named("hexagon".into()),
                overrides: overrides.iter().map(|s| s.to_string()).collect(),
            },
            axes: [axis(DEFAULT_X, "x_range"), axis(DEFAULT_Y, "y_range")],
            out: None,
        }
    }

    #[test]
    fn a_map_past_the_work_budget_is_refused_before_any_node() {
        let nodes = std::sync::atomic::AtomicU64::new(0);
        let progress = |_: crate::progress::ProgressUpdate<'_>| {
            nodes.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        };
        let hooks = Hooks { progress: &progress, ..Hooks::SILENT };
        // The default 21 x 21 grid, one node's work allowed.
        let e = map(&request(&["limits.max_work=1000000"]), hooks).unwrap_err();
        match e {
            CommandError::Scenario(e) => assert_eq!(e.field(), "--x-range, --y-range", "{e}"),
            e => panic!("{e}"),
        }
        assert_eq!(nodes.into_inner(), 0);
        // Within the budget: every node, and the outcome of a map with feasible nodes.
        let done = map(&request(&[]), Hooks::SILENT).unwrap();
        assert_eq!((done.value.nodes.len(), done.outcome), (441, Outcome::Done));
        assert!(done.json.is_some() && done.summary.contains("feasible nodes:"));
    }

    #[test]
    fn a_map_of_a_3d_scenario_refuses_the_planar_default_axes() {
        let mut r = request(&[]);
        r.input.source = Source::Named("trifinger_peg".into());
        r.axes[0].field = None;
        r.axes[1].field = None;
        let e = map(&r, Hooks::SILENT).unwrap_err().to_string();
        assert!(e.contains("no default axes") && e.contains("--x FIELD"), "{e}");
        // A field under a table the scenario lacks (3-D contacts given as points have no `uv`).
        r.axes[0].field = Some("grasp.contacts.0.uv.0".into());
        r.axes[1].field = Some("grasp.mu".into());
        let e = map(&r, Hooks::SILENT).unwrap_err().to_string();
        assert!(e.contains("no `grasp.contacts.0.uv`"), "{e}");
        // Axes the scenario has: a 3 x 3 map.
        let axis =
            |field: &str, range: &str| AxisRequest { field: Some(field.into()), range: range.into(), flag: "x".into() };
        r.axes = [axis("object.pose.position.2", "0.096:0.098:0.001"), axis("grasp.mu", "0.4:0.6:0.1")];
        let done = map(&r, Hooks::SILENT).unwrap();
        assert_eq!(done.value.nodes.len(), 9);
    }
}
