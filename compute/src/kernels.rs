//! The GLSL kernels of `compute/kernels`, compiled to SPIR-V by CMake and embedded by
//! `build.rs`: one [`Spirv`](crate::Spirv) constant per `.comp` file, in modules that mirror
//! the folders (`display.comp` -> [`DISPLAY`], `tests/spec_scale.comp` -> `tests::SPEC_SCALE`).
//! `ALL` in each module lists that folder's kernels.

include!(concat!(env!("OUT_DIR"), "/kernels.rs"));

/// The sources of the light kernel and of the GLSL files it includes (`compute/kernels`), for
/// compiling it at run time (light shaders, issue 16): `#include "name"` resolves to these.
pub mod source {
    /// `light.comp`, the built-in uberlight.
    pub const LIGHT: &str = include_str!("../kernels/light.comp");

    /// Every `.glsl` file of `compute/kernels` by name (a test checks none is missing).
    pub const LIBRARY: &[(&str, &str)] = &[
        ("brdf.glsl", include_str!("../kernels/brdf.glsl")),
        ("display_common.glsl", include_str!("../kernels/display_common.glsl")),
        ("display_store.glsl", include_str!("../kernels/display_store.glsl")),
        ("light_main.glsl", include_str!("../kernels/light_main.glsl")),
        ("light_params.glsl", include_str!("../kernels/light_params.glsl")),
        ("noise.glsl", include_str!("../kernels/noise.glsl")),
        ("relit_shader.glsl", include_str!("../kernels/relit_shader.glsl")),
        ("uberlight.glsl", include_str!("../kernels/uberlight.glsl")),
    ];
}
