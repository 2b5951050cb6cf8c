//! The rig's fields, defined once (docs/rig.md): each light field's name, value type, range,
//! component, the light types that take it, its default and a one-line doc, with the code that
//! reads it from and writes it to the model. The reader (`light.rs`), the writer
//! (`rig_to_json`), deltas ([`super::apply_delta`]), the GPU side's range guard
//! (`params::validate`) and docs/rig.md's field tables ([`super::doc_tables`]) all go through
//! [`FIELDS`] and [`BLOCKER_FIELDS`], so adding a field is one entry here plus the model field.
//!
//! Most fields are plain: the reader checks the value against the entry's kind and range and
//! hands it to the entry's `set`, which switches the field's component on with the model's
//! defaults (`Shape::default()`, ...). Fields whose reading needs a rule across fields (name,
//! type, position / aim / up, images, blockers, `shadowfrom`, `include` / `exclude`) have no
//! `set`: `light.rs` and `shadow.rs` read them, and say why.

use std::borrow::Cow;
use std::sync::LazyLock;

use crate::light::model::{
    BarnDoors, Blocker, Falloff, Image, Light, LightShader, LightType, Linking, Noise, Shadow, ShadowMode, Shape, WhileMoving, ZRange,
};

use LightType::{Distant, Dome, Omni, Rect, Spot};

/// Every light type, in the order docs/rig.md lists them.
pub const TYPES: [LightType; 6] = [Spot, Omni, Distant, Rect, Dome, LightType::Shader];

/// The types whose shading is relit's own (every type but `shader`).
const BUILT_IN: &[LightType] = &[Spot, Omni, Distant, Rect, Dome];

/// The groups a light's fields belong to: the base parameters (with the type-specific `size`
/// of a rect and `environment` of a dome) and each component.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    Base,
    Shape,
    ZRange,
    Falloff,
    BarnDoors,
    Cookie,
    Noise,
    Blockers,
    Shadow,
    Linking,
}

impl Group {
    /// The components, in the order docs/rig.md's tables list them.
    pub const COMPONENTS: [Group; 9] = [
        Group::Shape,
        Group::ZRange,
        Group::Falloff,
        Group::BarnDoors,
        Group::Cookie,
        Group::Noise,
        Group::Blockers,
        Group::Shadow,
        Group::Linking,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Group::Base => "base",
            Group::Shape => "shape",
            Group::ZRange => "z range",
            Group::Falloff => "falloff",
            Group::BarnDoors => "barn doors",
            Group::Cookie => "cookie",
            Group::Noise => "noise",
            Group::Blockers => "blockers",
            Group::Shadow => "shadow",
            Group::Linking => "linking",
        }
    }

    /// docs/lights.md, "Types": the components each light type takes.
    pub fn allowed_on(self, kind: LightType) -> bool {
        match self {
            Group::Base => true,
            // A shader light's shading is its shader's; relit traces its shadow mask.
            Group::Linking => kind != LightType::Shader,
            Group::Shape | Group::BarnDoors | Group::Cookie => matches!(kind, Spot | Distant),
            Group::ZRange | Group::Blockers => !matches!(kind, Dome | LightType::Shader),
            Group::Shadow => kind != Dome,
            Group::Falloff => matches!(kind, Spot | Omni | Rect),
            Group::Noise => matches!(kind, Spot | Omni | Distant),
        }
    }

    /// The rules of the component beyond its fields' ranges (docs/rig.md, "Components").
    pub fn rule(self) -> &'static str {
        match self {
            Group::ZRange => "cutoff >= cuton",
            Group::Cookie => "the image must load",
            Group::Blockers => "`[]` leaves the component off",
            Group::Shadow => "`\"shadow\": false` with any other shadow field is refused; see \"Shadows\" below",
            Group::Linking => "not both; ids are integers 0 .. 2^32-1 (the cache's `id` channel), names match the cache's object names",
            _ => "",
        }
    }
}

/// What each type takes, for the "not allowed" message (docs/lights.md, "Types").
pub(super) fn takes(kind: LightType) -> &'static str {
    match kind {
        Spot => "every component",
        Omni => "colour, z range, falloff, noise, blockers, shadow, contribution, linking",
        Distant => "every component but falloff",
        Rect => "colour, z range, falloff, blockers, shadow, contribution, linking, size",
        Dome => "colour, contribution, linking, environment",
        LightType::Shader => "colour, shadow, its shader and the shader's parameters",
    }
}

/// The range a number must lie in. Nothing is clamped: a value outside is a problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    Any,
    /// `>= 0`
    NonNegative,
    /// `> 0`
    Positive,
    /// `lo <= v <= hi`
    Between(f32, f32),
}

impl Range {
    pub fn admits(self, v: f32) -> bool {
        match self {
            Range::Any => true,
            Range::NonNegative => v >= 0.0,
            Range::Positive => v > 0.0,
            Range::Between(lo, hi) => (lo..=hi).contains(&v),
        }
    }

    /// "must be >= 0", ... (empty for `Any`).
    pub fn rule(self) -> String {
        match self {
            Range::Any => String::new(),
            Range::NonNegative => "must be >= 0".to_string(),
            Range::Positive => "must be > 0".to_string(),
            Range::Between(lo, hi) => format!("must be between {lo} and {hi}"),
        }
    }

