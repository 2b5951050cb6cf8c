//! The CPU reference of the whole light model (docs/lights.md): the specification in code, and
//! what the tests compare `compute/kernels/light.comp` with.
//!
//! Precision: f32, with the kernel's operations in the kernel's order (see `vec3.rs`). f32
//! rather than f64 because the reference exists to check the kernel: computed the same way, the
//! two then differ only by what the GPU may do differently (fused multiply-adds, its own
//! `pow`/`exp`/`atan`/`acos`, a few ULP each), so the comparison tolerances can be tight and a
//! kernel bug shows as a difference far above them. Where the host precomputes something (the
//! light frame, colour * intensity * 2^exposure, the falloff clamp's constants, the dome's SH9
//! irradiance, in f64 where it integrates), both sides use the same function (`params.rs`,
//! `sh.rs`) and so the same bits. Noise is bit-exact (`noise.rs`).
//!
//! Sources: the uberlight attenuations are Barzel 1997 ("Lighting Controls for Computer
//! Cinematography", uberlight.sl in Advanced RenderMan); the specular is GGX with the
//! height-correlated Smith visibility (Heitz 2014, "Understanding the Masking-Shadowing Function
//! in Microfacet-Based BRDFs"); the rect light's diffuse is Lambert's polygon irradiance formula
//! (Lambert 1760; in the form of Arvo 1995, "Applications of Irradiance Tensors to the Simulation
//! of Non-Lambertian Phenomena"); the dome's diffuse is the order-2 SH irradiance of Ramamoorthi &
//! Hanrahan 2001 ("An Efficient Representation for Irradiance Environment Maps").
//!
//! Decisions docs/lights.md leaves open are stated where they are made; `light.comp` makes the
//! same ones. The light is expected to pass `params::validate` (the GPU side refuses it
//! otherwise); an invalid one gives unspecified (possibly NaN) pixels here, not a panic.

use std::f32::consts::PI;

use super::cache::CacheData;
use super::model::{Components, Image, Light, LightType, Linking, Rig};
use super::noise::noise2;
use super::params::{allowed_components, falloff_clamp, light_color, rect_diffuse_scale, BlockerFrame, LightFrame};
use super::sh::{self, Sh9};
use super::vec3::Vec3;

/// One light's contribution to every pixel of `cache`, as three planes (R, G, B) of
/// `cache.pixels()` values: per pixel, the sum over its slots, front to back, of the slot's
/// weight A times its diffuse + specular. Emission is not included (see [`render_frame`]).
/// `shadow_mask` (1 = unoccluded), when given, must hold one value per slot; it is used only
/// when the light has the shadow component, and `None` means unoccluded.
pub fn shade_light(cache: &CacheData, light: &Light, shadow_mask: Option<&[f32]>) -> [Vec<f32>; 3] {
    let n = cache.pixels();
    if let Some(m) = shadow_mask {
        assert_eq!(m.len(), cache.slots(), "shadow mask of light {:?}: one value per cache slot", light.name);
    }
    let setup = Setup::new(light, cache.camera_position, &cache.object_names);
    let mut out = [Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n)];
    for i in 0..n {
        // The first slot's value itself, then the others added front to back, as light.comp.
        let mut slots = cache.slots_of(i);
        let first = slots.next().map_or(Vec3::ZERO, |s| shade_slot(&setup, cache, s, shadow_mask));
        let rgb = slots.fold(first, |sum, s| sum + shade_slot(&setup, cache, s, shadow_mask));
        out[0].push(rgb.x);
        out[1].push(rgb.y);
        out[2].push(rgb.z);
    }
    out
}

/// The frame: the emission ([`CacheData::emission`], `Ke * A` per slot) plus every active light ([`Rig::is_active`]: not muted; the soloed ones
/// if any are), summed per pixel in one canonical order: `((Ke*A + L0) + L1) + ...` in rig order.
/// `masks[k]` is light k's shadow mask; `masks` may be shorter than the rig (missing = `None`).
pub fn render_frame(cache: &CacheData, rig: &Rig, masks: &[Option<&[f32]>]) -> [Vec<f32>; 3] {
    let mut frame = cache.emission();
    for (k, light) in rig.lights.iter().enumerate() {
        if !rig.is_active(k) {
            continue;
        }
        let mask = masks.get(k).copied().flatten();
        let contribution = shade_light(cache, light, mask);
        for c in 0..3 {
            for (f, l) in frame[c].iter_mut().zip(&contribution[c]) {
                *f += l;
            }
        }
    }
    frame
}

