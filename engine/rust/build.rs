//! Links the C++ engine's shared library (built by CMake as librelit_engine.so).
//! CMake passes its location in RELIT_ENGINE_LIB_DIR; dependents get it back as
//! DEP_RELIT_ENGINE_LIB_DIR to set their run-time search path.
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-env-changed=RELIT_ENGINE_LIB_DIR");
    let dir = match std::env::var("RELIT_ENGINE_LIB_DIR") {
        Ok(d) if !d.is_empty() => PathBuf::from(d),
        _ => panic!(
            "RELIT_ENGINE_LIB_DIR is not set: build relit through CMake \
             (cmake -S . -B build && cmake --build build), which builds the C++ engine first \
             and points cargo at build/lib"
        ),
    };
    let lib = dir.join("librelit_engine.so");
    if !lib.exists() {
        panic!("{} does not exist: build the `relit_engine` CMake target first", lib.display());
    }
    println!("cargo:rerun-if-changed={}", lib.display());
    println!("cargo:rustc-link-search=native={}", dir.display());
    println!("cargo:rustc-link-lib=dylib=relit_engine");
    // This crate's own tests find the library at run time through its absolute path.
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    println!("cargo:lib_dir={}", dir.display());
}
