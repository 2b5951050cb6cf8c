//! The light kernel compiled at run time (glslang as a library, relit_engine::compile_glsl) from
//! the sources embedded in the crate: the same SPIR-V the build makes, word for word, and the
//! library of includes complete. (server/tests/golden.rs renders every golden case both ways.)
use relit_compute::kernels;

#[test]
fn the_uberlight_compiled_at_run_time_is_the_build_s_spirv() {
    let t = std::time::Instant::now();
    let words = relit_engine::compile_glsl("light.comp", kernels::source::LIGHT, kernels::source::LIBRARY).unwrap();
    println!("light.comp compiled in {:.0} ms", t.elapsed().as_secs_f64() * 1e3);
    let built = kernels::LIGHT.words().unwrap();
    let first = words.iter().zip(&built).position(|(a, b)| a != b);
    assert_eq!((words.len(), first), (built.len(), None), "run-time {} words, build {} words", words.len(), built.len());
}

#[test]
fn the_library_holds_every_glsl_file_of_the_kernels() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("kernels");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".glsl"))
        .collect();
    on_disk.sort();
    let listed: Vec<&str> = kernels::source::LIBRARY.iter().map(|(n, _)| *n).collect();
    assert_eq!(on_disk, listed);
    for (name, text) in kernels::source::LIBRARY {
        assert_eq!(*text, std::fs::read_to_string(dir.join(name)).unwrap(), "{name} is embedded as it is on disk");
    }
}