/// What a light needs per pixel, derived once.
struct Setup<'a> {
    light: &'a Light,
    /// The light's linking with its names matched against the cache's objects, as the
    /// scheduler gives the kernel.
    linking: Option<Linking>,
    /// The component mask the kernel is specialized with: the light's components that its type
    /// has.
    mask: u32,
    position: Vec3,
    frame: LightFrame,
    camera: Vec3,
    /// color * intensity * 2^exposure.
    color: Vec3,
    falloff_clamp: [f32; 2],
    blockers: Vec<(BlockerFrame, [f32; 5])>,
    /// Dome: the SH9 coefficients of E(N) / pi.
    sh: Option<Sh9>,
}

impl<'a> Setup<'a> {
    fn new(light: &'a Light, camera: [f32; 3], objects: &[String]) -> Self {
        Setup {
            light,
            linking: light.resolved_linking(objects),
            mask: light.components() & allowed_components(light.kind),
            position: Vec3::from_array(light.position),
            frame: LightFrame::of(light),
            camera: Vec3::from_array(camera),
            color: light_color(light),
            falloff_clamp: light.falloff.as_ref().map_or([0.0; 2], falloff_clamp),
            blockers: light.blockers.iter().map(|b| (BlockerFrame::of(b), [b.width, b.height, b.wedge, b.hedge, b.roundness])).collect(),
            sh: match light.kind {
                LightType::Dome => light.environment.as_ref().map(sh::irradiance_coefficients),
                _ => None,
            },
        }
    }

    fn has(&self, component: u32) -> bool {
        self.mask & component != 0
    }
}

/// The cache's values at pixel `i`.
struct Pixel {
    p: Vec3,
    n: Vec3,
    kd: Vec3,
    ks: Vec3,
    kr: Vec3,
    rough: f32,
    ao: f32,
}

impl Pixel {
    fn at(cache: &CacheData, i: usize) -> Self {
        let v = |planes: &[Vec<f32>; 3]| Vec3::new(planes[0][i], planes[1][i], planes[2][i]);
        Pixel {
            p: v(&cache.p),
            n: v(&cache.n),
            kd: v(&cache.kd),
            ks: v(&cache.ks),
            kr: v(&cache.kr),
            rough: cache.rough[i],
            ao: cache.ao[i],
        }
    }
}

/// One slot weighted by its A: light.comp's `light()` (weighted in light_main.glsl).
fn shade_slot(s: &Setup, cache: &CacheData, i: usize, shadow_mask: Option<&[f32]>) -> Vec3 {
    // docs/lights.md: "A surface with A = 0 gets 0", and so does an object unlinked from the light.
    let a = cache.a[i];
    if a == 0.0 {
        return Vec3::ZERO;
    }
    if s.has(Components::LINKING) && !linked(&s.linking, cache.ids[i]) {
        return Vec3::ZERO;
    }
    // The shadow engine's mask, 1 = unoccluded; 1 without a mask (not computed yet).
    let m = if s.has(Components::SHADOW) { shadow_mask.map_or(1.0, |mask| mask[i]) } else { 1.0 };
    let px = Pixel::at(cache, i);
    let rgb = match s.light.kind {
        LightType::Dome => shade_dome(s, &px),
        LightType::Rect => shade_rect(s, &px, m),
        LightType::Spot | LightType::Omni | LightType::Distant => shade_point(s, &px, m),
        // The CPU reference has no GLSL interpreter: a shader light is rendered by its kernel only
        // (compute/tests/light_shaders.rs checks the examples against CPU evaluations of their own).
        LightType::Shader => Vec3::ZERO,
    };
    // The frame is premultiplied by coverage (the slot's weight).
    a * rgb
}

/// Linking: include (only the listed ids are lit) or exclude (all but the listed ids).
fn linked(linking: &Option<Linking>, id: u32) -> bool {
    match linking {
        Some(Linking::Include(ids)) => ids.contains(&id),
        Some(Linking::Exclude(ids)) => !ids.contains(&id),
        None => true,
    }
}

