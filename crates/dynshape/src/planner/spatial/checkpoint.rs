//! The checkpoint of an interrupted 3-D search: a versioned JSON file from which
//! `dynshape plan SCENARIO --resume FILE` continues the search where it stopped.
//!
//! It holds what identifies the search (the program's version and the resolved scenario: every
//! field with its default filled in and the overrides applied, as text and as a fingerprint of
//! that text) and the search's [`SearchState`]: the batches of poses done, the counts summed over
//! them and every survivor of the criterion so far (`c` and the angle as the bits of their `f64`).
//! The pose-independent work (contact candidates, force closure) is not stored: it is redone on
//! resume, deterministically, and the state is checked against it (space, poses, batches, every
//! survivor a force-closure set of the space).
//!
//! A checkpoint is refused, with the field named, when it was written by another version of the
//! program or of the format, or for another scenario or other settings: a resumed search must be
//! the same search, or its result would silently mix two.
//!
//! Size: about 60 bytes of JSON per survivor of the criterion, counted by
//! `counts.precision_direction` (`plan trifinger_peg`: 638 of its 100,000 samples, about 40 kB).

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::search::SearchState;
use crate::error::Error;

/// The `format` field of a checkpoint file.
pub const FORMAT: &str = "dynshape spatial plan checkpoint";

/// The version of the checkpoint format; a file of another version is refused.
pub const FORMAT_VERSION: u32 = 2;

/// A checkpoint of a 3-D search (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpatialCheckpoint {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`FORMAT_VERSION`] when written.
    pub format_version: u32,
    /// The version of the program that wrote it (a resumed search must run the same code).
    pub program_version: String,
    /// The scenario's name (for the messages).
    pub scenario_name: String,
    /// FNV-1a (64 bits, hexadecimal) of `resolved_scenario`.
    pub scenario_fingerprint: String,
    /// The resolved scenario as compact JSON text: compared as text on resume (a number read back
    /// from JSON may differ from the one written in its last bit; text does not).
    pub resolved_scenario: String,
    /// The search's state.
    pub search: SearchState,
    /// FNV-1a (64 bits, hexadecimal) of the checkpoint's canonical content: its compact JSON with
    /// this field empty. An edit anywhere (a count, a survivor, the progress) is refused on resume.
    pub content_fingerprint: String,
}

/// FNV-1a, 64 bits, of `text`, as 16 hexadecimal digits: a fingerprint, not a cryptographic hash
/// (it tells an edited scenario from the original, not a forged one).
pub fn fingerprint(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The first place where `a` and `b` differ, as a dotted path (`plan.seed`), with both values;
/// `None` when equal.
pub fn first_difference(a: &Value, b: &Value, path: &str) -> Option<(String, String, String)> {
    let join = |k: &str| if path.is_empty() { k.to_string() } else { format!("{path}.{k}") };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                (Some(u), Some(v)) => first_difference(u, v, &join(k)),
                (u, v) => Some((join(k), show(u), show(v))),
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            x.iter().zip(y).enumerate().find_map(|(i, (u, v))| first_difference(u, v, &join(&i.to_string())))
        }
        _ if a == b => None,
        _ => Some((
            if path.is_empty() { "(the whole scenario)".into() } else { path.to_string() },
            a.to_string(),
            b.to_string(),
        )),
    }
}

fn show(v: Option<&Value>) -> String {
    v.map_or_else(|| "(absent)".to_string(), Value::to_string)
}

/// The fix of every refusal.
const FIX: &str = "resume with the same scenario, --set overrides and program version that wrote the checkpoint, \
                   or start the search afresh without --resume";

