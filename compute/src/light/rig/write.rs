//! Writing a rig back as a rig file (docs/rig.md), so that `parse_rig(rig_to_json(r)) == r`.
//!
//! Every field of every enabled component is written (defaults included), which is what makes
//! the round trip exact, except the shadow component's soft-shadow, shadow-map, linking, origin
//! and sharing fields, which are written only where they differ from `Shadow::default()` (most
//! shadows use none of them); numbers use Rust's shortest representation that reads back as the
//! same f32. A shadow's angle is written in degrees, as the shortest literal that reads back to
//! the same f32 radians. Images are written as their `source` (the path the rig file gave); a dome image
//! with an empty `source` is a constant colour and is written as `environment_color`.
//! Non-finite values are written as `NaN` / `inf`, which the parser refuses: a rig that does
//! not validate does not round-trip.

use std::fmt::Write as _;

use super::shadow::angle_from_degrees;
use crate::light::model::{Blocker, Light, LightType, Linking, Rig, Shadow};

/// The rig as a rig file (version 1), one light per block, lights in rig order.
pub fn rig_to_json(rig: &Rig) -> String {
    let mut out = String::from("{\n  \"relit_rig\": 1,\n  \"lights\": [");
    for (i, light) in rig.lights.iter().enumerate() {
        out.push_str(if i == 0 { "\n" } else { ",\n" });
        write_light(&mut out, light);
    }
    out.push_str(if rig.lights.is_empty() {
        "]\n}\n"
    } else {
        "\n  ]\n}\n"
    });
    out
}

/// A light as a block of lines, each a group of related fields.
fn write_light(out: &mut String, l: &Light) {
    let mut lines: Vec<Vec<(&str, String)>> = vec![
        vec![("name", string(&l.name)), ("type", string(l.kind.name()))],
        vec![
            ("position", vector(&l.position)),
            ("aim", vector(&l.aim)),
            ("up", vector(&l.up)),
        ],
        vec![
            ("color", vector(&l.color)),
            ("intensity", number(l.intensity)),
            ("exposure", number(l.exposure)),
        ],
        vec![
            ("diffuse", number(l.diffuse)),
            ("specular", number(l.specular)),
            ("mute", l.mute.to_string()),
            ("solo", l.solo.to_string()),
        ],
    ];
    if l.kind == LightType::Rect {
        lines.push(vec![("size", vector(&l.area_size))]);
    }
    if let Some(env) = &l.environment {
        if env.source.is_empty() {
            let rgb = env.rgb.get(0..3).map_or([0.0; 3], |c| [c[0], c[1], c[2]]);
            lines.push(vec![("environment_color", vector(&rgb))]);
        } else {
            lines.push(vec![("environment", string(&env.source))]);
        }
    }
    if let Some(s) = &l.shape {
        lines.push(vec![
            ("width", number(s.width)),
            ("height", number(s.height)),
            ("wedge", number(s.wedge)),
            ("hedge", number(s.hedge)),
            ("roundness", number(s.roundness)),
        ]);
        lines.push(vec![
            ("shearx", number(s.shearx)),
            ("sheary", number(s.sheary)),
            ("beamdistribution", number(s.beamdistribution)),
        ]);
    }
    if let Some(z) = &l.zrange {
        lines.push(vec![
            ("cuton", number(z.cuton)),
            ("cutoff", number(z.cutoff)),
            ("nearedge", number(z.nearedge)),
            ("faredge", number(z.faredge)),
        ]);
    }
    if let Some(fo) = &l.falloff {
        lines.push(vec![
            ("falloff", number(fo.falloff)),
            ("falloffdist", number(fo.falloffdist)),
            ("maxintensity", number(fo.maxintensity)),
        ]);
    }
    if let Some(b) = &l.barndoors {
        lines.push(vec![
            ("barnleft", number(b.left)),
            ("barnright", number(b.right)),
            ("barntop", number(b.top)),
            ("barnbottom", number(b.bottom)),
            ("barnsoftness", number(b.softness)),
        ]);
    }
    if let Some(c) = &l.cookie {
        lines.push(vec![("cookie", string(&c.source))]);
    }
    if let Some(n) = &l.noise {
        lines.push(vec![
            ("noiseamp", number(n.noiseamp)),
            ("noisefreq", number(n.noisefreq)),
            ("noiseoffset", vector(&n.noiseoffset)),
        ]);
    }
    if let Some(s) = &l.shadow {
        write_shadow(&mut lines, s);
    }
    match &l.linking {
        Some(Linking::Include(ids)) => lines.push(vec![("include", id_list(ids))]),
        Some(Linking::Exclude(ids)) => lines.push(vec![("exclude", id_list(ids))]),
        None => {}
    }
    if !l.blockers.is_empty() {
        let items: Vec<String> = l
            .blockers
            .iter()
            .map(|b| format!("        {}", blocker(b)))
            .collect();
        lines.push(vec![(
            "blockers",
            format!("[\n{}\n      ]", items.join(",\n")),
        )]);
    }

    out.push_str("    {\n");
    let text: Vec<String> = lines
        .iter()
        .map(|line| {
            let fields: Vec<String> = line.iter().map(|(k, v)| format!("\"{k}\": {v}")).collect();
            format!("      {}", fields.join(", "))
        })
        .collect();
    out.push_str(&text.join(",\n"));
    out.push_str("\n    }");
}