/// Spot, omni and distant lights.
///
/// `C = color * intensity * 2^exposure * attenuation * cookie`,
/// `diff = Kd max(0, N.L) C mix(shadowcolor, 1, m) diffuse`,
/// `spec = Ks specular(N, L, V, rough) C m specular_multiplier`.
fn shade_point(s: &Setup, px: &Pixel, m: f32) -> Vec3 {
    let kind = s.light.kind;
    let spot = kind == LightType::Spot;
    let distant = kind == LightType::Distant;
    let d = px.p - s.position;
    let q = s.frame.to_light(d);
    if spot && q.z <= 0.0 {
        return Vec3::ZERO; // behind the spot
    }
    let dist = d.dot(d).sqrt();
    if !distant && dist == 0.0 {
        return Vec3::ZERO; // the surface point is the light: no direction
    }
    let l = if distant { -s.frame.z } else { (-d) / dist };

    // The projection-plane point p: spot perspective (Q.xy / Q.z), distant orthographic
    // (Q.xy). Omni (for noise only): decision (docs/lights.md says "the direction's lat-long"):
    // longitude atan2(Q.x, Q.z) around light-space y, 0 along the aim, and latitude
    // atan2(Q.y, |Q.xz|), both in radians: near the aim axis they match a spot's tan() plane, so
    // noisefreq means about the same on both.
    let mut p = [0.0f32; 2];
    if spot {
        p = [q.x / q.z, q.y / q.z];
    } else if distant {
        p = [q.x, q.y];
    } else if s.has(Components::NOISE) {
        let h = (q.x * q.x + q.z * q.z).sqrt();
        p = [if h > 0.0 { q.x.atan2(q.z) } else { 0.0 }, q.y.atan2(h)];
    }

    let mut atten = 1.0f32;
    // Outer frustum half-sizes the cookie spans; [-1, 1]^2 without a shape.
    let (mut outer_a, mut outer_b) = (1.0f32, 1.0f32);
    if let (true, Some(shape)) = (s.has(Components::SHAPE), &s.light.shape) {
        // Decision: p is sheared once here and the sheared p is then used by the barn doors,
        // the cookie and the noise as well (docs/lights.md defines p with the shear in "shape").
        p = [p[0] - shape.shearx, p[1] - shape.sheary];
        outer_a = shape.width + shape.wedge;
        outer_b = shape.height + shape.hedge;
        atten *= 1.0 - superellipse_clip(p[0].abs(), p[1].abs(), shape.width, shape.height, outer_a, outer_b, shape.roundness);
        if spot && shape.beamdistribution != 0.0 {
            // (Q.z / |Q|)^beamdistribution, |Q| = |P - position| (the frame is orthonormal).
            atten *= (q.z / dist).powf(shape.beamdistribution);
        }
    }
    atten = range_and_falloff(s, atten, q.z, dist);
    if let (true, Some(b)) = (s.has(Components::BARNDOORS), &s.light.barndoors) {
        let sf = b.softness;
        atten *= (1.0 - soft_step(b.left, b.left + sf, -p[0]))
            * (1.0 - soft_step(b.right, b.right + sf, p[0]))
            * (1.0 - soft_step(b.top, b.top + sf, p[1]))
            * (1.0 - soft_step(b.bottom, b.bottom + sf, -p[1]));
    }
    if atten == 0.0 {
        return Vec3::ZERO; // outside the cone, the range or the doors
    }
    if let (true, Some(nz)) = (s.has(Components::NOISE), &s.light.noise) {
        let np = [nz.noisefreq * p[0] + nz.noiseoffset[0], nz.noisefreq * p[1] + nz.noiseoffset[1]];
        atten *= (1.0 + nz.noiseamp * noise2(np[0], np[1])).max(0.0);
    }
    if s.has(Components::BLOCKERS) {
        // Distant: from P along -z (= L) to infinity; otherwise the segment from P to the light.
        atten *= blocker_attenuation(s, px.p, if distant { l } else { -d }, distant);
    }
    let mut c = s.color * atten;
    if let (true, Some(cookie)) = (s.has(Components::COOKIE), &s.light.cookie) {
        c *= cookie_lookup(cookie, p, outer_a, outer_b);
    }

    let mut rgb = Vec3::ZERO;
    if s.has(Components::DIFFUSE) {
        let mut diff = px.kd * px.n.dot(l).max(0.0) * c;
        if s.has(Components::SHADOW) {
            diff *= shadow_tint(s, m);
        }
        rgb += diff * s.light.diffuse;
    }
    if s.has(Components::SPECULAR) {
        let v = (s.camera - px.p).unit();
        let spec = ggx_specular(px.n, l, v, px.rough);
        // Shadowed areas lose their highlights: m, not the shadow colour.
        rgb += px.ks * spec * c * m * s.light.specular;
    }
    rgb
}

