//! Scenario files: the TOML description of a hand, an object, a grasp and a task, the built-in
//! scenarios, command-line overrides (`path.to.field=value`), and the construction of the models.

pub mod assets;
pub mod built;
pub mod builtin;
pub mod resolve;
pub mod schema;
pub mod settings;
pub mod spatial_plan;

use std::fmt;
use std::path::Path;

pub use built::BuiltScenario;
pub use resolve::build;
pub use schema::Scenario;
pub use settings::{plan_settings, refine_settings};
pub use spatial_plan::spatial_plan_settings;

use crate::error::Error;

/// A scenario that could not be read or built. Every variant says where (file, [`Self::origin`]),
/// which field ([`Self::field`], empty when none), what ([`Self::message`]) and the fix
/// ([`Self::fix`]); `Display` writes `<origin>: field <field>: <message>` and the fix on a second
/// line, and [`std::error::Error::source`] gives the underlying error where there is one.
#[derive(Debug)]
#[non_exhaustive]
pub enum ScenarioError {
    /// The source is neither a file nor the name of a built-in scenario.
    NotFound {
        /// The path or name as given.
        origin: String,
    },
    /// The file exists but cannot be read.
    Unreadable {
        /// The path.
        origin: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not one that is read (a device, a FIFO, a directory, too large, not text).
    Refused {
        /// The path.
        origin: String,
        /// What is wrong.
        reason: String,
        /// What would fix it.
        fix: String,
    },
    /// The text is not TOML.
    MalformedToml {
        /// The file, or `built-in <name>`.
        origin: String,
        /// The parser's error, with the position (boxed: it is large).
        source: Box<toml::de::Error>,
    },
    /// A command-line override could not be applied.
    BadOverride {
        /// The file, or `built-in <name>`.
        origin: String,
        /// The override as given (`path=value`).
        spec: String,
        /// What is wrong with it.
        source: OverrideError,
    },
    /// The TOML does not fit the schema (unknown field, wrong type, missing table).
    Schema {
        /// The file, or `built-in <name>`.
        origin: String,
        /// Dotted path of the field (empty when the error is at the top).
        field: String,
        /// The deserialiser's error (boxed: it is large).
        source: Box<toml::de::Error>,
    },
    /// A field has a value the model cannot take.
    Invalid {
        /// The file, or `built-in <name>`.
        origin: String,
        /// The library's error, which names the field.
        source: Error,
    },
}

impl ScenarioError {
    /// Attach an origin to a library error.
    pub fn from_error(origin: &str, e: Error) -> Self {
        ScenarioError::Invalid { origin: origin.into(), source: e }
    }

    /// The file, or `built-in <name>` (with the override, for a bad override).
    pub fn origin(&self) -> String {
        match self {
            ScenarioError::NotFound { origin }
            | ScenarioError::Unreadable { origin, .. }
            | ScenarioError::Refused { origin, .. }
            | ScenarioError::MalformedToml { origin, .. }
            | ScenarioError::Schema { origin, .. }
            | ScenarioError::Invalid { origin, .. } => origin.clone(),
            ScenarioError::BadOverride { origin, spec, .. } => format!("{origin} (override `{}`)", shortened(spec)),
        }
    }

    /// Dotted path of the field; empty when the error is not about one field (a syntax error).
    pub fn field(&self) -> String {
        match self {
            ScenarioError::NotFound { .. }
            | ScenarioError::Unreadable { .. }
            | ScenarioError::Refused { .. }
            | ScenarioError::MalformedToml { .. } => String::new(),
            ScenarioError::BadOverride { source, .. } => source.field(),
            ScenarioError::Schema { field, .. } => field.clone(),
            ScenarioError::Invalid { source, .. } => match source {
                Error::InvalidField { field, .. } | Error::Geometry { field, .. } => field.clone(),
            },
        }
    }