    /// The rule as docs/rig.md's tables write it (">= 0", "0 to 0.5").
    pub fn doc(self) -> String {
        match self {
            Range::Any => String::new(),
            Range::NonNegative => ">= 0".to_string(),
            Range::Positive => "> 0".to_string(),
            Range::Between(lo, hi) => format!("{lo} to {hi}"),
        }
    }
}

/// What a field's value is in a rig file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    Number,
    Vector2,
    Vector3,
    Flag,
    Text,
    /// A string naming one of `names`; `what` names the choice in messages.
    Choice {
        what: &'static str,
        names: &'static [&'static str],
    },
    /// A whole number in `min ..= max`.
    Integer(u32, u32),
    /// A list of object ids and object names or glob patterns (linking).
    Links,
    /// An image file path, loaded by the caller's loader.
    Image,
    /// Degrees in the file, radians in the model.
    Degrees,
    /// An array of blocker objects ([`BLOCKER_FIELDS`]).
    Blockers,
    /// A light shader file path, loaded and compiled by the caller's loader.
    Shader,
    /// An object of a light shader's parameter values by name.
    Params,
}

impl Kind {
    /// The value column of docs/rig.md's tables.
    pub fn doc(self) -> String {
        match self {
            Kind::Number => "number".into(),
            Kind::Vector2 => "[x, y]".into(),
            Kind::Vector3 => "[x, y, z]".into(),
            Kind::Flag => "true / false".into(),
            Kind::Text => "string".into(),
            Kind::Choice { names, .. } => {
                let quoted: Vec<String> = names.iter().map(|n| format!("`\"{n}\"`")).collect();
                quoted.join(" or ")
            }
            Kind::Integer(lo, hi) => format!("integer, {lo} to {hi}"),
            Kind::Links => "array of object ids and names (globs: `*`, `?`)".into(),
            Kind::Image => "string (image file)".into(),
            Kind::Degrees => "degrees".into(),
            Kind::Blockers => "array of blocker objects".into(),
            Kind::Shader => "string (light shader file)".into(),
            Kind::Params => "object: parameter name -> value".into(),
        }
    }
}

/// A field's value as the model holds it: what a field's `get` gives and its `set` takes.
/// Borrowed from the light where that saves a copy (a delta's unchanged cookie is not copied
/// twice).
#[derive(Debug, Clone, PartialEq)]
pub enum Val<'a> {
    Number(f32),
    Vec2([f32; 2]),
    Vec3([f32; 3]),
    Flag(bool),
    /// Strings and choices (a choice by its name).
    Text(&'a str),
    Integer(u32),
    /// Object ids and names (or patterns) of one linking list.
    Links(Cow<'a, [u32]>, Cow<'a, [String]>),
    Image(Cow<'a, Image>),
    /// Radians (a `Degrees` field).
    Angle(f32),
    Blockers(Cow<'a, [Blocker]>),
    /// A shader light's shader with its values.
    Shader(Cow<'a, LightShader>),
    /// A shader light's parameter values and textures by name (its shader's `values` and
    /// `textures`).
    Params(Cow<'a, LightShader>),
}

// The accessors fall back to a neutral value on a mismatch instead of panicking: the reader
// only hands a field the variant of its kind, which `every_field_reads_back_what_it_writes`
// checks for the whole table.
impl Val<'_> {
    pub fn num(&self) -> f32 {
        match self {
            Val::Number(v) | Val::Angle(v) => *v,
            _ => 0.0,
        }
    }
    pub fn vec2(&self) -> [f32; 2] {
        match self {
            Val::Vec2(v) => *v,
            _ => [0.0; 2],
        }
    }
    pub fn vec3(&self) -> [f32; 3] {
        match self {
            Val::Vec3(v) => *v,
            _ => [0.0; 3],
        }
    }
    pub fn flag(&self) -> bool {
        matches!(self, Val::Flag(true))
    }
    pub fn text(&self) -> &str {
        match self {
            Val::Text(s) => s,
            _ => "",
        }
    }
    pub fn int(&self) -> u32 {
        match self {
            Val::Integer(v) => *v,
            _ => 0,
        }
    }
    pub fn into_links(self) -> (Vec<u32>, Vec<String>) {
        match self {
            Val::Links(ids, names) => (ids.into_owned(), names.into_owned()),
            _ => (Vec::new(), Vec::new()),
        }
    }
}

/// When `rig_to_json` writes a field of a light whose `get` gives a value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Written {
    Always,
    /// Only where it differs from the component's default (most shadows use none of these).
    UnlessDefault,
}

type Get = for<'a> fn(&'a Light) -> Option<Val<'a>>;
type Set = for<'a> fn(&mut Light, Val<'a>);
type NotFor = fn(&Field, LightType) -> String;

/// One light field of a rig file.
pub struct Field {
    pub name: &'static str,
    pub group: Group,
    pub kind: Kind,
    pub range: Range,
    /// The types of its group that take it, when not all do (empty: all of them).
    pub only: &'static [LightType],
    /// Why a type of its group that is not in `only` refuses it (the whole reason).
    pub(crate) not_for: Option<NotFor>,
    /// The default as docs/rig.md says it, where the model's default is not the whole story
    /// ("required", "none"); otherwise the docs write the value of a default component.
    pub default: Option<&'static str>,
    /// One line for docs/rig.md.
    pub doc: &'static str,
    /// The value column of docs/rig.md where the kind's words are not the clearest
    /// ("[r, g, b]" for a colour).
    pub value_doc: Option<&'static str>,
    /// `rig_to_json` writes the fields of one line number on one line.
    pub(crate) line: u8,
    pub(crate) written: Written,
    /// The value a rig file written from the light gives (None: the file leaves it out).
    pub(crate) get: Get,
    /// Sets the value, switching its component on with the model's defaults. None for the
    /// fields that the reader's rules read (`light.rs`, `shadow.rs`).
    pub(crate) set: Option<Set>,
}

