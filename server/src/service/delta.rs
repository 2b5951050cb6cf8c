//! Light deltas: only the changed fields of one light, in the rig file's names, turned from the
//! protocol's `Value`s into `relit_compute::light::rig::apply_delta`'s fields, which applies them
//! on the model and checks the result as a rig file's light is (light, field and reason in every
//! refusal; docs/rig.md, "Deltas").
use std::collections::HashMap;

use relit_compute::light::rig::{apply_delta, check_shared_shadows_of, parse_rig, Assets, DeltaValue};
use relit_compute::light::Light;
use relit_proto::pb::{value::Kind, Value};

/// Whether a delta changes what lights share shadows (`shadowfrom`, or a shadow switched or
/// cleared): then it is checked against the whole rig ([`apply`]'s `rig`).
pub fn touches_sharing(fields: &HashMap<String, Value>) -> bool {
    fields.contains_key("shadowfrom") || fields.contains_key("shadow")
}

/// `light` with `fields` changed; `Err` names the light, the field and the reason (every
/// problem, the message bounded: docs/rig.md, "Errors").
///
/// `shadowfrom` is a rule across lights: when the delta [`touches_sharing`], `rig` (the
/// session's lights, `light` at `index`) is checked with the changed light in place, as a rig
/// file would be: a light may share a shadow that another light casts, and a shadow another
/// light shares cannot be switched off.
pub fn apply(
    light: &Light,
    fields: &HashMap<String, Value>,
    rig: Option<(&[Light], usize)>,
    load_image: &dyn Assets,
) -> Result<Light, String> {
    // Sorted, so that several problems come back in a stable order.
    let mut names: Vec<&String> = fields.keys().collect();
    names.sort();
    let mut delta = Vec::with_capacity(names.len());
    for name in names {
        let value = match &fields[name].kind {
            Some(Kind::Number(x)) => DeltaValue::Number(*x),
            Some(Kind::Flag(b)) => DeltaValue::Flag(*b),
            Some(Kind::Text(t)) => DeltaValue::Text(t.clone()),
            Some(Kind::Vector(v)) => DeltaValue::Vector(v.v.clone()),
            Some(Kind::Ids(ids)) => DeltaValue::Links(ids.ids.clone(), ids.names.clone()),
            Some(Kind::Clear(_)) => DeltaValue::Clear,
            Some(Kind::Json(t)) => DeltaValue::Json(t.clone()),
            None => {
                return Err(format!(
                    "light \"{}\": field \"{name}\": the value is empty (set one of number, flag, text, vector, ids, clear, json)",
                    light.name
                ))
            }
        };
        delta.push((name.clone(), value));
    }
    let changed = apply_delta(light, &delta, "delta", load_image).map_err(|e| e.to_string())?;
    if touches_sharing(fields) {
        let lights = match rig {
            Some((lights, index)) => {
                let mut lights = lights.to_vec();
                lights[index] = changed.clone();
                lights
            }
            None => vec![changed.clone()],
        };
        check_shared_shadows_of(&lights, "delta").map_err(|e| e.to_string())?;
    }
    Ok(changed)
}

