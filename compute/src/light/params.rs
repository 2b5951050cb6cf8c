//! What the light kernel is given: the `#[repr(C)]` twins of `compute/kernels/light_params.glsl`
//! ([`LightParams`], [`BlockerParams`]), the push constants ([`LightPush`]), the rules on which
//! lights are valid ([`validate`]), and the quantities derived from a rig light on the host
//! ([`LightFrame`], [`light_color`], [`falloff_clamp`], [`BlockerFrame`]).
//!
//! The derived quantities are computed once, in f32, by these functions, and both the GPU
//! parameters and the CPU reference (`reference.rs`) use them: the kernel and the reference then
//! start from the same bits and differ only by the GPU's own rounding.

use super::model::{Blocker, Components, Falloff, Light, LightType, Linking};
use super::rig::schema::{self, Kind, Range, Val};
use super::sh;
use super::vec3::Vec3;
use crate::pod::Pod;

/// The components each light type has (docs/lights.md, "Types"). Contribution (the `diffuse` and
/// `specular` bits) and linking apply to every type.
pub fn allowed_components(kind: LightType) -> u32 {
    use Components as C;
    let common = C::LINKING | C::SPECULAR | C::DIFFUSE;
    common
        | match kind {
            LightType::Spot => C::ALL,
            LightType::Omni => C::ZRANGE | C::FALLOFF | C::NOISE | C::BLOCKERS | C::SHADOW,
            LightType::Distant => C::ALL & !C::FALLOFF,
            LightType::Rect => C::ZRANGE | C::FALLOFF | C::BLOCKERS | C::SHADOW,
            LightType::Dome => 0,
            // Everything else is the shader's: it reads the mask with `shadow(s)`.
            LightType::Shader => C::SHADOW,
        }
}

/// Names of component bits, for messages.
pub fn component_names(mask: u32) -> Vec<&'static str> {
    use Components as C;
    [
        (C::SHAPE, "shape"),
        (C::ZRANGE, "zrange"),
        (C::FALLOFF, "falloff"),
        (C::BARNDOORS, "barndoors"),
        (C::COOKIE, "cookie"),
        (C::NOISE, "noise"),
        (C::BLOCKERS, "blockers"),
        (C::SHADOW, "shadow"),
        (C::LINKING, "linking"),
        (C::SPECULAR, "specular"),
        (C::DIFFUSE, "diffuse"),
    ]
    .into_iter()
    .filter(|(bit, _)| mask & bit != 0)
    .map(|(_, name)| name)
    .collect()
}

/// Checks that `light` can be rendered: finite numbers, sizes and distances in range, a usable
/// frame, well-formed images, and only the components its type has. `Err` says what is wrong,
/// naming the light. The rig parser refuses most of this earlier; this is the GPU side's own
/// guard, so that a bad light is an error rather than NaN pixels or an out-of-bounds read.
pub fn validate(light: &Light) -> Result<(), String> {
    let name = &light.name;
    let bad = |what: String| Err(format!("light {name:?} ({}): {what}", light.kind.name()));
    // The rig file's ranges (one table: rig::schema), so that a light built in code is held to
    // what a rig file would be.
    for field in schema::FIELDS {
        if let Some(v) = field.value(light) {
            if let Err(e) = check_value(field.name, field.kind, field.range, &v) {
                return bad(e);
            }
        }
    }
    if !light_color(light).is_finite() {
        return bad(format!("color * intensity * 2^exposure overflows (intensity {}, exposure {})", light.intensity, light.exposure));
    }
    let extra = light.components() & !allowed_components(light.kind);
    if extra != 0 {
        return bad(format!(
            "has {} which a {} light does not have (docs/lights.md, \"Types\")",
            component_names(extra).join(", "),
            light.kind.name()
        ));
    }
    // Decision: an omni light uses its frame only for the z range and the noise's lat-long, so
    // only then must aim differ from position (an omni at the origin with the default aim is
    // fine); a dome has no frame at all.
    let needs_frame = match light.kind {
        LightType::Dome => false,
        LightType::Omni => light.zrange.is_some() || light.noise.is_some(),
        _ => true,
    };
    if needs_frame {
        if let Err(e) = LightFrame::try_of(light) {
            return bad(e);
        }
    }
    for (k, b) in light.blockers.iter().enumerate() {
        let what = format!("blocker {k} ({:?})", b.name);
        for field in schema::BLOCKER_FIELDS {
            if let Err(e) = check_value(field.name, field.kind, field.range, &field.value(b)) {
                return bad(format!("{what}: {e}"));
            }
        }
        let f = BlockerFrame::of(b);
        if !(f.xaxis.is_finite() && f.yaxis.is_finite() && f.normal.is_finite()) {
            return bad(format!("{what}: axes must be non-zero and not parallel"));
        }
    }
    for (what, image) in [("cookie", &light.cookie), ("environment", &light.environment)] {
        if let Some(im) = image {
            if im.width == 0 || im.height == 0 {
                return bad(format!("{what} {:?} is empty ({}x{})", im.source, im.width, im.height));
            }
            let texels = im.width as usize * im.height as usize;
            if im.rgb.len() != texels * 3 {
                return bad(format!(
                    "{what} {:?}: {}x{} needs {} values, has {}",
                    im.source,
                    im.width,
                    im.height,
                    texels * 3,
                    im.rgb.len()
                ));
            }
            if let Some(k) = im.rgb.iter().position(|v| !v.is_finite()) {
                return bad(format!("{what} {:?}: value {k} is not finite", im.source));
            }
        }
    }
    if light.kind == LightType::Dome && light.environment.is_none() {
        return bad("a dome light needs an environment image".into());
    }
    Ok(())
}

