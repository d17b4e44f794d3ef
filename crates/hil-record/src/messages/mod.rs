//! The recorded messages: one struct per channel, JSON-encoded (`message_encoding = "json"`,
//! schema encoding `jsonschema`), SI units in the field names.
//!
//! Floats are written by `serde_json` in shortest round-trip form, so a recorded value reads
//! back to the same bits. A non-finite value (the model's swing-leg foot point, the VPP model's
//! residual leg) is written as `null` and reads back as NaN ([`FiniteOrNull`]).

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::{json, Value};

mod bench;
mod model;

pub use bench::*;
pub use model::*;

/// A float that is written as `null` when it is not finite and read back from `null` as NaN.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FiniteOrNull(pub f64);

impl Serialize for FiniteOrNull {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.0.is_finite() {
            s.serialize_f64(self.0)
        } else {
            s.serialize_none()
        }
    }
}

impl<'de> Deserialize<'de> for FiniteOrNull {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(FiniteOrNull(
            Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN),
        ))
    }
}

pub(crate) fn n2(a: [f64; 2]) -> [FiniteOrNull; 2] {
    [FiniteOrNull(a[0]), FiniteOrNull(a[1])]
}
pub(crate) fn n3(a: [f64; 3]) -> [FiniteOrNull; 3] {
    [FiniteOrNull(a[0]), FiniteOrNull(a[1]), FiniteOrNull(a[2])]
}
pub(crate) fn n6(a: [f64; 6]) -> [FiniteOrNull; 6] {
    a.map(FiniteOrNull)
}
pub(crate) fn f2(a: [FiniteOrNull; 2]) -> [f64; 2] {
    [a[0].0, a[1].0]
}

/// Constants for the derived values.
#[derive(Debug, Clone, Copy)]
pub struct Scales {
    /// m g, N.
    pub body_weight_n: f64,
    /// m g l_0, N m (hip torque normalisation).
    pub torque_scale_n_m: f64,
}

/// A JSON schema (draft 2020-12) for the shape of `example`: numbers may be `null` (a
/// non-finite value), integers are integers.
pub fn json_schema_of(title: &str, example: &Value) -> Value {
    fn of(v: &Value) -> Value {
        match v {
            Value::Null => json!({"type": ["number", "null"]}),
            Value::Bool(_) => json!({"type": "boolean"}),
            Value::Number(n) if n.is_u64() || n.is_i64() => json!({"type": "integer"}),
            Value::Number(_) => json!({"type": ["number", "null"]}),
            Value::String(_) => json!({"type": "string"}),
            Value::Array(a) => match a.first() {
                Some(first) => json!({"type": "array", "items": of(first)}),
                None => json!({"type": "array"}),
            },
            Value::Object(o) => {
                let props: serde_json::Map<String, Value> =
                    o.iter().map(|(k, v)| (k.clone(), of(v))).collect();
                let required: Vec<&String> = o.keys().collect();
                json!({"type": "object", "properties": props, "required": required})
            }
        }
    }
    let mut s = of(example);
    s["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
    s["title"] = json!(title);
    s
}

/// Example values of every JSON channel's message (for the schemas): floats as `0.5` so that
/// they are typed as numbers, not integers.
pub fn example_value<T: Serialize>(m: &T) -> Value {
    fn floatify(v: &mut Value, path_is_int: bool) {
        match v {
            Value::Array(a) => a.iter_mut().for_each(|x| floatify(x, path_is_int)),
            Value::Object(o) => o.iter_mut().for_each(|(k, x)| {
                let int = matches!(
                    k.as_str(),
                    "tick"
                        | "bench_tick"
                        | "status_code"
                        | "iterations"
                        | "active_code"
                        | "state_code"
                        | "stop_bench_tick"
                        | "parked_bench_tick"
                        | "held_control_ticks"
                        | "hold_limit_control_ticks"
                );
                floatify(x, int)
            }),
            Value::Number(_) if !path_is_int => *v = json!(0.5),
            _ => {}
        }
    }
    let mut v = serde_json::to_value(m).expect("messages serialise");
    floatify(&mut v, false);
    v
}
