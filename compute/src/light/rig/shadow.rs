//! The shadow component of a light (docs/rig.md, "Shadows"): its fields, which light types take
//! which of them, and the checks across lights that shared shadows (`shadowfrom`) need once every
//! light of the rig has been read.

use super::error::LightRef;
use super::fields::{closest, record, Fields, Got, Problems, Range};
use super::json::{Pos, Value};
use crate::light::model::{Light, LightType, Shadow, ShadowMode, WhileMoving};

/// The shadow component's fields, in the order `rig_to_json` writes them. Any of them but
/// `"shadow": false` switches the component on.
pub(super) const SHADOW_FIELDS: [&str; 13] = [
    "shadow",
    "shadowcolor",
    "shadowwhilemoving",
    "shadowmode",
    "shadowradius",
    "shadowangle",
    "shadowsamples",
    "shadoworigin",
    "shadowblur",
    "shadowbias",
    "shadowmapres",
    "shadownoncasters",
    "shadowfrom",
];

/// The fields that say how a light's mask is made: a light that shares another light's mask
/// (`shadowfrom`) takes none of them (they would be silently ignored).
const MASK_FIELDS: [&str; 9] = [
    "shadowmode",
    "shadowradius",
    "shadowangle",
    "shadowsamples",
    "shadoworigin",
    "shadowblur",
    "shadowbias",
    "shadowmapres",
    "shadownoncasters",
];

const MODES: [(&str, ShadowMode); 2] = [
    ("raytrace", ShadowMode::RayTraced),
    ("map", ShadowMode::Map),
];

const WHILE_MOVING: [(&str, WhileMoving); 2] = [("last", WhileMoving::Last), ("none", WhileMoving::None)];

/// Ranges of the numeric fields (docs/rig.md, "Shadows").
pub(super) const MAX_ANGLE_DEGREES: f32 = 90.0;
pub(super) const SAMPLES: (u32, u32) = (1, 4096);
pub(super) const MAX_BLUR: f32 = 0.5;
pub(super) const MAP_RESOLUTION: (u32, u32) = (64, 8192);

/// Reports (and drops) the shadow fields a light's type does not take. The component itself is
/// checked before (`refuse_components_not_allowed`: no shadow on a dome); here are the fields
/// that only some of the types taking shadows take.
pub(super) fn refuse_fields_not_allowed(f: &mut Fields<'_, '_>, kind: LightType) {
    use LightType::*;
    const RECT_IS_SOFT: &str = "a rect light's shadow is always soft, from its area (\"size\")";
    for key in f.names() {
        let t = kind.name();
        let reason = match (key, kind) {
            ("shadowradius", Rect) => {
                format!("\"shadowradius\" is for spot and omni lights only, not a rect light: {RECT_IS_SOFT}")
            }
            ("shadowradius", Distant) => "\"shadowradius\" is for spot and omni lights only, not a distant light: a distant light's shadow is softened by \"shadowangle\" (the sun's angular radius, degrees)".to_string(),
            ("shadowangle", Spot | Omni) => format!("\"shadowangle\" is for distant lights only, not {} {t} light: a {t} light's shadow is softened by \"shadowradius\" (world units)", article(kind)),
            ("shadowangle", Rect) => {
                format!("\"shadowangle\" is for distant lights only, not a rect light: {RECT_IS_SOFT}")
            }
            ("shadoworigin", Distant) => "\"shadoworigin\" is for spot, omni and rect lights only, not a distant light: its shadow rays follow its direction and go to no point".to_string(),
            ("shadowblur" | "shadowbias" | "shadowmapres", Rect) => format!("\"{key}\" is a shadow-map setting and a rect light's shadow is always ray-traced (shadow maps are for spot, distant and omni lights)"),
            _ => continue,
        };
        f.problem(key, reason);
        f.forget(key);
    }
}

/// The shadow component, when any of its fields switches it on. `kind` is None when the light's
/// type could not be read (type-specific checks are then left out).
pub(super) fn read_shadow(f: &mut Fields<'_, '_>, kind: Option<LightType>) -> Option<Shadow> {
    let on = f.boolean("shadow");
    let given: Vec<&str> = SHADOW_FIELDS[1..]
        .iter()
        .copied()
        .filter(|k| f.has(k))
        .collect();
    let d = Shadow::default();
    let shadow = Shadow {
        shadowcolor: f
            .vector::<3>("shadowcolor", Range::NonNegative)
            .or(d.shadowcolor),
        radius: f.number("shadowradius", Range::NonNegative).or(d.radius),
        angle: read_angle(f).or(d.angle),
        samples: f
            .integer("shadowsamples", SAMPLES.0, SAMPLES.1)
            .or(d.samples),
        noncasters: f.ids("shadownoncasters").or(Vec::new()),
        origin: f.vector::<3>("shadoworigin", Range::Any).good(),
        from: read_from(f),
        mode: read_mode(f, kind).or(d.mode),
        while_moving: read_choice(f, "shadowwhilemoving", "what to show while the light moves", &WHILE_MOVING)
            .or(d.while_moving),
        blur: f
            .number("shadowblur", Range::Between(0.0, MAX_BLUR))
            .or(d.blur),
        bias: f.number("shadowbias", Range::NonNegative).or(d.bias),
        map_resolution: f
            .integer("shadowmapres", MAP_RESOLUTION.0, MAP_RESOLUTION.1)
            .or(d.map_resolution),
    };
    if on == Got::Good(false) {
        for key in &given {
            f.problem(
                key,
                "is given but \"shadow\" is false (remove one of them)".to_string(),
            );
        }
    }
    if let Some(from) = &shadow.from {
        for key in MASK_FIELDS {
            if f.has(key) {
                f.problem(
                    key,
                    format!(
                        "is given but \"shadowfrom\" shares light \"{from}\"'s shadow mask, which that light's fields make (remove one of them)"
                    ),
                );
            }
        }
    }
    (on == Got::Good(true) || !given.is_empty()).then_some(shadow)
}