    /// What is wrong.
    pub fn message(&self) -> String {
        match self {
            ScenarioError::NotFound { .. } => "no such file, and no built-in scenario of that name".into(),
            ScenarioError::Unreadable { source, .. } => format!("cannot read the file: {source}"),
            ScenarioError::Refused { reason, .. } => reason.clone(),
            ScenarioError::MalformedToml { source, .. } => {
                format!("malformed TOML: {}", source.to_string().trim_end())
            }
            ScenarioError::BadOverride { source, .. } => source.to_string(),
            ScenarioError::Schema { source, .. } => source.to_string().trim_end().to_string(),
            ScenarioError::Invalid { source, .. } => match source {
                Error::InvalidField { reason, .. } | Error::Geometry { reason, .. } => reason.clone(),
            },
        }
    }

    /// What would fix it (empty when there is nothing to say).
    pub fn fix(&self) -> String {
        match self {
            ScenarioError::NotFound { .. } => {
                format!("give a TOML file path or one of the built-ins: {}", builtin::names().join(", "))
            }
            ScenarioError::Unreadable { .. } => "check the path and its permissions".into(),
            ScenarioError::Refused { fix, .. } => fix.clone(),
            ScenarioError::MalformedToml { .. } => "correct the TOML syntax at the position shown".into(),
            ScenarioError::BadOverride { source, .. } => source.fix(),
            ScenarioError::Schema { .. } => "see docs/scenario.md for every field, its unit and its default".into(),
            ScenarioError::Invalid { source, .. } => match source {
                Error::InvalidField { fix, .. } => fix.clone(),
                Error::Geometry { .. } => "check the shape's vertices".into(),
            },
        }
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.origin())?;
        let field = self.field();
        if !field.is_empty() {
            write!(f, "field `{field}`: ")?;
        }
        write!(f, "{}", self.message())?;
        let fix = self.fix();
        if !fix.is_empty() {
            write!(f, "\n  fix: {fix}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ScenarioError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ScenarioError::NotFound { .. } | ScenarioError::Refused { .. } => None,
            ScenarioError::Unreadable { source, .. } => Some(source),
            ScenarioError::MalformedToml { source, .. } | ScenarioError::Schema { source, .. } => Some(source.as_ref()),
            ScenarioError::BadOverride { source, .. } => Some(source),
            ScenarioError::Invalid { source, .. } => Some(source),
        }
    }
}

/// An override (`path.to.field=value`) that cannot be applied. `Display` gives what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum OverrideError {
    /// No `=` in the override.
    #[error("an override must look like `path.to.field=value`")]
    NoValue,
    /// An integer past TOML's range (a scenario holds 64-bit signed integers).
    #[error(
        "the integer {value} lies outside the range a scenario holds, [-2^63, 2^63 - 1] = [-9223372036854775808, 9223372036854775807]"
    )]
    IntegerOutOfRange {
        /// The field's path.
        path: String,
        /// The value as given.
        value: String,
    },
    /// A path such as `a..b`.
    #[error("empty component in the field path")]
    EmptyComponent {
        /// The path as given.
        path: String,
    },
    /// A non-numeric key where the path meets an array.
    #[error("`{key}` indexes an array and must be a number")]
    NotAnIndex {
        /// The path up to the key.
        path: String,
        /// The key.
        key: String,
    },
    /// An array index past the end.
    #[error("index {index} is out of range (the array has {len} elements)")]
    IndexOutOfRange {
        /// The path up to the index.
        path: String,
        /// The index.
        index: usize,
        /// Elements of the array.
        len: usize,
    },
    /// A path longer than [`MAX_OVERRIDE_PATH_COMPONENTS`] (no scenario field is that deep; a
    /// bound keeps a runaway path from building a table nested beyond what the stack can hold).
    #[error("the field path has {components} components; `--set` paths are limited to {limit}")]
    PathTooLong {
        /// Components in the path as given.
        components: usize,
        /// [`MAX_OVERRIDE_PATH_COMPONENTS`].
        limit: usize,
    },
    /// The path goes on past a plain value.
    #[error("this field holds a value, not a table or an array")]
    NotAContainer {
        /// The path up to the value.
        path: String,
    },
}

