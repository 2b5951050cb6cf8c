//! The engine's cache (read from OpenEXR by the C++ engine) as the compute side's `CacheData`.
use relit_compute::light::CacheData;
use relit_engine::Cache;

use crate::{Error, Result};

/// Copies every channel the light kernels read, per slot (a fragment cache's fragments too). Refuses a cache without camera matrices: the
/// specular term needs the camera position.
pub fn cache_data(cache: &Cache) -> Result<CacheData> {
    let header = cache.header();
    if !header.has_camera {
        return Err(Error::Session("the cache has no camera (worldToCamera): relighting needs the camera position for specular".into()));
    }
    // The engine refuses a non-finite camera, and non-finite P, N or Z where A > 0; the copy
    // below changes no value, so the kernels see exactly what the reader checked.
    if !header.camera_position.iter().all(|v| v.is_finite()) {
        return Err(Error::Session(format!("the cache's camera position {:?} is not finite", header.camera_position)));
    }
    // Every slot (relit.h): the pixels' front surfaces, then a fragment cache's further
    // fragments with their links; A is each slot's weight.
    let plane = |n: &str| cache.slot_plane(n).map(|p| p.to_vec());
    let three = |a: &str, b: &str, c: &str| -> Result<[Vec<f32>; 3]> { Ok([plane(a)?, plane(b)?, plane(c)?]) };
    let data = CacheData {
        width: cache.width(),
        height: cache.height(),
        camera_position: header.camera_position,
        p: three("P.X", "P.Y", "P.Z")?,
        n: three("N.X", "N.Y", "N.Z")?,
        kd: three("Kd.R", "Kd.G", "Kd.B")?,
        ks: three("Ks.R", "Ks.G", "Ks.B")?,
        kr: three("Kr.R", "Kr.G", "Kr.B")?,
        ke: three("Ke.R", "Ke.G", "Ke.B")?,
        rough: plane("rough")?,
        ao: plane("ao")?,
        a: plane("A")?,
        z: plane("Z")?,
        ids: cache.slot_ids().to_vec(),
        next: cache.slot_next().map(|n| n.to_vec()).unwrap_or_default(),
        object_names: cache.object_names(),
    };
    data.check().map_err(Error::Session)?;
    Ok(data)
}