/// A field's value is finite and in its range (`Err` says which field and why).
fn check_value(field: &str, kind: Kind, range: Range, v: &Val<'_>) -> Result<(), String> {
    let numbers: &[f32] = match v {
        Val::Number(x) | Val::Angle(x) => std::slice::from_ref(x),
        Val::Vec2(x) => x,
        Val::Vec3(x) => x,
        Val::Integer(i) => {
            return match kind {
                Kind::Integer(lo, hi) if !(lo..=hi).contains(i) => Err(format!("{field} {i} must be an integer from {lo} to {hi}")),
                _ => Ok(()),
            };
        }
        _ => return Ok(()),
    };
    if numbers.iter().any(|x| !x.is_finite()) {
        let shown: Vec<String> = numbers.iter().map(|x| x.to_string()).collect();
        let shown = match shown.len() {
            1 => shown[0].clone(),
            _ => format!("[{}]", shown.join(", ")),
        };
        return Err(format!("{field} {shown} is not finite"));
    }
    // Angles are radians in the model, degrees in the table's range.
    if matches!(v, Val::Angle(_)) {
        return Ok(());
    }
    match numbers.iter().find(|x| !range.admits(**x)) {
        Some(x) => Err(format!("{field} {x} is out of range ({})", range.rule())),
        None => Ok(()),
    }
}

/// Light space (docs/lights.md, "Light space"): `z = normalize(aim - position)`,
/// `x = normalize(cross(z, up))`, `y = cross(x, z)`, all world space and unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightFrame {
    pub x: Vec3,
    pub y: Vec3,
    pub z: Vec3,
}

impl LightFrame {
    /// The frame of a validated light (a dome has none: its frame is the identity).
    pub fn of(light: &Light) -> LightFrame {
        Self::try_of(light).unwrap_or(LightFrame { x: Vec3::new(1.0, 0.0, 0.0), y: Vec3::new(0.0, 1.0, 0.0), z: Vec3::new(0.0, 0.0, 1.0) })
    }

    /// `Err` when aim equals position or up is parallel to the aim direction.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // !(x > 0.0) on purpose: NaN is refused too
    pub fn try_of(light: &Light) -> Result<LightFrame, String> {
        let axis = Vec3::from_array(light.aim) - Vec3::from_array(light.position);
        if axis.dot(axis) == 0.0 {
            return Err("aim equals position: the light has no direction".into());
        }
        let z = axis.unit();
        let side = z.cross(Vec3::from_array(light.up));
        if !(side.dot(side) > 0.0) {
            return Err(format!("up {:?} is parallel to the aim direction", light.up));
        }
        let x = side.unit();
        let y = x.cross(z);
        let frame = LightFrame { x, y, z };
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return Err("light frame is not finite (position / aim / up too large?)".into());
        }
        Ok(frame)
    }

    /// Light-space coordinates `Q` of the world-space offset `d = P - position`.
    pub fn to_light(&self, d: Vec3) -> Vec3 {
        Vec3::new(d.dot(self.x), d.dot(self.y), d.dot(self.z))
    }
}

