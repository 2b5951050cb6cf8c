//! Writing a rig back as a rig file (docs/rig.md), so that `parse_rig(rig_to_json(r)) == r`.
//!
//! Every field of every enabled component is written (defaults included), in the order and on
//! the lines of `schema::FIELDS`, which is what makes the round trip exact, except the shadow
//! component's soft-shadow, shadow-map, linking, origin and sharing fields, which are written
//! only where they differ from `Shadow::default()` (most shadows use none of them); numbers use Rust's shortest representation that reads back as the
//! same f32. A shadow's angle is written in degrees, as the shortest literal that reads back to
//! the same f32 radians. Images are written as their `source` (the path the rig file gave); a dome image
//! with an empty `source` is a constant colour and is written as `environment_color`.
//! Non-finite values are written as `NaN` / `inf`, which the parser refuses: a rig that does
//! not validate does not round-trip.

use std::fmt::Write as _;

use super::fields::{angle_from_degrees, number_text as number};
use super::schema::{Val, BLOCKER_FIELDS, FIELDS};
use crate::light::model::{Blocker, Light, Rig};
use crate::shader::ParamValue;

/// The rig as a rig file (version 1), one light per block, lights in rig order.
pub fn rig_to_json(rig: &Rig) -> String {
    let mut out = String::from("{\n  \"relit_rig\": 1,\n  \"lights\": [");
    for (i, light) in rig.lights.iter().enumerate() {
        out.push_str(if i == 0 { "\n" } else { ",\n" });
        write_light(&mut out, light);
    }
    out.push_str(if rig.lights.is_empty() { "]" } else { "\n  ]" });
    if !rig.light_groups.is_empty() {
        out.push_str(",\n  \"light_groups\": {");
        for (i, g) in rig.light_groups.iter().enumerate() {
            let lights: Vec<String> = g.lights.iter().map(|l| string(l)).collect();
            out.push_str(&format!("{}\n    {}: [{}]", if i == 0 { "" } else { "," }, string(&g.name), lights.join(", ")));
        }
        out.push_str("\n  }");
    }
    out.push_str("\n}\n");
    out
}

/// A light as a block of lines, each a group of related fields (the table's `line`), in the
/// table's order.
fn write_light(out: &mut String, l: &Light) {
    let mut lines: Vec<(u8, Vec<String>)> = Vec::new();
    for field in FIELDS {
        let Some(v) = field.written_value(l) else {
            continue;
        };
        let text = format!("\"{}\": {}", field.name, value_text(&v));
        match lines.last_mut() {
            Some((line, fields)) if *line == field.line => fields.push(text),
            _ => lines.push((field.line, vec![text])),
        }
    }
    out.push_str("    {\n");
    let text: Vec<String> = lines.iter().map(|(_, fields)| format!("      {}", fields.join(", "))).collect();
    out.push_str(&text.join(",\n"));
    out.push_str("\n    }");
}

/// A value as rig-file text: numbers in their shortest form, angles in degrees, images as
/// their `source`, blockers one per line.
pub(super) fn value_text(v: &Val<'_>) -> String {
    match v {
        Val::Number(x) => number(*x),
        Val::Vec2(x) => vector(x),
        Val::Vec3(x) => vector(x),
        Val::Flag(b) => b.to_string(),
        Val::Text(t) => string(t),
        Val::Integer(i) => i.to_string(),
        Val::Links(ids, names) => {
            let items: Vec<String> = ids.iter().map(|i| i.to_string()).chain(names.iter().map(|n| string(n))).collect();
            format!("[{}]", items.join(", "))
        }
        Val::Image(image) => string(&image.source),
        Val::Angle(radians) => degrees(*radians),
        Val::Blockers(blockers) => {
            let items: Vec<String> = blockers.iter().map(|b| format!("        {}", blocker(b))).collect();
            format!("[\n{}\n      ]", items.join(",\n"))
        }
        Val::Shader(shader) => string(&shader.source),
        Val::Params(shader) => {
            let mut items: Vec<(&String, String)> = shader.values.iter().map(|(name, v)| (name, param_text(*v))).collect();
            items.extend(shader.textures.iter().map(|(name, t)| (name, string(&t.source))));
            items.sort();
            let items: Vec<String> = items.into_iter().map(|(name, v)| format!("{}: {v}", string(name))).collect();
            format!("{{{}}}", items.join(", "))
        }
    }
}

