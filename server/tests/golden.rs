//! Golden images (tests/golden/*/case.json): bake, render on lavapipe through the real `relit`
//! binary, compare with the committed reference through `relit diff` under the case's stated
//! thresholds (the comparison the nightly image diffs use). A missing reference fails;
//! references are rewritten only when RELIT_GOLDEN_WRITE names the case (or is `all`), which
//! is what scripts/regen_golden.sh sets.
//!
//! This target has `test = false` (server/Cargo.toml): `cargo test --workspace` leaves it out
//! and ctest runs it on its own under the label `golden` (cmake/cargo.cmake). Run it with
//! `cargo test --release -p relit --test golden`.
//!
//! Each distinct bake spec is baked once per run into a temporary folder shared by the tests
//! running at the same time (`Bakes`), and removed when the last of them is done.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Arc, Mutex, OnceLock, Weak};

use serde_json::Value;

fn relit_output(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_relit")).args(args).output().expect("run relit")
}

fn relit(args: &[&str]) {
    let o = relit_output(args);
    assert!(
        o.status.success(),
        "relit {} failed:\n{}{}",
        args.join(" "),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The cases: tests/golden, or RELIT_GOLDEN_CASES (scripts/nightly.sh's own test points it at a
/// folder with a deliberately broken case).
fn cases_dir() -> PathBuf {
    let dir = std::env::var_os("RELIT_GOLDEN_CASES")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/golden"));
    dir.canonicalize().unwrap_or(dir)
}

/// Where the nightly report goes (RELIT_GOLDEN_REPORT, set by scripts/nightly.sh): each
/// comparison's `relit diff --json` report in report.json, and for each failing one its frame,
/// reference and heat map in a folder named after the case.
fn report_dir() -> Option<PathBuf> {
    std::env::var_os("RELIT_GOLDEN_REPORT").map(PathBuf::from)
}

/// The comparisons of this run, for report.json.
static REPORT: Mutex<Vec<Value>> = Mutex::new(Vec::new());

fn record(case: &Case, thresholds: &Thresholds, reference: &Path, frame: &Path, heat: &Path) {
    let Some(dir) = report_dir() else { return };
    let mut args: Vec<String> = vec!["diff".into(), path_str(reference).into(), path_str(frame).into(), "--json".into()];
    args.extend(thresholds.args());
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = relit_output(&refs);
    let report: Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("relit diff --json: {e}"));
    let kind = if frame.extension().is_some_and(|e| e == "exr") { "exr" } else { "png" };
    let mut entry = serde_json::json!({"case": case.name, "kind": kind, "command": format!("relit {}", args.join(" ")),
                                       "verdict": report["verdict"], "exit_code": report["exit_code"], "diff": report});
    if report["verdict"] != "PASS" {
        let keep = dir.join(&case.name);
        std::fs::create_dir_all(&keep).unwrap();
        let ext = if kind == "exr" { "exr" } else { "png" };
        for (key, from, name) in [
            ("frame_file", frame, format!("frame.{ext}")),
            ("reference_file", reference, format!("reference.{ext}")),
            ("heat_file", heat, format!("heat_{kind}.png")),
        ] {
            std::fs::copy(from, keep.join(&name)).unwrap_or_else(|e| panic!("{}: {e}", from.display()));
            entry[key] = Value::String(path_str(&keep.join(&name)).into());
        }
    }
    REPORT.lock().unwrap_or_else(|e| e.into_inner()).push(entry);
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// A folder of its own under the system temp dir (pid plus a per-process counter: tests run in
/// parallel threads, and several runs may share the machine).
fn fresh_temp_dir(what: &str) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("relit-golden-{}-{n}-{what}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// idiff's thresholds as `relit diff` takes them (docs/diff.md), in the units of the stored
/// values: 8-bit samples / 255 for PNG references (1 LSB = 0.0039), linear values for EXR ones.
struct Thresholds {
    fail: f64,
    failrelative: f64,
    failpercent: f64,
    hardfail: f64,
    warn: f64,
    warnrelative: f64,
    warnpercent: f64,
}

impl Thresholds {
    fn args(&self) -> Vec<String> {
        let mut a = Vec::new();
        for (flag, v) in [
            ("--fail", self.fail),
            ("--failrelative", self.failrelative),
            ("--failpercent", self.failpercent),
            ("--hardfail", self.hardfail),
            ("--warn", self.warn),
            ("--warnrelative", self.warnrelative),
            ("--warnpercent", self.warnpercent),
        ] {
            a.push(flag.to_string());
            a.push(v.to_string());
        }
        a
    }
}

/// One tests/golden/<name>/case.json, read and checked.
struct Case {
    name: String,
    dir: PathBuf,
    bake: Bake,
    rig: PathBuf,
    exposure: f64,
    reference: PathBuf,
    thresholds: Thresholds,
    /// A half-float linear EXR reference with its own thresholds, for what the 8-bit PNG cannot
    /// guard: values above 1 (highlights, emitters) and below 1/255.
    exr: Option<ExrReference>,
    /// Changes that each take out one component the case covers; each must fail the case.
    covers: Vec<Cover>,
}

struct ExrReference {
    reference: PathBuf,
    thresholds: Thresholds,
}

#[derive(Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Bake {
    scene: String,
    res: String,
    spp: u64,
    ao_samples: u64,
}

struct Cover {
    what: String,
    light: String,
    /// Fields to set on the light; `null` removes the field.
    set: serde_json::Map<String, Value>,
}

impl Case {
    fn load(dir: &Path) -> Case {
        let file = dir.join("case.json");
        let text = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let case: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let field = |name: &str| case.get(name).unwrap_or_else(|| panic!("{}: no \"{name}\"", file.display()));
        let num = |v: &Value, name: &str| v.as_f64().unwrap_or_else(|| panic!("{}: \"{name}\" is not a number", file.display()));
        let text_of =
            |v: &Value, name: &str| v.as_str().unwrap_or_else(|| panic!("{}: \"{name}\" is not a string", file.display())).to_string();
        let b = field("bake");
        let bake = Bake {
            scene: text_of(&b["scene"], "bake.scene"),
            res: text_of(&b["res"], "bake.res"),
            spp: num(&b["spp"], "bake.spp") as u64,
            ao_samples: num(&b["ao_samples"], "bake.ao_samples") as u64,
        };
        let thresholds_of = |t: &Value, at: &str| Thresholds {
            fail: num(&t["fail"], &format!("{at}.fail")),
            failrelative: t.get("failrelative").map_or(0.0, |v| num(v, &format!("{at}.failrelative"))),
            failpercent: num(&t["failpercent"], &format!("{at}.failpercent")),
            hardfail: num(&t["hardfail"], &format!("{at}.hardfail")),
            warn: num(&t["warn"], &format!("{at}.warn")),
            warnrelative: t.get("warnrelative").map_or(0.0, |v| num(v, &format!("{at}.warnrelative"))),
            warnpercent: num(&t["warnpercent"], &format!("{at}.warnpercent")),
        };
        let thresholds = thresholds_of(field("thresholds"), "thresholds");
        let why_given = |v: Option<&Value>| v.and_then(Value::as_str).is_some_and(|w| !w.is_empty());
        assert!(why_given(case.get("why")), "{}: \"why\" must say why the thresholds are that size", file.display());
        let exr = case.get("exr").map(|e| {
            assert!(why_given(e.get("why")), "{}: exr.\"why\" must say why its thresholds are that size", file.display());
            ExrReference {
                reference: dir.join(text_of(&e["reference"], "exr.reference")),
                thresholds: thresholds_of(&e["thresholds"], "exr.thresholds"),
            }
        });
        let covers = case
            .get("covers")
            .map(|c| {
                c.as_array()
                    .unwrap_or_else(|| panic!("{}: \"covers\" is not an array", file.display()))
                    .iter()
                    .map(|c| Cover {
                        what: text_of(&c["what"], "covers[].what"),
                        light: text_of(&c["light"], "covers[].light"),
                        set: c["set"].as_object().cloned().unwrap_or_else(|| panic!("{}: covers[].set", file.display())),
                    })
                    .collect()
            })
            .unwrap_or_default();
        Case {
            name: dir.file_name().unwrap().to_string_lossy().to_string(),
            dir: dir.to_path_buf(),
            bake,
            rig: dir.join(text_of(field("rig"), "rig")),
            exposure: num(field("exposure"), "exposure"),
            reference: dir.join(text_of(field("reference"), "reference")),
            thresholds,
            exr,
            covers,
        }
    }

    fn all() -> Vec<Case> {
        let mut dirs: Vec<PathBuf> =
            std::fs::read_dir(cases_dir()).unwrap().map(|e| e.unwrap().path()).filter(|p| p.join("case.json").is_file()).collect();
        dirs.sort();
        let cases: Vec<Case> = dirs.iter().map(|d| Case::load(d)).collect();
        assert!(!cases.is_empty(), "no golden cases under {}", cases_dir().display());
        cases
    }

    fn render(&self, cache: &Path, rig: &Path, out: &Path) {
        let half = out.extension().is_some_and(|e| e == "exr");
        relit(
            &[
                &[
                    "render",
                    "--cache",
                    path_str(cache),
                    "--rig",
                    path_str(rig),
                    "--out",
                    path_str(out),
                    "--exposure",
                    &self.exposure.to_string(),
                ][..],
                if half { &["--half"][..] } else { &[] },
            ]
            .concat(),
        );
    }
}

/// The caches of this run, one per distinct bake spec, in a temporary folder that goes when the
/// last test holding it is done.
struct Bakes {
    dir: PathBuf,
    caches: Mutex<BTreeMap<Bake, PathBuf>>,
}

impl Bakes {
    fn shared() -> Arc<Bakes> {
        static SHARED: OnceLock<Mutex<Weak<Bakes>>> = OnceLock::new();
        let mut slot = SHARED.get_or_init(|| Mutex::new(Weak::new())).lock().unwrap();
        if let Some(b) = slot.upgrade() {
            return b;
        }
        let b = Arc::new(Bakes { dir: fresh_temp_dir("bakes"), caches: Mutex::new(BTreeMap::new()) });
        *slot = Arc::downgrade(&b);
        b
    }

    /// The cache for `bake`, baking it on first use (under the lock: two tests asking for the
    /// same spec at once bake it once).
    fn cache(&self, bake: &Bake) -> PathBuf {
        let mut caches = self.caches.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = caches.get(bake) {
            return p.clone();
        }
        let path = self.dir.join(format!("cache{}.exr", caches.len()));
        relit(&[
            "bake",
            "--quiet",
            "--scene",
            &bake.scene,
            "--res",
            &bake.res,
            "--spp",
            &bake.spp.to_string(),
            "--ao-samples",
            &bake.ao_samples.to_string(),
            "--out",
            path_str(&path),
        ]);
        caches.insert(bake.clone(), path.clone());
        path
    }
}

impl Drop for Bakes {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

enum Diff {
    Pass,
    Warning(String),
    Failure(String),
}

/// `relit diff reference frame` under the case's thresholds, writing the heat map to `heat`.
fn diff(thresholds: &Thresholds, reference: &Path, frame: &Path, heat: &Path) -> Diff {
    let mut args: Vec<String> = vec!["diff".into(), path_str(reference).into(), path_str(frame).into()];
    args.extend(thresholds.args());
    args.extend(["--heatmap".to_string(), path_str(heat).to_string()]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = relit_output(&refs);
    let report = format!("relit {}\n{}{}", args.join(" "), String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    match o.status.code() {
        Some(0) => Diff::Pass,
        Some(1) => Diff::Warning(report),
        _ => Diff::Failure(report),
    }
}

/// Whether the frame has real content: a black frame would match a black reference.
fn assert_lit(case: &Case, frame: &Path) {
    let img = relit_server::diff::load(frame).unwrap();
    let nc = img.channels.len();
    let lit = img.values.chunks(nc).filter(|p| p[..3].iter().any(|&v| v > 16.0 / 255.0)).count();
    let n = (img.width * img.height) as usize;
    assert!(lit > n / 4, "{}: only {lit} of {n} pixels are lit", case.name);
}

/// A failed case: why, and the folder kept for a look (the new frame and the heat map).
struct Failed {
    message: String,
    kept: PathBuf,
}

/// `frame` against `reference` under `thresholds`: Err with the report, the frame and the heat map.
fn compare_frame(case: &Case, thresholds: &Thresholds, reference: &Path, frame: &Path, heat: &Path) -> Result<(), String> {
    let verdict = diff(thresholds, reference, frame, heat);
    record(case, thresholds, reference, frame, heat);
    match verdict {
        Diff::Pass => Ok(()),
        Diff::Warning(report) => {
            eprintln!("{}: within the failure thresholds, over the warning ones:\n{report}", case.name);
            Ok(())
        }
        Diff::Failure(report) => Err(format!(
            "{}: the frame differs from its reference beyond the thresholds:\n{report}\
             new frame: {}\nheat map:  {}\n\
             look at both; regenerate with scripts/regen_golden.sh {} only if the new frame is right",
            case.name,
            frame.display(),
            heat.display(),
            case.name
        )),
    }
}

/// Renders the case and compares it with its reference (and its EXR reference, if it has one).
fn check_case(case: &Case, bakes: &Bakes, write: bool) -> Result<(), Failed> {
    let cache = bakes.cache(&case.bake);
    let tmp = fresh_temp_dir(&case.name);
    let fail = |message: String| Err(Failed { message, kept: tmp.clone() });
    let frame = tmp.join("frame.png");
    case.render(&cache, &case.rig, &frame);
    assert_lit(case, &frame);
    if write {
        // Atomically: a test reading the reference meanwhile sees the old or the new one.
        let part = case.dir.join(".reference.png.part");
        std::fs::copy(&frame, &part).unwrap();
        std::fs::rename(&part, &case.reference).unwrap();
        eprintln!("wrote {}", case.reference.display());
    }
    if !case.reference.is_file() {
        return fail(format!(
            "{}: missing reference {} (look at {}, then regenerate on purpose with scripts/regen_golden.sh {})",
            case.name,
            case.reference.display(),
            frame.display(),
            case.name
        ));
    }
    // Both references are compared even when the first fails, so the report has both.
    let mut failures: Vec<String> =
        compare_frame(case, &case.thresholds, &case.reference, &frame, &tmp.join("heat.png")).err().into_iter().collect();
    if let Some(exr) = &case.exr {
        let frame = tmp.join("frame.exr");
        case.render(&cache, &case.rig, &frame);
        if write {
            let part = case.dir.join(".reference.exr.part");
            std::fs::copy(&frame, &part).unwrap();
            std::fs::rename(&part, &exr.reference).unwrap();
            eprintln!("wrote {}", exr.reference.display());
        }
        if !exr.reference.is_file() {
            return fail(format!(
                "{}: missing EXR reference {} (regenerate on purpose with scripts/regen_golden.sh {})",
                case.name,
                exr.reference.display(),
                case.name
            ));
        }
        failures.extend(compare_frame(case, &exr.thresholds, &exr.reference, &frame, &tmp.join("heat_exr.png")).err());
    }
    if !failures.is_empty() {
        return fail(failures.join("\n\n"));
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(())
}

fn write_requested(name: &str) -> bool {
    std::env::var("RELIT_GOLDEN_WRITE").is_ok_and(|w| w.split_whitespace().any(|c| c == "all" || c == name))
}

#[test]
fn golden_images_match_their_references() {
    let bakes = Bakes::shared();
    let failures: Vec<String> =
        Case::all().iter().filter_map(|c| check_case(c, &bakes, write_requested(&c.name)).err().map(|f| f.message)).collect();
    if let Some(dir) = report_dir() {
        let entries = REPORT.lock().unwrap_or_else(|e| e.into_inner()).clone();
        let failed: Vec<&Value> = entries.iter().filter(|e| e["verdict"] == "FAILURE").map(|e| &e["case"]).collect();
        let summary = serde_json::json!({"cases": cases_dir().display().to_string(), "comparisons": entries.len(),
                                         "failed": failed, "results": entries});
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("report.json"), serde_json::to_string_pretty(&summary).unwrap()).unwrap();
    }
    assert!(failures.is_empty(), "{} golden case(s) failed:\n\n{}", failures.len(), failures.join("\n\n"));
}

/// The rig with one light changed as `set` says, written into `dir` (image paths made absolute,
/// since they are relative to the rig's own folder).
fn variant_rig(case: &Case, cover: &Cover, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(&case.rig).unwrap();
    let mut rig: Value = serde_json::from_str(&text).unwrap();
    let rig_dir = case.rig.parent().unwrap();
    let lights = rig["lights"].as_array_mut().unwrap();
    for light in lights.iter_mut() {
        let light = light.as_object_mut().unwrap();
        for key in ["cookie", "environment"] {
            if let Some(Value::String(p)) = light.get(key) {
                let abs = rig_dir.join(p);
                light.insert(key.into(), Value::String(path_str(&abs).into()));
            }
        }
    }
    let light = lights
        .iter_mut()
        .find(|l| l["name"] == cover.light.as_str())
        .unwrap_or_else(|| panic!("{}: covers \"{}\": no light \"{}\" in the rig", case.name, cover.what, cover.light))
        .as_object_mut()
        .unwrap();
    for (k, v) in &cover.set {
        if v.is_null() {
            assert!(light.remove(k).is_some(), "{}: covers \"{}\": light has no \"{k}\" to remove", case.name, cover.what);
        } else {
            assert!(
                light.insert(k.clone(), v.clone()).as_ref() != Some(v),
                "{}: covers \"{}\": \"{k}\" already is {v}",
                case.name,
                cover.what
            );
        }
    }
    let path = dir.join("variant.json");
    std::fs::write(&path, serde_json::to_string_pretty(&rig).unwrap()).unwrap();
    path
}

/// Every component a case says it covers changes its image visibly: taking it out (the case's
/// `covers` entries) fails the case's own thresholds against its reference. So a component that
/// quietly became a no-op, or a case rig that stopped exercising it, cannot hide behind a
/// reference that never showed it.
#[test]
fn golden_removing_a_covered_component_fails_its_case() {
    let bakes = Bakes::shared();
    let mut problems = Vec::new();
    let mut checked = 0;
    for case in Case::all() {
        if !case.reference.is_file() {
            continue; // golden_images_match_their_references reports it
        }
        let cache = bakes.cache(&case.bake);
        for cover in &case.covers {
            let tmp = fresh_temp_dir(&format!("{}-cover", case.name));
            let rig = variant_rig(&case, cover, &tmp);
            let frame = tmp.join("frame.png");
            case.render(&cache, &rig, &frame);
            checked += 1;
            match diff(&case.thresholds, &case.reference, &frame, &tmp.join("heat.png")) {
                Diff::Failure(_) => {
                    let _ = std::fs::remove_dir_all(&tmp);
                }
                Diff::Pass | Diff::Warning(_) => problems.push(format!(
                    "{}: covers \"{}\", but light \"{}\" with {} still passes the case's thresholds \
                     (variant rig {}, frame {})",
                    case.name,
                    cover.what,
                    cover.light,
                    Value::Object(cover.set.clone()),
                    rig.display(),
                    frame.display()
                )),
            }
        }
    }
    assert!(checked > 0, "no golden case lists what it covers");
    assert!(problems.is_empty(), "{} covered component(s) do not show:\n{}", problems.len(), problems.join("\n"));
}

/// Reads every sample of an EXR's R, G, B as bits (through the comparison library's reader).
fn exr_bits(path: &Path) -> Vec<u32> {
    relit_server::diff::load(path).unwrap().values.iter().map(|v| v.to_bits()).collect()
}

/// The same shadowed case (hard and soft ray-traced shadows) rendered twice, in fresh
/// processes, is bit-identical on lavapipe: the RGBA8 PNG's pixels and the EXR's R, G, B values
/// (and the EXR file as a whole). This is what lets the golden thresholds be a few LSB.
#[test]
fn golden_render_twice_is_bit_identical() {
    let case = Case::load(&cases_dir().join("shadows_raytrace"));
    let bakes = Bakes::shared();
    let cache = bakes.cache(&case.bake);
    let tmp = fresh_temp_dir("determinism");
    let render = |name: &str| {
        let out = tmp.join(name);
        case.render(&cache, &case.rig, &out);
        out
    };
    let (png_a, png_b) = (render("a.png"), render("b.png"));
    let (a, b) = (relit_server::diff::load(&png_a).unwrap(), relit_server::diff::load(&png_b).unwrap());
    assert_eq!(a.channels, ["R", "G", "B", "A"]);
    assert!(a == b, "two renders of {} differ as RGBA8: {} vs {}", case.name, png_a.display(), png_b.display());
    let (exr_a, exr_b) = (render("a.exr"), render("b.exr"));
    let (va, vb) = (exr_bits(&exr_a), exr_bits(&exr_b));
    assert_eq!(va.len(), vb.len());
    let differing = va.iter().zip(&vb).filter(|(x, y)| x != y).count();
    assert_eq!(differing, 0, "two renders of {} differ in {differing} EXR samples: {} vs {}", case.name, exr_a.display(), exr_b.display());
    assert!(std::fs::read(&exr_a).unwrap() == std::fs::read(&exr_b).unwrap(), "the EXR files differ in bytes");
    let _ = std::fs::remove_dir_all(&tmp);
}

/// The EXR reference guards what the PNG cannot: a change to values above 1.0 alone (a highlight
/// 2 % brighter, which an 8-bit PNG shows as the same 255) fails the case's EXR thresholds, and
/// so does one value above 1 changed by 5 % (the hard limit). Both start from the reference
/// itself, so this needs no render; half floats step by at most 2^-10 of a value, so 2 % and
/// 5 % changes survive the half rounding.
#[test]
fn golden_exr_reference_fails_when_a_value_above_one_changes() {
    let case = Case::load(&cases_dir().join("rect_softbox"));
    let exr = case.exr.as_ref().expect("rect_softbox has an EXR reference");
    let img = relit_server::diff::load(&exr.reference).unwrap();
    assert_eq!(img.channels, ["R", "G", "B", "A"]);
    let (w, h, nc) = (img.width, img.height, img.channels.len());
    let tmp = fresh_temp_dir("exr-hdr");
    let write = |name: &str, values: &[f32]| {
        let planes: Vec<Vec<f32>> = (0..nc).map(|c| values.iter().skip(c).step_by(nc).copied().collect()).collect();
        let channels: Vec<(&str, &[f32])> = img.channels.iter().map(String::as_str).zip(planes.iter().map(Vec::as_slice)).collect();
        let path = tmp.join(name);
        relit_engine::write_exr(&path, w, h, &channels, true).unwrap();
        path
    };
    let above_one: Vec<usize> = (0..img.values.len()).filter(|&i| i % nc < 3 && img.values[i] > 1.0).collect();
    assert!(above_one.len() > 100, "the case's frame has values above 1 to guard ({} of them)", above_one.len());
    // Unchanged (rewritten through the same half writer): passes.
    let same = write("same.exr", &img.values);
    assert!(matches!(diff(&exr.thresholds, &exr.reference, &same, &tmp.join("h0.png")), Diff::Pass));
    // Every value above 1 brighter by 2 %: over 0.5 % of the pixels fail.
    let mut brighter = img.values.clone();
    above_one.iter().for_each(|&i| brighter[i] *= 1.02);
    let brighter = write("brighter.exr", &brighter);
    assert!(matches!(diff(&exr.thresholds, &exr.reference, &brighter, &tmp.join("h1.png")), Diff::Failure(_)));
    // The brightest value alone, 5 % up: over the hard limit.
    let mut one = img.values.clone();
    let brightest = *above_one.iter().max_by(|&&a, &&b| img.values[a].total_cmp(&img.values[b])).unwrap();
    one[brightest] *= 1.05;
    let one = write("one.exr", &one);
    assert!(matches!(diff(&exr.thresholds, &exr.reference, &one, &tmp.join("h2.png")), Diff::Failure(_)));
    // The PNG reference cannot see either change: values above 1 are 255 before and after.
    let png = relit_server::diff::load(&case.reference).unwrap();
    let clipped = (0..png.values.len()).filter(|&i| i % 4 < 3 && png.values[i] == 1.0).count();
    assert!(clipped >= above_one.len() / 2, "the PNG clips the highlights ({clipped} values at 1.0)");
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn golden_missing_reference_fails_and_is_not_written() {
    let dir = fresh_temp_dir("missing");
    let rig = cases_dir().join("../../examples/rigs/demo.json");
    let case = serde_json::json!({
        "bake": {"scene": "demo", "res": "24x10", "spp": 1, "ao_samples": 0},
        "rig": path_str(&rig), "exposure": 0.0, "reference": "reference.png",
        "thresholds": {"fail": 0.006, "failpercent": 0.5, "hardfail": 0.01, "warn": 0.001, "warnpercent": 0},
        "why": "test"
    });
    std::fs::write(dir.join("case.json"), case.to_string()).unwrap();
    let case = Case::load(&dir);
    let result = check_case(&case, &Bakes::shared(), false);
    let written = dir.join("reference.png").exists();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!written, "the test wrote a reference by itself");
    let Err(failed) = result else { panic!("a case without a reference passed") };
    let _ = std::fs::remove_dir_all(&failed.kept);
    assert!(failed.message.contains("missing reference"), "{}", failed.message);
}

/// Every golden case rendered with the uberlight compiled from its GLSL source when `relit`
/// starts (RELIT_LIGHT_KERNEL=source: glslang and SPIRV-Tools linked in, the path a studio's
/// light shaders take) gives the float EXR the build's SPIR-V gives, bit for bit.
#[test]
fn golden_cases_render_the_same_bits_with_the_uberlight_compiled_at_run_time() {
    let bakes = Bakes::shared();
    let tmp = fresh_temp_dir("runtime-kernel");
    for case in Case::all() {
        let cache = bakes.cache(&case.bake);
        let render = |kernel: &str| {
            let out = tmp.join(format!("{}-{kernel}.exr", case.name));
            let exposure = case.exposure.to_string();
            let args =
                ["render", "--cache", path_str(&cache), "--rig", path_str(&case.rig), "--out", path_str(&out), "--exposure", &exposure];
            let o = Command::new(env!("CARGO_BIN_EXE_relit")).args(args).env("RELIT_LIGHT_KERNEL", kernel).output().expect("run relit");
            let log = String::from_utf8_lossy(&o.stderr).into_owned();
            assert!(o.status.success(), "{} with RELIT_LIGHT_KERNEL={kernel} failed:\n{log}", case.name);
            // The log says which kernel rendered: the test cannot pass by ignoring the variable.
            assert_eq!(log.contains("light kernel compiled from source"), kernel == "source", "{}: {log}", case.name);
            out
        };
        let (built, runtime) = (render("built-in"), render("source"));
        let (a, b) = (exr_bits(&built), exr_bits(&runtime));
        assert!(!a.is_empty() && a.iter().any(|&v| v != 0), "{}: an empty frame", case.name);
        let differing = a.iter().zip(&b).filter(|(x, y)| x != y).count();
        assert_eq!((a.len(), differing), (b.len(), 0), "{}: {differing} samples differ", case.name);
    }
    let o = Command::new(env!("CARGO_BIN_EXE_relit")).args(["info", "demo"]).env("RELIT_LIGHT_KERNEL", "fast").output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("RELIT_LIGHT_KERNEL=\"fast\""), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&tmp);
}
