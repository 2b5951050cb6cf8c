//! One light of a rig file: its fields, which components they switch on, and the rules of
//! docs/lights.md (ranges, which components each type takes, a usable light space). The plain
//! fields are read as the table says (`schema::FIELDS`); this file has the rules across fields.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use super::error::LightRef;
use super::fields::{record, Fields, Got, Problems, Raw};
use super::json::{Node, Pos, Value};
use super::schema::{
    self, article, takes, Range, Val, BLOCKER_DEFAULT, BLOCKER_FIELDS, BLOCKER_FIELD_NAMES, FIELDS, FIELD_NAMES, TYPE_NAMES,
};
use super::shadow;
use crate::light::model::{Blocker, Image, Light, LightShader, LightType, Linking};
use crate::shader::ParamValue;

pub(super) type LoadImage<'l> = &'l dyn super::Assets;

/// Lengths below this (world units) count as zero: a direction from them would be noise.
const EPS_LENGTH: f64 = 1e-6;
/// `|sin|` of the angle between two directions below which they count as parallel.
const EPS_PARALLEL: f64 = 1e-6;

/// The name a light is known by in messages: its `name` when that is a non-empty string.
pub(super) fn usable_name(node: &Node) -> Option<&str> {
    let Value::Object(members) = &node.value else {
        return None;
    };
    match &members.iter().find(|m| m.key == "name")?.value.value {
        Value::String(s) if !s.is_empty() => Some(s.as_str()),
        _ => None,
    }
}

/// Reads one light of a rig file, recording every problem. Returns the light as far as it
/// could be read (the caller discards it when any problem was recorded).
pub(super) fn parse_light(node: &Node, label: LightRef, load_image: LoadImage<'_>, problems: &mut Problems) -> Option<Light> {
    let Value::Object(members) = &node.value else {
        let reason = format!("expected an object (a light), found {}", node.value.kind());
        record(problems, Some(&label), None, node.pos, reason);
        return None;
    };
    let mut f = Fields::new(members, &FIELD_NAMES, Some(label), "", node.pos, problems);
    Some(read_light(&mut f, load_image))
}

/// Reads a light from its fields (a rig file's, or a delta laid over a light's), recording
/// every problem.
pub(super) fn read_light(f: &mut Fields<'_, '_>, load_image: LoadImage<'_>) -> Light {
    let name = match f.string("name") {
        Got::Good("") => {
            f.problem("name", "is empty (every light needs a unique, non-empty name)".to_string());
            String::new()
        }
        Got::Good(s) => s.to_string(),
        Got::Missing => {
            f.missing("name", "every light needs a unique, non-empty name");
            String::new()
        }
        Got::Bad => String::new(),
    };

    let kind = match f.choice("type", "light type", TYPE_NAMES) {
        Got::Good(s) => schema::type_named(s),
        Got::Missing => {
            f.missing("type", &format!("one of {}", TYPE_NAMES.join(", ")));
            None
        }
        Got::Bad => None,
    };

    if let Some(kind) = kind {
        refuse_fields_not_allowed(f, kind);
    }

    // --- base parameters ---
    let position = f.vector::<3>("position", Range::Any);
    if position.is_missing() && kind.is_some_and(|k| k != LightType::Dome) {
        f.missing("position", &format!("required for a {} light", kind.unwrap().name()));
    }
    let aim = f.vector::<3>("aim", Range::Any);
    let aim_required = matches!(kind, Some(LightType::Spot | LightType::Distant | LightType::Rect));
    if aim.is_missing() && aim_required {
        f.missing("aim", &format!("required for a {} light: the point it aims at", kind.unwrap().name()));
    }
    let up = f.vector::<3>("up", Range::Any);
    let p = position.clone().or([0.0; 3]);
    // Omni and dome lights may leave out `aim`: they look down world -Z from their position.
    let mut light = Light::new(&name, kind.unwrap_or(LightType::Spot), p);
    light.aim = aim.clone().or([p[0], p[1], p[2] - 1.0]);
    light.up = up.clone().or([0.0, 1.0, 0.0]);

    // The light space needs a real position and aim (a left-out aim of an omni is a default).
    let placed = !(position.is_missing() || aim.is_missing() && aim_required);
    if kind != Some(LightType::Dome) && placed && !position.is_bad() && !aim.is_bad() && !up.is_bad() {
        check_light_space(f, &light);
    }

    // --- the plain fields, as the table says; each switches its component on ---
    let mut bad = Vec::new();
    for field in FIELDS {
        let Some(set) = field.set else { continue };
        if !f.has(field.name) {
            continue;
        }
        match f.value(field.name, field.kind, field.range) {
            Some(v) => set(&mut light, v),
            None => bad.push(field.name),
        }
    }

    // --- the rules across fields ---
    check_zrange(f, &light, &bad);
    if f.has("cookie") {
        light.cookie = read_image(f, "cookie", load_image);
    }
    light.blockers = read_blockers(f);
    shadow::check_shadow(f, kind, &mut light);
    (light.linking, light.link_names) = read_linking(f);
    if kind == Some(LightType::Dome) || f.has("environment") || f.has("environment_color") {
        light.environment = read_environment(f, load_image);
    }
    if kind == Some(LightType::Shader) {
        light.shader = read_shader(f, load_image);
    }
    light
}

