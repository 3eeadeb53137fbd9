//! Where a result came from: the program and the scenario, recorded in every JSON result.

use serde::Serialize;

use crate::scenario::{BuiltScenario, LoadedScenario, Scenario};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario;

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
}
