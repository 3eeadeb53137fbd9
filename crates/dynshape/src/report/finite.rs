//! The last check before output: before a result is turned into JSON (where `serde_json` would write
//! a NaN or an infinity as `null` without a word), every floating-point number in it is checked,
//! and the first non-finite one is an error naming its field path. Such a number is a bug of the
//! library, not of the input (inputs are checked when the scenario is built): the CLI reports it
//! with exit status 70 (`EX_SOFTWARE`), see [`NonFiniteOutput`].

use std::fmt::{self, Display};

use serde::ser::{self, Serialize};

/// A result holds a non-finite number: a bug report (the CLI's exit status 70).
#[derive(Debug, Clone, PartialEq)]
pub struct NonFiniteOutput {
    /// What was checked (`analysis`, `monte_carlo`, ...).
    pub what: String,
    /// The dotted path of the field inside it, as in the JSON (`contacts.0.friction.margin_n`).
    pub path: String,
    /// The value (NaN or an infinity).
    pub value: f64,
}

impl Display for NonFiniteOutput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "internal error: the {} result holds the non-finite number {} at `{}`; no output was written. \
             This is a bug of dynshape: please report it with the command line",
            self.what, self.value, self.path
        )
    }
}

impl std::error::Error for NonFiniteOutput {}

/// `Ok` when every `f32`/`f64` that `value` serialises is finite, else the first non-finite one
/// with its path. `what` names the result in the message.
///
/// # Errors
/// [`NonFiniteOutput`] for the first non-finite number (in serialisation order).
pub fn check_finite<T: Serialize + ?Sized>(what: &str, value: &T) -> Result<(), NonFiniteOutput> {
    match value.serialize(Walk { path: String::new() }) {
        Ok(()) => Ok(()),
        Err(Stop::Found { path, value }) => Err(NonFiniteOutput { what: what.into(), path, value }),
        // A value serde cannot serialise fails again, with its own error, when it is written.
        Err(Stop::Other(_)) => Ok(()),
    }
}

/// Why the walk stopped.
#[derive(Debug)]
enum Stop {
    Found { path: String, value: f64 },
    Other(String),
}

impl Display for Stop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Stop::Found { path, value } => write!(f, "{path} = {value}"),
            Stop::Other(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for Stop {}

impl ser::Error for Stop {
    fn custom<T: Display>(msg: T) -> Self {
        Stop::Other(msg.to_string())
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() { key.to_string() } else { format!("{path}.{key}") }
}

/// A serializer that only looks at numbers, with the path of the value it serialises.
struct Walk {
    path: String,
}

impl Walk {
    fn float(self, v: f64) -> Result<(), Stop> {
        if v.is_finite() { Ok(()) } else { Err(Stop::Found { path: self.path, value: v }) }
    }
}

/// The compound serializers: the path of the compound and the next element's index.
struct Compound {
    path: String,
    next: usize,
    key: Option<String>,
}

impl Compound {
    fn element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Stop> {
        let path = join(&self.path, &self.next.to_string());
        self.next += 1;
        value.serialize(Walk { path })
    }

    fn field<T: Serialize + ?Sized>(&mut self, key: &str, value: &T) -> Result<(), Stop> {
        value.serialize(Walk { path: join(&self.path, key) })
    }
}

macro_rules! ignore {
    ($($name:ident: $t:ty),*) => {
        $(fn $name(self, _v: $t) -> Result<(), Stop> { Ok(()) })*
    };
}

impl ser::Serializer for Walk {
    type Ok = ();
    type Error = Stop;
    type SerializeSeq = Compound;
    type SerializeTuple = Compound;
    type SerializeTupleStruct = Compound;
    type SerializeTupleVariant = Compound;
    type SerializeMap = Compound;
    type SerializeStruct = Compound;
    type SerializeStructVariant = Compound;

    ignore!(serialize_bool: bool, serialize_i8: i8, serialize_i16: i16, serialize_i32: i32, serialize_i64: i64,
        serialize_i128: i128, serialize_u8: u8, serialize_u16: u16, serialize_u32: u32, serialize_u64: u64,
        serialize_u128: u128, serialize_char: char, serialize_str: &str, serialize_bytes: &[u8]);

    fn serialize_f32(self, v: f32) -> Result<(), Stop> {
        self.float(f64::from(v))
    }
    fn serialize_f64(self, v: f64) -> Result<(), Stop> {
        self.float(v)
    }
    fn serialize_none(self) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<(), Stop> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_unit_struct(self, _name: &'static str) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_unit_variant(self, _name: &'static str, _index: u32, _variant: &'static str) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(self, _name: &'static str, value: &T) -> Result<(), Stop> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
        value: &T,
    ) -> Result<(), Stop> {
        value.serialize(Walk { path: join(&self.path, variant) })
    }
    fn serialize_seq(self, _len: Option<usize>) -> Result<Compound, Stop> {
        Ok(Compound { path: self.path, next: 0, key: None })
    }
    fn serialize_tuple(self, _len: usize) -> Result<Compound, Stop> {
        Ok(Compound { path: self.path, next: 0, key: None })
    }
    fn serialize_tuple_struct(self, _name: &'static str, _len: usize) -> Result<Compound, Stop> {
        Ok(Compound { path: self.path, next: 0, key: None })
    }
    fn serialize_tuple_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
        _len: usize,
    ) -> Result<Compound, Stop> {
        Ok(Compound { path: join(&self.path, variant), next: 0, key: None })
    }
    fn serialize_map(self, _len: Option<usize>) -> Result<Compound, Stop> {
        Ok(Compound { path: self.path, next: 0, key: None })
    }
    fn serialize_struct(self, _name: &'static str, _len: usize) -> Result<Compound, Stop> {
        Ok(Compound { path: self.path, next: 0, key: None })
    }
    fn serialize_struct_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
        _len: usize,
    ) -> Result<Compound, Stop> {
        Ok(Compound { path: join(&self.path, variant), next: 0, key: None })
    }
}

