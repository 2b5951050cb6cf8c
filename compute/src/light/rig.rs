//! Rig files (JSON): parsing, validation and writing back. The format is docs/rig.md; the
//! model it fills is [`crate::light::model`] (docs/lights.md).
//!
//! A rig file is untrusted input (it comes from TDs' editors and over the network): nothing in
//! it can panic the reader, every value is checked against docs/lights.md, nothing is clamped,
//! and all problems of a file come back together in one [`RigError`].
//!
//! - `schema`: the one table of fields (name, value type, range, component, types, default,
//!   doc) that the reader, the writer, deltas, `params::validate` and docs/rig.md use.
//! - `json`: a small JSON reader that keeps positions and reads `NaN` / `Infinity` as numbers
//!   so they can be reported as a light's field rather than as a syntax error.
//! - `fields`: typed, range-checked reads of one object's fields.
//! - `light`: one light: components, type rules, light space.
//! - `shadow`: the shadow component's rules and the checks across lights of `shadowfrom`.
//! - `write`: [`rig_to_json`].
//! - `delta`: [`apply_delta`], a few fields of one light changed on the model.
//! - `docs`: docs/rig.md's field tables, generated from the table ([`doc_tables`]).

mod delta;
mod docs;
mod error;
mod fields;
mod json;
mod light;
pub mod schema;
mod shadow;
mod write;

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

pub use delta::{apply_delta, DeltaValue};
pub use docs::{doc_tables, update_doc_tables};
pub use error::{LightRef, Problem, RigError, MAX_PROBLEMS, SHOWN_PROBLEMS};
pub use light::constant_image;
pub use shadow::check_shared_shadows_of;
pub use write::rig_to_json;

use self::fields::{record, Fields, Problems};
use self::json::{Pos, Value};
use self::shadow::SharedShadow;
use crate::light::model::{Image, Light, LightGroup, Rig};
use crate::shader::ShaderKernel;

/// What a rig's fields point at, loaded by the caller: images (`cookie`, `environment`) and
/// light shaders (`shader`, compiled: compute stays free of the compiler). Any
/// `Fn(&Path) -> Result<Image, String>` is an `Assets` that loads images and refuses shaders.
pub trait Assets {
    fn image(&self, path: &Path) -> Result<Image, String>;

    fn shader(&self, path: &Path) -> Result<Arc<ShaderKernel>, String> {
        Err(format!("light shaders are not loaded here ({})", path.display()))
    }
}

impl<F: Fn(&Path) -> Result<Image, String>> Assets for F {
    fn image(&self, path: &Path) -> Result<Image, String> {
        self(path)
    }
}

/// `inner` with relative paths taken from `folder` (a rig file's).
struct Relative<'a> {
    folder: &'a Path,
    inner: &'a dyn Assets,
}

impl Assets for Relative<'_> {
    fn image(&self, path: &Path) -> Result<Image, String> {
        self.inner.image(&self.folder.join(path))
    }

    fn shader(&self, path: &Path) -> Result<Arc<ShaderKernel>, String> {
        self.inner.shader(&self.folder.join(path))
    }
}

/// The rig file format version this reader understands (`"relit_rig": 1`).
pub const RIG_VERSION: u32 = 1;

/// Parses and validates a rig file's text.
///
/// `source` names the file in messages. `load_image` is called with each image path exactly as
/// the file writes it (`cookie`, dome `environment`) and returns the image or a message; the
/// loaded image's `source` is then set to that path (so [`rig_to_json`] writes it back).
/// [`load_rig`] resolves the paths against the rig file's folder.
pub fn parse_rig(text: &str, source: &str, load_image: &dyn Assets) -> Result<Rig, RigError> {
    let root = json::parse(text).map_err(|e| RigError::Syntax {
        file: source.to_string(),
        line: e.pos.line,
        column: e.pos.column,
        message: e.message,
    })?;
    let mut problems = Problems::new();
    let (lights, light_groups) = read_rig(&root, load_image, &mut problems);
    match problems.into_error(source) {
        None => Ok(Rig { light_groups, lights }),
        Some(e) => Err(e),
    }
}

/// Reads and parses a rig file. Relative image paths in it are relative to the file's folder;
/// messages name the file as `path` displays.
pub fn load_rig(path: &Path, load_image: &dyn Assets) -> Result<Rig, RigError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| RigError::Read { file: file.clone(), message: e.to_string() })?;
    let text = String::from_utf8(bytes).map_err(|e| RigError::Read {
        file: file.clone(),
        message: format!("not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()),
    })?;
    // Path::join keeps an absolute path as it is.
    let folder = path.parent().unwrap_or(Path::new(""));
    parse_rig(&text, &file, &Relative { folder, inner: load_image })
}

