//! One light of a rig file: its fields, which components they switch on, and the rules of
//! docs/lights.md (ranges, which components each type takes, a usable light space).

use std::path::Path;

use super::error::LightRef;
use super::fields::{closest, record, Fields, Got, Problems, Range};
use super::json::{Node, Value};
use super::shadow;
use crate::light::model::{
    BarnDoors, Blocker, Falloff, Image, Light, LightType, Linking, Noise, Shape, ZRange,
};

pub(super) type LoadImage<'l> = &'l dyn Fn(&Path) -> Result<Image, String>;

/// The groups a light's fields belong to: the base parameters, each component, and the
/// type-specific `size` (rect) and `environment` (dome).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Group {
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
    Size,
    Environment,
}

impl Group {
    fn name(self) -> &'static str {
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
            Group::Size => "size",
            Group::Environment => "environment",
        }
    }

    /// docs/lights.md, "Types": the components each light type takes.
    fn allowed_on(self, kind: LightType) -> bool {
        use LightType::*;
        match self {
            Group::Base | Group::Linking => true,
            Group::Shape | Group::BarnDoors | Group::Cookie => matches!(kind, Spot | Distant),
            Group::ZRange | Group::Blockers | Group::Shadow => kind != Dome,
            Group::Falloff => matches!(kind, Spot | Omni | Rect),
            Group::Noise => matches!(kind, Spot | Omni | Distant),
            Group::Size => kind == Rect,
            Group::Environment => kind == Dome,
        }
    }
}

/// What each type takes, for the "not allowed" message (docs/lights.md, "Types").
fn takes(kind: LightType) -> &'static str {
    match kind {
        LightType::Spot => "every component",
        LightType::Omni => {
            "colour, z range, falloff, noise, blockers, shadow, contribution, linking"
        }
        LightType::Distant => "every component but falloff",
        LightType::Rect => {
            "colour, z range, falloff, blockers, shadow, contribution, linking, size"
        }
        LightType::Dome => "colour, contribution, linking, environment",
    }
}

const TYPES: [(&str, LightType); 5] = [
    ("spot", LightType::Spot),
    ("omni", LightType::Omni),
    ("distant", LightType::Distant),
    ("rect", LightType::Rect),
    ("dome", LightType::Dome),
];

/// Every field a light may have, with its group.
const LIGHT_FIELDS: &[(&str, Group)] = &[
    ("name", Group::Base),
    ("type", Group::Base),
    ("position", Group::Base),
    ("aim", Group::Base),
    ("up", Group::Base),
    ("color", Group::Base),
    ("intensity", Group::Base),
    ("exposure", Group::Base),
    ("diffuse", Group::Base),
    ("specular", Group::Base),
    ("mute", Group::Base),
    ("solo", Group::Base),
    ("width", Group::Shape),
    ("height", Group::Shape),
    ("wedge", Group::Shape),
    ("hedge", Group::Shape),
    ("roundness", Group::Shape),
    ("shearx", Group::Shape),
    ("sheary", Group::Shape),
    ("beamdistribution", Group::Shape),
    ("cuton", Group::ZRange),
    ("cutoff", Group::ZRange),
    ("nearedge", Group::ZRange),
    ("faredge", Group::ZRange),
    ("falloff", Group::Falloff),
    ("falloffdist", Group::Falloff),
    ("maxintensity", Group::Falloff),
    ("barnleft", Group::BarnDoors),
    ("barnright", Group::BarnDoors),
    ("barntop", Group::BarnDoors),
    ("barnbottom", Group::BarnDoors),
    ("barnsoftness", Group::BarnDoors),
    ("cookie", Group::Cookie),
    ("noiseamp", Group::Noise),
    ("noisefreq", Group::Noise),
    ("noiseoffset", Group::Noise),
    ("blockers", Group::Blockers),
    ("shadow", Group::Shadow),
    ("shadowcolor", Group::Shadow),
    ("shadowmode", Group::Shadow),
    ("shadowwhilemoving", Group::Shadow),
    ("shadowradius", Group::Shadow),
    ("shadowangle", Group::Shadow),
    ("shadowsamples", Group::Shadow),
    ("shadoworigin", Group::Shadow),
    ("shadowblur", Group::Shadow),
    ("shadowbias", Group::Shadow),
    ("shadowmapres", Group::Shadow),
    ("shadownoncasters", Group::Shadow),
    ("shadowfrom", Group::Shadow),
    ("include", Group::Linking),
    ("exclude", Group::Linking),
    ("size", Group::Size),
    ("environment", Group::Environment),
    ("environment_color", Group::Environment),
];