/// Rect area light: one-sided, `W x H` centred at `position` in the light's x-y plane, emitting
/// towards +z, intensity spread evenly over the area, each element Lambertian.
///
/// Decision: the analytic diffuse (and the sampled specular) already fall off with the inverse
/// square of the distance, as area lights do; the falloff component, when on, multiplies the
/// attenuation on top of that with `d` to the centre, like every other attenuation term (so
/// falloff 0, or leaving the component off, is the physical light).
fn shade_rect(s: &Setup, px: &Pixel, m: f32) -> Vec3 {
    let (ax, ay, az) = (s.frame.x, s.frame.y, s.frame.z);
    let pos = s.position;
    let d = px.p - pos;
    let qz = d.dot(az);
    if qz <= 0.0 {
        return Vec3::ZERO; // behind the emitting face
    }
    let dist = d.dot(d).sqrt();
    let mut atten = 1.0f32;
    atten = range_and_falloff(s, atten, qz, dist);
    if atten == 0.0 {
        return Vec3::ZERO;
    }
    if s.has(Components::BLOCKERS) {
        atten *= blocker_attenuation(s, px.p, -d, false); // through the centre
    }
    let c = s.color * atten;
    let [w, h] = s.light.area_size;
    let (hw, hh) = (0.5 * w, 0.5 * h);
    let n = px.n;

    let mut rgb = Vec3::ZERO;
    if s.has(Components::DIFFUSE) {
        // Lambert's formula: the form factor from the pixel to the rectangle clipped to the
        // pixel's upper hemisphere is (1 / 2pi) sum_i angle_i N.unit(v_i x v_{i+1}), v_i the
        // corners relative to P, wound so the sum is positive from the lit side. The angle is
        // atan2(|v_i x v_{i+1}|, v_i . v_{i+1}): acos loses the small angles of a far light.
        // (The docs' light frame is left-handed: x X y = -z; hence this winding.)
        let corners = [
            pos - hw * ax - hh * ay - px.p,
            pos + hw * ax - hh * ay - px.p,
            pos + hw * ax + hh * ay - px.p,
            pos - hw * ax + hh * ay - px.p,
        ];
        let poly = clip_to_hemisphere(&corners, n);
        let mut sum = 0.0f32;
        if poly.len() >= 3 {
            for k in 0..poly.len() {
                let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
                let cr = a.cross(b);
                let lc = cr.dot(cr).sqrt();
                if lc > 0.0 {
                    sum += lc.atan2(a.dot(b)) * (n.dot(cr) / lc);
                }
            }
        }
        // diff = Kd C (pi / (W H)) sum / (2 pi) = Kd C sum / (2 W H).
        let mut diff = px.kd * (sum.max(0.0) * rect_diffuse_scale(s.light)) * c;
        if s.has(Components::SHADOW) {
            diff *= shadow_tint(s, m);
        }
        rgb += diff * s.light.diffuse;
    }
    if s.has(Components::SPECULAR) {
        // 8 x 8 stratified samples at the cell centres, each a point light of intensity
        // I cos(theta_e) / 64 with the inverse square of its own distance (the area integral's
        // 1/r^2, consistent with the analytic diffuse: far away both tend to a point light of
        // intensity I cos(theta_e) with falloff 2 from 1 unit).
        let v = (s.camera - px.p).unit();
        let mut sum = 0.0f32;
        for jy in 0..8 {
            let oy = ((jy as f32 + 0.5) / 8.0 - 0.5) * h;
            for jx in 0..8 {
                let ox = ((jx as f32 + 0.5) / 8.0 - 0.5) * w;
                let ls = pos + ox * ax + oy * ay - px.p;
                let d2 = ls.dot(ls);
                let l = ls / d2.sqrt();
                let cos_e = -l.dot(az);
                if cos_e > 0.0 {
                    sum += ggx_specular(n, l, v, px.rough) * (cos_e / d2);
                }
            }
        }
        rgb += px.ks * (sum / 64.0) * c * m * s.light.specular;
    }
    rgb
}

/// Sutherland-Hodgman clip of a quadrilateral (relative to P) to the half-space N.v >= 0.
fn clip_to_hemisphere(corners: &[Vec3; 4], n: Vec3) -> Vec<Vec3> {
    let mut out = Vec::with_capacity(5);
    for k in 0..4 {
        let (a, b) = (corners[k], corners[(k + 1) & 3]);
        let (ha, hb) = (a.dot(n), b.dot(n));
        if ha >= 0.0 {
            out.push(a);
        }
        if (ha >= 0.0) != (hb >= 0.0) {
            out.push(a + (ha / (ha - hb)) * (b - a));
        }
    }
    out
}