/// The top level: `{"relit_rig": 1, "lights": [...], "light_groups": {...}}`.
fn read_rig(root: &json::Node, load_image: &dyn Assets, problems: &mut Problems) -> (Vec<Light>, Vec<LightGroup>) {
    let Value::Object(members) = &root.value else {
        let reason = format!("expected an object {{\"relit_rig\": 1, \"lights\": [...]}}, found {}", root.value.kind());
        record(problems, None, None, root.pos, reason);
        return (Vec::new(), Vec::new());
    };
    let mut top = Fields::new(members, &["relit_rig", "lights", "light_groups"], None, "", root.pos, problems);

    match top.node("relit_rig").map(|n| &n.value) {
        None => top.missing("relit_rig", "a rig file starts with \"relit_rig\": 1"),
        Some(Value::Number(n)) if n.value == RIG_VERSION as f64 => {}
        Some(Value::Number(n)) => {
            // Another version's lights would only produce misleading problems: stop here.
            top.problem("relit_rig", format!("version {} is not supported (this relit reads version {RIG_VERSION})", n.text));
            return (Vec::new(), Vec::new());
        }
        Some(other) => top.problem("relit_rig", format!("expected the format version (the number {RIG_VERSION}), found {}", other.kind())),
    }

    let items = match top.node("lights") {
        None => {
            top.missing("lights", "the rig's lights, a list");
            return (Vec::new(), Vec::new());
        }
        Some(json::Node { value: Value::Array(items), .. }) => items,
        Some(other) => {
            top.problem("lights", format!("expected an array of lights, found {}", other.value.kind()));
            return (Vec::new(), Vec::new());
        }
    };

    let mut lights = Vec::with_capacity(items.len());
    // The lights that share another light's shadow, checked once every light is read.
    let mut shared = Vec::new();
    // Name -> index of the first light with it.
    let mut seen: HashMap<&str, usize> = HashMap::new();
    for (index, item) in items.iter().enumerate() {
        let name = light::usable_name(item);
        let first = name.and_then(|n| seen.get(n).copied());
        if let (Some(n), None) = (name, first) {
            seen.insert(n, index);
        }
        let label = LightRef { index, name: name.map(str::to_string), show_index: first.is_some() };
        if let (Some(first), Some(n)) = (first, name) {
            let pos = member_pos(item, "name");
            let reason = format!("duplicate name: lights[{first}] is also called \"{n}\" (names must be unique in a rig)");
            record(top.problems, Some(&label), Some("name".to_string()), pos, reason);
        }
        if let Some(l) = light::parse_light(item, label.clone(), load_image, top.problems) {
            if l.shadow.as_ref().is_some_and(|s| s.from.is_some()) {
                shared.push(SharedShadow { light: lights.len(), label, pos: member_pos(item, "shadowfrom") });
            }
            lights.push(l);
        }
    }
    shadow::check_shared_shadows(&lights, &shared, top.problems);
    let groups = top.node("light_groups").map(|n| read_light_groups(n, &lights, top.problems)).unwrap_or_default();
    (lights, groups)
}

/// The name of the frame layer that holds the cache's own emission (`--light-aovs`); no light
/// group may take it.
pub const EMISSION_LAYER: &str = "emission";

/// `"light_groups": {"practicals": ["lamp*", "candle"], ...}`: each group a layer name and the
/// lights it sums, by name or glob. A name is an EXR layer: non-empty, without '.', unique, not
/// a light's (whose own AOV has that layer) nor the emission layer's; each pattern must name a
/// light of the rig.
fn read_light_groups(node: &json::Node, lights: &[Light], problems: &mut Problems) -> Vec<LightGroup> {
    let Value::Object(members) = &node.value else {
        let reason = format!("expected an object of groups, {{\"name\": [\"light\", \"glob*\"]}}, found {}", node.value.kind());
        record(problems, None, Some("light_groups".into()), node.pos, reason);
        return Vec::new();
    };
    let mut groups: Vec<LightGroup> = Vec::new();
    for m in members {
        let field = format!("light_groups.{}", m.key);
        let mut bad = |pos: Pos, reason: String| record(problems, None, Some(field.clone()), pos, reason);
        let name = m.key.as_str();
        if name.is_empty() || name.contains('.') || name.chars().any(|c| c.is_control() || c.is_whitespace()) {
            bad(m.key_pos, "a light group's name is an EXR layer name: non-empty, without '.' or spaces".into());
            continue;
        }
        if groups.iter().any(|g| g.name == name) {
            bad(m.key_pos, "given twice".into());
            continue;
        }
        if name == EMISSION_LAYER {
            bad(m.key_pos, format!("\"{EMISSION_LAYER}\" is the emission layer's name; call the group something else"));
            continue;
        }
        if lights.iter().any(|l| l.name == name) {
            bad(m.key_pos, format!("a light is called \"{name}\" too; its own layer would collide with the group's"));
            continue;
        }
        let Value::Array(items) = &m.value.value else {
            bad(m.value.pos, format!("expected a list of light names or globs, found {}", m.value.value.kind()));
            continue;
        };
        if items.is_empty() {
            bad(m.value.pos, "an empty group: list the lights it sums".into());
            continue;
        }
        let mut patterns = Vec::new();
        for (i, item) in items.iter().enumerate() {
            let item_field = format!("{field}[{i}]");
            match &item.value {
                Value::String(p) if lights.iter().any(|l| crate::light::model::glob_matches(p, &l.name)) => patterns.push(p.clone()),
                Value::String(p) => record(problems, None, Some(item_field), item.pos, format!("\"{p}\" names no light of the rig")),
                other => {
                    record(problems, None, Some(item_field), item.pos, format!("expected a light's name or a glob, found {}", other.kind()))
                }
            }
        }
        groups.push(LightGroup { name: name.to_string(), lights: patterns });
    }
    groups
}

/// Where the value of an object's first `key` member is (the object itself when it has none).
fn member_pos(item: &json::Node, key: &str) -> Pos {
    match &item.value {
        Value::Object(m) => m.iter().find(|m| m.key == key).map_or(item.pos, |m| m.value.pos),
        _ => item.pos,
    }
}