const BLOCKER_FIELDS: &[&str] = &[
    "name",
    "center",
    "xaxis",
    "yaxis",
    "width",
    "height",
    "wedge",
    "hedge",
    "roundness",
];

/// A blocker's values where the file leaves them out (the model has no `Default` for
/// `Blocker`): a 0.25 x 0.25 rounded flag with a soft edge, in the world x-y plane.
const BLOCKER_DEFAULT: Blocker = Blocker {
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

/// Reads one light, recording every problem. Returns the light as far as it could be read
/// (the caller discards it when any problem was recorded).
pub(super) fn parse_light(
    node: &Node,
    label: LightRef,
    load_image: LoadImage<'_>,
    problems: &mut Problems,
) -> Option<Light> {
    let Value::Object(members) = &node.value else {
        let reason = format!("expected an object (a light), found {}", node.value.kind());
        record(problems, Some(&label), None, node.pos, reason);
        return None;
    };
    let known: Vec<&str> = LIGHT_FIELDS.iter().map(|(k, _)| *k).collect();
    let mut f = Fields::new(members, &known, Some(label), "", node.pos, problems);

    let name = match f.string("name") {
        Got::Good("") => {
            f.problem(
                "name",
                "is empty (every light needs a unique, non-empty name)".to_string(),
            );
            String::new()
        }
        Got::Good(s) => s.to_string(),
        Got::Missing => {
            f.missing("name", "every light needs a unique, non-empty name");
            String::new()
        }
        Got::Bad => String::new(),
    };

    let kind = match f.string("type") {
        Got::Good(s) => {
            match TYPES.iter().find(|(n, _)| *n == s) {
                Some((_, k)) => Some(*k),
                None => {
                    let names: Vec<&str> = TYPES.iter().map(|(n, _)| *n).collect();
                    let hint = match closest(s, &names) {
                        Some(c) => format!(" (did you mean \"{c}\"?)"),
                        None => String::new(),
                    };
                    f.problem("type", format!("unknown light type \"{s}\"{hint}; one of spot, omni, distant, rect, dome"));
                    None
                }
            }
        }
        Got::Missing => {
            f.missing("type", "one of spot, omni, distant, rect, dome");
            None
        }
        Got::Bad => None,
    };

    if let Some(kind) = kind {
        refuse_components_not_allowed(&mut f, kind);
        shadow::refuse_fields_not_allowed(&mut f, kind);
    }

    // --- base parameters ---
    let position = f.vector::<3>("position", Range::Any);
    if position.is_missing() && kind.is_some_and(|k| k != LightType::Dome) {
        f.missing(
            "position",
            &format!("required for a {} light", kind.unwrap().name()),
        );
    }
    let aim = f.vector::<3>("aim", Range::Any);
    let aim_required = matches!(
        kind,
        Some(LightType::Spot | LightType::Distant | LightType::Rect)
    );
    if aim.is_missing() && aim_required {
        f.missing(
            "aim",
            &format!(
                "required for a {} light: the point it aims at",
                kind.unwrap().name()
            ),
        );
    }
    let up = f.vector::<3>("up", Range::Any);
    let p = position.clone().or([0.0; 3]);
    // Omni and dome lights may leave out `aim`: they look down world -Z from their position.
    let mut light = Light::new(&name, kind.unwrap_or(LightType::Spot), p);
    light.aim = aim.clone().or([p[0], p[1], p[2] - 1.0]);
    light.up = up.clone().or([0.0, 1.0, 0.0]);
    light.color = f.vector::<3>("color", Range::NonNegative).or([1.0; 3]);
    light.intensity = f.number("intensity", Range::NonNegative).or(1.0);
    light.exposure = f.number("exposure", Range::Any).or(0.0);
    light.diffuse = f.number("diffuse", Range::NonNegative).or(1.0);
    light.specular = f.number("specular", Range::NonNegative).or(1.0);
    light.mute = f.boolean("mute").or(false);
    light.solo = f.boolean("solo").or(false);

    // The light space needs a real position and aim (a left-out aim of an omni is a default).
    let placed = !(position.is_missing() || aim.is_missing() && aim_required);
    if kind != Some(LightType::Dome)
        && placed
        && !position.is_bad()
        && !aim.is_bad()
        && !up.is_bad()
    {
        check_light_space(&mut f, &light);
    }

    // --- components ---
    light.shape = read_shape(&mut f);
    light.zrange = read_zrange(&mut f);
    light.falloff = read_falloff(&mut f);
    light.barndoors = read_barndoors(&mut f);
    if f.has("cookie") {
        light.cookie = read_image(&mut f, "cookie", load_image);
    }
    light.noise = read_noise(&mut f);
    light.blockers = read_blockers(&mut f);
    light.shadow = shadow::read_shadow(&mut f, kind);
    light.linking = read_linking(&mut f);
    light.area_size = f.vector::<2>("size", Range::Positive).or([1.0, 1.0]);
    if kind == Some(LightType::Dome) || f.has("environment") || f.has("environment_color") {
        light.environment = read_environment(&mut f, load_image);
    }
    Some(light)
}

/// Reports (and drops) every field of a component the light's type does not take.
fn refuse_components_not_allowed(f: &mut Fields<'_, '_>, kind: LightType) {
    for key in f.names() {
        let group = LIGHT_FIELDS
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, g)| *g)
            .unwrap_or(Group::Base);
        if group.allowed_on(kind) {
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
        let reason = match group {
            Group::Size => format!("\"size\" is for rect lights only, not a {t} light"),
            Group::Environment => format!("\"{key}\" is for dome lights only, not a {t} light"),
            _ => {
                let mut r = format!(
                    "the {} component is not allowed on {} {t} light ({t} lights take {})",
                    group.name(),
                    if t == "omni" { "an" } else { "a" },
                    takes(kind)
                );
                if kind == LightType::Rect && (key == "width" || key == "height") {
                    r.push_str("; a rect light's emitter is \"size\": [width, height]");
                }
                r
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
        f.problem(
            "aim",
            "is the same point as position (the light has no direction)".to_string(),
        );
        return;
    }
    let ul = len(light.up.map(f64::from));
    if ul < EPS_LENGTH {
        f.problem(
            "up",
            "is a zero vector (it orients the light around its aim)".to_string(),
        );
        return;
    }
    let c = cross(z, light.up.map(f64::from));
    if len(c) / (zl * ul) < EPS_PARALLEL {
        let why = if f.has("aim") {
            "aim - position"
        } else {
            "world -Z, the default when aim is left out"
        };
        f.problem(
            "up",
            format!("is parallel to the aim direction ({why}): the light's x axis is undefined"),
        );
    }
}

fn read_shape(f: &mut Fields<'_, '_>) -> Option<Shape> {
    const KEYS: [&str; 8] = [
        "width",
        "height",
        "wedge",
        "hedge",
        "roundness",
        "shearx",
        "sheary",
        "beamdistribution",
    ];
    if !KEYS.iter().any(|k| f.has(k)) {
        return None;
    }
    let d = Shape::default();
    Some(Shape {
        width: f.number("width", Range::Positive).or(d.width),
        height: f.number("height", Range::Positive).or(d.height),
        wedge: f.number("wedge", Range::NonNegative).or(d.wedge),
        hedge: f.number("hedge", Range::NonNegative).or(d.hedge),
        roundness: f.number("roundness", Range::NonNegative).or(d.roundness),
        shearx: f.number("shearx", Range::Any).or(d.shearx),
        sheary: f.number("sheary", Range::Any).or(d.sheary),
        beamdistribution: f
            .number("beamdistribution", Range::NonNegative)
            .or(d.beamdistribution),
    })
}

fn read_zrange(f: &mut Fields<'_, '_>) -> Option<ZRange> {
    if !["cuton", "cutoff", "nearedge", "faredge"]
        .iter()
        .any(|k| f.has(k))
    {
        return None;
    }
    let d = ZRange::default();
    let cuton = f.number("cuton", Range::Any);
    let cutoff = f.number("cutoff", Range::Any);
    let z = ZRange {
        cuton: cuton.clone().or(d.cuton),
        cutoff: cutoff.clone().or(d.cutoff),
        nearedge: f.number("nearedge", Range::NonNegative).or(d.nearedge),
        faredge: f.number("faredge", Range::NonNegative).or(d.faredge),
    };
    if !cuton.is_bad() && !cutoff.is_bad() && z.cutoff < z.cuton {
        if cutoff.is_missing() {
            f.problem(
                "cuton",
                format!(
                    "{} is beyond the default cutoff ({:e}): give a cutoff",
                    z.cuton, z.cutoff
                ),
            );
        } else {
            f.problem(
                "cutoff",
                format!(
                    "{} is less than cuton ({}) (must be >= cuton)",
                    z.cutoff, z.cuton
                ),
            );
        }
    }
    Some(z)
}

fn read_falloff(f: &mut Fields<'_, '_>) -> Option<Falloff> {
    if !["falloff", "falloffdist", "maxintensity"]
        .iter()
        .any(|k| f.has(k))
    {
        return None;
    }
    let d = Falloff::default();
    Some(Falloff {
        falloff: f.number("falloff", Range::NonNegative).or(d.falloff),
        falloffdist: f.number("falloffdist", Range::Positive).or(d.falloffdist),
        maxintensity: f.number("maxintensity", Range::Positive).or(d.maxintensity),
    })
}

fn read_barndoors(f: &mut Fields<'_, '_>) -> Option<BarnDoors> {
    if ![
        "barnleft",
        "barnright",
        "barntop",
        "barnbottom",
        "barnsoftness",
    ]
    .iter()
    .any(|k| f.has(k))
    {
        return None;
    }
    let d = BarnDoors::default();
    Some(BarnDoors {
        left: f.number("barnleft", Range::Any).or(d.left),
        right: f.number("barnright", Range::Any).or(d.right),
        top: f.number("barntop", Range::Any).or(d.top),
        bottom: f.number("barnbottom", Range::Any).or(d.bottom),
        softness: f.number("barnsoftness", Range::NonNegative).or(d.softness),
    })
}

fn read_noise(f: &mut Fields<'_, '_>) -> Option<Noise> {
    if !["noiseamp", "noisefreq", "noiseoffset"]
        .iter()
        .any(|k| f.has(k))
    {
        return None;
    }
    let d = Noise::default();
    Some(Noise {
        noiseamp: f.number("noiseamp", Range::Any).or(d.noiseamp),
        noisefreq: f.number("noisefreq", Range::NonNegative).or(d.noisefreq),
        noiseoffset: f.vector::<2>("noiseoffset", Range::Any).or(d.noiseoffset),
    })
}

fn read_linking(f: &mut Fields<'_, '_>) -> Option<Linking> {
    let include = f.ids("include");
    let exclude = f.ids("exclude");
    match (include, exclude) {
        (Got::Missing, Got::Missing) => None,
        (Got::Missing, e) => Some(Linking::Exclude(e.or(Vec::new()))),
        (i, Got::Missing) => Some(Linking::Include(i.or(Vec::new()))),
        (i, _) => {
            f.problem(
                "exclude",
                "both \"include\" and \"exclude\" are given (a light takes one of them)"
                    .to_string(),
            );
            Some(Linking::Include(i.or(Vec::new())))
        }
    }
}

fn read_blockers(f: &mut Fields<'_, '_>) -> Vec<Blocker> {
    let Some(node) = f.node("blockers") else {
        return Vec::new();
    };
    let items = match &node.value {
        Value::Array(items) => items,
        other => {
            f.problem(
                "blockers",
                format!("expected an array of blockers, found {}", other.kind()),
            );
            return Vec::new();
        }
    };
    let mut out = Vec::new();
    for (i, item) in items.iter().enumerate() {
        let prefix = format!("blockers[{i}].");
        let Value::Object(members) = &item.value else {
            f.problem(
                "blockers",
                format!(
                    "element {i}: expected an object (a blocker), found {}",
                    item.value.kind()
                ),
            );
            continue;
        };
        let light = f.light().cloned();
        let mut b = Fields::new(
            members,
            BLOCKER_FIELDS,
            light,
            &prefix,
            item.pos,
            &mut *f.problems,
        );
        out.push(read_blocker(&mut b));
    }
    out
}

fn read_blocker(b: &mut Fields<'_, '_>) -> Blocker {
    let d = BLOCKER_DEFAULT;
    let center = b.vector::<3>("center", Range::Any);
    if center.is_missing() {
        b.missing(
            "center",
            "a blocker needs the world-space centre of its plane",
        );
    }
    let xaxis = b.vector::<3>("xaxis", Range::Any);
    let yaxis = b.vector::<3>("yaxis", Range::Any);
    let blocker = Blocker {
        name: b.string("name").or("").to_string(),
        center: center.or(d.center),
        xaxis: xaxis.clone().or(d.xaxis),
        yaxis: yaxis.clone().or(d.yaxis),
        width: b.number("width", Range::Positive).or(d.width),
        height: b.number("height", Range::Positive).or(d.height),
        wedge: b.number("wedge", Range::NonNegative).or(d.wedge),
        hedge: b.number("hedge", Range::NonNegative).or(d.hedge),
        roundness: b.number("roundness", Range::NonNegative).or(d.roundness),
    };
    if !xaxis.is_bad() && !yaxis.is_bad() {
        let (x, y) = (blocker.xaxis.map(f64::from), blocker.yaxis.map(f64::from));
        let (xl, yl) = (len(x), len(y));
        if xl < EPS_LENGTH {
            b.problem(
                "xaxis",
                "is a zero vector (a blocker's axes must span its plane)".to_string(),
            );
        }
        if yl < EPS_LENGTH {
            b.problem(
                "yaxis",
                "is a zero vector (a blocker's axes must span its plane)".to_string(),
            );
        }
        if xl >= EPS_LENGTH && yl >= EPS_LENGTH && len(cross(x, y)) / (xl * yl) < EPS_PARALLEL {
            b.problem(
                "yaxis",
                "is parallel to xaxis (a blocker's axes must span its plane)".to_string(),
            );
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
            let c = f
                .vector::<3>("environment_color", Range::NonNegative)
                .good()?;
            Some(constant_image(c))
        }
        (false, false) => {
            f.missing(
                "environment",
                "a dome needs \"environment\" (a lat-long image file) or \"environment_color\": [r, g, b]",
            );
            None
        }
    }
}

/// A 1 x 1 image of one colour, with an empty `source` (it came from no file).
pub fn constant_image(rgb: [f32; 3]) -> Image {
    Image {
        source: String::new(),
        width: 1,
        height: 1,
        rgb: rgb.to_vec(),
    }
}

/// Loads the image named by `key` (a path as written in the file; the caller's loader resolves
/// it) and sets its `source` to that path, so `rig_to_json` writes back what the file said.
fn read_image(f: &mut Fields<'_, '_>, key: &str, load_image: LoadImage<'_>) -> Option<Image> {
    let path = f.string(key).good()?;
    if path.is_empty() {
        f.problem(key, "is empty (expected an image file path)".to_string());
        return None;
    }
    match load_image(Path::new(path)) {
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
    [
        a[0] as f64 - b[0] as f64,
        a[1] as f64 - b[1] as f64,
        a[2] as f64 - b[2] as f64,
    ]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn len(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shadow_field_is_a_light_field_of_the_shadow_group() {
        for key in shadow::SHADOW_FIELDS {
            assert!(
                LIGHT_FIELDS.contains(&(key, Group::Shadow)),
                "{key} is not in LIGHT_FIELDS as a shadow field"
            );
        }
        let n = LIGHT_FIELDS
            .iter()
            .filter(|(_, g)| *g == Group::Shadow)
            .count();
        assert_eq!(n, shadow::SHADOW_FIELDS.len());
    }
}
