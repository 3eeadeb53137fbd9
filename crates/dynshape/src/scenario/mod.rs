//! Scenario files: the TOML description of a hand, an object, a grasp and a task, the built-in
//! scenarios, command-line overrides (`path.to.field=value`), and the construction of the models.

pub mod build;
pub mod builtin;
pub mod schema;

use std::fmt;
use std::path::Path;

pub use build::{BuiltScenario, build};
pub use schema::Scenario;

use crate::error::Error;

/// A scenario that could not be read or built: where (file), which field, what, and the fix.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioError {
    /// The file, or `built-in <name>`.
    pub origin: String,
    /// Dotted path of the field (empty for a syntax error).
    pub field: String,
    /// What is wrong.
    pub message: String,
    /// What would fix it.
    pub fix: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.origin)?;
        if !self.field.is_empty() {
            write!(f, "field `{}`: ", self.field)?;
        }
        write!(f, "{}", self.message)?;
        if !self.fix.is_empty() {
            write!(f, "\n  fix: {}", self.fix)?;
        }
        Ok(())
    }
}

impl std::error::Error for ScenarioError {}

impl ScenarioError {
    /// Attach an origin to a library error.
    pub fn from_error(origin: &str, e: Error) -> Self {
        match e {
            Error::InvalidField { field, reason, fix } => {
                ScenarioError { origin: origin.into(), field, message: reason, fix }
            }
            Error::Geometry { field, reason } => ScenarioError {
                origin: origin.into(),
                field,
                message: reason,
                fix: "check the shape's vertices".into(),
            },
        }
    }
}

/// A scenario as read, with where it came from and the overrides applied to it.
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    /// The file path or `built-in <name>`.
    pub origin: String,
    /// The scenario after overrides and with every default filled in.
    pub scenario: Scenario,
    /// The overrides, as given.
    pub overrides: Vec<String>,
    /// The scenario's TOML text before overrides (for sweeps that re-parse it with more overrides).
    pub text: String,
}

/// Read a scenario from a file path or a built-in name, apply `overrides` (`path.to.field=value`,
/// array elements by index: `grasp.contacts.0.point.1=0.018`) and fill in the defaults.
pub fn load(source: &str, overrides: &[String]) -> Result<LoadedScenario, ScenarioError> {
    let (origin, text) = if let Some(text) = builtin::get(source) {
        (format!("built-in `{source}`"), text.to_string())
    } else {
        let path = Path::new(source);
        if !path.exists() {
            return Err(ScenarioError {
                origin: source.into(),
                field: String::new(),
                message: "no such file, and no built-in scenario of that name".into(),
                fix: format!("give a TOML file path or one of the built-ins: {}", builtin::names().join(", ")),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            origin: source.into(),
            field: String::new(),
            message: format!("cannot read the file: {e}"),
            fix: "check the path and its permissions".into(),
        })?;
        (source.to_string(), text)
    };
    let scenario = parse(&origin, &text, overrides)?;
    Ok(LoadedScenario { origin, scenario, overrides: overrides.to_vec(), text })
}

/// Parse scenario text, apply overrides and resolve defaults.
pub fn parse(origin: &str, text: &str, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| ScenarioError {
        origin: origin.into(),
        field: String::new(),
        message: format!("malformed TOML: {}", e.to_string().trim_end()),
        fix: "correct the TOML syntax at the position shown".into(),
    })?;
    let mut root = toml::Value::Table(table);
    for o in overrides {
        apply_override(&mut root, o).map_err(|(field, message, fix)| ScenarioError {
            origin: format!("{origin} (override `{o}`)"),
            field,
            message,
            fix,
        })?;
    }
    let mut scenario: Scenario = serde_path_to_error::deserialize(root).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner().to_string();
        ScenarioError {
            origin: origin.into(),
            field: if field == "." { String::new() } else { field },
            message: inner.trim_end().to_string(),
            fix: "see docs/scenario.md for every field, its unit and its default".into(),
        }
    })?;
    scenario.resolve();
    Ok(scenario)
}

/// Set `path=value` in a TOML table. The value is read as TOML (`0.018`, `[1, 2]`, `"negative"`),
/// or taken as a string when it does not parse.
fn apply_override(root: &mut toml::Value, spec: &str) -> Result<(), (String, String, String)> {
    let Some((path, raw)) = spec.split_once('=') else {
        return Err((String::new(), "an override must look like `path.to.field=value`".into(), "add `=value`".into()));
    };
    let path = path.trim();
    let raw = raw.trim();
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.into()),
    };
    let keys: Vec<&str> = path.split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err((path.into(), "empty component in the field path".into(), "write the path as `a.b.0.c`".into()));
    }
    let mut cur: &mut toml::Value = root;
    for (depth, key) in keys.iter().enumerate() {
        let last = depth + 1 == keys.len();
        let here = keys[..=depth].join(".");
        cur = match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert((*key).to_string(), value);
                    return Ok(());
                }
                t.entry((*key).to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            toml::Value::Array(a) => {
                let idx: usize = key.parse().map_err(|_| {
                    (
                        here.clone(),
                        format!("`{key}` indexes an array and must be a number"),
                        "use an index such as `0`".into(),
                    )
                })?;
                let len = a.len();
                let slot = a.get_mut(idx).ok_or_else(|| {
                    (
                        here.clone(),
                        format!("index {idx} is out of range (the array has {len} elements)"),
                        format!("use an index below {len}"),
                    )
                })?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            _ => {
                return Err((
                    here,
                    "this field holds a value, not a table or an array".into(),
                    "shorten the path to the field itself".into(),
                ));
            }
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests;
