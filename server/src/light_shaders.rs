//! Light shaders a studio writes (docs/light-shaders.md): read from a file, declarations checked,
//! compiled to SPIR-V at run time with glslang linked in (`relit_engine::compile_glsl_bounded`,
//! every loop bounded) and kept by (name, text), so a rig loaded again, another session's rig or
//! a delta of a shader light compiles nothing. A shader that fails to compile is never cached:
//! fixing the file and loading it again compiles it again.

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex, PoisonError};

use relit_compute::shader::{ShaderDecl, ShaderKernel};

/// Largest light shader file read (its text is kept with the kernel).
pub const MAX_SHADER_BYTES: u64 = 1 << 20;

/// Most compiled shaders kept; past it the cache starts again (a kernel in use stays alive in
/// the lights that hold it).
const KEPT: usize = 256;

type Compiled = Mutex<HashMap<(String, String), Arc<ShaderKernel>>>;

fn compiled() -> &'static Compiled {
    static COMPILED: std::sync::OnceLock<Compiled> = std::sync::OnceLock::new();
    COMPILED.get_or_init(Default::default)
}

/// Reads the light shader at `path` and compiles it; messages name it `name` (the path as the rig
/// or the request gave it). Refusals: `name: cannot read ...`, or `name:LINE: message` lines (the
/// declarations' and glslang's).
pub fn load(path: &Path, name: &str) -> Result<Arc<ShaderKernel>, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("{name}: cannot read: {e}"))?;
    if !meta.is_file() {
        return Err(format!("{name}: not a file"));
    }
    if meta.len() > MAX_SHADER_BYTES {
        return Err(format!("{name}: {} bytes; a light shader is at most {MAX_SHADER_BYTES}", meta.len()));
    }
    let bytes = std::fs::read(path).map_err(|e| format!("{name}: cannot read: {e}"))?;
    let text = String::from_utf8(bytes)
        .map_err(|e| format!("{name}: not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()))?;
    compile(name, &text)
}

/// Compiles light shader `text` called `name` (or gives the kernel compiled from the same name
/// and text before).
pub fn compile(name: &str, text: &str) -> Result<Arc<ShaderKernel>, String> {
    let key = (name.to_string(), text.to_string());
    if let Some(k) = compiled().lock().unwrap_or_else(PoisonError::into_inner).get(&key) {
        return Ok(k.clone());
    }
    let t = std::time::Instant::now();
    let decl = ShaderDecl::parse(name, text).map_err(|e| e.to_string())?;
    let kernel = ShaderKernel::compile(decl, |file, source, library, loops| {
        relit_engine::compile_glsl_bounded(file, source, library, Some(loops)).map_err(|e| e.to_string())
    })?;
    tracing::info!(shader = name, ms = t.elapsed().as_secs_f64() * 1e3, "light shader compiled");
    let kernel = Arc::new(kernel);
    let mut kept = compiled().lock().unwrap_or_else(PoisonError::into_inner);
    if kept.len() >= KEPT {
        kept.clear();
    }
    kept.insert(key, kernel.clone());
    Ok(kernel)
}