impl SpatialCheckpoint {
    /// The checkpoint of `search`, a state of the search of the scenario `name` whose resolved
    /// scenario is `resolved` (compact JSON text), written by program version `program_version`.
    pub fn new(name: &str, resolved: String, program_version: &str, search: SearchState) -> Self {
        let mut ck = SpatialCheckpoint {
            format: FORMAT.to_string(),
            format_version: FORMAT_VERSION,
            program_version: program_version.to_string(),
            scenario_name: name.to_string(),
            scenario_fingerprint: fingerprint(&resolved),
            resolved_scenario: resolved,
            search,
            content_fingerprint: String::new(),
        };
        ck.content_fingerprint = ck.content_fingerprint_now();
        ck
    }

    /// The fingerprint of this checkpoint's content as it is now (see
    /// [`SpatialCheckpoint::content_fingerprint`]).
    fn content_fingerprint_now(&self) -> String {
        let blank = SpatialCheckpoint { content_fingerprint: String::new(), ..self.clone() };
        fingerprint(&serde_json::to_string(&blank).unwrap_or_default())
    }

    /// Read a checkpoint from its JSON text: the format and its version first (so that a file of
    /// another version is named as such, not as a field error), then every field.
    ///
    /// # Errors
    /// Not JSON, not a checkpoint, another format version, or a missing or malformed field (named).
    pub fn from_json(text: &str) -> Result<Self, Error> {
        let v: Value = serde_json::from_str(text).map_err(|e| {
            Error::invalid("checkpoint", format!("not JSON: {e}"), "give a checkpoint file that dynshape plan wrote")
        })?;
        if v.get("format").and_then(Value::as_str) != Some(FORMAT) {
            return Err(Error::invalid(
                "checkpoint.format",
                format!("not a checkpoint of the 3-D planner (`format` is not {FORMAT:?})"),
                "give the checkpoint file that an interrupted `dynshape plan` wrote",
            ));
        }
        let version = v.get("format_version").and_then(Value::as_u64);
        if version != Some(u64::from(FORMAT_VERSION)) {
            return Err(Error::invalid(
                "checkpoint.format_version",
                format!(
                    "format version {} is not this program's ({FORMAT_VERSION})",
                    version.map_or_else(|| "(none)".to_string(), |n| n.to_string())
                ),
                FIX,
            ));
        }
        serde_path_to_error::deserialize(v).map_err(|e| {
            let path = e.path().to_string();
            Error::invalid(format!("checkpoint.{path}"), e.inner().to_string(), "give the checkpoint file unedited")
        })
    }