/// `color * intensity * 2^exposure` (RGB, linear), in that order of f32 products; 2^exposure
/// with the host's `exp2`, the same bits for the kernel (through the parameters) and the reference.
pub fn light_color(light: &Light) -> Vec3 {
    let scale = light.exposure.exp2();
    Vec3::from_array(light.color) * light.intensity * scale
}

/// The smooth clamp's constants (docs/lights.md, "falloff"), meaningful for maxintensity > 1:
/// `s = ln(1 / m)`, `beta = -falloff / s`.
pub fn falloff_clamp(f: &Falloff) -> [f32; 2] {
    if f.maxintensity > 1.0 {
        let s = (1.0 / f.maxintensity).ln();
        [s, -f.falloff / s]
    } else {
        [0.0, 0.0]
    }
}

/// A blocker's plane (world space): its centre, unit axes and unit normal
/// `normalize(cross(xaxis, yaxis))`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlockerFrame {
    pub center: Vec3,
    pub xaxis: Vec3,
    pub yaxis: Vec3,
    pub normal: Vec3,
}

impl BlockerFrame {
    pub fn of(b: &Blocker) -> BlockerFrame {
        let xaxis = Vec3::from_array(b.xaxis).unit();
        let yaxis = Vec3::from_array(b.yaxis).unit();
        BlockerFrame { center: Vec3::from_array(b.center), xaxis, yaxis, normal: xaxis.cross(yaxis).unit() }
    }
}

/// `LightParams::counts[2]`: the ids are the only ones lit.
pub const LINK_INCLUDE: u32 = 0;
/// `LightParams::counts[2]`: the ids are the ones not lit.
pub const LINK_EXCLUDE: u32 = 1;

/// The linking mode and id list of a light (include of nothing when it has no linking; the
/// kernel then skips linking altogether since the LINKING bit is off).
pub fn link_ids(light: &Light) -> (u32, &[u32]) {
    match &light.linking {
        Some(Linking::Include(ids)) => (LINK_INCLUDE, ids),
        Some(Linking::Exclude(ids)) => (LINK_EXCLUDE, ids),
        None => (LINK_INCLUDE, &[]),
    }
}

/// A light's component parameters, laid out as `struct LightParams` in `light_params.glsl`
/// (std430: every member is 16 bytes, member k at offset 16 k; 9 vec4s then `sh[9]`, 288
/// bytes). Field meanings are documented there. The light's frame, colour, contribution and
/// falloff are in [`LightPush`]. Build with [`LightParams::new`].
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LightParams {
    pub shape_size: [f32; 4],
    pub shape_form: [f32; 4],
    pub zrange: [f32; 4],
    pub barndoors: [f32; 4],
    pub noise: [f32; 4],
    /// rgb: shadow colour; w: barn door softness.
    pub shadowcolor: [f32; 4],
    pub area: [f32; 4],
    pub counts: [u32; 4],
    pub images: [u32; 4],
    pub sh: [[f32; 4]; 9],
    /// x: index of the light's first blocker, y: of its first link id, in the dispatch's
    /// buffers (0 for a light alone; a light.comp MULTI batch concatenates its lights'); zw unused.
    pub bases: [u32; 4],
}

// SAFETY: repr(C) of 4-byte scalars in 16-byte groups: no padding, every bit pattern valid.
unsafe impl Pod for LightParams {}

fn v4(v: Vec3, w: f32) -> [f32; 4] {
    [v.x, v.y, v.z, w]
}

