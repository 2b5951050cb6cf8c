//! Ray-traced shadow masks for a rig's shadowed lights, from the scene the cache was baked from
//! (or a stand-in given explicitly), computed on the CPU with Embree and handed to the scheduler.
//! Synchronous for now: the asynchronous, progressive worker pool is the next step of the
//! shadows issue.
use std::time::Instant;

use relit_compute::light::{Light, LightType, Rig};
use relit_engine::{Cache, Scene, ShadowLight, ShadowTracer};

use crate::exit::{CliError, CliResult};

/// Samples per pixel for a soft (area) shadow; hard shadows take one.
pub const AREA_SAMPLES: u32 = 64;

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn normalize(a: [f32; 3]) -> [f32; 3] {
    let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}

/// How the tracer sees a light (docs/lights.md "Light space"), and how many samples it needs.
pub fn shadow_light(light: &Light) -> Option<(ShadowLight, u32)> {
    light.shadow.as_ref()?;
    let z = normalize(sub(light.aim, light.position));
    Some(match light.kind {
        LightType::Spot | LightType::Omni => (ShadowLight::Point { position: light.position, radius: 0.0 }, 1),
        LightType::Distant => (ShadowLight::Distant { direction: z, angle: 0.0 }, 1),
        LightType::Rect => {
            let x = normalize(cross(z, light.up));
            let y = cross(x, z);
            (ShadowLight::Rect { position: light.position, axis_x: x, axis_y: y, size: light.area_size }, AREA_SAMPLES)
        }
        LightType::Dome => return None,
    })
}

/// Loads the shadow geometry: `stand_in` if given, else the scene recorded in the cache.
pub fn load_geometry(cache: &Cache, stand_in: Option<&str>) -> CliResult<Option<ShadowTracer>> {
    let spec = match stand_in {
        Some(s) => s.to_string(),
        None => cache.scene(),
    };
    if spec.is_empty() {
        eprintln!("relit: warning: the cache does not say what scene it was baked from; shadows are off (give --shadow-geometry)");
        return Ok(None);
    }
    let scene = Scene::load(&spec).map_err(|e| CliError::input(format!("shadow geometry: {e}")))?;
    Ok(Some(ShadowTracer::new(&scene)?))
}

/// Masks (1 = lit) for every light with a shadow, in rig order; None for the others.
pub fn masks(tracer: &ShadowTracer, cache: &Cache, rig: &Rig) -> CliResult<(Vec<Option<Vec<f32>>>, f64)> {
    let n = cache.width() as usize * cache.height() as usize;
    let t = Instant::now();
    let mut out = Vec::with_capacity(rig.lights.len());
    for light in &rig.lights {
        out.push(match shadow_light(light) {
            Some((sl, samples)) => {
                let mut visible = vec![0.0f32; n];
                tracer.accumulate(cache, &sl, &[], 0, samples, &mut visible)?;
                let inv = 1.0 / samples as f32;
                Some(visible.into_iter().map(|v| v * inv).collect())
            }
            None => None,
        });
    }
    Ok((out, t.elapsed().as_secs_f64()))
}