/// A shader light's `shader` (loaded and compiled by the caller's loader; a delta's unchanged
/// shader is the light's) and `params`, each value checked against the shader's declaration.
fn read_shader(f: &mut Fields<'_, '_>, assets: LoadImage<'_>) -> Option<LightShader> {
    let mut shader = match f.raw("shader") {
        Some(Raw::Model(Val::Shader(s))) => s.clone().into_owned(),
        None => {
            f.missing("shader", "a shader light names its light shader file (docs/light-shaders.md)");
            return None;
        }
        Some(_) => {
            let path = f.string("shader").good()?;
            if path.is_empty() {
                f.problem("shader", "is empty (expected a light shader file path)".to_string());
                return None;
            }
            match assets.shader(Path::new(path)) {
                Ok(kernel) => LightShader { source: path.to_string(), kernel, values: BTreeMap::new(), textures: BTreeMap::new() },
                Err(message) => {
                    f.problem("shader", format!("cannot load light shader \"{path}\": {message}"));
                    return None;
                }
            }
        }
    };
    let given: Vec<(String, Given, Pos)> = match f.raw("params") {
        None => Vec::new(),
        Some(Raw::Model(Val::Params(current))) => {
            let at = f.pos_of("params");
            let values = current.values.iter().map(|(k, v)| (k.clone(), Given::Value(*v), at));
            values.chain(current.textures.iter().map(|(k, t)| (k.clone(), Given::Image(t.source.clone()), at))).collect()
        }
        Some(Raw::Model(_)) => Vec::new(),
        Some(Raw::Json(node)) => match &node.value {
            Value::Object(members) => members.iter().map(|m| (m.key.clone(), param_value(&m.value), m.value.pos)).collect(),
            other => {
                let reason = format!("expected an object of parameter values by name, found {}", other.kind());
                f.problem("params", reason);
                return None;
            }
        },
    };
    // A texture whose path is unchanged (a delta's) is the image already loaded.
    let loaded = std::mem::take(&mut shader.textures);
    shader.values.clear();
    let mut ok = true;
    for (name, value, pos) in given {
        let field = format!("params.{name}");
        let file = shader.decl().file.clone();
        let twice = shader.values.contains_key(&name) || shader.textures.contains_key(&name);
        let checked = match value {
            _ if twice => Err("given twice".to_string()),
            Given::Bad => Err(format!("{file}: parameter {name}: expected a number, true / false, [x, y, z] or an image file")),
            Given::Value(v) => shader.decl().check(&name, v).map(|v| {
                shader.values.insert(name.clone(), v);
            }),
            Given::Image(path) => match loaded.get(&name).filter(|t| t.source == path) {
                Some(t) => Ok(t.clone()),
                None => load_texture(&file, &name, &path, assets),
            }
            .and_then(|image| shader.decl().check_texture(&name, &image).map(|_| image))
            .map(|image| {
                shader.textures.insert(name.clone(), image);
            }),
        };
        if let Err(reason) = checked {
            f.problem_at(&field, pos, reason);
            ok = false;
        }
    }
    ok.then_some(shader)
}