impl OverrideError {
    /// Dotted path of the field (empty when the override has no path).
    pub fn field(&self) -> String {
        match self {
            OverrideError::NoValue | OverrideError::PathTooLong { .. } => String::new(),
            OverrideError::EmptyComponent { path }
            | OverrideError::NotAnIndex { path, .. }
            | OverrideError::IndexOutOfRange { path, .. }
            | OverrideError::NotAContainer { path }
            | OverrideError::IntegerOutOfRange { path, .. } => path.clone(),
        }
    }

    /// What would fix it.
    pub fn fix(&self) -> String {
        match self {
            OverrideError::NoValue => "add `=value`".into(),
            OverrideError::EmptyComponent { .. } => "write the path as `a.b.0.c`".into(),
            OverrideError::NotAnIndex { .. } => "use an index such as `0`".into(),
            OverrideError::IndexOutOfRange { len, .. } => format!("use an index below {len}"),
            OverrideError::NotAContainer { .. } => "shorten the path to the field itself".into(),
            OverrideError::PathTooLong { .. } => {
                "give the dotted path of one scenario field (see docs/scenario.md; the deepest has 6 components)".into()
            }
            OverrideError::IntegerOutOfRange { .. } => "give an integer in [0, 9223372036854775807]".into(),
        }
    }
}

/// The most components an override's field path may have (`--set a.b.0.c=...` has 4). The
/// deepest scenario fields (`hand.fingers.0.links.1.inertia.0`) have 6.
pub const MAX_OVERRIDE_PATH_COMPONENTS: usize = 64;

/// `text` cut to its first 120 characters with `...` when longer, for quoting input in a message.
fn shortened(text: &str) -> String {
    const KEEP: usize = 120;
    match text.char_indices().nth(KEEP) {
        Some((at, _)) => format!("{}... ({} characters)", &text[..at], text.chars().count()),
        None => text.to_string(),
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
    let (origin, text) = read(source)?;
    let scenario = parse(&origin, &text, overrides)?;
    Ok(LoadedScenario { origin, scenario, overrides: overrides.to_vec(), text })
}

/// The origin (`built-in `name`` or the path) and the text of a built-in name or a file path, as
/// [`load`] reads them, without parsing.
pub fn read(source: &str) -> Result<(String, String), ScenarioError> {
    if let Some(text) = builtin::get(source) {
        return Ok((format!("{BUILTIN_ORIGIN_PREFIX}`{source}`"), text.to_string()));
    }
    let path = Path::new(source);
    if !path.exists() {
        return Err(ScenarioError::NotFound { origin: source.into() });
    }
    let refused =
        |r: assets::FileRefusal| ScenarioError::Refused { origin: source.into(), reason: r.reason, fix: r.fix };
    let bytes = assets::read_file(path, assets::FileKind::Scenario).map_err(refused)?;
    let text = assets::text_of(bytes, &format!("`{source}`"), "a scenario file (TOML text)").map_err(refused)?;
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json")) {
        let toml = toml_of_json(&text).map_err(|e| ScenarioError::from_error(source, e))?;
        return Ok((source.to_string(), toml));
    }
    Ok((source.to_string(), text))
}

/// The TOML text of a scenario written as JSON: a result's JSON (its `scenario`, the scenario
/// resolved with every default, is taken) or a scenario object itself. JSON's `null`s are left
/// out (TOML has none; an absent field takes its default).
fn toml_of_json(text: &str) -> Result<String, Error> {
    let refuse = |what: String| {
        Error::invalid(
            "scenario",
            what,
            "give a scenario TOML file, or the JSON a command wrote (`--json` or `--out`), whose `scenario` is rerun",
        )
    };
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| refuse(format!("malformed JSON: {e}")))?;
    let mut scenario = match value {
        serde_json::Value::Object(mut o) if o.get("scenario").is_some_and(serde_json::Value::is_object) => {
            o.remove("scenario").unwrap_or_default()
        }
        v @ serde_json::Value::Object(_) => v,
        _ => return Err(refuse("the JSON is not an object".into())),
    };
    fn drop_nulls(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(o) => {
                o.retain(|_, x| !x.is_null());
                o.values_mut().for_each(drop_nulls);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(drop_nulls),
            _ => {}
        }
    }
    drop_nulls(&mut scenario);
    let table = toml::Value::try_from(&scenario).map_err(|e| refuse(format!("not a scenario: {e}")))?;
    toml::to_string(&table).map_err(|e| refuse(format!("not a scenario: {e}")))
}