    /// The search state, when this checkpoint was written by `program_version` for the resolved
    /// scenario `resolved` (compact JSON text).
    ///
    /// # Errors
    /// Another program version, an edited file (the fingerprint does not match its scenario), or
    /// another scenario or other settings: the first field that differs is named.
    pub fn state_for(&self, resolved: &str, program_version: &str) -> Result<&SearchState, Error> {
        if self.program_version != program_version {
            return Err(Error::invalid(
                "checkpoint.program_version",
                format!("written by dynshape {}, this is {program_version}", self.program_version),
                FIX,
            ));
        }
        if fingerprint(&self.resolved_scenario) != self.scenario_fingerprint {
            return Err(Error::invalid(
                "checkpoint.scenario_fingerprint",
                "does not match the checkpoint's own scenario: the file was edited",
                FIX,
            ));
        }
        if self.content_fingerprint_now() != self.content_fingerprint {
            return Err(Error::invalid(
                "checkpoint.content_fingerprint",
                "does not match the checkpoint's content: the file was edited",
                FIX,
            ));
        }
        if self.resolved_scenario == resolved {
            return Ok(&self.search);
        }
        let parse = |t: &str| serde_json::from_str::<Value>(t).unwrap_or(Value::Null);
        let (field, then, now) = first_difference(&parse(&self.resolved_scenario), &parse(resolved), "")
            .unwrap_or_else(|| ("(the whole scenario)".into(), "one text".into(), "another".into()));
        Err(Error::invalid(
            format!("checkpoint.resolved_scenario.{field}"),
            format!(
                "the checkpoint is of another search of `{}`: `{field}` was {then}, is {now} in this run",
                self.scenario_name
            ),
            FIX,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::spatial::search::{PoseCounts, SearchProgress, SurvivorRecord};

    fn state() -> SearchState {
        SearchState {
            progress: SearchProgress {
                batches_done: 1,
                batches: 3,
                poses_done: 8,
                poses: 20,
                candidates_done: 5,
                candidates: 40,
            },
            space: 40,
            counts: PoseCounts { evaluated: 5, ..PoseCounts::default() },
            survivors: vec![SurvivorRecord(3, 0, 7, 2.5f64.to_bits(), 0.1f64.to_bits())],
        }
    }

    #[test]
    fn fingerprint_is_fnv1a_64() {
        // The published FNV-1a test vectors.
        assert_eq!(fingerprint(""), "cbf29ce484222325");
        assert_eq!(fingerprint("a"), "af63dc4c8601ec8c");
        assert_eq!(fingerprint("foobar"), "85944171f73967e8");
    }

    #[test]
    fn a_checkpoint_round_trips_and_is_refused_for_another_scenario_or_version() {
        let resolved = r#"{"name":"x","plan":{"seed":1,"top_k":5}}"#;
        let ck = SpatialCheckpoint::new("x", resolved.to_string(), "0.1.0", state());
        let text = serde_json::to_string_pretty(&ck).unwrap();
        let back = SpatialCheckpoint::from_json(&text).unwrap();
        assert_eq!(back, ck);
        assert_eq!(back.state_for(resolved, "0.1.0").unwrap(), &state());

        let other = r#"{"name":"x","plan":{"seed":2,"top_k":5}}"#;
        let e = back.state_for(other, "0.1.0").unwrap_err().to_string();
        assert!(e.contains("checkpoint.resolved_scenario.plan.seed") && e.contains("was 1, is 2"), "{e}");
        let e = back.state_for(resolved, "0.2.0").unwrap_err().to_string();
        assert!(e.contains("checkpoint.program_version") && e.contains("0.1.0"), "{e}");

        let edited = text.replace("\\\"seed\\\":1", "\\\"seed\\\":3");
        assert_ne!(edited, text);
        let e = SpatialCheckpoint::from_json(&edited).unwrap().state_for(resolved, "0.1.0").unwrap_err().to_string();
        assert!(e.contains("checkpoint.scenario_fingerprint"), "{e}");

        // Any edit of the search state (a stage count raised by 1e6, a survivor's c) is refused.
        let compact = serde_json::to_string(&ck).unwrap();
        for (from, to) in
            [("\"batches_done\":1", "\"batches_done\":1000001"), ("\"evaluated\":5", "\"evaluated\":1000005")]
        {
            let edited = compact.replace(from, to);
            assert_ne!(edited, compact, "{from}");
            let e =
                SpatialCheckpoint::from_json(&edited).unwrap().state_for(resolved, "0.1.0").unwrap_err().to_string();
            assert!(e.contains("checkpoint.content_fingerprint") && e.contains("edited"), "{e}");
        }
    }

    #[test]
    fn a_file_of_another_format_or_version_or_malformed_is_refused_naming_the_field() {
        let ck = SpatialCheckpoint::new("x", "{}".to_string(), "0.1.0", state());
        let text = serde_json::to_string(&ck).unwrap();
        let e = SpatialCheckpoint::from_json("[1, 2").unwrap_err().to_string();
        assert!(e.contains("not JSON"), "{e}");
        let e = SpatialCheckpoint::from_json(r#"{"format": "other"}"#).unwrap_err().to_string();
        assert!(e.contains("checkpoint.format"), "{e}");
        let e = SpatialCheckpoint::from_json(&text.replace("\"format_version\":2", "\"format_version\":9"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("checkpoint.format_version") && e.contains('9'), "{e}");
        let e = SpatialCheckpoint::from_json(&text.replace("\"batches_done\":1", "\"batches_done\":\"one\""))
            .unwrap_err()
            .to_string();
        assert!(e.contains("checkpoint.search.progress.batches_done"), "{e}");
    }
}