const fn field(name: &'static str, group: Group, kind: Kind, line: u8, get: Get, set: Option<Set>) -> Field {
    Field {
        name,
        group,
        kind,
        range: Range::Any,
        only: &[],
        not_for: None,
        default: None,
        doc: "",
        value_doc: None,
        line,
        written: Written::Always,
        get,
        set,
    }
}

impl Field {
    const fn range(mut self, range: Range) -> Self {
        self.range = range;
        self
    }
    const fn only(mut self, types: &'static [LightType], not_for: NotFor) -> Self {
        self.only = types;
        self.not_for = Some(not_for);
        self
    }
    const fn default(mut self, text: &'static str) -> Self {
        self.default = Some(text);
        self
    }
    const fn doc(mut self, doc: &'static str) -> Self {
        self.doc = doc;
        self
    }
    const fn shown_as(mut self, text: &'static str) -> Self {
        self.value_doc = Some(text);
        self
    }
    const fn unless_default(mut self) -> Self {
        self.written = Written::UnlessDefault;
        self
    }

    /// The value column of docs/rig.md.
    pub fn value_text(&self) -> String {
        self.value_doc.map_or_else(|| self.kind.doc(), str::to_string)
    }

    /// Whether a light of `kind` takes the field.
    pub fn taken_by(&self, kind: LightType) -> bool {
        self.group.allowed_on(kind) && (self.only.is_empty() || self.only.contains(&kind))
    }

    /// The light types that take the field.
    pub fn types(&self) -> Vec<LightType> {
        TYPES.into_iter().filter(|&t| self.taken_by(t)).collect()
    }

    /// The value a rig file written from `light` gives the field, None when it is left out
    /// (its component is off, or it is a field written only where it is not the default).
    pub fn written_value<'a>(&self, light: &'a Light) -> Option<Val<'a>> {
        let v = (self.get)(light)?;
        if self.written == Written::UnlessDefault && (self.get)(&DEFAULTS).as_ref() == Some(&v) {
            return None;
        }
        Some(v)
    }

    /// The value the field has on `light` when its component is on (None when it is off, or
    /// the field is unset: an optional field such as `shadoworigin`).
    pub fn value<'a>(&self, light: &'a Light) -> Option<Val<'a>> {
        (self.get)(light)
    }

    /// The value of a component that a rig file switches on without giving this field.
    pub fn default_value(&self) -> Option<Val<'static>> {
        (self.get)(&DEFAULTS)
    }
}

/// A light with every component on at the model's defaults: what a component's left-out fields
/// are, and what `Written::UnlessDefault` compares with. A rect, so that `size` has a value.
static DEFAULTS: LazyLock<Light> = LazyLock::new(|| {
    let mut l = Light::new("", Rect, [0.0; 3]);
    l.shape = Some(Shape::default());
    l.zrange = Some(ZRange::default());
    l.falloff = Some(Falloff::default());
    l.barndoors = Some(BarnDoors::default());
    l.noise = Some(Noise::default());
    l.shadow = Some(Shadow::default());
    l
});

fn shape(l: &mut Light) -> &mut Shape {
    l.shape.get_or_insert_with(Shape::default)
}
fn zrange(l: &mut Light) -> &mut ZRange {
    l.zrange.get_or_insert_with(ZRange::default)
}
fn falloff(l: &mut Light) -> &mut Falloff {
    l.falloff.get_or_insert_with(Falloff::default)
}
fn barndoors(l: &mut Light) -> &mut BarnDoors {
    l.barndoors.get_or_insert_with(BarnDoors::default)
}
fn noise(l: &mut Light) -> &mut Noise {
    l.noise.get_or_insert_with(Noise::default)
}
fn shadow(l: &mut Light) -> &mut Shadow {
    l.shadow.get_or_insert_with(Shadow::default)
}

/// The names of `light type`, for `type`.
pub const TYPE_NAMES: &[&str] = &["spot", "omni", "distant", "rect", "dome", "shader"];
const MODE_NAMES: &[&str] = &["raytrace", "map"];
const WHILE_MOVING_NAMES: &[&str] = &["last", "none"];

/// The light type called `name` (one of [`TYPE_NAMES`]).
pub fn type_named(name: &str) -> Option<LightType> {
    TYPES.into_iter().find(|t| t.name() == name)
}

/// The ranges of the shadow's numeric fields (docs/rig.md, "Shadows").
pub const MAX_ANGLE_DEGREES: f32 = 90.0;
pub const MAX_BLUR: f32 = 0.5;
pub const SAMPLES: (u32, u32) = (1, 4096);
pub const MAP_RESOLUTION: (u32, u32) = (64, 8192);

const RECT_IS_SOFT: &str = "a rect light's shadow is always soft, from its area (\"size\")";

/// "an omni light", "a spot light".
pub(super) fn article(kind: LightType) -> &'static str {
    if kind == Omni {
        "an"
    } else {
        "a"
    }
}