impl LightParams {
    /// The component parameters of a validated `light`. `sh` is the dome's irradiance
    /// ([`sh::irradiance_coefficients`] of its environment), zero otherwise; it is passed in so
    /// that callers can keep it across edits that do not touch the image.
    pub fn new(light: &Light, sh: Option<&sh::Sh9>) -> Self {
        let mut p = LightParams::default();
        if let Some(s) = &light.shape {
            p.shape_size = [s.width, s.height, s.wedge, s.hedge];
            p.shape_form = [s.roundness, s.shearx, s.sheary, s.beamdistribution];
        }
        if let Some(z) = &light.zrange {
            p.zrange = [z.cuton, z.cutoff, z.nearedge, z.faredge];
        }
        if let Some(b) = &light.barndoors {
            p.barndoors = [b.left, b.right, b.top, b.bottom];
            p.shadowcolor[3] = b.softness;
        }
        if let Some(n) = &light.noise {
            p.noise = [n.noiseamp, n.noisefreq, n.noiseoffset[0], n.noiseoffset[1]];
        }
        if let Some(s) = &light.shadow {
            let [r, g, b] = s.shadowcolor;
            p.shadowcolor[..3].copy_from_slice(&[r, g, b]);
        }
        let [w, h] = light.area_size;
        p.area = [w, h, rect_diffuse_scale(light), 0.0];
        let (mode, ids) = link_ids(light);
        p.counts = [light.blockers.len() as u32, ids.len() as u32, mode, 0];
        if let Some(c) = &light.cookie {
            p.images[0] = c.width;
            p.images[1] = c.height;
        }
        if let Some(e) = &light.environment {
            p.images[2] = e.width;
            p.images[3] = e.height;
        }
        if let Some(sh) = sh {
            for (dst, src) in p.sh.iter_mut().zip(sh) {
                *dst = [src[0], src[1], src[2], 0.0];
            }
        }
        p
    }
}

/// The rect light's diffuse factor `(pi / (W H)) * (1 / (2 pi)) = 1 / (2 W H)`, applied to the
/// sum of Lambert's polygon formula.
pub fn rect_diffuse_scale(light: &Light) -> f32 {
    let [w, h] = light.area_size;
    0.5 / (w * h)
}

/// One blocker, laid out as `struct BlockerParams` in `light_params.glsl` (4 vec4s, 64 bytes):
/// centre and width, unit x axis and height, unit y axis and wedge, hedge and roundness. The
/// kernel recomputes the plane normal from the axes as [`BlockerFrame::of`] does.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BlockerParams {
    pub center: [f32; 4],
    pub xaxis: [f32; 4],
    pub yaxis: [f32; 4],
    pub form: [f32; 4],
}

// SAFETY: as for LightParams.
unsafe impl Pod for BlockerParams {}

impl BlockerParams {
    pub fn new(b: &Blocker) -> Self {
        let f = BlockerFrame::of(b);
        BlockerParams {
            center: v4(f.center, b.width),
            xaxis: v4(f.xaxis, b.height),
            yaxis: v4(f.yaxis, b.wedge),
            form: [b.hedge, b.roundness, 0.0, 0.0],
        }
    }
}

/// The light kernel's push constants, field for field (`light.comp`, `Push`; 128 bytes, the
/// most every Vulkan device guarantees): the grid, and everything each pixel reads (frame,
/// colour, contribution, falloff), which on lavapipe is much cheaper to read from push constants
/// than from a storage buffer. std430 puts a float after a vec3 in its fourth slot, which is
/// what `#[repr(C)]` does with `[f32; 3]` then `f32`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LightPush {
    /// Image width and height in pixels.
    pub width: u32,
    pub height: u32,
    /// width * height: the stride between the planes of every cache buffer and of the output.
    pub pixels: u32,
    /// Index of the light in the parameter buffer (binding 7).
    pub light: u32,
    /// [`FLAG_SHADOW_MASK`] or 0.
    pub flags: u32,
    /// Contribution multipliers.
    pub diffuse: f32,
    pub specular: f32,
    /// Falloff exponent (0 when the light has no falloff component).
    pub falloff: f32,
    /// World-space light position.
    pub position: [f32; 3],
    pub falloffdist: f32,
    /// Light-space x axis in world space (unit).
    pub axis_x: [f32; 3],
    pub maxintensity: f32,
    pub axis_y: [f32; 3],
    /// `s = ln(1 / maxintensity)` of the smooth clamp ([`falloff_clamp`]).
    pub falloff_s: f32,
    /// The aim direction.
    pub axis_z: [f32; 3],
    /// `beta = -falloff / s`.
    pub falloff_beta: f32,
    /// color * intensity * 2^exposure ([`light_color`]).
    pub color: [f32; 3],
    /// Fused frames only: the display's 2^exposure.
    pub display_scale: f32,
    /// World-space camera position.
    pub camera: [f32; 3],
    /// The cache planes' stride: one value per slot (pixels plus further fragments).
    pub slots: u32,
}