/// `shadowangle`: degrees in the file, radians in the model. The radians are computed from the
/// literal's f64 value rather than from its f32 rounding, so that every f32 angle has a degree
/// literal that reads back to it exactly ([`angle_from_degrees`], `write::degrees`).
fn read_angle(f: &mut Fields<'_, '_>) -> Got<f32> {
    match f.number("shadowangle", Range::Between(0.0, MAX_ANGLE_DEGREES)) {
        Got::Good(degrees) => match f.node("shadowangle").map(|n| &n.value) {
            Some(Value::Number(n)) => Got::Good(angle_from_degrees(n.value)),
            _ => Got::Good(angle_from_degrees(degrees as f64)),
        },
        other => other,
    }
}

/// The model's angle (radians, f32) for a rig file's degrees.
pub(super) fn angle_from_degrees(degrees: f64) -> f32 {
    degrees.to_radians() as f32
}

fn read_from(f: &mut Fields<'_, '_>) -> Option<String> {
    match f.string("shadowfrom") {
        Got::Good("") => {
            f.problem(
                "shadowfrom",
                "is empty (expected the name of the light whose shadow mask this light shares)"
                    .to_string(),
            );
            None
        }
        Got::Good(name) => Some(name.to_string()),
        _ => None,
    }
}

fn read_mode(f: &mut Fields<'_, '_>, kind: Option<LightType>) -> Got<ShadowMode> {
    match read_choice(f, "shadowmode", "shadow mode", &MODES) {
        Got::Good(ShadowMode::Map) if kind == Some(LightType::Rect) => {
            f.problem(
                "shadowmode",
                "\"map\" is not available on a rect light: shadow maps are for spot, distant and omni lights (a rect light's shadow is ray-traced, soft from its area)".to_string(),
            );
            Got::Bad
        }
        other => other,
    }
}

/// A string field naming one of `choices`; an unknown name is a problem with the closest
/// choice suggested and all of them listed.
fn read_choice<T: Copy>(f: &mut Fields<'_, '_>, key: &str, what: &str, choices: &[(&str, T)]) -> Got<T> {
    let s = match f.string(key) {
        Got::Good(s) => s,
        Got::Missing => return Got::Missing,
        Got::Bad => return Got::Bad,
    };
    if let Some((_, v)) = choices.iter().find(|(n, _)| *n == s) {
        return Got::Good(*v);
    }
    let names: Vec<&str> = choices.iter().map(|(n, _)| *n).collect();
    let hint = match closest(s, &names) {
        Some(c) => format!(" (did you mean \"{c}\"?)"),
        None => String::new(),
    };
    f.problem(key, format!("unknown {what} \"{s}\"{hint}; one of {}", names.join(", ")));
    Got::Bad
}

fn article(kind: LightType) -> &'static str {
    if kind == LightType::Omni {
        "an"
    } else {
        "a"
    }
}

/// A light that shares another light's shadow, for [`check_shared_shadows`].
pub(super) struct SharedShadow {
    /// Its place in the rig's lights as read.
    pub light: usize,
    pub label: LightRef,
    /// Where its `shadowfrom` value is.
    pub pos: Pos,
}

/// The checks of `shadowfrom` that need the whole rig: the named light exists, is not the light
/// itself, has a shadow, and computes its own mask (a chain of shared shadows is refused).
/// A repeated name means the first light with it (repeats are refused on their own).
pub(super) fn check_shared_shadows(
    lights: &[Light],
    shared: &[SharedShadow],
    problems: &mut Problems,
) {
    for s in shared {
        let light = &lights[s.light];
        let Some(from) = light.shadow.as_ref().and_then(|sh| sh.from.as_deref()) else {
            continue;
        };
        let reason = if from == light.name {
            "names the light itself (a light cannot share its own shadow; leave \"shadowfrom\" out to compute one)".to_string()
        } else {
            match lights.iter().find(|l| l.name == from) {
                None => {
                    let names: Vec<&str> = lights
                        .iter()
                        .map(|l| l.name.as_str())
                        .filter(|n| !n.is_empty() && *n != light.name)
                        .collect();
                    let hint = match closest(from, &names) {
                        Some(c) => format!(" (did you mean \"{c}\"?)"),
                        None => String::new(),
                    };
                    format!("no light in the rig is called \"{from}\"{hint}")
                }
                Some(other) => match &other.shadow {
                    None => format!(
                        "light \"{from}\" has no shadow to share (give it \"shadow\": true)"
                    ),
                    Some(Shadow { from: Some(next), .. }) => format!(
                        "light \"{from}\" shares a shadow itself (\"shadowfrom\": \"{next}\"); chains are refused: name the light that computes the mask"
                    ),
                    Some(_) => continue,
                },
            }
        };
        record(
            problems,
            Some(&s.label),
            Some("shadowfrom".to_string()),
            s.pos,
            reason,
        );
    }
}