/// "\"key\" is for spot and omni lights only, not a rect light".
fn only_for(f: &Field, kind: LightType) -> String {
    let names: Vec<&str> = f.only.iter().map(|t| t.name()).collect();
    let list = match names.split_last() {
        Some((last, rest)) if !rest.is_empty() => format!("{} and {last}", rest.join(", ")),
        _ => names.join(""),
    };
    format!("\"{}\" is for {list} lights only, not {} {} light", f.name, article(kind), kind.name())
}

fn not_for_plain(f: &Field, kind: LightType) -> String {
    only_for(f, kind)
}

fn not_for_radius(f: &Field, kind: LightType) -> String {
    let why = match kind {
        Rect => RECT_IS_SOFT,
        _ => "a distant light's shadow is softened by \"shadowangle\" (the sun's angular radius, degrees)",
    };
    format!("{}: {why}", only_for(f, kind))
}

fn not_for_angle(f: &Field, kind: LightType) -> String {
    match kind {
        Rect => format!("{}: {RECT_IS_SOFT}", only_for(f, kind)),
        _ => {
            format!("{}: {} {} light's shadow is softened by \"shadowradius\" (world units)", only_for(f, kind), article(kind), kind.name())
        }
    }
}

fn not_for_origin(f: &Field, kind: LightType) -> String {
    format!("{}: its shadow rays follow its direction and go to no point", only_for(f, kind))
}

fn not_for_map(f: &Field, _kind: LightType) -> String {
    format!(
        "\"{}\" is a shadow-map setting and a rect light's shadow is always ray-traced (shadow maps are for spot, distant and omni lights)",
        f.name
    )
}

fn pick<T: Copy>(names: &[&str], values: &[T], v: &Val<'_>) -> T {
    let i = names.iter().position(|n| *n == v.text()).unwrap_or(0);
    values[i]
}

fn environment(l: &Light, constant: bool) -> Option<&Image> {
    l.environment.as_ref().filter(|e| e.source.is_empty() == constant)
}

use Group as G;
use Kind as K;
use Range as R;

