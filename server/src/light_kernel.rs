//! Which light kernel the process renders with: the build's SPIR-V, or (`RELIT_LIGHT_KERNEL=source`)
//! the uberlight compiled from its GLSL source when the process starts, with glslang linked in
//! (`relit_engine::compile_glsl`), the path a studio's light shaders take (issue 16). The two
//! are the same SPIR-V (compute/tests/runtime_kernels.rs) and render the same bits
//! (server/tests/golden.rs).

use relit_compute::kernels::source;
use relit_compute::light::gpu;
use relit_compute::Spirv;

/// The module name of the uberlight compiled at run time (pipelines and messages name it).
pub const RUNTIME_NAME: &str = "light.comp (compiled at run time)";

/// Reads `RELIT_LIGHT_KERNEL`: unset or `built-in` keeps the build's kernel; `source` compiles
/// `light.comp` now and renders every light with it. Anything else, or a compile failure, is an
/// error that names the variable (or the file and line glslang refused).
pub fn from_env() -> Result<(), String> {
    match std::env::var("RELIT_LIGHT_KERNEL").as_deref() {
        Err(_) | Ok("") | Ok("built-in") => Ok(()),
        Ok("source") => compile_uberlight(),
        Ok(other) => Err(format!("RELIT_LIGHT_KERNEL={other:?}: expected `built-in` or `source`")),
    }
}

/// Compiles the uberlight from the sources embedded in relit-compute and makes it this
/// process's light kernel.
pub fn compile_uberlight() -> Result<(), String> {
    let t = std::time::Instant::now();
    let words = relit_engine::compile_glsl("light.comp", source::LIGHT, source::LIBRARY).map_err(|e| e.to_string())?;
    let spirv = Spirv::runtime(RUNTIME_NAME, &words).map_err(|e| e.to_string())?;
    gpu::use_light_kernel(spirv).map_err(|e| e.to_string())?;
    tracing::info!(words = words.len(), ms = t.elapsed().as_secs_f64() * 1e3, "light kernel compiled from source");
    Ok(())
}