/// Dome: `diff = Kd ao C E(N) / pi` (SH9 irradiance) and the reflection
/// `Kr C env(reflect(-V, N)) ao`.
///
/// Decisions: the `diffuse` multiplier (and DIFFUSE bit) scales the irradiance term and the
/// `specular` multiplier (and SPECULAR bit) the Kr reflection, which is the dome's specular; Ks
/// plays no part. The environment lookup is bilinear between texel centres, wrapping in u
/// (longitude) and clamped in v. E(N) is clamped at 0.
fn shade_dome(s: &Setup, px: &Pixel) -> Vec3 {
    let c = s.color;
    let mut rgb = Vec3::ZERO;
    if s.has(Components::DIFFUSE) {
        let sh = s.sh.as_ref().expect("validated dome lights have an environment");
        let e = sh::irradiance_over_pi(sh, px.n);
        rgb += px.kd * px.ao * c * e * s.light.diffuse;
    }
    if s.has(Components::SPECULAR) {
        let env = s.light.environment.as_ref().expect("validated dome lights have an environment");
        let v = (s.camera - px.p).unit();
        let r = 2.0 * px.n.dot(v) * px.n - v; // reflect(-V, N)
        rgb += px.kr * c * env_lookup(env, r) * px.ao * s.light.specular;
    }
    rgb
}

/// `mix(shadowcolor, 1, m)`: the shadow colour where fully occluded, white where lit.
fn shadow_tint(s: &Setup, m: f32) -> Vec3 {
    let sc = Vec3::from_array(s.light.shadow.as_ref().map_or([0.0; 3], |sh| sh.shadowcolor));
    sc + (Vec3::ONE - sc) * m
}