// SAFETY: repr(C) of 4-byte scalars (arrays of them included): no padding, all bit patterns valid.
unsafe impl Pod for LightPush {}

impl LightPush {
    /// The light's part of the push constants for a validated `light` seen from `camera` (world
    /// space); the grid fields (`width`, `height`, `pixels`, `slots`, `flags`) are 0, for the
    /// caller.
    pub fn for_light(light: &Light, camera: [f32; 3]) -> Self {
        let frame = LightFrame::of(light);
        let mut p = LightPush {
            diffuse: light.diffuse,
            specular: light.specular,
            position: light.position,
            axis_x: frame.x.to_array(),
            axis_y: frame.y.to_array(),
            axis_z: frame.z.to_array(),
            color: light_color(light).to_array(),
            camera,
            ..Default::default()
        };
        if let Some(f) = &light.falloff {
            let [s, beta] = falloff_clamp(f);
            p.falloff = f.falloff;
            p.falloffdist = f.falloffdist;
            p.maxintensity = f.maxintensity;
            p.falloff_s = s;
            p.falloff_beta = beta;
        }
        p
    }
}

/// [`LightPush::flags`]: binding 10 holds a shadow mask of `slots` values; without it the kernel
/// uses 1 (unoccluded) and never reads the (dummy) buffer.
pub const FLAG_SHADOW_MASK: u32 = 1;

/// [`LightPush::flags`]: binding 17 holds `slots` slot links (a fragment cache); without it the
/// kernel shades each pixel's front slot only and never reads the (dummy) buffer.
pub const FLAG_FRAGMENTS: u32 = 8;

/// [`LightPush::flags`] of a summing batch's lights ([`super::gpu::LightBatch::summing`]): the
/// first and the last light of a run (light.comp RELIT_FLAG_RUN_START / RUN_END).
pub const FLAG_RUN_START: u32 = 2;
pub const FLAG_RUN_END: u32 = 4;

