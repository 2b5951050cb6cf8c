//! Run-time search path for librelit_engine.so (see server/build.rs).
fn main() {
    if let Ok(dir) = std::env::var("DEP_RELIT_ENGINE_LIB_DIR") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