/// A shader parameter's value in a rig.
enum Given {
    Value(ParamValue),
    /// A texture's image file.
    Image(String),
    /// Nothing a parameter takes.
    Bad,
}

/// A texture parameter's image, loaded by the caller's loader; its `source` is the path as the rig
/// gives it.
fn load_texture(file: &str, name: &str, path: &str, assets: LoadImage<'_>) -> Result<Arc<Image>, String> {
    if path.is_empty() {
        return Err(format!("{file}: parameter {name}: an empty image path"));
    }
    let mut image = assets.image(Path::new(path)).map_err(|m| format!("{file}: parameter {name}: cannot load image \"{path}\": {m}"))?;
    image.source = path.to_string();
    Ok(Arc::new(image))
}

/// A parameter value as JSON gives it: a whole number is an int (taken as a float where one is
/// declared), other numbers floats, true / false, three numbers a vec3 (NaN and infinities
/// stay, for the declaration's check to refuse by name), a string a texture's image file.
fn param_value(node: &Node) -> Given {
    match &node.value {
        Value::String(path) => Given::Image(path.clone()),
        _ => param_number(node).map_or(Given::Bad, Given::Value),
    }
}

fn param_number(node: &Node) -> Option<ParamValue> {
    let number = |n: &super::json::Number| -> ParamValue {
        let v = n.value;
        let whole = v.is_finite() && v.fract() == 0.0 && v.abs() <= i32::MAX as f64 && !n.text.contains(['.', 'e', 'E']);
        if whole {
            ParamValue::Int(v as i32)
        } else {
            ParamValue::Float(v as f32)
        }
    };
    match &node.value {
        Value::Number(n) => Some(number(n)),
        Value::Bool(b) => Some(ParamValue::Bool(*b)),
        Value::Array(items) if items.len() == 3 => {
            let mut v = [0.0f32; 3];
            for (x, item) in v.iter_mut().zip(items) {
                let Value::Number(n) = &item.value else { return None };
                *x = n.value as f32;
            }
            Some(ParamValue::Vec3(v))
        }
        _ => None,
    }
}

/// Reports (and drops) every field the light's type does not take: a component's fields where
/// the type refuses the component, and the fields only some of the types of their component
/// take (docs/lights.md, "Types"; docs/rig.md, "Shadows").
fn refuse_fields_not_allowed(f: &mut Fields<'_, '_>, kind: LightType) {
    for key in f.names() {
        let Some(field) = schema::field_named(key) else {
            continue;
        };
        if field.taken_by(kind) {
            continue;
        }
        // Fields that leave their component off are harmless anywhere.
        let off = match (key, f.node(key).map(|n| &n.value)) {
            ("blockers", Some(Value::Array(items))) => items.is_empty(),
            ("shadow", Some(Value::Bool(false))) => true,
            _ => false,
        };
        if off {
            continue;
        }
        let t = kind.name();
        let reason = if !field.group.allowed_on(kind) {
            let mut r = format!(
                "the {} component is not allowed on {} {t} light ({t} lights take {})",
                field.group.name(),
                article(kind),
                takes(kind)
            );
            if kind == LightType::Rect && (key == "width" || key == "height") {
                r.push_str("; a rect light's emitter is \"size\": [width, height]");
            }
            r
        } else {
            match field.not_for {
                Some(not_for) => not_for(field, kind),
                None => continue,
            }
        };
        f.problem(key, reason);
        f.forget(key);
    }
}

