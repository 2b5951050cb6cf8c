//! Light deltas (docs/rig.md, "Deltas"): a few fields of one light changed, in the rig file's
//! names, checked with the rig reader's rules and messages.
//!
//! The delta is laid over the light's own fields as the table gives them (`Field::written_value`:
//! typed values borrowed from the model, no text), and the result is read by the same code as a
//! rig file's light (`light::read_light`). So a delta means exactly what editing that light in a
//! rig file would: a field of a component that is off switches it on with the other fields at
//! their defaults, a cleared field is one the file leaves out, and a new type is checked against
//! every field the light has. The light's images are passed on as they are (not loaded again);
//! a new `cookie` or `environment` path loads through `load_image`.

use super::error::{LightRef, RigError};
use super::fields::{closest, record, Fields, Problems, Raw};
use super::json::{self, Node, Number, Pos, Value};
use super::light::read_light;
use super::schema::{self, Group, FIELDS, FIELD_NAMES};
use super::shadow;
use crate::light::model::Light;
use crate::shader::ParamValue;

/// A delta field's new value. The variants are what the service's protocol carries
/// (proto/relit.proto, `Value`); each is checked as the same JSON value in a rig file would be.
#[derive(Debug, Clone, PartialEq)]
pub enum DeltaValue {
    Number(f64),
    Flag(bool),
    Text(String),
    /// A vector of numbers; empty, it is `[]` (`"blockers": []` switches blockers off).
    Vector(Vec<f64>),
    /// A linking list: object ids and object names or globs.
    Links(Vec<u32>, Vec<String>),
    /// A value as JSON text, for what the other kinds cannot carry (a list of blockers).
    Json(String),
    /// Back to what a rig file that leaves the field out gives, the light's other fields as
    /// they are.
    Clear,
}

/// Longest unknown field name a message quotes whole: a hostile delta's megabyte-long names
/// would otherwise make a megabyte message (the known names are under 20 characters).
const MAX_QUOTED_NAME: usize = 64;