/// Every field a light may have, in the order `rig_to_json` writes them and docs/rig.md lists
/// them.
pub static FIELDS: &[Field] = &[
    field("name", G::Base, K::Text, 0, |l| Some(Val::Text(&l.name)), None)
        .default("required")
        .doc("non-empty, unique in the rig"),
    field("type", G::Base, K::Choice { what: "light type", names: TYPE_NAMES }, 0, |l| Some(Val::Text(l.kind.name())), None)
        .default("required")
        .doc("the light type (docs/lights.md, \"Types\")"),
    field("position", G::Base, K::Vector3, 1, |l| Some(Val::Vec3(l.position)), None)
        .default("required, except `dome`: [0, 0, 0]")
        .doc("world point"),
    field("aim", G::Base, K::Vector3, 1, |l| Some(Val::Vec3(l.aim)), None)
        .default("required for `spot`, `distant`, `rect`; `omni`, `dome`: `position` + [0, 0, -1]")
        .doc("a world point the light aims at, not `position`"),
    field("up", G::Base, K::Vector3, 1, |l| Some(Val::Vec3(l.up)), None)
        .doc("not zero, not parallel to `aim - position`"),
    field("color", G::Base, K::Vector3, 2, |l| Some(Val::Vec3(l.color)), Some(|l, v| l.color = v.vec3()))
        .range(R::NonNegative)
        .shown_as("[r, g, b]")
        .doc("linear RGB"),
    field("intensity", G::Base, K::Number, 2, |l| Some(Val::Number(l.intensity)), Some(|l, v| l.intensity = v.num()))
        .range(R::NonNegative)
        .doc("see \"Intensities\" below"),
    field("exposure", G::Base, K::Number, 2, |l| Some(Val::Number(l.exposure)), Some(|l, v| l.exposure = v.num()))
        .shown_as("number (stops)")
        .doc("the colour is scaled by 2^exposure"),
    field("diffuse", G::Base, K::Number, 3, |l| (l.kind != LightType::Shader).then_some(Val::Number(l.diffuse)), Some(|l, v| l.diffuse = v.num()))
        .range(R::NonNegative)
        .only(BUILT_IN, not_for_plain)
        .doc("0 makes a nondiffuse light"),
    field("specular", G::Base, K::Number, 3, |l| (l.kind != LightType::Shader).then_some(Val::Number(l.specular)), Some(|l, v| l.specular = v.num()))
        .range(R::NonNegative)
        .only(BUILT_IN, not_for_plain)
        .doc("0 makes a nonspecular light"),
    field("mute", G::Base, K::Flag, 3, |l| Some(Val::Flag(l.mute)), Some(|l, v| l.mute = v.flag()))
        .doc("the light contributes nothing"),
    field("solo", G::Base, K::Flag, 3, |l| Some(Val::Flag(l.solo)), Some(|l, v| l.solo = v.flag()))
        .doc("only soloed lights contribute, when any is"),
    field("size", G::Base, K::Vector2, 4, |l| (l.kind == Rect).then_some(Val::Vec2(l.area_size)), Some(|l, v| l.area_size = v.vec2()))
        .shown_as("[w, h]")
        .range(R::Positive)
        .only(&[Rect], not_for_plain)
        .doc("the emitter's width and height, world units"),
    field("environment", G::Base, K::Image, 5, |l| environment(l, false).map(|e| Val::Image(Cow::Borrowed(e))), None)
        .only(&[Dome], not_for_plain)
        .default("none")
        .doc("the lat-long image"),
    field("environment_color", G::Base, K::Vector3, 5, |l| environment(l, true).map(|e| Val::Vec3(e.rgb.get(0..3).map_or([0.0; 3], |c| [c[0], c[1], c[2]]))), None)
        .range(R::NonNegative)
        .shown_as("[r, g, b]")
        .only(&[Dome], not_for_plain)
        .default("none")
        .doc("instead of `environment`: a constant environment"),
    field("shader", G::Base, K::Shader, 5, |l| l.shader.as_ref().map(|s| Val::Shader(Cow::Borrowed(s))), None)
        .only(&[LightType::Shader], not_for_plain)
        .default("required for `shader`")
        .doc("the light shader file (docs/light-shaders.md); in the service, a path under its root"),
    field("params", G::Base, K::Params, 5, |l| l.shader.as_ref().filter(|s| !(s.values.is_empty() && s.textures.is_empty())).map(|s| Val::Params(Cow::Borrowed(s))), None)
        .only(&[LightType::Shader], not_for_plain)
        .default("the shader's defaults")
        .doc("values of the shader's parameters by name, each checked against its declaration (type, range, finite); a texture's is an image file (PNG or EXR)"),
    // shape (Barzel 1997's superellipse)
    field("width", G::Shape, K::Number, 6, |l| l.shape.as_ref().map(|s| Val::Number(s.width)), Some(|l, v| shape(l).width = v.num()))
        .range(R::Positive)
        .doc("half-width of the cross-section at unit distance"),
    field("height", G::Shape, K::Number, 6, |l| l.shape.as_ref().map(|s| Val::Number(s.height)), Some(|l, v| shape(l).height = v.num()))
        .range(R::Positive)
        .doc("half-height of the cross-section at unit distance"),
    field("wedge", G::Shape, K::Number, 6, |l| l.shape.as_ref().map(|s| Val::Number(s.wedge)), Some(|l, v| shape(l).wedge = v.num()))
        .range(R::NonNegative)
        .doc("soft edge width, horizontally"),
    field("hedge", G::Shape, K::Number, 6, |l| l.shape.as_ref().map(|s| Val::Number(s.hedge)), Some(|l, v| shape(l).hedge = v.num()))
        .range(R::NonNegative)
        .doc("soft edge width, vertically"),
    field("roundness", G::Shape, K::Number, 6, |l| l.shape.as_ref().map(|s| Val::Number(s.roundness)), Some(|l, v| shape(l).roundness = v.num()))
        .range(R::NonNegative)
        .doc("0 a rectangle, 1 an ellipse"),
    field("shearx", G::Shape, K::Number, 7, |l| l.shape.as_ref().map(|s| Val::Number(s.shearx)), Some(|l, v| shape(l).shearx = v.num()))
        .doc("shear of the cross-section along x"),
    field("sheary", G::Shape, K::Number, 7, |l| l.shape.as_ref().map(|s| Val::Number(s.sheary)), Some(|l, v| shape(l).sheary = v.num()))
        .doc("shear of the cross-section along y"),
    field("beamdistribution", G::Shape, K::Number, 7, |l| l.shape.as_ref().map(|s| Val::Number(s.beamdistribution)), Some(|l, v| shape(l).beamdistribution = v.num()))
        .range(R::NonNegative)
        .doc("falloff towards the beam's edge (cosine power)"),
    // z range
    field("cuton", G::ZRange, K::Number, 8, |l| l.zrange.as_ref().map(|z| Val::Number(z.cuton)), Some(|l, v| zrange(l).cuton = v.num()))
        .doc("light-space z where the light starts"),
    field("cutoff", G::ZRange, K::Number, 8, |l| l.zrange.as_ref().map(|z| Val::Number(z.cutoff)), Some(|l, v| zrange(l).cutoff = v.num()))
        .doc("light-space z where it ends"),
    field("nearedge", G::ZRange, K::Number, 8, |l| l.zrange.as_ref().map(|z| Val::Number(z.nearedge)), Some(|l, v| zrange(l).nearedge = v.num()))
        .range(R::NonNegative)
        .doc("soft edge after cuton"),
    field("faredge", G::ZRange, K::Number, 8, |l| l.zrange.as_ref().map(|z| Val::Number(z.faredge)), Some(|l, v| zrange(l).faredge = v.num()))
        .range(R::NonNegative)
        .doc("soft edge before cutoff"),
    // falloff
    field("falloff", G::Falloff, K::Number, 9, |l| l.falloff.as_ref().map(|f| Val::Number(f.falloff)), Some(|l, v| falloff(l).falloff = v.num()))
        .range(R::NonNegative)
        .doc("the distance exponent (2: inverse square)"),
    field("falloffdist", G::Falloff, K::Number, 9, |l| l.falloff.as_ref().map(|f| Val::Number(f.falloffdist)), Some(|l, v| falloff(l).falloffdist = v.num()))
        .range(R::Positive)
        .doc("the distance of full intensity"),
    field("maxintensity", G::Falloff, K::Number, 9, |l| l.falloff.as_ref().map(|f| Val::Number(f.maxintensity)), Some(|l, v| falloff(l).maxintensity = v.num()))
        .range(R::Positive)
        .doc("the smooth clamp inside falloffdist"),
    // barn doors
    field("barnleft", G::BarnDoors, K::Number, 10, |l| l.barndoors.as_ref().map(|b| Val::Number(b.left)), Some(|l, v| barndoors(l).left = v.num()))
        .doc("left door's edge, in the projection plane"),
    field("barnright", G::BarnDoors, K::Number, 10, |l| l.barndoors.as_ref().map(|b| Val::Number(b.right)), Some(|l, v| barndoors(l).right = v.num()))
        .doc("right door's edge"),
    field("barntop", G::BarnDoors, K::Number, 10, |l| l.barndoors.as_ref().map(|b| Val::Number(b.top)), Some(|l, v| barndoors(l).top = v.num()))
        .doc("top door's edge"),
    field("barnbottom", G::BarnDoors, K::Number, 10, |l| l.barndoors.as_ref().map(|b| Val::Number(b.bottom)), Some(|l, v| barndoors(l).bottom = v.num()))
        .doc("bottom door's edge"),
    field("barnsoftness", G::BarnDoors, K::Number, 10, |l| l.barndoors.as_ref().map(|b| Val::Number(b.softness)), Some(|l, v| barndoors(l).softness = v.num()))
        .range(R::NonNegative)
        .doc("the doors' soft edge"),
    // cookie
    field("cookie", G::Cookie, K::Image, 11, |l| l.cookie.as_ref().map(|c| Val::Image(Cow::Borrowed(c))), None)
        .default("none")
        .doc("a slide projected through the shape"),
    // noise
    field("noiseamp", G::Noise, K::Number, 12, |l| l.noise.as_ref().map(|n| Val::Number(n.noiseamp)), Some(|l, v| noise(l).noiseamp = v.num()))
        .doc("the noise's amplitude"),
    field("noisefreq", G::Noise, K::Number, 12, |l| l.noise.as_ref().map(|n| Val::Number(n.noisefreq)), Some(|l, v| noise(l).noisefreq = v.num()))
        .range(R::NonNegative)
        .doc("its frequency in the projection plane"),
    field("noiseoffset", G::Noise, K::Vector2, 12, |l| l.noise.as_ref().map(|n| Val::Vec2(n.noiseoffset)), Some(|l, v| noise(l).noiseoffset = v.vec2()))
        .doc("its offset (animate it to move the pattern)"),
    // shadow (docs/rig.md, "Shadows"; `shadow.rs` has the rules across its fields)
    field("shadow", G::Shadow, K::Flag, 13, |l| l.shadow.as_ref().map(|_| Val::Flag(true)), Some(|l, v| {
        if v.flag() {
            shadow(l);
        }
    }))
    .default("false")
    .doc("switches the component on; `false` leaves it off (and takes no other shadow field)"),
    field("shadowcolor", G::Shadow, K::Vector3, 13, |l| l.shadow.as_ref().map(|s| Val::Vec3(s.shadowcolor)), Some(|l, v| shadow(l).shadowcolor = v.vec3()))
        .range(R::NonNegative)
        .shown_as("[r, g, b]")
        .only(&[Spot, Omni, Distant, Rect], not_for_plain)
        .doc("the colour of fully shadowed areas (`mix(shadowcolor, 1, m)`; a shader light's shader uses the mask as it likes)"),
    field("shadowwhilemoving", G::Shadow, K::Choice { what: "what to show while the light moves", names: WHILE_MOVING_NAMES }, 13, |l| l.shadow.as_ref().map(|s| Val::Text(s.while_moving.name())), Some(|l, v| shadow(l).while_moving = pick(WHILE_MOVING_NAMES, &[WhileMoving::Last, WhileMoving::None], &v)))
        .unless_default()
        .doc("what a moving light shows until its new shadow arrives: its last shadow (reported stale) or none (docs/shadows.md)"),
    field("shadowmode", G::Shadow, K::Choice { what: "shadow mode", names: MODE_NAMES }, 14, |l| l.shadow.as_ref().map(|s| Val::Text(s.mode.name())), Some(|l, v| shadow(l).mode = pick(MODE_NAMES, &[ShadowMode::RayTraced, ShadowMode::Map], &v)))
        .unless_default()
        .doc("a ray-traced mask (Embree, from each cached position towards the light) or a shadow map (depth from the light, filtered lookups); `\"map\"`: spot, distant, omni, shader (as an omni's)"),
    field("shadowradius", G::Shadow, K::Number, 14, |l| l.shadow.as_ref().map(|s| Val::Number(s.radius)), Some(|l, v| shadow(l).radius = v.num()))
        .range(R::NonNegative)
        .only(&[Spot, Omni, LightType::Shader], not_for_radius)
        .unless_default()
        .doc("world units: a soft shadow from a sphere light of this radius around the light's position (or `shadoworigin`); 0 is hard"),
    field("shadowangle", G::Shadow, K::Degrees, 14, |l| l.shadow.as_ref().map(|s| Val::Angle(s.angle)), Some(|l, v| shadow(l).angle = v.num()))
        .range(R::Between(0.0, MAX_ANGLE_DEGREES))
        .only(&[Distant], not_for_angle)
        .unless_default()
        .doc("the sun's angular radius (the real sun's is about 0.27); 0 is hard. The model (`Shadow::angle`) holds radians"),
    field("shadowsamples", G::Shadow, K::Integer(SAMPLES.0, SAMPLES.1), 14, |l| l.shadow.as_ref().map(|s| Val::Integer(s.samples)), Some(|l, v| shadow(l).samples = v.int()))
        .unless_default()
        .doc("ray-traced samples per pixel of the converged soft shadow (refined progressively); a hard shadow traces one ray whatever this says"),
    field("shadoworigin", G::Shadow, K::Vector3, 14, |l| l.shadow.as_ref().and_then(|s| s.origin).map(Val::Vec3), Some(|l, v| shadow(l).origin = Some(v.vec3())))
        .only(&[Spot, Omni, Rect, LightType::Shader], not_for_origin)
        .default("none")
        .doc("a cheated shadow: shadow rays go to this world point instead of the light's position (a rect's area, and `shadowradius`'s sphere, are centred there); the light itself does not move"),
    field("shadowblur", G::Shadow, K::Number, 15, |l| l.shadow.as_ref().map(|s| Val::Number(s.blur)), Some(|l, v| shadow(l).blur = v.num()))
        .range(R::Between(0.0, MAX_BLUR))
        .only(&[Spot, Omni, Distant], not_for_map)
        .unless_default()
        .doc("fraction of the map: the shadow-map filter width (uberlight `shadowblur`)"),
    field("shadowbias", G::Shadow, K::Number, 15, |l| l.shadow.as_ref().map(|s| Val::Number(s.bias)), Some(|l, v| shadow(l).bias = v.num()))
        .range(R::NonNegative)
        .only(&[Spot, Omni, Distant], not_for_map)
        .unless_default()
        .doc("world units: the shadow-map depth bias"),
    field("shadowmapres", G::Shadow, K::Integer(MAP_RESOLUTION.0, MAP_RESOLUTION.1), 15, |l| l.shadow.as_ref().map(|s| Val::Integer(s.map_resolution)), Some(|l, v| shadow(l).map_resolution = v.int()))
        .only(&[Spot, Omni, Distant], not_for_map)
        .unless_default()
        .doc("the shadow map's width and height in texels"),
    field("shadownoncasters", G::Shadow, K::Links, 16, |l| l.shadow.as_ref().map(|s| Val::Links(Cow::Borrowed(&s.noncasters), Cow::Borrowed(&s.noncaster_names))), Some(|l, v| {
        let (ids, names) = v.into_links();
        let s = shadow(l);
        s.noncasters = ids;
        s.noncaster_names = names;
    }))
        .unless_default()
        .doc("shadow linking: these objects (ids, names and globs as in `include`) cast no shadow for this light; they are still lit by it"),
    field("shadowfrom", G::Shadow, K::Text, 16, |l| l.shadow.as_ref().and_then(|s| s.from.as_deref()).map(Val::Text), None)
        .default("none")
        .doc("a light's name: a shared shadow, this light uses the named light's mask instead of computing one"),
    // linking
    field("include", G::Linking, K::Links, 17, |l| match &l.linking {
        Some(Linking::Include(ids)) => Some(Val::Links(Cow::Borrowed(ids), Cow::Borrowed(&l.link_names))),
        _ => None,
    }, None)
    .default("none")
    .doc("only these objects are lit: ids (the cache's `id` channel, integers 0 .. 2^32-1) or names and globs (`\"crate*\"`: the cache's object names, `relit info`)"),
    field("exclude", G::Linking, K::Links, 17, |l| match &l.linking {
        Some(Linking::Exclude(ids)) => Some(Val::Links(Cow::Borrowed(ids), Cow::Borrowed(&l.link_names))),
        _ => None,
    }, None)
    .default("none")
    .doc("every object but these is lit"),
    // blockers
    field("blockers", G::Blockers, K::Blockers, 18, |l| (!l.blockers.is_empty()).then(|| Val::Blockers(Cow::Borrowed(&l.blockers))), None)
        .default("[]")
        .doc("blocker objects (\"Blockers\" below)"),
];