/// The light space of docs/lights.md ("Light space") must exist: `aim` away from `position`,
/// `up` not along the aim direction.
fn check_light_space(f: &mut Fields<'_, '_>, light: &Light) {
    let z = sub(light.aim, light.position);
    let zl = len(z);
    if zl < EPS_LENGTH {
        f.problem("aim", "is the same point as position (the light has no direction)".to_string());
        return;
    }
    let ul = len(light.up.map(f64::from));
    if ul < EPS_LENGTH {
        f.problem("up", "is a zero vector (it orients the light around its aim)".to_string());
        return;
    }
    let c = cross(z, light.up.map(f64::from));
    if len(c) / (zl * ul) < EPS_PARALLEL {
        let why = if f.has("aim") { "aim - position" } else { "world -Z, the default when aim is left out" };
        f.problem("up", format!("is parallel to the aim direction ({why}): the light's x axis is undefined"));
    }
}

/// `cutoff >= cuton`, said about the field the file gave (a cuton beyond the default cutoff
/// asks for a cutoff).
fn check_zrange(f: &mut Fields<'_, '_>, light: &Light, bad: &[&str]) {
    let Some(z) = &light.zrange else { return };
    if bad.contains(&"cuton") || bad.contains(&"cutoff") || z.cutoff >= z.cuton {
        return;
    }
    if !f.has("cutoff") {
        f.problem("cuton", format!("{} is beyond the default cutoff ({:e}): give a cutoff", z.cuton, z.cutoff));
    } else {
        f.problem("cutoff", format!("{} is less than cuton ({}) (must be >= cuton)", z.cutoff, z.cuton));
    }
}

/// The linking list (ids) and its names.
fn read_linking(f: &mut Fields<'_, '_>) -> (Option<Linking>, Vec<String>) {
    let include = f.links("include");
    let exclude = f.links("exclude");
    match (include, exclude) {
        (Got::Missing, Got::Missing) => (None, Vec::new()),
        (Got::Missing, e) => {
            let (ids, names) = e.or((Vec::new(), Vec::new()));
            (Some(Linking::Exclude(ids)), names)
        }
        (i, Got::Missing) => {
            let (ids, names) = i.or((Vec::new(), Vec::new()));
            (Some(Linking::Include(ids)), names)
        }
        (i, _) => {
            f.problem("exclude", "both \"include\" and \"exclude\" are given (a light takes one of them)".to_string());
            let (ids, names) = i.or((Vec::new(), Vec::new()));
            (Some(Linking::Include(ids)), names)
        }
    }
}

fn read_blockers(f: &mut Fields<'_, '_>) -> Vec<Blocker> {
    let node = match f.raw("blockers") {
        None => return Vec::new(),
        Some(Raw::Model(Val::Blockers(b))) => return b.to_vec(),
        Some(Raw::Json(node)) => *node,
        Some(Raw::Model(_)) => {
            f.problem("blockers", "expected an array of blockers".to_string());
            return Vec::new();
        }
    };
    let items = match &node.value {
        Value::Array(items) => items,
        other => {
            f.problem("blockers", format!("expected an array of blockers, found {}", other.kind()));
            return Vec::new();
        }
    };
    let mut out = Vec::new();
    for (i, item) in items.iter().enumerate() {
        let prefix = format!("blockers[{i}].");
        let Value::Object(members) = &item.value else {
            f.problem("blockers", format!("element {i}: expected an object (a blocker), found {}", item.value.kind()));
            continue;
        };
        let light = f.light().cloned();
        let mut b = Fields::new(members, &BLOCKER_FIELD_NAMES, light, &prefix, item.pos, &mut *f.problems);
        out.push(read_blocker(&mut b));
    }
    out
}

