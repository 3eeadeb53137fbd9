//! `dynshape scenarios`: the built-in scenarios, listed with their descriptions, or one as TOML.

use super::command::CommandError;
use crate::scenario::{self, builtin};

/// With `show`, that built-in scenario's TOML text; else one line per built-in, its name and its
/// description.
///
/// # Errors
/// No built-in of that name (the message lists them), or a built-in that does not load (a bug:
/// the built-ins are tested).
pub fn scenarios(show: Option<&str>) -> Result<String, CommandError> {
    if let Some(name) = show {
        return builtin::get(name).map(str::to_string).ok_or_else(|| {
            CommandError::Refused(format!(
                "no built-in scenario `{name}`; the built-ins are: {}",
                builtin::names().join(", ")
            ))
        });
    }
    let mut text = String::new();
    for name in builtin::names() {
        let s = scenario::load(name, &[])?;
        text.push_str(&format!("{name:<22} {}\n", s.scenario.description));
    }
    Ok(text)
}