/// One light object of the rig format (AddLight), validated as a rig file's light is.
/// `shadowfrom` may name only lights of the same object, since it is read alone.
pub fn parse_light(light_json: &str, load_image: &dyn Assets) -> Result<Light, String> {
    let light: serde_json::Value = serde_json::from_str(light_json).map_err(|e| format!("AddLight: not JSON: {e}"))?;
    if !light.is_object() {
        return Err("AddLight: expected one light object of the rig format (docs/rig.md)".into());
    }
    let doc = serde_json::json!({ "relit_rig": 1, "lights": [light] });
    let rig = parse_rig(&doc.to_string(), "AddLight", load_image).map_err(|e| e.to_string())?;
    rig.lights.into_iter().next().ok_or_else(|| "internal: AddLight parsed no light".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use relit_compute::light::model::Image;
    use relit_compute::light::LightType;
    use relit_proto::pb;
    use std::path::Path;

    fn no_images(p: &Path) -> Result<Image, String> {
        Err(format!("no images here ({})", p.display()))
    }

    fn spot() -> Light {
        let mut l = Light::new("key", LightType::Spot, [0.0, 2.0, 4.0]);
        l.aim = [0.0, 1.0, 0.0];
        l.shadow = Some(Default::default());
        l
    }

    fn value(kind: Kind) -> Value {
        Value { kind: Some(kind) }
    }

    #[test]
    fn every_wire_value_reaches_the_delta() {
        let mut fields = HashMap::new();
        fields.insert("intensity".to_string(), value(Kind::Number(3.0)));
        fields.insert("mute".to_string(), value(Kind::Flag(true)));
        fields.insert("shadowmode".to_string(), value(Kind::Text("map".into())));
        fields.insert("color".to_string(), value(Kind::Vector(pb::Vector { v: vec![1.0, 0.5, 0.25] })));
        fields.insert("include".to_string(), value(Kind::Ids(pb::IdList { ids: vec![4], names: vec!["crate*".into()] })));
        fields.insert("shadownoncasters".to_string(), value(Kind::Ids(pb::IdList { ids: vec![], names: vec!["stone?".into()] })));
        fields.insert("up".to_string(), value(Kind::Clear(pb::Clear {})));
        let mut l = spot();
        l.up = [0.0, 0.0, 1.0];
        let out = apply(&l, &fields, None, &no_images).unwrap();
        assert_eq!((out.intensity, out.mute, out.color, out.up), (3.0, true, [1.0, 0.5, 0.25], [0.0, 1.0, 0.0]));
        let shadow = out.shadow.unwrap();
        assert_eq!(shadow.mode, relit_compute::light::model::ShadowMode::Map);
        assert_eq!(shadow.noncaster_names, ["stone?"]);
        assert_eq!(out.linking, Some(relit_compute::light::model::Linking::Include(vec![4])));
        assert_eq!(out.link_names, ["crate*"]);
    }

    #[test]
    fn shadow_false_switches_the_shadow_off_and_an_empty_value_is_refused() {
        let mut fields = HashMap::new();
        fields.insert("shadow".to_string(), value(Kind::Flag(false)));
        assert_eq!(apply(&spot(), &fields, None, &no_images).unwrap().shadow, None);
        fields.insert("exposure".to_string(), Value { kind: None });
        let e = apply(&spot(), &fields, None, &no_images).unwrap_err();
        assert!(e.contains("\"exposure\"") && e.contains("the value is empty"), "{e}");
    }

    #[test]
    fn a_new_shadowfrom_is_checked_against_the_rig() {
        let mut fields = HashMap::new();
        fields.insert("shadowfrom".to_string(), value(Kind::Text("fill".into())));
        let e = apply(&spot(), &fields, None, &no_images).unwrap_err();
        assert!(e.contains("no light in the rig is called \"fill\""), "{e}");
        // With the rig it names a light that casts a shadow: accepted.
        let mut fill = spot();
        fill.name = "fill".into();
        let rig = [spot(), fill.clone()];
        let shared = apply(&rig[0], &fields, Some((&rig, 0)), &no_images).unwrap();
        assert_eq!(shared.shadow.unwrap().from.as_deref(), Some("fill"));
        // The shadow another light shares cannot be switched off.
        let mut key = spot();
        key.shadow.as_mut().unwrap().from = Some("fill".into());
        let rig = [key, fill];
        let mut off = HashMap::new();
        off.insert("shadow".to_string(), value(Kind::Flag(false)));
        let e = apply(&rig[1], &off, Some((&rig, 1)), &no_images).unwrap_err();
        assert!(e.contains("fill"), "{e}");
        // A sharing light's other fields still change.
        let mut kicker = spot();
        kicker.shadow.as_mut().unwrap().from = Some("fill".into());
        let mut fields = HashMap::new();
        fields.insert("intensity".to_string(), value(Kind::Number(2.0)));
        assert_eq!(apply(&kicker, &fields, None, &no_images).unwrap().intensity, 2.0);
    }
}