/// Parse scenario text, apply overrides and resolve defaults. The files the scenario names are read
/// relative to the directory of `origin` (a path), or from the built-in files when `origin` is
/// `built-in <name>` (as [`load`] writes it).
pub fn parse(origin: &str, text: &str, overrides: &[String]) -> Result<Scenario, ScenarioError> {
    let table: toml::Table =
        text.parse().map_err(|e| ScenarioError::MalformedToml { origin: origin.into(), source: Box::new(e) })?;
    let mut root = toml::Value::Table(table);
    for o in overrides {
        apply_override(&mut root, o).map_err(|e| ScenarioError::BadOverride {
            origin: origin.into(),
            spec: o.clone(),
            source: e,
        })?;
    }
    let mut scenario: Scenario = serde_path_to_error::deserialize(root).map_err(|e| {
        let field = e.path().to_string();
        ScenarioError::Schema {
            origin: origin.into(),
            field: if field == "." { String::new() } else { field },
            source: Box::new(e.into_inner()),
        }
    })?;
    scenario.resolve();
    scenario.builtin_files |= origin.starts_with(BUILTIN_ORIGIN_PREFIX);
    scenario.assets = if scenario.builtin_files {
        assets::AssetRoot::Builtin
    } else {
        assets::AssetRoot::of_scenario_file(Path::new(origin))
    };
    Ok(scenario)
}

/// How [`load`] names a built-in scenario's origin: `built-in `name``.
const BUILTIN_ORIGIN_PREFIX: &str = "built-in ";

/// Whether `raw` is a decimal integer (optional sign, digits and `_` separators).
fn is_integer_literal(raw: &str) -> bool {
    let digits = raw.strip_prefix(['+', '-']).unwrap_or(raw);
    digits.starts_with(|c: char| c.is_ascii_digit()) && digits.chars().all(|c| c.is_ascii_digit() || c == '_')
}

/// Set `path=value` in a TOML table. The value is read as TOML (`0.018`, `[1, 2]`, `"negative"`),
/// or taken as a string when it does not parse.
fn apply_override(root: &mut toml::Value, spec: &str) -> Result<(), OverrideError> {
    let Some((path, raw)) = spec.split_once('=') else {
        return Err(OverrideError::NoValue);
    };
    let path = path.trim();
    let raw = raw.trim();
    let components = path.split('.').count();
    if components > MAX_OVERRIDE_PATH_COMPONENTS {
        return Err(OverrideError::PathTooLong { components, limit: MAX_OVERRIDE_PATH_COMPONENTS });
    }
    let value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.into())),
        // An integer TOML cannot hold would otherwise become a string ("expected u64").
        Err(_) if is_integer_literal(raw) => {
            return Err(OverrideError::IntegerOutOfRange { path: path.into(), value: raw.into() });
        }
        Err(_) => toml::Value::String(raw.into()),
    };
    let keys: Vec<&str> = path.split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(OverrideError::EmptyComponent { path: path.into() });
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
                let index: usize = key
                    .parse()
                    .map_err(|_| OverrideError::NotAnIndex { path: here.clone(), key: (*key).to_string() })?;
                let len = a.len();
                let slot = a.get_mut(index).ok_or(OverrideError::IndexOutOfRange { path: here, index, len })?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                slot
            }
            _ => return Err(OverrideError::NotAContainer { path: here }),
        };
    }
    Ok(())
}

#[cfg(test)]
mod budget_tests;
#[cfg(test)]
mod docs_tests;
#[cfg(test)]
mod tests;