/// [`LightPush::flags`] of a tree batch's dispatch ([`super::gpu::LightBatch::tree`]): its stack
/// starts with binding 14 (light.comp RELIT_FLAG_TREE_START).
pub const FLAG_TREE_START: u32 = 16;
/// A tree batch's light: the additions after its push, in these bits of its flags (light.comp
/// TREE_ADDS_SHIFT; 8 bits).
pub const TREE_ADDS_SHIFT: u32 = 8;

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{offset_of, size_of};

    /// std430 offsets of light_params.glsl: every member is a vec4 / uvec4 (16 bytes, 16-aligned)
    /// and `sh` an array of vec4 (stride 16), so member k starts at 16 k. The push block follows
    /// std430 too: scalars at 4-byte steps, each vec3 16-aligned with the next float in its
    /// fourth slot. Written out so that a field added, removed or reordered on one side only
    /// fails here.
    #[test]
    fn params_layout_is_std430() {
        let light = [
            ("shape_size", offset_of!(LightParams, shape_size), 0),
            ("shape_form", offset_of!(LightParams, shape_form), 16),
            ("zrange", offset_of!(LightParams, zrange), 32),
            ("barndoors", offset_of!(LightParams, barndoors), 48),
            ("noise", offset_of!(LightParams, noise), 64),
            ("shadowcolor", offset_of!(LightParams, shadowcolor), 80),
            ("area", offset_of!(LightParams, area), 96),
            ("counts", offset_of!(LightParams, counts), 112),
            ("images", offset_of!(LightParams, images), 128),
            ("sh", offset_of!(LightParams, sh), 144),
            ("bases", offset_of!(LightParams, bases), 288),
        ];
        for (name, got, want) in light {
            assert_eq!(got, want, "LightParams::{name}");
        }
        // std430 array stride of a struct is its size rounded up to its 16-byte alignment.
        assert_eq!(size_of::<LightParams>(), 144 + 9 * 16 + 16);
        assert_eq!(size_of::<LightParams>() % 16, 0);

        let blocker = [
            ("center", offset_of!(BlockerParams, center), 0),
            ("xaxis", offset_of!(BlockerParams, xaxis), 16),
            ("yaxis", offset_of!(BlockerParams, yaxis), 32),
            ("form", offset_of!(BlockerParams, form), 48),
        ];
        for (name, got, want) in blocker {
            assert_eq!(got, want, "BlockerParams::{name}");
        }
        assert_eq!(size_of::<BlockerParams>(), 64);

        let push = [
            ("width", offset_of!(LightPush, width), 0),
            ("height", offset_of!(LightPush, height), 4),
            ("pixels", offset_of!(LightPush, pixels), 8),
            ("light", offset_of!(LightPush, light), 12),
            ("flags", offset_of!(LightPush, flags), 16),
            ("diffuse", offset_of!(LightPush, diffuse), 20),
            ("specular", offset_of!(LightPush, specular), 24),
            ("falloff", offset_of!(LightPush, falloff), 28),
            ("position", offset_of!(LightPush, position), 32),
            ("falloffdist", offset_of!(LightPush, falloffdist), 44),
            ("axis_x", offset_of!(LightPush, axis_x), 48),
            ("maxintensity", offset_of!(LightPush, maxintensity), 60),
            ("axis_y", offset_of!(LightPush, axis_y), 64),
            ("falloff_s", offset_of!(LightPush, falloff_s), 76),
            ("axis_z", offset_of!(LightPush, axis_z), 80),
            ("falloff_beta", offset_of!(LightPush, falloff_beta), 92),
            ("color", offset_of!(LightPush, color), 96),
            ("display_scale", offset_of!(LightPush, display_scale), 108),
            ("camera", offset_of!(LightPush, camera), 112),
            ("slots", offset_of!(LightPush, slots), 124),
        ];
        for (name, got, want) in push {
            assert_eq!(got, want, "LightPush::{name}");
        }
        assert_eq!(size_of::<LightPush>(), 128);
        assert!(size_of::<LightPush>() as u32 <= crate::MAX_PUSH_CONSTANT_SIZE);
    }

    /// docs/lights.md: a light aimed down world -Z with up +Y has x = +X and y = +Y.
    #[test]
    fn frame_follows_the_documented_convention() {
        let mut l = Light::new("k", LightType::Spot, [0.0, 0.0, 5.0]);
        l.aim = [0.0, 0.0, 0.0];
        let f = LightFrame::of(&l);
        assert_eq!(f.z, Vec3::new(0.0, 0.0, -1.0));
        assert_eq!(f.x, Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(f.y, Vec3::new(0.0, 1.0, 0.0));
        assert_eq!(f.to_light(Vec3::new(1.0, 2.0, -3.0)), Vec3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn validation_names_the_problem() {
        let mut l = Light::new("key", LightType::Omni, [0.0, 0.0, 5.0]);
        assert!(validate(&l).is_ok());
        l.shape = Some(Default::default());
        let e = validate(&l).unwrap_err();
        assert!(e.contains("key") && e.contains("shape") && e.contains("omni"), "{e}");
        l.shape = None;
        l.aim = l.position;
        assert!(validate(&l).is_ok(), "an omni without z range or noise needs no direction");
        l.noise = Some(Default::default());
        assert!(validate(&l).unwrap_err().contains("aim equals position"));
        l.noise = None;
        let mut s = Light::new("s", LightType::Spot, [0.0, 0.0, 5.0]);
        s.up = [0.0, 0.0, 1.0];
        assert!(validate(&s).unwrap_err().contains("parallel"));
        let mut d = Light::new("sky", LightType::Dome, [0.0; 3]);
        assert!(validate(&d).unwrap_err().contains("environment"));
        d.environment = Some(super::super::model::Image { source: "sky.exr".into(), width: 2, height: 1, rgb: vec![1.0; 5] });
        assert!(validate(&d).unwrap_err().contains("needs 6 values"));
        let mut f = Light::new("f", LightType::Spot, [0.0, 0.0, 5.0]);
        f.falloff = Some(Falloff { falloff: 2.0, falloffdist: 0.0, maxintensity: 1.0 });
        assert!(validate(&f).unwrap_err().contains("falloffdist"));
    }

    #[test]
    fn color_includes_intensity_and_exposure() {
        let mut l = Light::new("k", LightType::Spot, [0.0, 0.0, 5.0]);
        l.color = [1.0, 0.5, 0.25];
        l.intensity = 3.0;
        l.exposure = 2.0;
        assert_eq!(light_color(&l), Vec3::new(12.0, 6.0, 3.0));
    }
}