fn read_blocker(b: &mut Fields<'_, '_>) -> Blocker {
    let center = b.vector::<3>("center", Range::Any);
    if center.is_missing() {
        b.missing("center", "a blocker needs the world-space centre of its plane");
    }
    let mut blocker = Blocker { name: b.string("name").or("").to_string(), center: center.or(BLOCKER_DEFAULT.center), ..BLOCKER_DEFAULT };
    let mut axes_bad = false;
    for field in BLOCKER_FIELDS {
        let Some(set) = field.set else { continue };
        if !b.has(field.name) {
            continue;
        }
        match b.value(field.name, field.kind, field.range) {
            Some(v) => set(&mut blocker, v),
            None => axes_bad |= field.name == "xaxis" || field.name == "yaxis",
        }
    }
    if !axes_bad {
        let (x, y) = (blocker.xaxis.map(f64::from), blocker.yaxis.map(f64::from));
        let (xl, yl) = (len(x), len(y));
        if xl < EPS_LENGTH {
            b.problem("xaxis", "is a zero vector (a blocker's axes must span its plane)".to_string());
        }
        if yl < EPS_LENGTH {
            b.problem("yaxis", "is a zero vector (a blocker's axes must span its plane)".to_string());
        }
        if xl >= EPS_LENGTH && yl >= EPS_LENGTH && len(cross(x, y)) / (xl * yl) < EPS_PARALLEL {
            b.problem("yaxis", "is parallel to xaxis (a blocker's axes must span its plane)".to_string());
        }
    }
    blocker
}

/// A dome's environment: an image file, or a constant colour (a 1 x 1 image whose `source`
/// is empty, which is how `rig_to_json` tells the two apart).
fn read_environment(f: &mut Fields<'_, '_>, load_image: LoadImage<'_>) -> Option<Image> {
    match (f.has("environment"), f.has("environment_color")) {
        (true, true) => {
            f.problem(
                "environment_color",
                "both \"environment\" and \"environment_color\" are given (a dome takes one of them)".to_string(),
            );
            None
        }
        (true, false) => read_image(f, "environment", load_image),
        (false, true) => {
            let c = f.vector::<3>("environment_color", Range::NonNegative).good()?;
            Some(constant_image(c))
        }
        (false, false) => {
            // A delta that cleared the dome's only environment is told about that field.
            let key = if f.was_cleared("environment_color") { "environment_color" } else { "environment" };
            f.missing(key, "a dome needs \"environment\" (a lat-long image file) or \"environment_color\": [r, g, b]");
            None
        }
    }
}

/// A 1 x 1 image of one colour, with an empty `source` (it came from no file).
pub fn constant_image(rgb: [f32; 3]) -> Image {
    Image { source: String::new(), width: 1, height: 1, rgb: rgb.to_vec() }
}

/// Loads the image named by `key` (a path as written in the file; the caller's loader resolves
/// it) and sets its `source` to that path, so `rig_to_json` writes back what the file said.
fn read_image(f: &mut Fields<'_, '_>, key: &str, load_image: LoadImage<'_>) -> Option<Image> {
    // A delta's unchanged image is the light's, already loaded.
    if let Some(Raw::Model(Val::Image(image))) = f.raw(key) {
        return Some(image.clone().into_owned());
    }
    let path = f.string(key).good()?;
    if path.is_empty() {
        f.problem(key, "is empty (expected an image file path)".to_string());
        return None;
    }
    match load_image.image(Path::new(path)) {
        Ok(mut image) => {
            let pixels = image.width as usize * image.height as usize;
            if pixels == 0 || image.rgb.len() != pixels * 3 {
                f.problem(
                    key,
                    format!(
                        "image \"{path}\" is unusable: {} x {} pixels with {} values (expected width * height * 3 > 0)",
                        image.width,
                        image.height,
                        image.rgb.len()
                    ),
                );
                return None;
            }
            image.source = path.to_string();
            Some(image)
        }
        Err(message) => {
            f.problem(key, format!("cannot load image \"{path}\": {message}"));
            None
        }
    }
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f64; 3] {
    [a[0] as f64 - b[0] as f64, a[1] as f64 - b[1] as f64, a[2] as f64 - b[2] as f64]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn len(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}