/// `light` with `fields` changed: set fields replace their values, [`DeltaValue::Clear`]ed ones
/// are left out, `"shadow": false` drops the light's shadow fields and `"blockers": []` its
/// blockers, then the whole light is checked as a rig file's light is (docs/rig.md, "Deltas").
/// `Err` has every problem (up to [`super::MAX_PROBLEMS`]), each naming the light and the
/// field; `source` names the delta in messages, as a rig file's name does.
///
/// `name` cannot change (a delta naming another name is refused). `shadowfrom` is checked as
/// far as one light can be (not empty, not the light itself, no mask fields beside it); whether
/// the named light exists and computes its own mask needs the rig: [`super::check_shared_shadows_of`].
pub fn apply_delta(
    light: &Light,
    fields: &[(String, DeltaValue)],
    source: &str,
    load_image: &dyn super::Assets,
) -> Result<Light, RigError> {
    let label = LightRef { index: 0, name: (!light.name.is_empty()).then(|| light.name.clone()), show_index: false };
    // A delta has no text: its problems have no position.
    let at = Pos { line: 0, column: 0 };
    let mut problems = Problems::new();

    let mut set: Vec<(&'static str, Node)> = Vec::new();
    let mut cleared: Vec<&'static str> = Vec::new();
    // `params.NAME`: one parameter of a shader light (Clear: back to the shader's default).
    let mut params: Vec<(&str, Option<Node>)> = Vec::new();
    for (key, value) in fields {
        if let Some(name) = key.strip_prefix("params.") {
            if params.iter().any(|(n, _)| *n == name) {
                record(&mut problems, Some(&label), Some(quoted_name(key)), at, "given twice in the delta".to_string());
                continue;
            }
            let node = match value {
                DeltaValue::Clear => None,
                v => match value_node(v, at) {
                    Ok(node) => Some(node),
                    Err(reason) => {
                        record(&mut problems, Some(&label), Some(quoted_name(key)), at, reason);
                        continue;
                    }
                },
            };
            params.push((name, node));
            continue;
        }
        let Some(field) = schema::field_named(key) else {
            if problems.is_full() {
                problems.count_dropped();
                continue;
            }
            let reason = match closest(key, &FIELD_NAMES) {
                Some(s) => format!("unknown field (did you mean \"{s}\"?)"),
                None => "unknown field".to_string(),
            };
            record(&mut problems, Some(&label), Some(quoted_name(key)), at, reason);
            continue;
        };
        let name = field.name;
        if set.iter().any(|(k, _)| *k == name) || cleared.contains(&name) {
            let reason = "given twice in the delta".to_string();
            record(&mut problems, Some(&label), Some(name.to_string()), at, reason);
            continue;
        }
        if name == "name" && !matches!(value, DeltaValue::Clear) {
            if *value != DeltaValue::Text(light.name.clone()) {
                let reason = "a delta cannot rename a light".to_string();
                record(&mut problems, Some(&label), Some(name.to_string()), at, reason);
            }
            continue;
        }
        match value {
            DeltaValue::Clear => cleared.push(name),
            v => match value_node(v, at) {
                Ok(node) => set.push((name, node)),
                Err(reason) => record(&mut problems, Some(&label), Some(name.to_string()), at, reason),
            },
        }
    }

    let shadow_off = set.iter().any(|(k, n)| *k == "shadow" && n.value == Value::Bool(false));
    let mut values: Vec<(&str, Raw<'_>)> = Vec::with_capacity(FIELDS.len());
    for field in FIELDS {
        if let Some((_, node)) = set.iter().find(|(k, _)| *k == field.name) {
            values.push((field.name, Raw::Json(node)));
        } else if cleared.contains(&field.name) || shadow_off && field.group == Group::Shadow {
            continue;
        } else if let Some(v) = field.written_value(light) {
            values.push((field.name, Raw::Model(v)));
        }
    }

    // The parameters named one by one are laid over the whole `params` (the delta's, else the
    // light's), and the result is read as a rig file's `params` is.
    let params_node = (!params.is_empty()).then(|| {
        let mut members: Vec<json::Member> = match values.iter().find(|(k, _)| *k == "params").map(|(_, r)| r) {
            Some(Raw::Json(Node { value: Value::Object(m), .. })) => m.clone(),
            Some(Raw::Model(schema::Val::Params(current))) => {
                let values = current.values.iter().map(|(k, v)| json::Member { key: k.clone(), key_pos: at, value: param_node(*v, at) });
                let textures = current.textures.iter().map(|(k, t)| json::Member {
                    key: k.clone(),
                    key_pos: at,
                    value: Node { value: Value::String(t.source.clone()), pos: at },
                });
                values.chain(textures).collect()
            }
            _ => Vec::new(),
        };
        for (name, node) in &params {
            members.retain(|m| m.key != *name);
            if let Some(node) = node {
                members.push(json::Member { key: name.to_string(), key_pos: at, value: node.clone() });
            }
        }
        Node { value: Value::Object(members), pos: at }
    });
    if let Some(node) = &params_node {
        values.retain(|(k, _)| *k != "params");
        values.push(("params", Raw::Json(node)));
    }

    let mut f = Fields::from_values(values, cleared, Some(label.clone()), at, &mut problems);
    let result = read_light(&mut f, load_image);
    if result.shadow.as_ref().is_some_and(|s| s.from.as_deref() == Some(result.name.as_str())) {
        let reason = shadow::SELF_SHARE.to_string();
        record(&mut problems, Some(&label), Some("shadowfrom".to_string()), at, reason);
    }
    match problems.into_error(source) {
        None => Ok(result),
        Some(e) => Err(e),
    }
}

/// A set value (not [`DeltaValue::Clear`]) as the JSON value a rig file would hold; JSON text is
/// parsed, and refused with where in the value it is not JSON.
fn value_node(v: &DeltaValue, at: Pos) -> Result<Node, String> {
    match v {
        DeltaValue::Json(text) => json::parse(text)
            .map(|node| placed(node, at))
            .map_err(|e| format!("not JSON: {} (line {}, column {} of the value)", e.message, e.pos.line, e.pos.column)),
        v => Ok(node_of(v, at)),
    }
}

/// A shader parameter's value as the JSON value a rig file would hold.
fn param_node(v: ParamValue, pos: Pos) -> Node {
    let number = |x: f64, text: String| Node { value: Value::Number(Number { text, value: x }), pos };
    match v {
        ParamValue::Float(x) => number(x as f64, format!("{:?}", x as f64)),
        ParamValue::Int(i) => number(i as f64, i.to_string()),
        ParamValue::Bool(b) => Node { value: Value::Bool(b), pos },
        ParamValue::Vec3(xs) => {
            Node { value: Value::Array(xs.iter().map(|&x| number(x as f64, format!("{:?}", x as f64))).collect()), pos }
        }
    }
}

/// A delta value as the JSON value a rig file would hold.
fn node_of(v: &DeltaValue, pos: Pos) -> Node {
    let number = |x: f64| Node { value: Value::Number(Number { text: f64_text(x), value: x }), pos };
    let value = match v {
        DeltaValue::Number(x) => return number(*x),
        DeltaValue::Flag(b) => Value::Bool(*b),
        DeltaValue::Text(t) => Value::String(t.clone()),
        DeltaValue::Vector(xs) => Value::Array(xs.iter().map(|x| number(*x)).collect()),
        DeltaValue::Links(ids, names) => Value::Array(
            ids.iter().map(|&i| number(i as f64)).chain(names.iter().map(|n| Node { value: Value::String(n.clone()), pos })).collect(),
        ),
        DeltaValue::Clear => Value::Null,
        DeltaValue::Json(_) => unreachable!("JSON values are parsed, not converted"),
    };
    Node { value, pos }
}

/// A node parsed from a delta's JSON text with every position set to the delta's own (none): a
/// position inside the value's text would read as one in a rig file.
fn placed(mut node: Node, pos: Pos) -> Node {
    node.pos = pos;
    node.value = match node.value {
        Value::Array(items) => Value::Array(items.into_iter().map(|n| placed(n, pos)).collect()),
        Value::Object(members) => Value::Object(
            members
                .into_iter()
                .map(|mut m| {
                    m.key_pos = pos;
                    m.value = placed(m.value, pos);
                    m
                })
                .collect(),
        ),
        other => other,
    };
    node
}

/// The shortest decimal that reads back as the same f64 (what the message quotes, and what the
/// reader turns into the nearest f32, as for a rig file's literal); `NaN`, `inf`, `-inf`.
fn f64_text(x: f64) -> String {
    if !x.is_finite() {
        return x.to_string();
    }
    let s = format!("{x:?}");
    match s.strip_suffix(".0") {
        Some(t) => t.to_string(),
        None => s,
    }
}

fn quoted_name(key: &str) -> String {
    if key.chars().count() <= MAX_QUOTED_NAME {
        return key.to_string();
    }
    let head: String = key.chars().take(MAX_QUOTED_NAME).collect();
    format!("{head}... ({} bytes)", key.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_quoted_as_a_rig_file_would_write_them() {
        assert_eq!(f64_text(-1.0), "-1");
        assert_eq!(f64_text(0.1), "0.1");
        assert_eq!(f64_text(1e30), "1e30");
        assert_eq!(f64_text(f64::NAN), "NaN");
        assert_eq!(f64_text(f64::NEG_INFINITY), "-inf");
    }

    #[test]
    fn long_unknown_names_are_cut_in_messages() {
        let long = "x".repeat(1000);
        let q = quoted_name(&long);
        assert!(q.len() < 100 && q.ends_with("(1000 bytes)"), "{q}");
        assert_eq!(quoted_name("colour"), "colour");
    }
}
