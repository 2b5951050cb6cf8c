//! The light model as data: what a rig file describes and what the kernels compute
//! (`docs/lights.md` is the normative description; keep the two in step).
//!
//! A component is present (`Some`, or a non-empty list) exactly when the rig switched it on;
//! [`Light::components`] turns that into the specialization mask the kernel is compiled with.

use std::collections::BTreeMap;
use std::sync::Arc;

use crate::shader::{ParamValue, ShaderDecl, ShaderKernel};

/// Light types (docs/lights.md, "Types").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LightType {
    Spot,
    Omni,
    Distant,
    Rect,
    Dome,
    /// A light shader the studio wrote (docs/light-shaders.md): its contribution is the shader's
    /// `light()` function; [`Light::shader`] holds it.
    Shader,
}

impl LightType {
    pub fn name(self) -> &'static str {
        match self {
            LightType::Spot => "spot",
            LightType::Omni => "omni",
            LightType::Distant => "distant",
            LightType::Rect => "rect",
            LightType::Dome => "dome",
            LightType::Shader => "shader",
        }
    }

    /// The value of the kernel's `LIGHT_TYPE` specialization constant.
    pub fn code(self) -> u32 {
        match self {
            LightType::Spot => 0,
            LightType::Omni => 1,
            LightType::Distant => 2,
            LightType::Rect => 3,
            LightType::Dome => 4,
            // The light kernel never sees it: a shader light has a kernel of its own.
            LightType::Shader => 5,
        }
    }
}

/// Component bits of the kernel's `COMPONENTS` specialization constant.
pub struct Components;

impl Components {
    pub const SHAPE: u32 = 1 << 0;
    pub const ZRANGE: u32 = 1 << 1;
    pub const FALLOFF: u32 = 1 << 2;
    pub const BARNDOORS: u32 = 1 << 3;
    pub const COOKIE: u32 = 1 << 4;
    pub const NOISE: u32 = 1 << 5;
    pub const BLOCKERS: u32 = 1 << 6;
    pub const SHADOW: u32 = 1 << 7;
    pub const LINKING: u32 = 1 << 8;
    /// The light has a specular term (its `specular` multiplier is not 0).
    pub const SPECULAR: u32 = 1 << 9;
    /// The light has a diffuse term (its `diffuse` multiplier is not 0).
    pub const DIFFUSE: u32 = 1 << 10;
    pub const ALL: u32 = (1 << 11) - 1;
}

/// Superellipse cross-section (Barzel 1997), in the projection plane.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    pub width: f32,
    pub height: f32,
    pub wedge: f32,
    pub hedge: f32,
    pub roundness: f32,
    pub shearx: f32,
    pub sheary: f32,
    pub beamdistribution: f32,
}

