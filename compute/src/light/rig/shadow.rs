//! The shadow component of a light (docs/rig.md, "Shadows"): the rules across its fields, and
//! the checks across lights that shared shadows (`shadowfrom`) need once every light of the rig
//! has been read. Its fields, their ranges and which types take which are `schema::FIELDS`.

use super::error::LightRef;
use super::fields::{closest, record, Fields, Got, Problems};
use super::json::Pos;
use super::schema::{Group, FIELDS};
use crate::light::model::{Light, LightType, Shadow, ShadowMode};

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

/// The rules of the shadow component once its plain fields are read into `light`: `"shadow":
/// false` takes no other shadow field, `shadowfrom` names a light and takes none of the mask's
/// fields, and a rect light has no shadow map. `kind` is None when the light's type could not
/// be read (type-specific checks are then left out).
pub(super) fn check_shadow(f: &mut Fields<'_, '_>, kind: Option<LightType>, light: &mut Light) {
    let given: Vec<&str> =
        FIELDS.iter().filter(|d| d.group == Group::Shadow && d.name != "shadow" && f.has(d.name)).map(|d| d.name).collect();
    if f.boolean("shadow") == Got::Good(false) {
        for key in &given {
            f.problem(key, "is given but \"shadow\" is false (remove one of them)".to_string());
        }
    }
    if kind == Some(LightType::Rect) && f.has("shadowmode") && light.shadow.as_ref().is_some_and(|s| s.mode == ShadowMode::Map) {
        f.problem(
            "shadowmode",
            "\"map\" is not available on a rect light: shadow maps are for spot, distant and omni lights (a rect light's shadow is ray-traced, soft from its area)".to_string(),
        );
    }
    let Some(from) = read_from(f) else { return };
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
    light.shadow.get_or_insert_with(Shadow::default).from = Some(from.to_string());
}

fn read_from<'a>(f: &mut Fields<'a, '_>) -> Option<&'a str> {
    match f.string("shadowfrom") {
        Got::Good("") => {
            f.problem("shadowfrom", "is empty (expected the name of the light whose shadow mask this light shares)".to_string());
            None
        }
        Got::Good(name) => Some(name),
        _ => None,
    }
}

/// The problem of a light whose `shadowfrom` names itself.
pub(super) const SELF_SHARE: &str = "names the light itself (a light cannot share its own shadow; leave \"shadowfrom\" out to compute one)";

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
pub(super) fn check_shared_shadows(lights: &[Light], shared: &[SharedShadow], problems: &mut Problems) {
    for s in shared {
        let light = &lights[s.light];
        let Some(from) = light.shadow.as_ref().and_then(|sh| sh.from.as_deref()) else {
            continue;
        };
        let reason = if from == light.name {
            SELF_SHARE.to_string()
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
        record(problems, Some(&s.label), Some("shadowfrom".to_string()), s.pos, reason);
    }
}

/// The checks of `shadowfrom` across lights for a rig that is not read from a file (a session's
/// lights after a delta, which [`super::apply_delta`] sees one at a time): the same problems
/// as a rig file gets, naming the lights, with no position (line and column 0). `source` names
/// the rig in messages.
pub fn check_shared_shadows_of(lights: &[Light], source: &str) -> Result<(), super::RigError> {
    let shared: Vec<SharedShadow> = lights
        .iter()
        .enumerate()
        .filter(|(_, l)| l.shadow.as_ref().is_some_and(|s| s.from.is_some()))
        .map(|(i, l)| SharedShadow {
            light: i,
            label: LightRef { index: i, name: (!l.name.is_empty()).then(|| l.name.clone()), show_index: false },
            pos: Pos { line: 0, column: 0 },
        })
        .collect();
    let mut problems = Problems::new();
    check_shared_shadows(lights, &shared, &mut problems);
    problems.into_error(source).map_or(Ok(()), Err)
}