/// The shadow component: `shadow` and `shadowcolor` always, the other fields where they are not
/// the default (docs/rig.md, "Shadows"), in the order of `shadow::SHADOW_FIELDS`.
fn write_shadow(lines: &mut Vec<Vec<(&str, String)>>, s: &Shadow) {
    let d = Shadow::default();
    let mut first = vec![("shadow", "true".to_string()), ("shadowcolor", vector(&s.shadowcolor))];
    if s.while_moving != d.while_moving {
        first.push(("shadowwhilemoving", string(s.while_moving.name())));
    }
    lines.push(first);
    let mut soft = Vec::new();
    if s.mode != d.mode {
        soft.push(("shadowmode", string(s.mode.name())));
    }
    if s.radius != d.radius {
        soft.push(("shadowradius", number(s.radius)));
    }
    if s.angle != d.angle {
        soft.push(("shadowangle", degrees(s.angle)));
    }
    if s.samples != d.samples {
        soft.push(("shadowsamples", s.samples.to_string()));
    }
    if let Some(origin) = &s.origin {
        soft.push(("shadoworigin", vector(origin)));
    }
    let mut map = Vec::new();
    if s.blur != d.blur {
        map.push(("shadowblur", number(s.blur)));
    }
    if s.bias != d.bias {
        map.push(("shadowbias", number(s.bias)));
    }
    if s.map_resolution != d.map_resolution {
        map.push(("shadowmapres", s.map_resolution.to_string()));
    }
    let mut links = Vec::new();
    if !s.noncasters.is_empty() {
        links.push(("shadownoncasters", id_list(&s.noncasters)));
    }
    if let Some(from) = &s.from {
        links.push(("shadowfrom", string(from)));
    }
    lines.extend([soft, map, links].into_iter().filter(|l| !l.is_empty()));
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

fn blocker(b: &Blocker) -> String {
    let mut s = String::from("{");
    if !b.name.is_empty() {
        let _ = write!(s, "\"name\": {}, ", string(&b.name));
    }
    let _ = write!(
        s,
        "\"center\": {}, \"xaxis\": {}, \"yaxis\": {}, \"width\": {}, \"height\": {}, \"wedge\": {}, \
         \"hedge\": {}, \"roundness\": {}}}",
        vector(&b.center),
        vector(&b.xaxis),
        vector(&b.yaxis),
        number(b.width),
        number(b.height),
        number(b.wedge),
        number(b.hedge),
        number(b.roundness)
    );
    s
}

/// The shortest decimal that reads back as the same f32, without a needless ".0".
fn number(v: f32) -> String {
    let s = format!("{v:?}");
    match s.strip_suffix(".0") {
        Some(t) => t.to_string(),
        None => s,
    }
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

fn id_list(ids: &[u32]) -> String {
    let items: Vec<String> = ids.iter().map(|i| i.to_string()).collect();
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
        for v in [
            0.0f32,
            1.0,
            -2.5,
            0.1,
            0.414,
            1.0e30,
            3.0e-7,
            f32::MAX,
            f32::MIN_POSITIVE,
            123456.79,
        ] {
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