impl Default for Shape {
    fn default() -> Self {
        // A 45-degree-wide cone (tan 22.5 deg ~ 0.414) with a soft edge, as a TD would start.
        Shape { width: 0.414, height: 0.414, wedge: 0.1, hedge: 0.1, roundness: 1.0, shearx: 0.0, sheary: 0.0, beamdistribution: 0.0 }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct ZRange {
    pub cuton: f32,
    pub cutoff: f32,
    pub nearedge: f32,
    pub faredge: f32,
}

impl Default for ZRange {
    fn default() -> Self {
        ZRange { cuton: 0.0, cutoff: 1.0e30, nearedge: 0.0, faredge: 0.0 }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Falloff {
    pub falloff: f32,
    pub falloffdist: f32,
    pub maxintensity: f32,
}

impl Default for Falloff {
    fn default() -> Self {
        // Inverse square from 1 unit, clamped at 1 inside it (the safe branch).
        Falloff { falloff: 2.0, falloffdist: 1.0, maxintensity: 1.0 }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct BarnDoors {
    pub left: f32,
    pub right: f32,
    pub top: f32,
    pub bottom: f32,
    pub softness: f32,
}

impl Default for BarnDoors {
    fn default() -> Self {
        BarnDoors { left: 1.0, right: 1.0, top: 1.0, bottom: 1.0, softness: 0.05 }
    }
}

/// An RGB image: a cookie (slide) or a dome's environment. Row 0 is the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Where it came from (for messages and light-group names).
    pub source: String,
    pub width: u32,
    pub height: u32,
    /// width * height RGB triples, linear.
    pub rgb: Vec<f32>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Noise {
    pub noiseamp: f32,
    pub noisefreq: f32,
    pub noiseoffset: [f32; 2],
}

impl Default for Noise {
    fn default() -> Self {
        Noise { noiseamp: 0.0, noisefreq: 4.0, noiseoffset: [0.0, 0.0] }
    }
}

/// A superellipse blocker in its own plane (world space).
#[derive(Debug, Clone, PartialEq)]
pub struct Blocker {
    pub name: String,
    pub center: [f32; 3],
    pub xaxis: [f32; 3],
    pub yaxis: [f32; 3],
    pub width: f32,
    pub height: f32,
    pub wedge: f32,
    pub hedge: f32,
    pub roundness: f32,
}

/// How a light's shadow mask is computed (docs/architecture.md, "Shadows").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ShadowMode {
    /// Embree rays from each cached position towards the light (hard, or soft over
    /// `radius` / `angle` / a rect's area, `samples` per pixel).
    #[default]
    RayTraced,
    /// A depth map rendered from the light, looked up with a filter of width `blur`.
    /// Spot, distant and omni lights only.
    Map,
}

impl ShadowMode {
    /// The rig file's name for the mode (`shadowmode`).
    pub fn name(self) -> &'static str {
        match self {
            ShadowMode::RayTraced => "raytrace",
            ShadowMode::Map => "map",
        }
    }
}

/// What a moving light shows until its new shadow arrives (docs/architecture.md, "Shadows": the shadow
/// is computed asynchronously while the light is dragged).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum WhileMoving {
    /// The last shadow, reported stale.
    #[default]
    Last,
    /// No shadow until the first pass for the new position.
    None,
}

impl WhileMoving {
    /// The rig file's name (`shadowwhilemoving`).
    pub fn name(self) -> &'static str {
        match self {
            WhileMoving::Last => "last",
            WhileMoving::None => "none",
        }
    }
}

/// The shadow component: Barzel 1997's shadow controls (colour, "cheated" origin, shared
/// shadows, shadow linking) plus soft ray-traced shadows and shadow maps. docs/rig.md says which
/// light types take which field.
#[derive(Debug, Clone, PartialEq)]
pub struct Shadow {
    pub shadowcolor: [f32; 3],
    /// Spot and omni lights: soft shadows from a sphere light of this radius (world units)
    /// around the light position (or `origin`); 0 = hard.
    pub radius: f32,
    /// Distant lights: the sun's angular radius, radians (degrees in the rig file); 0 = hard.
    pub angle: f32,
    /// Ray-traced samples per pixel of a converged soft shadow (1 ..= 4096); a hard shadow
    /// traces one ray whatever this says.
    pub samples: u32,
    /// Object ids that cast no shadow for this light (shadow linking).
    pub noncasters: Vec<u32>,
    /// Object names or glob patterns beside those ids (`"shadownoncasters": ["crate*"]`),
    /// matched against the cache's object names ([`Shadow::resolved_noncasters`]).
    pub noncaster_names: Vec<String>,
    /// "Cheated" shadows: shadow rays go to this world point instead of the light's position.
    /// Spot, omni and rect lights only.
    pub origin: Option<[f32; 3]>,
    /// Shared shadows: use the named light's mask instead of computing one. The named light is
    /// in the same rig, is not this light, has a shadow and does not share another's.
    pub from: Option<String>,
    pub mode: ShadowMode,
    /// Shadow maps: the filter width as a fraction of the map (uberlight `shadowblur`), [0, 0.5].
    pub blur: f32,
    /// Shadow maps: depth bias in world units, >= 0.
    pub bias: f32,
    /// Shadow maps: width and height in texels, 64 ..= 8192.
    pub map_resolution: u32,
    /// What the light shows while its new shadow is being computed.
    pub while_moving: WhileMoving,
}

impl Shadow {
    /// The non-casting object ids with the names matched against a cache's objects (object id
    /// i + 1 is `objects[i]`), sorted; the ids as they are without names.
    pub fn resolved_noncasters(&self, objects: &[String]) -> Vec<u32> {
        let mut ids = self.noncasters.clone();
        if self.noncaster_names.is_empty() {
            return ids;
        }
        ids.extend(
            objects
                .iter()
                .enumerate()
                .filter(|(_, name)| self.noncaster_names.iter().any(|p| object_matches(p, name)))
                .map(|(i, _)| i as u32 + 1),
        );
        ids.sort_unstable();
        ids.dedup();
        ids
    }
}

impl Default for Shadow {
    fn default() -> Self {
        Shadow {
            shadowcolor: [0.0, 0.0, 0.0],
            radius: 0.0,
            angle: 0.0,
            samples: 64,
            noncasters: Vec::new(),
            noncaster_names: Vec::new(),
            origin: None,
            from: None,
            mode: ShadowMode::RayTraced,
            blur: 0.01,
            bias: 0.01,
            map_resolution: 1024,
            while_moving: WhileMoving::Last,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Linking {
    /// Only these object ids receive the light.
    Include(Vec<u32>),
    /// Every object but these receives the light.
    Exclude(Vec<u32>),
}

/// A shader light's shader (docs/light-shaders.md): the compiled file and the values the rig
/// gives its parameters.
#[derive(Debug, Clone)]
pub struct LightShader {
    /// The shader file as the rig file writes it (`"shader": "lights/ring.glsl"`).
    pub source: String,
    pub kernel: Arc<ShaderKernel>,
    /// The parameters the rig sets, by name, each checked against the declaration
    /// ([`ShaderDecl::check`]); the others are at their defaults.
    pub values: BTreeMap<String, ParamValue>,
    /// The texture parameters the rig sets (images, their `source` the path the rig gives);
    /// the others are 1x1 of their default colour. Shared: a delta does not copy them.
    pub textures: BTreeMap<String, Arc<Image>>,
}

impl LightShader {
    /// The shader's parameter block ([`ShaderDecl::block`]).
    pub fn block(&self) -> Result<Vec<[f32; 4]>, String> {
        self.kernel.decl.block(&self.values, &self.textures)
    }

    /// Its textures' texels ([`ShaderDecl::texels`]).
    pub fn texels(&self) -> Vec<[f32; 4]> {
        self.kernel.decl.texels(&self.textures)
    }

    /// Whether `other` samples the same textures (the same kernel and the same images, by
    /// identity: a delta shares them).
    pub fn same_textures(&self, other: &LightShader) -> bool {
        Arc::ptr_eq(&self.kernel, &other.kernel)
            && self.textures.len() == other.textures.len()
            && self.textures.iter().zip(&other.textures).all(|((a, x), (b, y))| a == b && Arc::ptr_eq(x, y))
    }

    pub fn decl(&self) -> &ShaderDecl {
        &self.kernel.decl
    }
}

/// Two shader lights are the same when their files read the same, compiled from the same text, with
/// the same values.
impl PartialEq for LightShader {
    fn eq(&self, other: &Self) -> bool {
        self.source == other.source
            && self.kernel.decl == other.kernel.decl
            && self.values == other.values
            && self.textures == other.textures
    }
}

/// One light of a rig.
#[derive(Debug, Clone, PartialEq)]
pub struct Light {
    pub name: String,
    pub kind: LightType,
    pub position: [f32; 3],
    /// A world-space point the light aims at.
    pub aim: [f32; 3],
    pub up: [f32; 3],
    pub color: [f32; 3],
    pub intensity: f32,
    pub exposure: f32,
    pub mute: bool,
    pub solo: bool,
    /// Contribution multipliers (docs/lights.md): 0 makes a nonspecular / nondiffuse light.
    pub diffuse: f32,
    pub specular: f32,
    pub shape: Option<Shape>,
    pub zrange: Option<ZRange>,
    pub falloff: Option<Falloff>,
    pub barndoors: Option<BarnDoors>,
    pub cookie: Option<Image>,
    pub noise: Option<Noise>,
    pub blockers: Vec<Blocker>,
    pub shadow: Option<Shadow>,
    pub linking: Option<Linking>,
    /// Object names or glob patterns (`*` any run of characters, `?` one) in the linking list
    /// beside its ids (`"include": [3, "crate*"]`), matched against the cache's object names
    /// ([`Light::resolved_linking`]); empty without linking.
    pub link_names: Vec<String>,
    /// Rect lights: the emitter's size in world units along light-space x and y.
    pub area_size: [f32; 2],
    /// Dome lights: the environment.
    pub environment: Option<Image>,
    /// Shader lights: the shader and its parameters.
    pub shader: Option<LightShader>,
}

impl Light {
    /// A white light of intensity 1 at `position` aimed at the origin, no components.
    pub fn new(name: &str, kind: LightType, position: [f32; 3]) -> Self {
        Light {
            name: name.to_string(),
            kind,
            position,
            aim: [0.0, 0.0, 0.0],
            up: [0.0, 1.0, 0.0],
            color: [1.0, 1.0, 1.0],
            intensity: 1.0,
            exposure: 0.0,
            mute: false,
            solo: false,
            diffuse: 1.0,
            specular: 1.0,
            shape: None,
            zrange: None,
            falloff: None,
            barndoors: None,
            cookie: None,
            noise: None,
            blockers: Vec::new(),
            shadow: None,
            linking: None,
            link_names: Vec::new(),
            area_size: [1.0, 1.0],
            environment: None,
            shader: None,
        }
    }

    /// This light's linking with its names matched against a cache's objects (object id i + 1
    /// is `objects[i]`): the ids of every object a name or pattern matches join the list's ids.
    /// What the kernels and the CPU reference shade with; without names, the linking as it is.
    pub fn resolved_linking(&self, objects: &[String]) -> Option<Linking> {
        let mut linking = self.linking.clone();
        if self.link_names.is_empty() {
            return linking;
        }
        let matched = objects
            .iter()
            .enumerate()
            .filter(|(_, name)| self.link_names.iter().any(|p| object_matches(p, name)))
            .map(|(i, _)| i as u32 + 1);
        if let Some(Linking::Include(ids) | Linking::Exclude(ids)) = &mut linking {
            ids.extend(matched);
            ids.sort_unstable();
            ids.dedup();
        }
        linking
    }

    /// The specialization mask this light's kernel is compiled with.
    pub fn components(&self) -> u32 {
        let mut m = 0;
        if self.shape.is_some() {
            m |= Components::SHAPE;
        }
        if self.zrange.is_some() {
            m |= Components::ZRANGE;
        }
        if self.falloff.is_some() {
            m |= Components::FALLOFF;
        }
        if self.barndoors.is_some() {
            m |= Components::BARNDOORS;
        }
        if self.cookie.is_some() {
            m |= Components::COOKIE;
        }
        if self.noise.is_some() {
            m |= Components::NOISE;
        }
        if !self.blockers.is_empty() {
            m |= Components::BLOCKERS;
        }
        if self.shadow.is_some() {
            m |= Components::SHADOW;
        }
        if self.linking.is_some() {
            m |= Components::LINKING;
        }
        if self.specular != 0.0 {
            m |= Components::SPECULAR;
        }
        if self.diffuse != 0.0 {
            m |= Components::DIFFUSE;
        }
        m
    }
}

/// A rig: the lights of a shot, in a canonical order (the file's), which is also the
/// summation order of the frame, and its light groups.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Rig {
    pub lights: Vec<Light>,
    /// Named sets of lights, each summed into a layer of its own in a frame's AOVs
    /// (`--light-aovs`, the service's EXR frames), in the file's order.
    pub light_groups: Vec<LightGroup>,
}

/// A light group (docs/lights.md): the lights its patterns name (a light's name, or a glob
/// with `*` and `?`), summed into the frame layer `<name>.R`, `.G`, `.B`.
#[derive(Debug, Clone, PartialEq)]
pub struct LightGroup {
    pub name: String,
    pub lights: Vec<String>,
}

impl Rig {
    /// A rig of these lights and no light groups.
    pub fn new(lights: Vec<Light>) -> Rig {
        Rig { lights, light_groups: Vec::new() }
    }

    /// The indices of the lights `group` names, each once, in rig order (muted ones too: what
    /// contributes is [`Rig::is_active`]'s to say).
    pub fn group_members(&self, group: &LightGroup) -> Vec<usize> {
        (0..self.lights.len()).filter(|&i| group.lights.iter().any(|p| glob_matches(p, &self.lights[i].name))).collect()
    }

    /// Whether light `i` contributes to the frame: not muted, and either no light is soloed or
    /// this one is.
    pub fn is_active(&self, i: usize) -> bool {
        let any_solo = self.lights.iter().any(|l| l.solo);
        let l = &self.lights[i];
        !l.mute && (!any_solo || l.solo)
    }
}

/// Whether the object called `name` (a path: "Shelf/crate_01/Crate/0", docs/cache.md "Objects")
/// is named by `pattern`: the glob matches the whole name, or the part after any `/` in it. So
/// `"crate*"` names every object at or under a node whose name starts with `crate`,
/// `"Shelf/*"` everything under the top node `Shelf`, `"*/Crate/*"` every primitive of the
/// mesh `Crate`.
pub fn object_matches(pattern: &str, name: &str) -> bool {
    glob_matches(pattern, name) || name.match_indices('/').any(|(i, _)| glob_matches(pattern, &name[i + 1..]))
}

/// Whether `name` matches `pattern`: `*` matches any run of characters (none included), `?`
/// exactly one, everything else itself (case-sensitive, no escapes: object names rarely hold
/// `*` or `?`). Iterative with one backtrack point, so linear-ish in the lengths, never
/// exponential.
pub fn glob_matches(pattern: &str, name: &str) -> bool {
    let (p, n): (Vec<char>, Vec<char>) = (pattern.chars().collect(), name.chars().collect());
    let (mut pi, mut ni) = (0usize, 0usize);
    let mut star: Option<(usize, usize)> = None; // (pattern index after '*', name index)
    while ni < n.len() {
        if pi < p.len() && (p[pi] == '?' || p[pi] == n[ni]) {
            pi += 1;
            ni += 1;
        } else if pi < p.len() && p[pi] == '*' {
            star = Some((pi + 1, ni));
            pi += 1;
        } else if let Some((sp, sn)) = star {
            pi = sp;
            ni = sn + 1;
            star = Some((sp, sn + 1));
        } else {
            return false;
        }
    }
    p[pi..].iter().all(|&c| c == '*')
}

#[cfg(test)]
mod glob_tests {
    use super::{glob_matches, object_matches};

    #[test]
    fn object_names_match_by_any_trailing_part_of_their_path() {
        let name = "Shelf/crate_01/Crate/0";
        for p in ["crate*", "Shelf/*", "*/Crate/*", "Shelf/crate_01/Crate/0", "Crate/0", "*"] {
            assert!(object_matches(p, name), "{p} should name {name}");
        }
        for p in ["crate_01", "Crate", "helf/*", "rate*", "shelf/*"] {
            assert!(!object_matches(p, name), "{p} should not name {name}");
        }
        assert!(object_matches("stone*", "stone_blob"), "a name without a path");
    }

    #[test]
    fn globs_match_as_documented() {
        for (p, n) in
            [("crate*", "crate/0"), ("crate*", "crate"), ("*lamp*", "desk lamp/2"), ("c?ate", "crate"), ("*", ""), ("a*b*c", "aXbYc")]
        {
            assert!(glob_matches(p, n), "{p} should match {n}");
        }
        for (p, n) in [("crate*", "Crate/0"), ("crate", "crate/0"), ("c?ate", "cate"), ("a*b*c", "aXbY"), ("?", "")] {
            assert!(!glob_matches(p, n), "{p} should not match {n}");
        }
        // A long run of stars over a long name stays fast (no exponential backtracking).
        let name = "a".repeat(2000);
        assert!(!glob_matches(&format!("{}b", "*a".repeat(50)), &name));
    }
}