/// The light field called `name`.
pub fn field_named(name: &str) -> Option<&'static Field> {
    FIELDS.iter().find(|f| f.name == name)
}

/// Every light field's name, for unknown-field suggestions.
pub(super) static FIELD_NAMES: LazyLock<Vec<&'static str>> = LazyLock::new(|| FIELDS.iter().map(|f| f.name).collect());

/// One field of a blocker object.
pub struct BlockerField {
    pub name: &'static str,
    pub kind: Kind,
    pub range: Range,
    pub default: Option<&'static str>,
    pub doc: &'static str,
    pub(crate) get: for<'a> fn(&'a Blocker) -> Val<'a>,
    pub(crate) set: Option<for<'a> fn(&mut Blocker, Val<'a>)>,
}

impl BlockerField {
    pub fn default_value(&self) -> Val<'static> {
        (self.get)(&BLOCKER_DEFAULTS)
    }
    pub fn value<'a>(&self, b: &'a Blocker) -> Val<'a> {
        (self.get)(b)
    }
}

/// A blocker's values where the file leaves them out (the model has no `Default` for
/// `Blocker`): a 0.25 x 0.25 rounded flag with a soft edge, in the world x-y plane.
pub const BLOCKER_DEFAULT: Blocker = Blocker {
    name: String::new(),
    center: [0.0, 0.0, 0.0],
    xaxis: [1.0, 0.0, 0.0],
    yaxis: [0.0, 1.0, 0.0],
    width: 0.25,
    height: 0.25,
    wedge: 0.05,
    hedge: 0.05,
    roundness: 1.0,
};