/// A shader parameter's value as rig-file text (read back to the same bits).
fn param_text(v: ParamValue) -> String {
    match v {
        ParamValue::Float(x) => number(x),
        ParamValue::Vec3(x) => vector(&x),
        ParamValue::Int(i) => i.to_string(),
        ParamValue::Bool(b) => b.to_string(),
    }
}

/// An angle in radians as the shortest degree literal that the reader turns back into the same
/// f32 (the reader converts the literal's f64 value: `shadow::angle_from_degrees`).
fn degrees(radians: f32) -> String {
    if !radians.is_finite() {
        return number(radians);
    }
    let exact = (radians as f64).to_degrees();
    for digits in 0..17 {
        let literal = format!("{exact:.digits$e}");
        let value: f64 = literal.parse().unwrap_or(exact);
        if angle_from_degrees(value) == radians {
            return shortest(value);
        }
    }
    shortest(exact)
}

/// A blocker as one object: every field, but `name` only when it has one.
fn blocker(b: &Blocker) -> String {
    let mut fields = Vec::with_capacity(BLOCKER_FIELDS.len());
    for field in BLOCKER_FIELDS {
        let v = field.value(b);
        if field.name == "name" && v.text().is_empty() {
            continue;
        }
        fields.push(format!("\"{}\": {}", field.name, value_text(&v)));
    }
    let mut s = String::from("{");
    let _ = write!(s, "{}}}", fields.join(", "));
    s
}

/// The shortest decimal that reads back as the same f64, without a needless ".0".
fn shortest(v: f64) -> String {
    let s = format!("{v:?}");
    match s.strip_suffix(".0") {
        Some(t) => t.to_string(),
        None => s,
    }
}

fn vector(v: &[f32]) -> String {
    let items: Vec<String> = v.iter().map(|x| number(*x)).collect();
    format!("[{}]", items.join(", "))
}

/// A JSON string literal.
fn string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short_and_read_back_exactly() {
        for v in [0.0f32, 1.0, -2.5, 0.1, 0.414, 1.0e30, 3.0e-7, f32::MAX, f32::MIN_POSITIVE, 123456.79] {
            let s = number(v);
            assert_eq!(s.parse::<f32>().unwrap(), v, "{s}");
        }
        assert_eq!(number(40.0), "40");
        assert_eq!(number(0.95), "0.95");
        assert_eq!(number(1.0e30), "1e30");
    }

    #[test]
    fn degrees_are_short_and_read_back_to_the_same_radians() {
        assert_eq!(degrees(angle_from_degrees(0.265)), "0.265");
        assert_eq!(degrees(angle_from_degrees(90.0)), "90");
        assert_eq!(degrees(angle_from_degrees(1.0e-7)), "1e-7");
        // Every f32 angle, not only those that came from a short literal.
        let mut bits = 0x3a00_0000u32;
        while bits < 0x3fc9_0fdb {
            let r = f32::from_bits(bits);
            let d = degrees(r);
            assert_eq!(angle_from_degrees(d.parse().unwrap()), r, "{r} as {d}");
            assert!(d.parse::<f32>().unwrap() <= 90.0, "{d}");
            bits += 997;
        }
    }

    #[test]
    fn strings_are_escaped() {
        assert_eq!(string("a\"b\\c\n\u{1}"), "\"a\\\"b\\\\c\\n\\u0001\"");
    }
}
