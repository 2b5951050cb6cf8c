//! The GLSL kernels of `compute/kernels`, compiled to SPIR-V by CMake and embedded by
//! `build.rs`: one [`Spirv`](crate::Spirv) constant per `.comp` file, in modules that mirror
//! the folders (`display.comp` -> [`DISPLAY`], `tests/spec_scale.comp` -> `tests::SPEC_SCALE`).
//! `ALL` in each module lists that folder's kernels.

include!(concat!(env!("OUT_DIR"), "/kernels.rs"));