static BLOCKER_DEFAULTS: Blocker = BLOCKER_DEFAULT;

/// A blocker's fields, in the order `rig_to_json` writes them. `name` and `center` have no
/// `set`: the reader's rules read them (a string; a required field).
pub static BLOCKER_FIELDS: &[BlockerField] = &[
    BlockerField {
        name: "name",
        kind: K::Text,
        range: R::Any,
        default: Some("\"\""),
        doc: "for messages and the UI",
        get: |b| Val::Text(&b.name),
        set: None,
    },
    BlockerField {
        name: "center",
        kind: K::Vector3,
        range: R::Any,
        default: Some("required"),
        doc: "world point on the blocker's plane",
        get: |b| Val::Vec3(b.center),
        set: None,
    },
    BlockerField {
        name: "xaxis",
        kind: K::Vector3,
        range: R::Any,
        default: None,
        doc: "world vector along the blocker's width: not zero",
        get: |b| Val::Vec3(b.xaxis),
        set: Some(|b, v| b.xaxis = v.vec3()),
    },
    BlockerField {
        name: "yaxis",
        kind: K::Vector3,
        range: R::Any,
        default: None,
        doc: "world vector along its height: not zero, not parallel to `xaxis`",
        get: |b| Val::Vec3(b.yaxis),
        set: Some(|b, v| b.yaxis = v.vec3()),
    },
    BlockerField {
        name: "width",
        kind: K::Number,
        range: R::Positive,
        default: None,
        doc: "half-size along the normalised `xaxis` (as the shape's)",
        get: |b| Val::Number(b.width),
        set: Some(|b, v| b.width = v.num()),
    },
    BlockerField {
        name: "height",
        kind: K::Number,
        range: R::Positive,
        default: None,
        doc: "half-size along the normalised `yaxis`",
        get: |b| Val::Number(b.height),
        set: Some(|b, v| b.height = v.num()),
    },
    BlockerField {
        name: "wedge",
        kind: K::Number,
        range: R::NonNegative,
        default: None,
        doc: "soft edge width along x",
        get: |b| Val::Number(b.wedge),
        set: Some(|b, v| b.wedge = v.num()),
    },
    BlockerField {
        name: "hedge",
        kind: K::Number,
        range: R::NonNegative,
        default: None,
        doc: "soft edge width along y",
        get: |b| Val::Number(b.hedge),
        set: Some(|b, v| b.hedge = v.num()),
    },
    BlockerField {
        name: "roundness",
        kind: K::Number,
        range: R::NonNegative,
        default: None,
        doc: "0 a rectangle, 1 an ellipse",
        get: |b| Val::Number(b.roundness),
        set: Some(|b, v| b.roundness = v.num()),
    },
];

