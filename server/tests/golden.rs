//! Golden images (tests/golden/*/case.json): bake, render on lavapipe through the real `relit`
//! binary, compare with the committed reference under the case's stated thresholds. A missing
//! reference fails; references are rewritten only by scripts/regen_golden.sh.
use std::path::{Path, PathBuf};
use std::process::Command;

fn relit(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_relit")).args(args).output().expect("run relit");
    assert!(
        o.status.success(),
        "relit {} failed:\n{}{}",
        args.join(" "),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn read_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba, "{}: expected RGBA8", path.display());
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn cases_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/golden")
}

fn field<'a>(case: &'a serde_json::Value, name: &str, dir: &Path) -> &'a serde_json::Value {
    case.get(name).unwrap_or_else(|| panic!("{}/case.json: no \"{name}\"", dir.display()))
}

fn run_case(dir: &Path, write: bool) {
    let text = std::fs::read_to_string(dir.join("case.json")).unwrap();
    let case: serde_json::Value = serde_json::from_str(&text).unwrap();
    let bake = field(&case, "bake", dir);
    let tmp = std::env::temp_dir().join(format!("relit-golden-{}-{}", dir.file_name().unwrap().to_string_lossy(), std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let cache = tmp.join("cache.exr");
    let out = tmp.join("frame.png");
    let s = |v: &serde_json::Value| v.as_str().map(str::to_string).unwrap_or_else(|| v.to_string());
    relit(&[
        "bake", "--quiet", "--scene", &s(&bake["scene"]), "--res", &s(&bake["res"]), "--spp", &s(&bake["spp"]),
        "--ao-samples", &s(&bake["ao_samples"]), "--out", cache.to_str().unwrap(),
    ]);
    let rig = dir.join(s(field(&case, "rig", dir)));
    relit(&[
        "render", "--cache", cache.to_str().unwrap(), "--rig", rig.to_str().unwrap(), "--out", out.to_str().unwrap(),
        "--exposure", &s(field(&case, "exposure", dir)),
    ]);
    let reference = dir.join(s(field(&case, "reference", dir)));
    if write {
        std::fs::copy(&out, &reference).unwrap();
        eprintln!("wrote {}", reference.display());
    }
    assert!(
        reference.is_file(),
        "{}: missing reference {} (regenerate on purpose with scripts/regen_golden.sh)",
        dir.display(),
        reference.display()
    );
    let (w, h, got) = read_png(&out);
    let (rw, rh, want) = read_png(&reference);
    assert_eq!((w, h), (rw, rh), "{}: size differs from the reference", dir.display());
    let max_allowed = field(&case, "max_abs_difference", dir).as_u64().unwrap() as u8;
    let frac_allowed = field(&case, "max_fraction_over_1", dir).as_f64().unwrap();
    let mut max = 0u8;
    let mut over = 0usize;
    for (px_got, px_want) in got.chunks(4).zip(want.chunks(4)) {
        let d = px_got.iter().zip(px_want).map(|(a, b)| a.abs_diff(*b)).max().unwrap();
        max = max.max(d);
        over += (d > 1) as usize;
    }
    let frac = over as f64 / (w * h) as f64;
    // A frame that is all black would match a black reference: require real content.
    let lit = got.chunks(4).filter(|p| p[0] > 16 || p[1] > 16 || p[2] > 16).count();
    assert!(lit > (w * h / 4) as usize, "{}: only {lit} lit pixels", dir.display());
    assert!(
        max <= max_allowed && frac <= frac_allowed,
        "{}: max difference {max} (allowed {max_allowed}), {:.3}% of pixels over 1 LSB (allowed {:.3}%); \
         the new frame is {} — look at it, and regenerate with scripts/regen_golden.sh only if it is right",
        dir.display(),
        100.0 * frac,
        100.0 * frac_allowed,
        out.display()
    );
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn golden_images_match_their_references() {
    let write = std::env::var("RELIT_GOLDEN_WRITE").ok();
    let mut n = 0;
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(cases_dir()).unwrap().map(|e| e.unwrap().path()).filter(|p| p.join("case.json").is_file()).collect();
    dirs.sort();
    for dir in dirs {
        let name = dir.file_name().unwrap().to_string_lossy().to_string();
        let w = write.as_deref().is_some_and(|w| w == "all" || w.split_whitespace().any(|c| c == name));
        run_case(&dir, w);
        n += 1;
    }
    assert!(n > 0, "no golden cases under {}", cases_dir().display());
}

#[test]
#[should_panic(expected = "missing reference")]
fn a_missing_reference_fails_and_is_not_written() {
    let dir = std::env::temp_dir().join(format!("relit-golden-missing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rig = cases_dir().join("../../examples/rigs/demo.json");
    let case = serde_json::json!({
        "bake": {"scene": "demo", "res": "24x10", "spp": 1, "ao_samples": 0},
        "rig": rig.to_str().unwrap(), "exposure": 0.0, "reference": "reference.png",
        "max_abs_difference": 2, "max_fraction_over_1": 0.005
    });
    std::fs::write(dir.join("case.json"), case.to_string()).unwrap();
    let result = std::panic::catch_unwind(|| run_case(&dir, false));
    let written = dir.join("reference.png").exists();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!written, "the test wrote a reference by itself");
    if let Err(e) = result {
        std::panic::resume_unwind(e);
    }
}
