//! The relit binary loads librelit_engine.so from ../lib beside itself once CMake has copied it
//! to build/bin, and from the build tree's library directory when run from cargo's target dir.
fn main() {
    println!("cargo:rustc-link-arg-bins=-Wl,-rpath,$ORIGIN/../lib");
    if let Ok(dir) = std::env::var("DEP_RELIT_ENGINE_LIB_DIR") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