pub(super) static BLOCKER_FIELD_NAMES: LazyLock<Vec<&'static str>> = LazyLock::new(|| BLOCKER_FIELDS.iter().map(|f| f.name).collect());

#[cfg(test)]
mod tests {
    use super::*;

    /// Every plain field's `set` takes what its `get` gives: a value set on a light with the
    /// component off reads back, and switches the component on.
    #[test]
    fn every_field_reads_back_what_it_writes() {
        let mut lights = Vec::new();
        for f in FIELDS {
            let Some(set) = f.set else { continue };
            let v = match f.kind {
                K::Number => Val::Number(0.375),
                K::Degrees => Val::Angle(0.125),
                K::Vector2 => Val::Vec2([0.5, 0.25]),
                K::Vector3 => Val::Vec3([0.5, 0.25, 0.125]),
                K::Flag => Val::Flag(true),
                K::Integer(lo, _) => Val::Integer(lo + 1),
                K::Choice { names, .. } => Val::Text(names[names.len() - 1]),
                K::Links => Val::Links(Cow::Owned(vec![1, 3]), Cow::Owned(vec!["crate*".to_string()])),
                other => panic!("{}: a plain field of kind {other:?}", f.name),
            };
            let mut l = Light::new("k", Rect, [0.0; 3]);
            set(&mut l, v.clone());
            let got = f.value(&l);
            if f.name == "shadow" {
                assert!(l.shadow.is_some());
            } else {
                assert_eq!(got, Some(v), "{}", f.name);
            }
            lights.push(l);
        }
        assert!(lights.len() > 40);
        for f in BLOCKER_FIELDS {
            let Some(set) = f.set else { continue };
            let v = match f.kind {
                K::Number => Val::Number(0.375),
                K::Vector3 => Val::Vec3([0.5, 0.25, 0.125]),
                other => panic!("{}: {other:?}", f.name),
            };
            let mut b = BLOCKER_DEFAULT;
            set(&mut b, v.clone());
            assert_eq!(f.value(&b), v, "{}", f.name);
        }
    }

    #[test]
    fn field_names_are_unique_and_types_lie_within_the_group() {
        for (i, f) in FIELDS.iter().enumerate() {
            assert!(FIELDS[..i].iter().all(|g| g.name != f.name), "{} twice", f.name);
            for t in f.only {
                assert!(f.group.allowed_on(*t), "{} is only for {t:?}, which its group refuses", f.name);
            }
            assert_eq!(f.only.is_empty(), f.not_for.is_none(), "{}", f.name);
            assert!(!f.doc.is_empty(), "{} has no doc", f.name);
        }
        // The writer's lines follow the table's order.
        assert!(FIELDS.windows(2).all(|w| w[0].line <= w[1].line));
    }
}