impl ser::SerializeSeq for Compound {
    type Ok = ();
    type Error = Stop;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Stop> {
        self.element(value)
    }
    fn end(self) -> Result<(), Stop> {
        Ok(())
    }
}

impl ser::SerializeTuple for Compound {
    type Ok = ();
    type Error = Stop;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Stop> {
        self.element(value)
    }
    fn end(self) -> Result<(), Stop> {
        Ok(())
    }
}

impl ser::SerializeTupleStruct for Compound {
    type Ok = ();
    type Error = Stop;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Stop> {
        self.element(value)
    }
    fn end(self) -> Result<(), Stop> {
        Ok(())
    }
}

impl ser::SerializeTupleVariant for Compound {
    type Ok = ();
    type Error = Stop;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Stop> {
        self.element(value)
    }
    fn end(self) -> Result<(), Stop> {
        Ok(())
    }
}

impl ser::SerializeMap for Compound {
    type Ok = ();
    type Error = Stop;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, key: &T) -> Result<(), Stop> {
        // The key as JSON would write it (a string key without its quotes).
        let text = match serde_json::to_value(key) {
            Ok(serde_json::Value::String(s)) => s,
            Ok(other) => other.to_string(),
            Err(_) => self.next.to_string(),
        };
        self.key = Some(text);
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Stop> {
        let key = self.key.take().unwrap_or_else(|| self.next.to_string());
        self.next += 1;
        self.field(&key, value)
    }
    fn end(self) -> Result<(), Stop> {
        Ok(())
    }
}

impl ser::SerializeStruct for Compound {
    type Ok = ();
    type Error = Stop;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, value: &T) -> Result<(), Stop> {
        self.field(key, value)
    }
    fn end(self) -> Result<(), Stop> {
        Ok(())
    }
}

impl ser::SerializeStructVariant for Compound {
    type Ok = ();
    type Error = Stop;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, key: &'static str, value: &T) -> Result<(), Stop> {
        self.field(key, value)
    }
    fn end(self) -> Result<(), Stop> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    #[derive(serde::Serialize)]
    #[serde(tag = "kind", rename_all = "snake_case")]
    enum Reason {
        Slip { margin_n: f64 },
    }

    #[derive(serde::Serialize)]
    struct Report {
        feasible: bool,
        condition_number: Option<f64>,
        singular_values: Vec<f64>,
        reasons: Vec<Reason>,
        by_name: BTreeMap<String, (f32, f64)>,
    }

    fn report() -> Report {
        Report {
            feasible: true,
            condition_number: None,
            singular_values: vec![1.0, 0.5],
            reasons: vec![Reason::Slip { margin_n: 1.0 }],
            by_name: BTreeMap::from([("a".to_string(), (1.0, 2.0))]),
        }
    }

    #[test]
    fn finite_results_pass_and_absent_values_are_not_numbers() {
        assert_eq!(check_finite("analysis", &report()), Ok(()));
    }

    #[test]
    fn the_first_non_finite_number_is_named_by_its_json_path() {
        let path = |r: &Report| check_finite("analysis", r).expect_err("non-finite").path;
        let mut r = report();
        r.singular_values[1] = f64::NAN;
        assert_eq!(path(&r), "singular_values.1");
        let mut r = report();
        r.condition_number = Some(f64::INFINITY);
        assert_eq!(path(&r), "condition_number");
        let mut r = report();
        r.reasons[0] = Reason::Slip { margin_n: f64::NEG_INFINITY };
        let e = check_finite("analysis", &r).expect_err("non-finite");
        assert_eq!((e.path.as_str(), e.value), ("reasons.0.margin_n", f64::NEG_INFINITY));
        assert!(e.to_string().contains("`reasons.0.margin_n`") && e.to_string().contains("bug"), "{e}");
        let mut r = report();
        r.by_name.insert("b".into(), (f32::NAN, 0.0));
        assert_eq!(path(&r), "by_name.b.0");
    }
}
