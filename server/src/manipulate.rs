//! Direct manipulation (Lpics, section 5): a lighting TD points at the frame and the light
//! moves to make it so. Pure geometry on the cache: the cached position and normal under a pixel
//! and the camera position are all that is needed.
// `!(x > 0.0)` is meant: it is also true for NaN, which must be refused like zero.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
use relit_compute::light::params::{validate, LightFrame};
use relit_compute::light::reference::shade_light;
use relit_compute::light::{CacheData, Light, LightType, Rig};

fn at(c: &CacheData, x: u32, y: u32) -> Result<([f32; 3], [f32; 3]), String> {
    if x >= c.width || y >= c.height {
        return Err(format!("pixel ({x}, {y}) is outside the {}x{} frame", c.width, c.height));
    }
    let i = (y * c.width + x) as usize;
    if !(c.a[i] > 0.0) {
        return Err(format!("no surface under pixel ({x}, {y})"));
    }
    let (p, n) = ([c.p[0][i], c.p[1][i], c.p[2][i]], [c.n[0][i], c.n[1][i], c.n[2][i]]);
    // The cache reader refuses these, but a CacheData can come from elsewhere.
    if !p.iter().chain(&n).all(|v| v.is_finite()) {
        return Err(format!("pixel ({x}, {y}): the cached position {p:?} or normal {n:?} is not finite"));
    }
    Ok((p, n))
}

/// `out` if it is a light the kernels can render and that points where it was placed: finite,
/// valid (params::validate), and with a direction (aim != position) and a frame, whatever its
/// type needs otherwise, since the placement is all about where it points. Else an error
/// naming the pixel, so that a degenerate placement is refused instead of sent on as NaN.
fn usable(out: Light, pixel: &str) -> Result<Light, String> {
    let refuse = |why: String| Err(format!("{pixel}: the placed light {:?} is not usable: {why}", out.name));
    if !out.position.iter().all(|v| v.is_finite()) {
        return refuse(format!("its position {:?} is not finite", out.position));
    }
    if out.aim == out.position {
        return refuse("its position equals its aim (its distance is below float precision at that point)".into());
    }
    if out.kind != LightType::Omni {
        if let Err(e) = LightFrame::try_of(&out) {
            return refuse(format!("{e}; give it another up"));
        }
    }
    if let Err(e) = validate(&out) {
        return refuse(e);
    }
    Ok(out)
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn add(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: [f32; 3], s: f32) -> [f32; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn length(a: [f32; 3]) -> f32 {
    dot(a, a).sqrt()
}
fn unit(a: [f32; 3]) -> [f32; 3] {
    scale(a, 1.0 / length(a))
}

/// Moves `light` so its specular highlight falls on pixel (x, y): along the mirror direction
/// of the view ray about the cached normal there, at the light's current distance from that
/// point, aimed at it. (A mirror-direction light gives the highlight's peak for any isotropic
/// lobe, GGX included, since the half vector then equals the normal.)
pub fn place_highlight(c: &CacheData, light: &Light, x: u32, y: u32) -> Result<Light, String> {
    // A distant light's direction is aim - position, so moving the position turns it too.
    if light.kind == LightType::Dome {
        return Err(format!("light \"{}\": a dome light has no highlight to place", light.name));
    }
    let (p, n) = at(c, x, y)?;
    let pixel = format!("pixel ({x}, {y})");
    let to_camera = sub(c.camera_position, p);
    if !(length(to_camera) > 0.0) || !c.camera_position.iter().all(|v| v.is_finite()) {
        return Err(format!("{pixel}: the camera position {:?} gives no view direction there", c.camera_position));
    }
    if !(length(n) > 0.0) {
        return Err(format!("{pixel}: the cached normal is zero: no mirror direction"));
    }
    let v = unit(to_camera);
    let n = unit(n);
    let r = sub(scale(n, 2.0 * dot(n, v)), v); // reflect(-v, n) reversed: towards the light
    let mut out = light.clone();
    let dist = length(sub(light.position, p)).max(1e-3);
    out.position = add(p, scale(unit(r), dist));
    out.aim = p;
    usable(out, &pixel)
}

/// Moves `light` so the shadow of the surface under pixel `from` falls on pixel `to`: onto the
/// line from the `to` point through the `from` point, beyond it, at the light's current
/// distance from the `from` point, aimed at it.
pub fn place_shadow(c: &CacheData, light: &Light, from: (u32, u32), to: (u32, u32)) -> Result<Light, String> {
    if light.kind == LightType::Dome {
        return Err(format!("light \"{}\": a dome light casts no placeable shadow", light.name));
    }
    let (pa, _) = at(c, from.0, from.1)?;
    let (pb, _) = at(c, to.0, to.1)?;
    let dir = sub(pa, pb);
    if length(dir) < 1e-6 {
        return Err("the two pixels show the same point".into());
    }
    let mut out = light.clone();
    let dist = length(sub(light.position, pa)).max(1e-3);
    out.position = add(pa, scale(unit(dir), dist));
    out.aim = pb;
    usable(out, &format!("pixels ({}, {}) -> ({}, {})", from.0, from.1, to.0, to.1))
}

/// What is under pixel (x, y): the object id of its front surface (0: no surface) and every
/// active light that lights the pixel, brightest first, with its contribution's luminance
/// (Rec. 709 weights). Each light is shaded at that one pixel on the CPU (the reference shader
/// the GPU kernel is tested against), every fragment of it, with the shadow mask the frame shows
/// for it (`masks[i]`, one value per cache slot).
pub fn pick(c: &CacheData, rig: &Rig, masks: &[Option<&[f32]>], x: u32, y: u32) -> Result<Picked, String> {
    if x >= c.width || y >= c.height {
        return Err(format!("pixel ({x}, {y}) is outside the {}x{} frame", c.width, c.height));
    }
    let i = (y * c.width + x) as usize;
    if !(c.a[i] > 0.0) {
        return Ok(Picked { object_id: 0, lights: Vec::new() });
    }
    let one = c.pixel(i);
    let mut lights: Vec<(String, f32)> = Vec::new();
    for (k, light) in rig.lights.iter().enumerate() {
        if !rig.is_active(k) {
            continue;
        }
        let mask = masks.get(k).copied().flatten().map(|m| c.slots_of(i).map(|s| m[s]).collect::<Vec<f32>>());
        let rgb = shade_light(&one, light, mask.as_deref());
        let y = 0.2126 * rgb[0][0] + 0.7152 * rgb[1][0] + 0.0722 * rgb[2][0];
        if y > 0.0 {
            lights.push((light.name.clone(), y));
        }
    }
    lights.sort_by(|a, b| b.1.total_cmp(&a.1));
    Ok(Picked { object_id: c.ids[i], lights })
}

/// The answer of [`pick`].
#[derive(Debug, Clone, PartialEq)]
pub struct Picked {
    pub object_id: u32,
    /// (light, luminance of its contribution), brightest first.
    pub lights: Vec<(String, f32)>,
}