/// smoothstep(e0, e1, x) = t^2 (3 - 2t), t = clamp((x - e0) / (e1 - e0), 0, 1).
/// Decision: a zero-width (or inverted) edge, e0 >= e1, is a hard step at e0 (0 below, 1 from e0
/// on): wedge, hedge, nearedge, faredge or softness 0 make hard edges. (GLSL leaves it undefined.)
#[allow(clippy::neg_cmp_op_on_partial_ord)] // !(e0 < e1) on purpose: NaN edges take the step
pub fn soft_step(e0: f32, e1: f32, x: f32) -> f32 {
    if !(e0 < e1) {
        return if x < e0 { 0.0 } else { 1.0 };
    }
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// z range: `smoothstep(cuton - nearedge, cuton, z) * (1 - smoothstep(cutoff, cutoff + faredge, z))`.
/// The z-range and distance-falloff factors (when on) applied to `atten`, in the kernel's
/// order: shared by point-like and rect lights.
fn range_and_falloff(s: &Setup, mut atten: f32, z: f32, dist: f32) -> f32 {
    if let (true, Some(r)) = (s.has(Components::ZRANGE), &s.light.zrange) {
        atten *= zrange(r.cuton, r.cutoff, r.nearedge, r.faredge, z);
    }
    if let (true, Some(f)) = (s.has(Components::FALLOFF), &s.light.falloff) {
        atten *= distance_falloff(dist, f.falloff, f.falloffdist, f.maxintensity, s.falloff_clamp);
    }
    atten
}

fn zrange(cuton: f32, cutoff: f32, nearedge: f32, faredge: f32, z: f32) -> f32 {
    soft_step(cuton - nearedge, cuton, z) * (1.0 - soft_step(cutoff, cutoff + faredge, z))
}

/// `((u)^re + (v)^re)^(1/re)` for u, v >= 0, as `m (1 + (min/m)^re)^(1/re)`, m = max(u, v): no
/// overflow or underflow for the large exponents of small roundness. 0 at the origin.
fn superellipse_norm(u: f32, v: f32, re: f32) -> f32 {
    let m = u.max(v);
    if m == 0.0 {
        return 0.0;
    }
    let k = u.min(v) / m;
    m * (1.0 + k.powf(re)).powf(1.0 / re)
}

/// Barzel's superellipse soft clip at (x, y) = (|p.x|, |p.y|): 0 inside the inner superellipse
/// (semi-axes a, b), 1 outside the outer one (A, B).
///
/// roundness 0: `1 - (1 - smoothstep(a, A, x)) (1 - smoothstep(b, B, y))`; otherwise with
/// `re = 2 / roundness`, `q = a b ((b x)^re + (a y)^re)^(-1/re)`,
/// `r = A B ((B x)^re + (A y)^re)^(-1/re)`: `smoothstep(q, r, 1)`.
/// Computed through the superellipse norms ki = norm(x/a, y/b, re) = 1/q and ko = norm(x/A, y/B)
/// = 1/r: `(1 - q) / (r - q) = ko (ki - 1) / (ki - ko)`, which is finite at the origin (clip 0
/// there) and for huge exponents. Where ki == ko (no soft edge in that direction) the clip is a
/// hard step at ki = 1.
#[allow(clippy::neg_cmp_op_on_partial_ord)] // !(ko < ki) on purpose, as in the kernel
pub fn superellipse_clip(x: f32, y: f32, a: f32, b: f32, big_a: f32, big_b: f32, roundness: f32) -> f32 {
    if roundness == 0.0 {
        return 1.0 - (1.0 - soft_step(a, big_a, x)) * (1.0 - soft_step(b, big_b, y));
    }
    let re = 2.0 / roundness;
    let ki = superellipse_norm(x / a, y / b, re);
    let ko = superellipse_norm(x / big_a, y / big_b, re);
    if !(ko < ki) {
        return if ki < 1.0 { 0.0 } else { 1.0 };
    }
    let t = (ko * (ki - 1.0) / (ki - ko)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// `r^e`, exactly for the usual integer exponents 0-3 (repeated products; the kernel does the
/// same instead of its several-ULP `pow`).
fn pow_falloff(r: f32, e: f32) -> f32 {
    match e {
        _ if e == 0.0 => 1.0,
        _ if e == 1.0 => r,
        _ if e == 2.0 => r * r,
        _ if e == 3.0 => r * r * r,
        _ => r.powf(e),
    }
}

/// Distance falloff (docs/lights.md): beyond falloffdist `(falloffdist / d)^falloff`; inside it
/// the uberlight's smooth clamp `m exp(s (d / falloffdist)^beta)` (`s = ln(1/m)`,
/// `beta = -falloff / s`) when `m = maxintensity > 1`, else `min(m, (falloffdist / d)^falloff)`.
/// At d = 0 the limits: m, or min(m, 1) with falloff 0.
pub fn distance_falloff(d: f32, falloff: f32, falloffdist: f32, m: f32, clamp_sb: [f32; 2]) -> f32 {
    if d == 0.0 {
        return if falloff == 0.0 { m.min(1.0) } else { m };
    }
    let r = pow_falloff(falloffdist / d, falloff);
    if d > falloffdist {
        return r;
    }
    if m > 1.0 {
        let [s, beta] = clamp_sb;
        // beta == 0 (falloff 0): (d / fd)^0 = 1, so m exp(s) = 1.
        let xb = if beta == 0.0 { 1.0 } else { (d / falloffdist).powf(beta) };
        return m * (s * xb).exp();
    }
    m.min(r)
}

/// Blockers: the segment from `p` along `dir` (t in (0, 1); (0, inf) when `unbounded`, for a
/// distant light) crosses each blocker's plane at most once; there, at blocker-plane coordinates
/// (u, v) = dot products with the unit axes, the blocker's superellipse clip multiplies (0
/// inside the blocker, 1 outside). Decision: a crossing exactly at an end (t = 0 or 1) or a
/// segment parallel to the plane does not block.
fn blocker_attenuation(s: &Setup, p: Vec3, dir: Vec3, unbounded: bool) -> f32 {
    let mut atten = 1.0f32;
    for (f, [w, h, wedge, hedge, roundness]) in &s.blockers {
        let denom = dir.dot(f.normal);
        if denom == 0.0 {
            continue;
        }
        let t = (f.center - p).dot(f.normal) / denom;
        if t > 0.0 && (unbounded || t < 1.0) {
            let rel = p + t * dir - f.center;
            let u = rel.dot(f.xaxis).abs();
            let v = rel.dot(f.yaxis).abs();
            atten *= superellipse_clip(u, v, *w, *h, w + wedge, h + hedge, *roundness);
        }
    }
    atten
}

/// Cookie: projected over the outer frustum [-A, A] x [-B, B]: `u = 0.5 + 0.5 p.x / A`,
/// `v = 0.5 - 0.5 p.y / B` (row 0 at the top), bilinear between texel centres, clamped at the
/// border, black outside [0, 1]^2.
fn cookie_lookup(cookie: &Image, p: [f32; 2], big_a: f32, big_b: f32) -> Vec3 {
    let u = 0.5 + 0.5 * p[0] / big_a;
    let v = 0.5 - 0.5 * p[1] / big_b;
    if !((0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v)) {
        return Vec3::ZERO;
    }
    bilinear(cookie, u, v, false)
}

/// Lat-long lookup of a world direction (+Y up): `u = 0.5 + atan2(x, -z) / (2 pi)`,
/// `v = acos(y) / pi`, the latter computed as `atan2(|(x, z)|, y) / pi` (equal for a unit
/// direction; accurate near the poles, and GPU atan is far more accurate than GPU acos).
fn env_lookup(env: &Image, d: Vec3) -> Vec3 {
    let u = 0.5 + d.x.atan2(-d.z) / (2.0 * PI);
    let v = (d.x * d.x + d.z * d.z).sqrt().atan2(d.y) / PI;
    bilinear(env, u, v, true)
}

/// Bilinear interpolation between texel centres (texel (i, j) centred at ((i + 0.5) / W,
/// (j + 0.5) / H)); v clamped at the border; u clamped too, or wrapped (one period) for `wrap_u`.
fn bilinear(im: &Image, u: f32, v: f32, wrap_u: bool) -> Vec3 {
    let (w, h) = (im.width as i32, im.height as i32);
    let x = u * im.width as f32 - 0.5;
    let y = v * im.height as f32 - 0.5;
    let (x0f, y0f) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0f, y - y0f);
    let (mut x0, mut y0) = (x0f as i32, y0f as i32);
    let (mut x1, mut y1) = (x0 + 1, y0 + 1);
    if wrap_u {
        if x0 < 0 {
            x0 += w;
        }
        if x1 >= w {
            x1 -= w;
        }
    }
    x0 = x0.clamp(0, w - 1);
    x1 = x1.clamp(0, w - 1);
    y0 = y0.clamp(0, h - 1);
    y1 = y1.clamp(0, h - 1);
    let t = |xi: i32, yi: i32| {
        let k = 3 * (yi as usize * im.width as usize + xi as usize);
        Vec3::new(im.rgb[k], im.rgb[k + 1], im.rgb[k + 2])
    };
    let (t00, t10, t01, t11) = (t(x0, y0), t(x1, y0), t(x0, y1), t(x1, y1));
    let top = t00 + fx * (t10 - t00);
    let bottom = t01 + fx * (t11 - t01);
    top + fy * (bottom - top)
}

/// GGX (Trowbridge-Reitz) with the height-correlated Smith visibility (Heitz 2014), times pi
/// (docs/lights.md "Specular"): `pi D Vis N.L` with `alpha = max(rough^2, 1e-3)`, `a2 = alpha^2`,
/// `D = a2 / (pi ((N.H)^2 (a2 - 1) + 1)^2)`,
/// `Vis = 0.5 / (N.L sqrt((N.V)^2 (1 - a2) + a2) + N.V sqrt((N.L)^2 (1 - a2) + a2))`;
/// 0 when N.L <= 0 or N.V <= 0. The caller multiplies by Ks (no Fresnel). `pi D` is computed as
/// `a2 / (...)^2`: the two pi cancel, in the kernel too.
pub fn ggx_specular(n: Vec3, l: Vec3, v: Vec3, rough: f32) -> f32 {
    let nl = n.dot(l);
    let nv = n.dot(v);
    if nl <= 0.0 || nv <= 0.0 {
        return 0.0;
    }
    let hv = (l + v).unit();
    let nh = n.dot(hv).max(0.0);
    let alpha = (rough * rough).max(1.0e-3);
    let a2 = alpha * alpha;
    let t = nh * nh * (a2 - 1.0) + 1.0;
    let pi_d = a2 / (t * t);
    let vis = 0.5 / (nl * (nv * nv * (1.0 - a2) + a2).sqrt() + nv * (nl * nl * (1.0 - a2) + a2).sqrt());
    pi_d * vis * nl
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn soft_step_edges() {
        assert_eq!(soft_step(0.0, 1.0, 0.5), 0.5);
        assert_eq!(soft_step(0.0, 1.0, -1.0), 0.0);
        assert_eq!(soft_step(0.0, 1.0, 2.0), 1.0);
        // Zero width: a hard step at e0.
        assert_eq!(soft_step(1.0, 1.0, 0.999), 0.0);
        assert_eq!(soft_step(1.0, 1.0, 1.0), 1.0);
    }

    #[test]
    fn superellipse_is_zero_inside_one_outside() {
        for roundness in [0.0, 0.3, 1.0, 1e-6] {
            assert_eq!(superellipse_clip(0.0, 0.0, 0.5, 0.4, 0.6, 0.5, roundness), 0.0);
            assert_eq!(superellipse_clip(0.1, 0.1, 0.5, 0.4, 0.6, 0.5, roundness), 0.0);
            assert_eq!(superellipse_clip(0.7, 0.0, 0.5, 0.4, 0.6, 0.5, roundness), 1.0);
            assert_eq!(superellipse_clip(0.0, 0.55, 0.5, 0.4, 0.6, 0.5, roundness), 1.0);
            let mid = superellipse_clip(0.55, 0.0, 0.5, 0.4, 0.6, 0.5, roundness);
            assert!(mid > 0.0 && mid < 1.0, "roundness {roundness}: {mid}");
        }
        // Barzel's formula directly, at a point between the ellipses (roundness 1, re = 2).
        let (x, y, a, b, aa, bb) = (0.42f32, 0.21f32, 0.4f32, 0.3f32, 0.6f32, 0.45f32);
        let q = a * b * ((b * x).powi(2) + (a * y).powi(2)).powf(-0.5);
        let r = aa * bb * ((bb * x).powi(2) + (aa * y).powi(2)).powf(-0.5);
        let t = ((1.0 - q) / (r - q)).clamp(0.0, 1.0);
        let barzel = t * t * (3.0 - 2.0 * t);
        let ours = superellipse_clip(x, y, a, b, aa, bb, 1.0);
        assert!((barzel - ours).abs() < 1e-5, "{barzel} vs {ours}");
    }

    #[test]
    fn falloff_branches() {
        // Beyond falloffdist: (fd / d)^falloff, exactly for integer exponents.
        assert_eq!(distance_falloff(4.0, 2.0, 1.0, 1.0, [0.0; 2]), 0.0625);
        // Inside, m <= 1: min(m, (fd/d)^falloff).
        assert_eq!(distance_falloff(0.5, 2.0, 1.0, 1.0, [0.0; 2]), 1.0);
        assert_eq!(distance_falloff(0.0, 2.0, 1.0, 0.5, [0.0; 2]), 0.5);
        // Smooth clamp: m at d = 0, 1 at d = falloffdist (continuous with the outer branch);
        // falloff 0 is no falloff, d = 0 included.
        let f = super::super::model::Falloff { falloff: 2.0, falloffdist: 2.0, maxintensity: 4.0 };
        let sb = falloff_clamp(&f);
        assert!((distance_falloff(0.0, 2.0, 2.0, 4.0, sb) - 4.0).abs() < 1e-6);
        assert!((distance_falloff(2.0, 2.0, 2.0, 4.0, sb) - 1.0).abs() < 1e-6);
        let inside = distance_falloff(1.0, 2.0, 2.0, 4.0, sb);
        assert!(inside > 1.0 && inside < 4.0);
        let f0 = super::super::model::Falloff { falloff: 0.0, falloffdist: 2.0, maxintensity: 4.0 };
        let sb0 = falloff_clamp(&f0);
        for d in [0.0, 1.0, 3.0] {
            assert!((distance_falloff(d, 0.0, 2.0, 4.0, sb0) - 1.0).abs() < 1e-6, "d {d}");
        }
    }

    /// GGX integrates to at most 1 over the hemisphere (energy conservation of the microfacet
    /// model without Fresnel; with pi folded in, the cosine-weighted mean over directions is <= 1).
    #[test]
    fn ggx_is_energy_conserving() {
        let n = Vec3::new(0.0, 0.0, 1.0);
        let v = Vec3::new(0.6, 0.0, 0.8);
        for rough in [0.3f32, 0.6, 1.0] {
            // Riemann sum of spec(L) dOmega / pi over the hemisphere (spec already has N.L).
            let (nt, np) = (400, 400);
            let mut sum = 0.0f64;
            for it in 0..nt {
                let theta = (it as f64 + 0.5) / nt as f64 * std::f64::consts::FRAC_PI_2;
                for ip in 0..np {
                    let phi = (ip as f64 + 0.5) / np as f64 * 2.0 * std::f64::consts::PI;
                    let l = Vec3::new((theta.sin() * phi.cos()) as f32, (theta.sin() * phi.sin()) as f32, theta.cos() as f32);
                    let d_omega = theta.sin() * (std::f64::consts::FRAC_PI_2 / nt as f64) * (2.0 * std::f64::consts::PI / np as f64);
                    sum += f64::from(ggx_specular(n, l, v, rough)) * d_omega;
                }
            }
            let albedo = sum / std::f64::consts::PI;
            // Single-scattering GGX loses energy as roughness grows (about 0.35 at alpha = 1,
            // Kulla & Conty 2017); never more than 1 comes out.
            assert!(albedo > 0.3 && albedo <= 1.001, "rough {rough}: directional albedo {albedo}");
            if rough < 0.5 {
                assert!(albedo > 0.85, "rough {rough}: directional albedo {albedo}");
            }
        }
    }
}
