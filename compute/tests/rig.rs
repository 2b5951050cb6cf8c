//! Rig files (docs/rig.md): every refusal names the light, the field and the reason; all
//! problems of a file come back together; defaults and component detection; the example rigs
//! parse; writing a rig and reading it back gives the same rig. CPU only (no Vulkan).

use std::path::{Path, PathBuf};

use relit_compute::light::model::{
    BarnDoors, Blocker, Components, Falloff, Image, Light, LightType, Linking, Noise, Rig, Shadow, ShadowMode, Shape, ZRange,
};
use relit_compute::light::rig::{apply_delta, check_shared_shadows_of, load_rig, parse_rig, rig_to_json, DeltaValue, RigError};

// ---------------------------------------------------------------------------------------------
// helpers

/// A loader for rigs that must not load images: any call fails the parse with a clear problem.
fn no_images(path: &Path) -> Result<Image, String> {
    Err(format!("this test loads no images (asked for {})", path.display()))
}

/// A 2 x 1 image whose pixels depend on the path, so different paths give different images.
fn synthetic(path: &Path) -> Result<Image, String> {
    let h = path.to_string_lossy().bytes().fold(7u32, |h, b| h.wrapping_mul(31).wrapping_add(b as u32));
    let v = (h % 1000) as f32 / 1000.0;
    Ok(Image { source: format!("synthetic:{}", path.display()), width: 2, height: 1, rgb: vec![v, 0.5, 1.0 - v, 1.0, v, 0.25] })
}

/// A real PNG decoder (8-bit sRGB to linear RGB), for the example files.
fn png_loader(path: &Path) -> Result<Image, String> {
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut decoder = png::Decoder::new(file);
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().map_err(|e| e.to_string())?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    let samples = info.color_type.samples();
    let to_linear = |v: u8| {
        let c = v as f32 / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    let mut rgb = Vec::with_capacity((info.width * info.height * 3) as usize);
    for px in buf[..info.buffer_size()].chunks(samples) {
        let (r, g, b) = if samples >= 3 { (px[0], px[1], px[2]) } else { (px[0], px[0], px[0]) };
        rgb.extend([to_linear(r), to_linear(g), to_linear(b)]);
    }
    Ok(Image { source: path.display().to_string(), width: info.width, height: info.height, rgb })
}

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/rigs")
}

/// A rig file holding these lights (JSON object texts).
fn rig_of(lights: &[&str]) -> String {
    format!("{{\n  \"relit_rig\": 1,\n  \"lights\": [\n    {}\n  ]\n}}\n", lights.join(",\n    "))
}

/// A valid spot named "key" with `extra` fields (", ..."), aimed down and forward.
fn spot(extra: &str) -> String {
    format!(r#"{{"name": "key", "type": "spot", "position": [0, 2, 4], "aim": [0, 1, 0]{extra}}}"#)
}

/// A valid light of `kind` named "key" with the fields its type requires, plus `extra`.
fn light(kind: &str, extra: &str) -> String {
    let place = match kind {
        "dome" => "",
        "omni" => r#", "position": [0, 2, 4]"#,
        _ => r#", "position": [0, 2, 4], "aim": [0, 1, 0]"#,
    };
    let env = if kind == "dome" && !extra.contains("environment") { r#", "environment_color": [1, 1, 1]"# } else { "" };
    format!(r#"{{"name": "key", "type": "{kind}"{place}{env}{extra}}}"#)
}

fn parse(text: &str) -> Result<Rig, RigError> {
    parse_rig(text, "rig.json", &no_images)
}

fn parse_ok(text: &str) -> Rig {
    match parse(text) {
        Ok(rig) => rig,
        Err(e) => panic!("expected the rig to parse, got:\n{e}\nfrom:\n{text}"),
    }
}

fn only_light(text: &str) -> Light {
    let rig = parse_ok(text);
    assert_eq!(rig.lights.len(), 1);
    rig.lights.into_iter().next().unwrap()
}

/// The Display of a refused (Invalid) rig.
fn refuse(text: &str) -> (String, usize) {
    match parse(text) {
        Ok(_) => panic!("expected the rig to be refused:\n{text}"),
        Err(e @ RigError::Invalid { .. }) => {
            let n = e.problems().len();
            (e.to_string(), n)
        }
        Err(e) => panic!("expected validation problems, got another error: {e}"),
    }
}

/// Asserts that one line of `message` contains every part.
fn assert_line(message: &str, parts: &[&str]) {
    assert!(
        message.lines().any(|line| parts.iter().all(|p| line.contains(p))),
        "no line of the message contains all of {parts:?}; message:\n{message}"
    );
}

/// Each refusal: the file is refused with exactly one problem, and its line names the light,
/// the field and the reason.
macro_rules! refusal {
    ($test:ident, $light:expr, [$($part:expr),+ $(,)?]) => {
        #[test]
        fn $test() {
            let (message, count) = refuse(&rig_of(&[&$light]));
            assert_line(&message, &[$($part),+]);
            assert_eq!(count, 1, "expected exactly one problem:\n{message}");
            assert!(message.starts_with("rig.json: "), "{message}");
        }
    };
}

// ---------------------------------------------------------------------------------------------
// unknown fields, JSON types, non-finite numbers

refusal!(
    unknown_field_suggests_the_closest_name,
    spot(r#", "roudness": 1"#),
    ["light \"key\"", "field \"roudness\"", "unknown field (did you mean \"roundness\"?)"]
);
refusal!(
    unknown_field_with_a_transposition_suggests,
    spot(r#", "intesnity": 1"#),
    ["light \"key\"", "field \"intesnity\"", "did you mean \"intensity\"?"]
);
// The misspelt required field is not reported missing as well: one mistake, one line.
refusal!(
    unknown_blocker_field_suggests,
    spot(r#", "blockers": [{"centre": [0, 1, 1]}]"#),
    ["light \"key\"", "field \"blockers[0].centre\"", "did you mean \"center\"?"]
);

#[test]
fn unknown_field_far_from_every_name_gets_no_suggestion() {
    let (message, _) = refuse(&rig_of(&[&spot(r#", "colour_temperature": 5600"#)]));
    assert_line(&message, &["light \"key\"", "field \"colour_temperature\"", "unknown field"]);
    assert!(!message.contains("did you mean"), "{message}");
}

#[test]
fn unknown_top_level_field_suggests() {
    let (message, count) = refuse(r#"{"relit_rig": 1, "ligths": [], "lights": []}"#);
    assert_eq!(message, r#"rig.json: field "ligths": unknown field (did you mean "lights"?)"#);
    assert_eq!(count, 1);
}

refusal!(
    misspelt_required_field_is_one_problem,
    r#"{"name": "key", "type": "omni", "positon": [0, 1, 0]}"#,
    ["light \"key\"", "field \"positon\"", "did you mean \"position\"?"]
);
refusal!(
    string_for_a_number,
    spot(r#", "intensity": "40""#),
    ["light \"key\"", "field \"intensity\"", "expected a number, found a string"]
);
refusal!(number_for_a_string, spot(r#", "cookie": 3"#), ["light \"key\"", "field \"cookie\"", "expected a string, found a number"]);
refusal!(number_for_a_boolean, spot(r#", "mute": 1"#), ["light \"key\"", "field \"mute\"", "expected true or false, found a number"]);
refusal!(two_elements_for_a_vector, spot(r#", "up": [0, 1]"#), ["light \"key\"", "field \"up\"", "expected 3 numbers, found 2"]);
refusal!(
    scalar_for_a_vector,
    spot(r#", "color": 1"#),
    ["light \"key\"", "field \"color\"", "expected an array of 3 numbers, found a number"]
);
refusal!(
    string_in_a_vector,
    spot(r#", "color": [1, "red", 1]"#),
    ["light \"key\"", "field \"color\"", "element 1: expected a number, found a string"]
);
refusal!(nan_is_not_finite, spot(r#", "intensity": NaN"#), ["light \"key\"", "field \"intensity\"", "NaN is not a finite number"]);
refusal!(
    infinity_is_not_finite,
    spot(r#", "exposure": Infinity"#),
    ["light \"key\"", "field \"exposure\"", "Infinity is not a finite number"]
);
refusal!(
    minus_infinity_in_a_vector_is_not_finite,
    spot(r#", "color": [1, -Infinity, 1]"#),
    ["light \"key\"", "field \"color\"", "element 1: -Infinity is not a finite number"]
);
refusal!(
    overflowing_literal_is_not_finite,
    spot(r#", "width": 1e999"#),
    ["light \"key\"", "field \"width\"", "1e999 is not a finite number"]
);
refusal!(
    beyond_f32_is_not_finite,
    spot(r#", "falloffdist": 1e39"#),
    ["light \"key\"", "field \"falloffdist\"", "1e39 is not a finite number (beyond the 32-bit float range)"]
);
refusal!(
    nan_in_a_blocker_is_not_finite,
    spot(r#", "blockers": [{"center": [0, nan, 1]}]"#),
    ["light \"key\"", "field \"blockers[0].center\"", "element 1: nan is not a finite number"]
);
refusal!(
    field_given_twice,
    spot(r#", "intensity": 2, "intensity": 3"#),
    ["light \"key\"", "field \"intensity\"", "given twice (first at line"]
);

// ---------------------------------------------------------------------------------------------
// ranges (nothing is clamped)

#[test]
fn out_of_range_message_is_exact() {
    let err = parse(&rig_of(&[&spot(r#", "roundness": -1"#)])).unwrap_err();
    assert_eq!(err.to_string(), r#"rig.json: light "key": field "roundness": -1 is out of range (must be >= 0)"#);
    // The problem also says where the value is: line 4 of rig_of's layout.
    let p = &err.problems()[0];
    assert_eq!(p.line, 4);
    assert_eq!(&rig_of(&[&spot(r#", "roundness": -1"#)]).lines().nth(3).unwrap()[p.column as usize - 1..][..2], "-1");
}

refusal!(
    intensity_negative,
    spot(r#", "intensity": -0.5"#),
    ["light \"key\"", "field \"intensity\"", "-0.5 is out of range (must be >= 0)"]
);
refusal!(
    color_component_negative,
    spot(r#", "color": [1, -0.1, 1]"#),
    ["light \"key\"", "field \"color\"", "element 1: -0.1 is out of range (must be >= 0)"]
);
refusal!(width_zero, spot(r#", "width": 0"#), ["light \"key\"", "field \"width\"", "0 is out of range (must be > 0)"]);
refusal!(height_negative, spot(r#", "height": -0.2"#), ["light \"key\"", "field \"height\"", "-0.2 is out of range (must be > 0)"]);
refusal!(wedge_negative, spot(r#", "wedge": -0.1"#), ["light \"key\"", "field \"wedge\"", "-0.1 is out of range (must be >= 0)"]);
refusal!(hedge_negative, spot(r#", "hedge": -0.1"#), ["light \"key\"", "field \"hedge\"", "-0.1 is out of range (must be >= 0)"]);
refusal!(roundness_negative, spot(r#", "roundness": -2"#), ["light \"key\"", "field \"roundness\"", "-2 is out of range (must be >= 0)"]);
refusal!(
    beamdistribution_negative,
    spot(r#", "beamdistribution": -1"#),
    ["light \"key\"", "field \"beamdistribution\"", "-1 is out of range (must be >= 0)"]
);
refusal!(nearedge_negative, spot(r#", "nearedge": -1"#), ["light \"key\"", "field \"nearedge\"", "-1 is out of range (must be >= 0)"]);
refusal!(faredge_negative, spot(r#", "faredge": -1"#), ["light \"key\"", "field \"faredge\"", "-1 is out of range (must be >= 0)"]);
refusal!(
    cutoff_below_cuton,
    spot(r#", "cuton": 2, "cutoff": 1"#),
    ["light \"key\"", "field \"cutoff\"", "1 is less than cuton (2) (must be >= cuton)"]
);
refusal!(cutoff_below_default_cuton, spot(r#", "cutoff": -1"#), ["light \"key\"", "field \"cutoff\"", "-1 is less than cuton (0)"]);
refusal!(falloff_negative, spot(r#", "falloff": -2"#), ["light \"key\"", "field \"falloff\"", "-2 is out of range (must be >= 0)"]);
refusal!(falloffdist_zero, spot(r#", "falloffdist": 0"#), ["light \"key\"", "field \"falloffdist\"", "0 is out of range (must be > 0)"]);
refusal!(maxintensity_zero, spot(r#", "maxintensity": 0"#), ["light \"key\"", "field \"maxintensity\"", "0 is out of range (must be > 0)"]);
refusal!(
    barnsoftness_negative,
    spot(r#", "barnsoftness": -0.01"#),
    ["light \"key\"", "field \"barnsoftness\"", "-0.01 is out of range (must be >= 0)"]
);
refusal!(noisefreq_negative, spot(r#", "noisefreq": -4"#), ["light \"key\"", "field \"noisefreq\"", "-4 is out of range (must be >= 0)"]);
refusal!(
    blocker_width_zero,
    spot(r#", "blockers": [{"center": [0, 1, 1], "width": 0}]"#),
    ["light \"key\"", "field \"blockers[0].width\"", "0 is out of range (must be > 0)"]
);
refusal!(
    blocker_height_negative,
    spot(r#", "blockers": [{"center": [0, 1, 1]}, {"center": [0, 1, 1], "height": -1}]"#),
    ["light \"key\"", "field \"blockers[1].height\"", "-1 is out of range (must be > 0)"]
);
refusal!(
    blocker_axis_zero,
    spot(r#", "blockers": [{"center": [0, 1, 1], "xaxis": [0, 0, 0]}]"#),
    ["light \"key\"", "field \"blockers[0].xaxis\"", "is a zero vector"]
);
refusal!(
    blocker_axes_parallel,
    spot(r#", "blockers": [{"center": [0, 1, 1], "xaxis": [1, 0, 0], "yaxis": [-2, 0, 0]}]"#),
    ["light \"key\"", "field \"blockers[0].yaxis\"", "is parallel to xaxis"]
);
refusal!(blocker_without_center, spot(r#", "blockers": [{"width": 1}]"#), ["light \"key\"", "field \"blockers[0].center\"", "missing"]);
refusal!(
    blocker_not_an_object,
    spot(r#", "blockers": [3]"#),
    ["light \"key\"", "field \"blockers\"", "element 0: expected an object (a blocker), found a number"]
);
refusal!(diffuse_negative, spot(r#", "diffuse": -1"#), ["light \"key\"", "field \"diffuse\"", "-1 is out of range (must be >= 0)"]);
refusal!(specular_negative, spot(r#", "specular": -1"#), ["light \"key\"", "field \"specular\"", "-1 is out of range (must be >= 0)"]);
refusal!(
    size_component_zero,
    light("rect", r#", "size": [1, 0]"#),
    ["light \"key\"", "field \"size\"", "element 1: 0 is out of range (must be > 0)"]
);
refusal!(
    shadowcolor_negative,
    spot(r#", "shadowcolor": [0, 0, -1]"#),
    ["light \"key\"", "field \"shadowcolor\"", "element 2: -1 is out of range (must be >= 0)"]
);
refusal!(
    environment_color_negative,
    light("dome", r#", "environment_color": [0.5, -1, 0.5]"#),
    ["light \"key\"", "field \"environment_color\"", "element 1: -1 is out of range (must be >= 0)"]
);

// ---------------------------------------------------------------------------------------------
// light space

refusal!(
    aim_equal_to_position,
    r#"{"name": "key", "type": "spot", "position": [1, 2, 3], "aim": [1, 2, 3]}"#,
    ["light \"key\"", "field \"aim\"", "is the same point as position"]
);
refusal!(
    up_parallel_to_aim,
    r#"{"name": "key", "type": "distant", "position": [0, 5, 0], "aim": [0, 0, 0], "up": [0, -1, 0]}"#,
    ["light \"key\"", "field \"up\"", "is parallel to the aim direction"]
);
refusal!(
    up_parallel_to_default_omni_aim,
    r#"{"name": "key", "type": "omni", "position": [0, 5, 0], "up": [0, 0, 2]}"#,
    ["light \"key\"", "field \"up\"", "is parallel to the aim direction (world -Z"]
);
refusal!(up_zero, spot(r#", "up": [0, 0, 0]"#), ["light \"key\"", "field \"up\"", "is a zero vector"]);

// ---------------------------------------------------------------------------------------------
// components a type does not take (docs/lights.md, "Types")

refusal!(
    shape_on_omni,
    light("omni", r#", "width": 0.5"#),
    ["light \"key\"", "field \"width\"", "the shape component is not allowed on an omni light"]
);
refusal!(
    barn_doors_on_omni,
    light("omni", r#", "barnleft": 0.5"#),
    ["light \"key\"", "field \"barnleft\"", "the barn doors component is not allowed on an omni light"]
);
refusal!(
    falloff_on_distant,
    light("distant", r#", "falloff": 2"#),
    ["light \"key\"", "field \"falloff\"", "the falloff component is not allowed on a distant light"]
);
refusal!(
    noise_on_rect,
    light("rect", r#", "noiseamp": 0.5"#),
    ["light \"key\"", "field \"noiseamp\"", "the noise component is not allowed on a rect light"]
);
refusal!(
    shape_on_rect_points_to_size,
    light("rect", r#", "width": 2"#),
    ["light \"key\"", "field \"width\"", "not allowed on a rect light", "\"size\": [width, height]"]
);
refusal!(
    shadow_on_dome,
    light("dome", r#", "shadow": true"#),
    ["light \"key\"", "field \"shadow\"", "the shadow component is not allowed on a dome light"]
);
refusal!(
    zrange_on_dome,
    light("dome", r#", "cuton": 1"#),
    ["light \"key\"", "field \"cuton\"", "the z range component is not allowed on a dome light"]
);
refusal!(
    blockers_on_dome,
    light("dome", r#", "blockers": [{"center": [0, 1, 0]}]"#),
    ["light \"key\"", "field \"blockers\"", "the blockers component is not allowed on a dome light"]
);
refusal!(
    size_on_spot,
    spot(r#", "size": [1, 1]"#),
    ["light \"key\"", "field \"size\"", "\"size\" is for rect lights only, not a spot light"]
);
refusal!(
    environment_on_spot,
    spot(r#", "environment_color": [1, 1, 1]"#),
    ["light \"key\"", "field \"environment_color\"", "is for dome lights only, not a spot light"]
);

#[test]
fn cookie_on_omni_is_refused_without_loading_it() {
    let loaded = std::cell::Cell::new(false);
    let loader = |p: &Path| {
        loaded.set(true);
        synthetic(p)
    };
    let err = parse_rig(&rig_of(&[&light("omni", r#", "cookie": "c.png""#)]), "rig.json", &loader).unwrap_err();
    assert_line(&err.to_string(), &["light \"key\"", "field \"cookie\"", "the cookie component is not allowed on an omni light"]);
    assert!(!loaded.get(), "a refused cookie must not be loaded");
}

#[test]
fn fields_that_leave_a_component_off_are_fine_on_any_type() {
    let l = only_light(&rig_of(&[&light("dome", r#", "shadow": false, "blockers": []"#)]));
    assert_eq!(l.components() & (Components::SHADOW | Components::BLOCKERS), 0);
}

// ---------------------------------------------------------------------------------------------
// linking

refusal!(
    include_and_exclude,
    spot(r#", "include": [1], "exclude": [2]"#),
    ["light \"key\"", "field \"exclude\"", "both \"include\" and \"exclude\" are given"]
);
refusal!(
    negative_id,
    spot(r#", "include": [4, -1]"#),
    ["light \"key\"", "field \"include\"", "element 1: -1 is not an object id (ids are non-negative integers)"]
);
refusal!(fractional_id, spot(r#", "exclude": [1.5]"#), ["light \"key\"", "field \"exclude\"", "element 0: 1.5 is not an object id"]);
// A string in a linking list is an object name (or glob): "4" names an object called 4. What
// is neither an id nor a name is refused, and so is an empty name.
refusal!(
    neither_id_nor_name,
    spot(r#", "include": [4, true]"#),
    ["light \"key\"", "field \"include\"", "element 1: expected an object id or name, found a boolean"]
);
refusal!(
    empty_object_name,
    spot(r#", "exclude": ["crate*", ""]"#),
    ["light \"key\"", "field \"exclude\"", "element 1: an empty object name"]
);
refusal!(id_beyond_32_bits, spot(r#", "include": [4294967296]"#), ["light \"key\"", "field \"include\"", "4294967296 is not an object id"]);
refusal!(
    ids_not_a_list,
    spot(r#", "include": 4"#),
    ["light \"key\"", "field \"include\"", "expected an array of object ids and names, found a number"]
);

#[test]
fn ids_are_read_in_order() {
    let l = only_light(&rig_of(&[&spot(r#", "exclude": [9, 0, 4294967295, 2.0]"#)]));
    assert_eq!(l.linking, Some(Linking::Exclude(vec![9, 0, u32::MAX, 2])));
    let l = only_light(&rig_of(&[&spot(r#", "include": []"#)]));
    assert_eq!(l.linking, Some(Linking::Include(vec![])));
}

// ---------------------------------------------------------------------------------------------
// shadows: soft, cheated, shared, linked, shadow maps (docs/rig.md, "Shadows")

/// A valid omni named `name` at (2, 3, 1) with `extra` fields.
fn omni(name: &str, extra: &str) -> String {
    format!(r#"{{"name": "{name}", "type": "omni", "position": [2, 3, 1]{extra}}}"#)
}

// Fields only some of the shadowed types take.
refusal!(
    shadowradius_on_rect,
    light("rect", r#", "shadowradius": 0.1"#),
    [
        "light \"key\"",
        "field \"shadowradius\"",
        "\"shadowradius\" is for spot, omni and shader lights only, not a rect light: a rect light's shadow is always soft, from its area (\"size\")"
    ]
);
refusal!(
    shadowradius_on_distant,
    light("distant", r#", "shadowradius": 0.1"#),
    [
        "light \"key\"",
        "field \"shadowradius\"",
        "is for spot, omni and shader lights only, not a distant light",
        "softened by \"shadowangle\""
    ]
);
refusal!(
    shadowangle_on_spot,
    spot(r#", "shadowangle": 0.5"#),
    [
        "light \"key\"",
        "field \"shadowangle\"",
        "\"shadowangle\" is for distant lights only, not a spot light: a spot light's shadow is softened by \"shadowradius\""
    ]
);
refusal!(
    shadowangle_on_omni,
    light("omni", r#", "shadowangle": 0.5"#),
    ["light \"key\"", "field \"shadowangle\"", "is for distant lights only, not an omni light"]
);
refusal!(
    shadowangle_on_rect,
    light("rect", r#", "shadowangle": 0.5"#),
    ["light \"key\"", "field \"shadowangle\"", "is for distant lights only, not a rect light: a rect light's shadow is always soft"]
);
refusal!(
    shadoworigin_on_distant,
    light("distant", r#", "shadoworigin": [0, 3, 0]"#),
    ["light \"key\"", "field \"shadoworigin\"", "\"shadoworigin\" is for spot, omni, rect and shader lights only, not a distant light"]
);
refusal!(
    shadow_fields_on_dome,
    light("dome", r#", "shadowradius": 0.1"#),
    ["light \"key\"", "field \"shadowradius\"", "the shadow component is not allowed on a dome light"]
);
refusal!(
    shadowfrom_on_dome,
    format!(
        "{}, {}",
        light("dome", r#", "shadowfrom": "sun""#),
        r#"{"name": "sun", "type": "distant", "position": [0, 5, 0], "aim": [0, 0, -1], "shadow": true}"#
    ),
    ["light \"key\"", "field \"shadowfrom\"", "the shadow component is not allowed on a dome light"]
);
refusal!(
    shadowmode_map_on_rect,
    light("rect", r#", "shadowmode": "map""#),
    [
        "light \"key\"",
        "field \"shadowmode\"",
        "\"map\" is not available on a rect light: shadow maps are for spot, distant and omni lights"
    ]
);
refusal!(
    shadowblur_on_rect,
    light("rect", r#", "shadowblur": 0.02"#),
    ["light \"key\"", "field \"shadowblur\"", "\"shadowblur\" is a shadow-map setting and a rect light's shadow is always ray-traced"]
);
refusal!(
    shadowbias_on_rect,
    light("rect", r#", "shadowbias": 0.02"#),
    ["light \"key\"", "field \"shadowbias\"", "is a shadow-map setting"]
);
refusal!(
    shadowmapres_on_rect,
    light("rect", r#", "shadowmapres": 512"#),
    ["light \"key\"", "field \"shadowmapres\"", "is a shadow-map setting"]
);

// Values.
refusal!(
    shadowmode_unknown_suggests,
    spot(r#", "shadowmode": "maps""#),
    ["light \"key\"", "field \"shadowmode\"", "unknown shadow mode \"maps\" (did you mean \"map\"?); one of raytrace, map"]
);
refusal!(
    shadowmode_unknown_far_from_every_mode,
    spot(r#", "shadowmode": "deep""#),
    ["light \"key\"", "field \"shadowmode\"", "unknown shadow mode \"deep\"; one of raytrace, map"]
);
refusal!(
    shadowmode_not_a_string,
    spot(r#", "shadowmode": 1"#),
    ["light \"key\"", "field \"shadowmode\"", "expected a string, found a number"]
);
refusal!(
    shadowradius_negative,
    spot(r#", "shadowradius": -0.1"#),
    ["light \"key\"", "field \"shadowradius\"", "-0.1 is out of range (must be >= 0)"]
);
refusal!(
    shadowradius_not_finite,
    light("omni", r#", "shadowradius": Infinity"#),
    ["light \"key\"", "field \"shadowradius\"", "Infinity is not a finite number"]
);
refusal!(
    shadowangle_beyond_a_hemisphere,
    light("distant", r#", "shadowangle": 91"#),
    ["light \"key\"", "field \"shadowangle\"", "91 is out of range (must be between 0 and 90)"]
);
refusal!(
    shadowangle_negative,
    light("distant", r#", "shadowangle": -0.5"#),
    ["light \"key\"", "field \"shadowangle\"", "-0.5 is out of range (must be between 0 and 90)"]
);
refusal!(
    shadowsamples_zero,
    spot(r#", "shadowsamples": 0"#),
    ["light \"key\"", "field \"shadowsamples\"", "0 is out of range (must be an integer from 1 to 4096)"]
);
refusal!(
    shadowsamples_too_many,
    spot(r#", "shadowsamples": 4097"#),
    ["light \"key\"", "field \"shadowsamples\"", "4097 is out of range (must be an integer from 1 to 4096)"]
);
refusal!(
    shadowsamples_fractional,
    spot(r#", "shadowsamples": 2.5"#),
    ["light \"key\"", "field \"shadowsamples\"", "2.5 is not an integer (must be an integer from 1 to 4096)"]
);
refusal!(
    shadowsamples_not_finite,
    spot(r#", "shadowsamples": NaN"#),
    ["light \"key\"", "field \"shadowsamples\"", "NaN is not a finite number"]
);
refusal!(
    shadowsamples_a_string,
    spot(r#", "shadowsamples": "64""#),
    ["light \"key\"", "field \"shadowsamples\"", "expected an integer, found a string"]
);
refusal!(
    shadowblur_beyond_half_the_map,
    spot(r#", "shadowmode": "map", "shadowblur": 0.6"#),
    ["light \"key\"", "field \"shadowblur\"", "0.6 is out of range (must be between 0 and 0.5)"]
);
refusal!(
    shadowblur_negative,
    spot(r#", "shadowblur": -0.01"#),
    ["light \"key\"", "field \"shadowblur\"", "-0.01 is out of range (must be between 0 and 0.5)"]
);
refusal!(
    shadowbias_negative,
    light("distant", r#", "shadowbias": -0.001"#),
    ["light \"key\"", "field \"shadowbias\"", "-0.001 is out of range (must be >= 0)"]
);
refusal!(
    shadowmapres_too_small,
    spot(r#", "shadowmapres": 32"#),
    ["light \"key\"", "field \"shadowmapres\"", "32 is out of range (must be an integer from 64 to 8192)"]
);
refusal!(
    shadowmapres_too_large,
    light("omni", r#", "shadowmapres": 16384"#),
    ["light \"key\"", "field \"shadowmapres\"", "16384 is out of range (must be an integer from 64 to 8192)"]
);
refusal!(
    shadowmapres_fractional,
    spot(r#", "shadowmapres": 1024.5"#),
    ["light \"key\"", "field \"shadowmapres\"", "1024.5 is not an integer (must be an integer from 64 to 8192)"]
);
refusal!(
    shadownoncasters_bad_id,
    spot(r#", "shadownoncasters": [3, -1]"#),
    ["light \"key\"", "field \"shadownoncasters\"", "element 1: -1 is not an object id (ids are non-negative integers)"]
);
refusal!(
    shadownoncasters_not_a_list,
    spot(r#", "shadownoncasters": 3"#),
    ["light \"key\"", "field \"shadownoncasters\"", "expected an array of object ids and names, found a number"]
);
refusal!(
    shadoworigin_wrong_length,
    spot(r#", "shadoworigin": [1, 2]"#),
    ["light \"key\"", "field \"shadoworigin\"", "expected 3 numbers, found 2"]
);
refusal!(
    shadoworigin_not_finite,
    light("rect", r#", "shadoworigin": [1, NaN, 2]"#),
    ["light \"key\"", "field \"shadoworigin\"", "element 1: NaN is not a finite number"]
);
refusal!(
    shadowfrom_not_a_string,
    spot(r#", "shadowfrom": 1"#),
    ["light \"key\"", "field \"shadowfrom\"", "expected a string, found a number"]
);
refusal!(
    shadowfrom_empty,
    spot(r#", "shadowfrom": """#),
    ["light \"key\"", "field \"shadowfrom\"", "is empty (expected the name of the light whose shadow mask this light shares)"]
);
refusal!(
    shadow_false_with_a_soft_shadow_field,
    spot(r#", "shadow": false, "shadowradius": 0.1"#),
    ["light \"key\"", "field \"shadowradius\"", "is given but \"shadow\" is false (remove one of them)"]
);

#[test]
fn shadow_false_with_several_shadow_fields_names_each() {
    let (message, count) =
        refuse(&rig_of(&[&spot(r#", "shadow": false, "shadowsamples": 8, "shadownoncasters": [1], "shadowmode": "map""#)]));
    assert_eq!(count, 3, "{message}");
    for field in ["shadowsamples", "shadownoncasters", "shadowmode"] {
        assert_line(&message, &["light \"key\"", &format!("field \"{field}\""), "is given but \"shadow\" is false"]);
    }
}

// Shared shadows (checked across the rig).
refusal!(
    shadowfrom_with_a_field_that_makes_the_mask,
    format!("{}, {}", spot(r#", "shadowfrom": "fill", "shadowradius": 0.1"#), omni("fill", r#", "shadow": true"#)),
    [
        "light \"key\"",
        "field \"shadowradius\"",
        "is given but \"shadowfrom\" shares light \"fill\"'s shadow mask, which that light's fields make (remove one of them)"
    ]
);
refusal!(
    shadowfrom_unknown_light_suggests,
    format!("{}, {}", spot(r#", "shadowfrom": "fil""#), omni("fill", r#", "shadow": true"#)),
    ["light \"key\"", "field \"shadowfrom\"", "no light in the rig is called \"fil\" (did you mean \"fill\"?)"]
);
refusal!(
    shadowfrom_unknown_light,
    spot(r#", "shadowfrom": "sun""#),
    ["light \"key\"", "field \"shadowfrom\"", "no light in the rig is called \"sun\""]
);
refusal!(
    shadowfrom_itself,
    spot(r#", "shadowfrom": "key""#),
    ["light \"key\"", "field \"shadowfrom\"", "names the light itself (a light cannot share its own shadow"]
);
refusal!(
    shadowfrom_a_light_without_a_shadow,
    format!("{}, {}", spot(r#", "shadowfrom": "fill""#), omni("fill", "")),
    ["light \"key\"", "field \"shadowfrom\"", "light \"fill\" has no shadow to share (give it \"shadow\": true)"]
);
refusal!(
    shadowfrom_a_dome,
    format!("{}, {}", spot(r#", "shadowfrom": "sky""#), r#"{"name": "sky", "type": "dome", "environment_color": [1, 1, 1]}"#),
    ["light \"key\"", "field \"shadowfrom\"", "light \"sky\" has no shadow to share"]
);
refusal!(
    shadowfrom_chain,
    format!(
        "{}, {}, {}",
        spot(r#", "shadowfrom": "fill""#),
        omni("fill", r#", "shadowfrom": "bulb""#),
        omni("bulb", r#", "shadow": true"#)
    ),
    [
        "light \"key\"",
        "field \"shadowfrom\"",
        "light \"fill\" shares a shadow itself (\"shadowfrom\": \"bulb\"); chains are refused: name the light that computes the mask"
    ]
);

#[test]
fn shadowfrom_problems_point_at_the_value_and_keep_file_order() {
    let text = rig_of(&[
        &spot(r#", "shadowfrom": "nobody""#),
        &omni("fill", r#", "intensity": -1, "shadowfrom": "fill""#),
        &omni("bulb", r#", "shadowfrom": "key""#),
    ]);
    let err = parse(&text).unwrap_err();
    let message = err.to_string();
    let expected = [
        r#"rig.json: light "key": field "shadowfrom": no light in the rig is called "nobody""#,
        r#"rig.json: light "fill": field "intensity": -1 is out of range (must be >= 0)"#,
        r#"rig.json: light "fill": field "shadowfrom": names the light itself"#,
        r#"rig.json: light "bulb": field "shadowfrom": light "key" shares a shadow itself ("shadowfrom": "nobody")"#,
    ];
    let lines: Vec<&str> = message.lines().collect();
    assert_eq!(lines.len(), expected.len(), "{message}");
    for (line, want) in lines.iter().zip(expected) {
        assert!(line.starts_with(want), "expected a line starting with\n{want}\nin:\n{message}");
    }
    // The first problem's position is its "shadowfrom" value.
    let p = &err.problems()[0];
    let line = text.lines().nth(p.line as usize - 1).unwrap();
    let at: String = line.chars().skip(p.column as usize - 1).take(8).collect();
    assert_eq!(at, "\"nobody\"");
}

#[test]
fn the_shadow_errors_in_docs_rig_md_are_what_the_reader_says() {
    let text = rig_of(&[
        &spot(r#", "shadow": true"#),
        r#"{"name": "window", "type": "rect", "position": [-3.5, 2, 0], "aim": [0, 1.5, 0], "shadowradius": 0.1}"#,
        &spot(r#", "shadowfrom": "kee""#).replace("\"key\"", "\"kicker\""),
    ]);
    let message = parse(&text).unwrap_err().to_string();
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/rig.md")).unwrap();
    for line in message.lines() {
        assert!(doc.lines().any(|l| l == line), "docs/rig.md does not show\n{line}");
    }
    assert_eq!(message.lines().count(), 2, "{message}");
}

#[test]
fn shared_shadows_may_name_earlier_or_later_lights() {
    let rig = parse_ok(&rig_of(&[
        &spot(r#", "shadowfrom": "bulb", "shadowcolor": [0.1, 0.1, 0.1]"#),
        &omni("bulb", r#", "shadowradius": 0.05"#),
        &omni("fill", r#", "shadowfrom": "bulb""#),
        r#"{"name": "sun", "type": "distant", "position": [0, 5, 0], "aim": [0, 0, -1], "shadowfrom": "key2"}"#,
        &spot(r#", "shadow": true"#).replace("\"key\"", "\"key2\""),
    ]));
    let shadow = rig.lights[0].shadow.as_ref().unwrap();
    assert_eq!(shadow.from.as_deref(), Some("bulb"));
    assert_eq!(shadow.shadowcolor, [0.1, 0.1, 0.1]);
    assert_eq!(rig.lights[2].shadow.as_ref().unwrap().from.as_deref(), Some("bulb"));
    assert_eq!(rig.lights[3].shadow.as_ref().unwrap().from.as_deref(), Some("key2"));
    // A shared shadow is a shadow component.
    assert_ne!(rig.lights[2].components() & Components::SHADOW, 0);
    round_trip(&rig);
}

#[test]
fn shadow_defaults() {
    let d = Shadow::default();
    assert_eq!(d.shadowcolor, [0.0, 0.0, 0.0]);
    assert_eq!((d.radius, d.angle), (0.0, 0.0));
    assert_eq!(d.samples, 64);
    assert!(d.noncasters.is_empty());
    assert_eq!((d.origin, d.from.as_deref()), (None, None));
    assert_eq!(d.mode, ShadowMode::RayTraced);
    assert_eq!((d.blur, d.bias, d.map_resolution), (0.01, 0.01, 1024));
    assert_eq!(ShadowMode::default(), ShadowMode::RayTraced);
    assert_eq!((ShadowMode::RayTraced.name(), ShadowMode::Map.name()), ("raytrace", "map"));
    // Struct update syntax: what code that set only the colour writes.
    let s = Shadow { shadowcolor: [0.5, 0.5, 0.5], ..Default::default() };
    assert_eq!(s.samples, 64);
}

#[test]
fn each_shadow_field_is_read_and_the_others_default() {
    let d = Shadow::default();
    let shadow_of = |kind: &str, extra: &str| {
        only_light(&rig_of(&[&light(kind, extra)])).shadow.unwrap_or_else(|| panic!("{kind} with {extra}: no shadow"))
    };
    assert_eq!(shadow_of("spot", r#", "shadowradius": 0.15"#), Shadow { radius: 0.15, ..d.clone() });
    assert_eq!(shadow_of("omni", r#", "shadowradius": 0"#), Shadow { radius: 0.0, ..d.clone() });
    // Degrees in the file, radians in the model (from the literal's f64 value).
    assert_eq!(shadow_of("distant", r#", "shadowangle": 0.265"#), Shadow { angle: 0.265f64.to_radians() as f32, ..d.clone() });
    assert_eq!(shadow_of("distant", r#", "shadowangle": 90"#).angle, std::f32::consts::FRAC_PI_2);
    assert_eq!(shadow_of("rect", r#", "shadowsamples": 1"#), Shadow { samples: 1, ..d.clone() });
    assert_eq!(shadow_of("spot", r#", "shadowsamples": 4096"#).samples, 4096);
    assert_eq!(shadow_of("spot", r#", "shadowsamples": 32.0"#).samples, 32);
    assert_eq!(
        shadow_of("distant", r#", "shadownoncasters": [9, 0, 4294967295]"#),
        Shadow { noncasters: vec![9, 0, u32::MAX], ..d.clone() }
    );
    // An empty list switches the component on and links nothing out.
    assert_eq!(shadow_of("spot", r#", "shadownoncasters": []"#), d.clone());
    assert_eq!(shadow_of("rect", r#", "shadoworigin": [1, 2.5, -3]"#), Shadow { origin: Some([1.0, 2.5, -3.0]), ..d.clone() });
    assert_eq!(shadow_of("omni", r#", "shadoworigin": [0, 4, 0]"#).origin, Some([0.0, 4.0, 0.0]));
    for kind in ["spot", "omni", "distant"] {
        assert_eq!(shadow_of(kind, r#", "shadowmode": "map""#), Shadow { mode: ShadowMode::Map, ..d.clone() }, "{kind}");
    }
    assert_eq!(shadow_of("rect", r#", "shadowmode": "raytrace""#), d.clone());
    assert_eq!(
        shadow_of("spot", r#", "shadowmode": "map", "shadowblur": 0.5, "shadowbias": 0, "shadowmapres": 64"#),
        Shadow { mode: ShadowMode::Map, blur: 0.5, bias: 0.0, map_resolution: 64, ..d.clone() }
    );
    assert_eq!(shadow_of("distant", r#", "shadowmapres": 8192"#).map_resolution, 8192);
    assert_eq!(shadow_of("omni", r#", "shadowblur": 0"#).blur, 0.0);
}

#[test]
fn every_shadow_field_switches_the_shadow_on() {
    let cases: &[(&str, &str)] = &[
        ("spot", r#", "shadowradius": 0.1"#),
        ("distant", r#", "shadowangle": 0.5"#),
        ("rect", r#", "shadowsamples": 8"#),
        ("omni", r#", "shadownoncasters": [2]"#),
        ("rect", r#", "shadoworigin": [0, 3, 0]"#),
        ("spot", r#", "shadowmode": "raytrace""#),
        ("distant", r#", "shadowmode": "map""#),
        ("spot", r#", "shadowblur": 0.02"#),
        ("omni", r#", "shadowbias": 0.02"#),
        ("distant", r#", "shadowmapres": 2048"#),
    ];
    for (kind, extra) in cases {
        let l = only_light(&rig_of(&[&light(kind, extra)]));
        assert_ne!(l.components() & Components::SHADOW, 0, "{kind} with {extra}");
    }
    // shadowfrom too (it needs a light to share).
    let rig = parse_ok(&rig_of(&[&spot(r#", "shadowfrom": "bulb""#), &omni("bulb", r#", "shadow": true"#)]));
    assert_ne!(rig.lights[0].components() & Components::SHADOW, 0);
}

#[test]
fn only_non_default_shadow_fields_are_written() {
    let mut l = Light::new("key", LightType::Spot, [0.0, 2.0, 4.0]);
    l.shadow = Some(Shadow::default());
    let text = rig_to_json(&Rig { light_groups: Vec::new(), lights: vec![l.clone()] });
    assert!(text.contains(r#""shadow": true, "shadowcolor": [0, 0, 0]"#), "{text}");
    for field in [
        "shadowmode",
        "shadowradius",
        "shadowangle",
        "shadowsamples",
        "shadoworigin",
        "shadowblur",
        "shadowbias",
        "shadowmapres",
        "shadownoncasters",
        "shadowfrom",
    ] {
        assert!(!text.contains(field), "{field} written:\n{text}");
    }
    l.shadow =
        Some(Shadow { radius: 0.15, samples: 32, mode: ShadowMode::Map, map_resolution: 2048, noncasters: vec![9], ..Shadow::default() });
    let text = rig_to_json(&Rig { light_groups: Vec::new(), lights: vec![l] });
    assert!(text.contains(r#""shadowmode": "map", "shadowradius": 0.15, "shadowsamples": 32"#), "{text}");
    assert!(text.contains(r#""shadowmapres": 2048"#), "{text}");
    assert!(text.contains(r#""shadownoncasters": [9]"#), "{text}");
    assert!(!text.contains("shadowblur") && !text.contains("shadowbias"), "{text}");
}

#[test]
fn shadow_angles_are_written_in_degrees_and_read_back_exactly() {
    let text = rig_of(&[&light("distant", r#", "shadowangle": 0.265"#)]);
    let rig = parse_ok(&text);
    let written = rig_to_json(&rig);
    assert!(written.contains(r#""shadowangle": 0.265"#), "{written}");
    round_trip(&rig);
    // Angles that came from no literal (set in code) round-trip too.
    let mut lights = Vec::new();
    let mut bits = 0x3000_0000u32; // ~4.7e-10 rad
    while bits <= std::f32::consts::FRAC_PI_2.to_bits() {
        let mut l = Light::new(&format!("sun{}", lights.len()), LightType::Distant, [0.0, 5.0, 3.0]);
        l.shadow = Some(Shadow { angle: f32::from_bits(bits), ..Shadow::default() });
        lights.push(l);
        bits += 0x0004_1a3b;
    }
    assert!(lights.len() > 400, "{}", lights.len());
    round_trip(&Rig { light_groups: Vec::new(), lights });
}

// ---------------------------------------------------------------------------------------------
// names, types, required fields, version

refusal!(
    duplicate_names,
    format!("{}, {}", spot(""), spot("")),
    ["light \"key\" (lights[1])", "field \"name\"", "duplicate name: lights[0] is also called \"key\""]
);
refusal!(missing_name_is_reported_by_index, r#"{"type": "omni", "position": [0, 1, 0]}"#, ["lights[0]", "field \"name\"", "missing"]);
refusal!(
    empty_name_is_reported_by_index,
    r#"{"name": "", "type": "omni", "position": [0, 1, 0]}"#,
    ["lights[0]", "field \"name\"", "is empty"]
);
refusal!(
    name_not_a_string,
    r#"{"name": 7, "type": "omni", "position": [0, 1, 0]}"#,
    ["lights[0]", "field \"name\"", "expected a string, found a number"]
);
refusal!(
    missing_type,
    r#"{"name": "key", "position": [0, 1, 0]}"#,
    ["light \"key\"", "field \"type\"", "missing (one of spot, omni, distant, rect, dome, shader)"]
);
refusal!(
    unknown_type_suggests,
    r#"{"name": "key", "type": "sport", "position": [0, 1, 0], "aim": [0, 0, -1]}"#,
    ["light \"key\"", "field \"type\"", "unknown light type \"sport\" (did you mean \"spot\"?)"]
);
refusal!(
    missing_position,
    r#"{"name": "key", "type": "spot", "aim": [0, 0, 0]}"#,
    ["light \"key\"", "field \"position\"", "missing (required for a spot light)"]
);
refusal!(
    missing_aim,
    r#"{"name": "key", "type": "rect", "position": [0, 1, 0]}"#,
    ["light \"key\"", "field \"aim\"", "missing (required for a rect light"]
);
refusal!(
    dome_without_environment,
    r#"{"name": "key", "type": "dome"}"#,
    ["light \"key\"", "field \"environment\"", "missing (a dome needs"]
);
refusal!(
    dome_with_both_environments,
    light("dome", r#", "environment": "sky.png", "environment_color": [1, 1, 1]"#),
    ["light \"key\"", "field \"environment_color\"", "both \"environment\" and \"environment_color\" are given"]
);
refusal!(light_not_an_object, "42", ["lights[0]", "expected an object (a light), found a number"]);
refusal!(
    shadow_false_with_shadowcolor,
    spot(r#", "shadow": false, "shadowcolor": [0, 0, 0]"#),
    ["light \"key\"", "field \"shadowcolor\"", "is given but \"shadow\" is false"]
);

#[test]
fn unnamed_light_problems_are_reported_by_index() {
    let (message, count) = refuse(&rig_of(&[&spot(""), r#"{"type": "omni", "position": [0, 1, 0], "intensity": -1}"#]));
    assert_eq!(count, 2, "{message}");
    assert_line(&message, &["rig.json: lights[1]: field \"intensity\": -1 is out of range"]);
}

#[test]
fn version_other_than_1_is_refused() {
    let text = rig_of(&[&spot("")]).replace("\"relit_rig\": 1", "\"relit_rig\": 2");
    let err = parse(&text).unwrap_err();
    assert_eq!(err.to_string(), "rig.json: field \"relit_rig\": version 2 is not supported (this relit reads version 1)");
    let text = rig_of(&[&spot("")]).replace("\"relit_rig\": 1", "\"relit_rig\": \"1\"");
    assert_line(&refuse(&text).0, &["field \"relit_rig\"", "expected the format version (the number 1), found a string"]);
}

#[test]
fn missing_version_is_refused_and_the_lights_still_checked() {
    let text = rig_of(&[&spot(r#", "intensity": -1"#)]).replace("\"relit_rig\": 1,", "");
    let (message, count) = refuse(&text);
    assert_eq!(count, 2, "{message}");
    assert_line(&message, &["field \"relit_rig\"", "missing (a rig file starts with \"relit_rig\": 1)"]);
    assert_line(&message, &["light \"key\"", "field \"intensity\""]);
}

#[test]
fn top_level_must_be_a_rig_object() {
    assert_line(&refuse("[1, 2]").0, &["rig.json: expected an object {\"relit_rig\": 1, \"lights\": [...]}, found an array"]);
    assert_line(&refuse(r#"{"relit_rig": 1, "lights": {}}"#).0, &["field \"lights\"", "expected an array of lights, found an object"]);
    assert_line(&refuse(r#"{"relit_rig": 1}"#).0, &["field \"lights\"", "missing"]);
}

// ---------------------------------------------------------------------------------------------
// images

#[test]
fn unloadable_image_names_the_light_the_field_and_the_loader_message() {
    let text = rig_of(&[&spot(r#", "cookie": "does_not_exist.png""#)]);
    let err = parse_rig(&text, "rig.json", &png_loader).unwrap_err();
    assert_line(
        &err.to_string(),
        &["rig.json: light \"key\": field \"cookie\": cannot load image \"does_not_exist.png\": does_not_exist.png:"],
    );
    let text = rig_of(&[&light("dome", r#", "environment": "env.exr""#)]);
    let err = parse_rig(&text, "rig.json", &|_: &Path| Err("EXR is not supported yet".to_string())).unwrap_err();
    assert_line(&err.to_string(), &["light \"key\"", "field \"environment\"", "cannot load image \"env.exr\": EXR is not supported yet"]);
}

#[test]
fn empty_image_from_the_loader_is_refused() {
    let text = rig_of(&[&spot(r#", "cookie": "empty.png""#)]);
    let loader = |_: &Path| Ok(Image { source: String::new(), width: 0, height: 0, rgb: vec![] });
    let err = parse_rig(&text, "rig.json", &loader).unwrap_err();
    assert_line(&err.to_string(), &["light \"key\"", "field \"cookie\"", "image \"empty.png\" is unusable: 0 x 0 pixels"]);
}

#[test]
fn images_are_loaded_by_the_path_the_file_gives_and_keep_it_as_source() {
    let asked = std::cell::RefCell::new(Vec::new());
    let loader = |p: &Path| {
        asked.borrow_mut().push(p.to_path_buf());
        synthetic(p)
    };
    let text = rig_of(&[&spot(r#", "cookie": "slides/window.png""#), r#"{"name": "env", "type": "dome", "environment": "sky.png"}"#]);
    let rig = parse_rig(&text, "rig.json", &loader).unwrap();
    assert_eq!(*asked.borrow(), vec![PathBuf::from("slides/window.png"), PathBuf::from("sky.png")]);
    let cookie = rig.lights[0].cookie.as_ref().unwrap();
    assert_eq!(cookie.source, "slides/window.png");
    assert_eq!(cookie.rgb, synthetic(Path::new("slides/window.png")).unwrap().rgb);
    assert_eq!(rig.lights[1].environment.as_ref().unwrap().source, "sky.png");
}

#[test]
fn environment_color_becomes_a_1x1_image() {
    let l = only_light(&rig_of(&[r#"{"name": "sky", "type": "dome", "environment_color": [0.25, 0.5, 2]}"#]));
    let env = l.environment.unwrap();
    assert_eq!((env.width, env.height, env.rgb.as_slice(), env.source.as_str()), (1, 1, &[0.25f32, 0.5, 2.0][..], ""));
}

#[test]
fn load_rig_resolves_images_against_the_rig_folder_and_reports_missing_files() {
    let rig = load_rig(&examples().join("all_components.json"), &png_loader).unwrap();
    let cookie = rig.lights[0].cookie.as_ref().unwrap();
    assert_eq!((cookie.width, cookie.height), (32, 32));
    assert_eq!(cookie.source, "cookie.png");
    let err = load_rig(&examples().join("no_such_rig.json"), &png_loader).unwrap_err();
    assert!(matches!(err, RigError::Read { .. }), "{err}");
    assert!(err.to_string().contains("no_such_rig.json: cannot read the rig file"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// all problems at once

#[test]
fn every_problem_of_a_file_is_reported_one_per_line() {
    let text = rig_of(&[
        &spot(r#", "roundness": -1, "intensity": NaN, "roudness": 2"#),
        r#"{"name": "fill", "type": "omni", "position": [0, 1, 0], "width": 0.4, "include": [1], "exclude": [2]}"#,
        r#"{"type": "distant", "position": [0, 1, 0], "aim": [0, 1, 0]}"#,
        r#"{"name": "sky", "type": "dome", "environment_color": [1, 1], "shadow": true}"#,
        &spot(r#", "falloffdist": 0"#),
    ]);
    let err = parse(&text).unwrap_err();
    let message = err.to_string();
    // In file order; each names the light, the field and the reason.
    let expected = [
        r#"rig.json: light "key": field "roundness": -1 is out of range (must be >= 0)"#,
        r#"rig.json: light "key": field "intensity": NaN is not a finite number"#,
        r#"rig.json: light "key": field "roudness": unknown field (did you mean "roundness"?)"#,
        r#"rig.json: light "fill": field "width": the shape component is not allowed on an omni light"#,
        r#"rig.json: light "fill": field "exclude": both "include" and "exclude" are given"#,
        r#"rig.json: lights[2]: field "name": missing"#,
        r#"rig.json: lights[2]: field "aim": is the same point as position"#,
        r#"rig.json: light "sky": field "environment_color": expected 3 numbers, found 2"#,
        r#"rig.json: light "sky": field "shadow": the shadow component is not allowed on a dome light"#,
        r#"rig.json: light "key" (lights[4]): field "name": duplicate name"#,
        r#"rig.json: light "key" (lights[4]): field "falloffdist": 0 is out of range (must be > 0)"#,
    ];
    let lines: Vec<&str> = message.lines().collect();
    assert_eq!(lines.len(), expected.len(), "{message}");
    assert_eq!(err.problems().len(), expected.len(), "{message}");
    for (line, want) in lines.iter().zip(expected) {
        assert!(line.starts_with(want), "expected a line starting with\n{want}\nin:\n{message}");
    }
}

// ---------------------------------------------------------------------------------------------
// JSON syntax errors name line and column

fn syntax(text: &str) -> (u32, u32, String) {
    match parse(text) {
        Err(RigError::Syntax { line, column, message, .. }) => (line, column, message),
        other => panic!("expected a syntax error, got {other:?}"),
    }
}

#[test]
fn syntax_error_names_line_and_column() {
    let text = "{\n  \"relit_rig\": 1,\n  \"lights\": [\n    {\"name\": \"key\" \"type\": \"spot\"}\n  ]\n}\n";
    let (line, column, message) = syntax(text);
    assert_eq!((line, column), (4, 20), "{message}");
    assert!(message.contains("expected ',' or '}'"), "{message}");
    let err = parse(text).unwrap_err().to_string();
    assert!(err.starts_with("rig.json: line 4, column 20: JSON syntax error: "), "{err}");
}

#[test]
fn syntax_errors_of_several_kinds() {
    assert_eq!(syntax("{\"relit_rig\": 1,\n \"lights\": [1,]}").0, 2);
    let (l, c, m) = syntax("{\"relit_rig\": 1, \"lights\": [1,]}");
    assert_eq!((l, c), (1, 31), "{m}");
    assert!(m.contains("trailing ','"), "{m}");
    let (l, c, m) = syntax("{\"lights\": [{\"name\": hello}]}");
    assert_eq!((l, c), (1, 22), "{m}");
    assert!(m.contains("unexpected word 'hello' (strings need double quotes)"), "{m}");
    let (_, _, m) = syntax("{\"name\": \"unterminated}");
    assert!(m.contains("unterminated string"), "{m}");
    let (l, c, m) = syntax("");
    assert_eq!((l, c), (1, 1));
    assert!(m.contains("end of file"), "{m}");
    let (l, c, _) = syntax("{} x");
    assert_eq!((l, c), (1, 4));
    // Columns count characters, not bytes.
    let (l, c, _) = syntax("{\"é\": 1 2}");
    assert_eq!((l, c), (1, 9));
}

#[test]
fn hostile_nesting_is_a_syntax_error_not_a_crash() {
    let text = "[".repeat(100_000);
    let (_, _, m) = syntax(&text);
    assert!(m.contains("nested deeper than"), "{m}");
}

// ---------------------------------------------------------------------------------------------
// defaults, components, order

#[test]
fn defaults_fill_in() {
    let l = only_light(&rig_of(&[&spot("")]));
    assert_eq!(l.name, "key");
    assert_eq!(l.kind, LightType::Spot);
    assert_eq!(l.position, [0.0, 2.0, 4.0]);
    assert_eq!(l.aim, [0.0, 1.0, 0.0]);
    assert_eq!(l.up, [0.0, 1.0, 0.0]);
    assert_eq!(l.color, [1.0, 1.0, 1.0]);
    assert_eq!((l.intensity, l.exposure, l.diffuse, l.specular), (1.0, 0.0, 1.0, 1.0));
    assert_eq!((l.mute, l.solo), (false, false));
    assert_eq!(l.components(), Components::DIFFUSE | Components::SPECULAR);
    assert!(l.blockers.is_empty() && l.cookie.is_none() && l.environment.is_none());

    // An enabled component's missing fields take the model's defaults.
    let l =
        only_light(&rig_of(&[&spot(r#", "width": 0.3, "cutoff": 9, "maxintensity": 2, "barntop": 0.2, "noiseamp": 0.5, "shadow": true"#)]));
    assert_eq!(l.shape, Some(Shape { width: 0.3, ..Shape::default() }));
    assert_eq!(l.zrange, Some(ZRange { cutoff: 9.0, ..ZRange::default() }));
    assert_eq!(l.falloff, Some(Falloff { maxintensity: 2.0, ..Falloff::default() }));
    assert_eq!(l.barndoors, Some(BarnDoors { top: 0.2, ..BarnDoors::default() }));
    assert_eq!(l.noise, Some(Noise { noiseamp: 0.5, ..Noise::default() }));
    assert_eq!(l.shadow, Some(Shadow::default()));

    // A blocker needs only its centre.
    let l = only_light(&rig_of(&[&spot(r#", "blockers": [{"center": [1, 2, 3]}]"#)]));
    let b = &l.blockers[0];
    assert_eq!((b.name.as_str(), b.center, b.xaxis, b.yaxis), ("", [1.0, 2.0, 3.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]));
    assert!(b.width > 0.0 && b.height > 0.0 && b.wedge >= 0.0 && b.hedge >= 0.0 && b.roundness >= 0.0);

    // Omni and dome lights may leave out aim (and a dome its position): they look down -Z.
    let l = only_light(&rig_of(&[r#"{"name": "bulb", "type": "omni", "position": [1, 2, 3]}"#]));
    assert_eq!(l.aim, [1.0, 2.0, 2.0]);
    let l = only_light(&rig_of(&[r#"{"name": "sky", "type": "dome", "environment_color": [1, 1, 1]}"#]));
    assert_eq!((l.position, l.aim), ([0.0; 3], [0.0, 0.0, -1.0]));
    // A rect without size is 1 x 1.
    assert_eq!(only_light(&rig_of(&[&light("rect", "")])).area_size, [1.0, 1.0]);
    assert_eq!(only_light(&rig_of(&[&light("rect", r#", "size": [2, 0.5]"#)])).area_size, [2.0, 0.5]);
}

#[test]
fn each_component_is_detected_from_any_of_its_fields() {
    let base = Components::DIFFUSE | Components::SPECULAR;
    let cases: &[(&str, &str, u32)] = &[
        ("spot", r#", "width": 0.5"#, Components::SHAPE),
        ("spot", r#", "beamdistribution": 1"#, Components::SHAPE),
        ("distant", r#", "sheary": 0.1"#, Components::SHAPE),
        ("spot", r#", "faredge": 1"#, Components::ZRANGE),
        ("omni", r#", "cuton": 1"#, Components::ZRANGE),
        ("spot", r#", "falloffdist": 2"#, Components::FALLOFF),
        ("rect", r#", "falloff": 1"#, Components::FALLOFF),
        ("spot", r#", "barnsoftness": 0.1"#, Components::BARNDOORS),
        ("distant", r#", "barnleft": 0.1"#, Components::BARNDOORS),
        ("spot", r#", "cookie": "c.png""#, Components::COOKIE),
        ("spot", r#", "noiseoffset": [1, 2]"#, Components::NOISE),
        ("omni", r#", "noisefreq": 2"#, Components::NOISE),
        ("spot", r#", "blockers": [{"center": [0, 1, 1]}]"#, Components::BLOCKERS),
        ("rect", r#", "blockers": [{"center": [0, 1, 1]}]"#, Components::BLOCKERS),
        ("spot", r#", "blockers": []"#, 0),
        ("spot", r#", "shadow": true"#, Components::SHADOW),
        ("spot", r#", "shadowcolor": [0.1, 0.1, 0.1]"#, Components::SHADOW),
        ("spot", r#", "shadow": false"#, 0),
        ("omni", r#", "shadowradius": 0.1"#, Components::SHADOW),
        ("distant", r#", "shadowangle": 0.3"#, Components::SHADOW),
        ("rect", r#", "shadowsamples": 16"#, Components::SHADOW),
        ("distant", r#", "shadowmode": "map""#, Components::SHADOW),
        ("spot", r#", "shadownoncasters": []"#, Components::SHADOW),
        ("spot", r#", "include": [4]"#, Components::LINKING),
        ("dome", r#", "exclude": [4]"#, Components::LINKING),
        ("spot", r#", "mute": true, "exposure": 1"#, 0),
    ];
    for (kind, extra, bits) in cases {
        let rig = parse_rig(&rig_of(&[&light(kind, extra)]), "rig.json", &synthetic).unwrap_or_else(|e| panic!("{kind} with {extra}: {e}"));
        assert_eq!(rig.lights[0].components(), base | bits, "{kind} with {extra}");
    }
    // The contribution multipliers switch the diffuse / specular terms.
    assert_eq!(only_light(&rig_of(&[&spot(r#", "specular": 0"#)])).components(), Components::DIFFUSE);
    assert_eq!(only_light(&rig_of(&[&spot(r#", "diffuse": 0"#)])).components(), Components::SPECULAR);
    // Every component at once.
    let all = parse_rig(&std::fs::read_to_string(examples().join("all_components.json")).unwrap(), "all", &synthetic).unwrap();
    assert_eq!(all.lights[0].components(), Components::ALL, "spot_everything");
}

#[test]
fn lights_keep_file_order() {
    let names = ["zeta", "alpha", "mid", "beta"];
    let lights: Vec<String> = names.iter().map(|n| format!(r#"{{"name": "{n}", "type": "omni", "position": [0, 1, 0]}}"#)).collect();
    let refs: Vec<&str> = lights.iter().map(String::as_str).collect();
    let rig = parse_ok(&rig_of(&refs));
    assert_eq!(rig.lights.iter().map(|l| l.name.as_str()).collect::<Vec<_>>(), names);
}

#[test]
fn an_empty_rig_is_valid() {
    assert!(parse_ok(r#"{"relit_rig": 1, "lights": []}"#).lights.is_empty());
}

// ---------------------------------------------------------------------------------------------
// the example files

#[test]
fn demo_rig_parses() {
    let rig = load_rig(&examples().join("demo.json"), &no_images).unwrap_or_else(|e| panic!("{e}"));
    assert!((5..=8).contains(&rig.lights.len()));
    let by = |name: &str| rig.lights.iter().find(|l| l.name == name).unwrap_or_else(|| panic!("no light {name}"));
    let key = by("key");
    assert_eq!(key.kind, LightType::Spot);
    assert!(key.components() & Components::SHAPE != 0 && key.components() & Components::BARNDOORS != 0);
    let kinds: Vec<LightType> = rig.lights.iter().map(|l| l.kind).collect();
    for k in [LightType::Spot, LightType::Dome] {
        assert!(kinds.contains(&k), "{k:?}");
    }
    assert!(kinds.contains(&LightType::Distant) || kinds.contains(&LightType::Rect));
    let has = |bit| rig.lights.iter().any(|l| l.components() & bit != 0);
    assert!(has(Components::BLOCKERS) && has(Components::NOISE) && has(Components::LINKING) && has(Components::SHADOW));
    assert!(rig.lights.iter().any(|l| matches!(&l.linking, Some(Linking::Include(ids)) if ids.contains(&4))));
    // The dome is a constant colour: no image file needed.
    assert_eq!(by("sky").environment.as_ref().map(|e| (e.width, e.height)), Some((1, 1)));
    // The key's shadow is soft; the sun's is hard and the light panel casts none of it.
    let ks = key.shadow.as_ref().expect("the key has a shadow");
    assert_eq!((ks.radius, ks.samples, ks.mode), (0.15, 32, ShadowMode::RayTraced));
    let sun = by("sun").shadow.as_ref().expect("the sun has a shadow");
    assert_eq!((sun.angle, sun.noncasters.as_slice()), (0.0, &[9][..]));
}

#[test]
fn all_components_rig_parses_with_real_images() {
    let rig = load_rig(&examples().join("all_components.json"), &png_loader).unwrap_or_else(|e| panic!("{e}"));
    let types: Vec<LightType> = rig.lights.iter().map(|l| l.kind).collect();
    for k in [LightType::Spot, LightType::Omni, LightType::Distant, LightType::Rect, LightType::Dome] {
        assert!(types.contains(&k), "{k:?}");
    }
    let everything = &rig.lights[0];
    assert_eq!(everything.components(), Components::ALL);
    assert_eq!(everything.blockers.len(), 2);
    assert_eq!(everything.linking, Some(Linking::Include(vec![4, 5])));
    // cookie.png: a window, black frame and mullions, bright panes (row 0 is the top).
    let c = everything.cookie.as_ref().unwrap();
    let at = |x: u32, y: u32| c.rgb[((y * c.width + x) * 3) as usize];
    assert_eq!((at(0, 0), at(15, 8), at(8, 15)), (0.0, 0.0, 0.0));
    assert!(at(8, 8) > 0.9 && at(24, 24) > 0.9);
    let env = rig.lights.iter().find(|l| l.name == "dome_image").unwrap().environment.as_ref().unwrap();
    assert_eq!((env.width, env.height, env.source.as_str()), (32, 16, "sky.png"));
    // Rows go from the zenith (blue) to the ground (brown).
    let (top_b, bottom_b) = (env.rgb[2], env.rgb[(15 * 32) as usize * 3 + 2]);
    assert!(top_b > bottom_b);
    // Every shadow field is given a value other than its default somewhere.
    let d = Shadow::default();
    let shadows: Vec<&Shadow> = rig.lights.iter().filter_map(|l| l.shadow.as_ref()).collect();
    let any = |f: &dyn Fn(&Shadow) -> bool| shadows.iter().any(|s| f(s));
    assert!(any(&|s| s.shadowcolor != d.shadowcolor), "shadowcolor");
    assert!(any(&|s| s.radius != d.radius), "shadowradius");
    assert!(any(&|s| s.angle != d.angle), "shadowangle");
    assert!(any(&|s| s.samples != d.samples), "shadowsamples");
    assert!(any(&|s| !s.noncasters.is_empty()), "shadownoncasters");
    assert!(any(&|s| s.origin.is_some()), "shadoworigin");
    assert!(any(&|s| s.from.is_some()), "shadowfrom");
    assert!(any(&|s| s.mode == ShadowMode::Map), "shadowmode");
    assert!(any(&|s| s.blur != d.blur), "shadowblur");
    assert!(any(&|s| s.bias != d.bias), "shadowbias");
    assert!(any(&|s| s.map_resolution != d.map_resolution), "shadowmapres");
    let by = |name: &str| rig.lights.iter().find(|l| l.name == name).unwrap();
    let sun = by("distant_allowed").shadow.as_ref().unwrap();
    assert_eq!(sun.angle, 0.265f64.to_radians() as f32);
    let shared = by("nonspecular_fill").shadow.as_ref().unwrap();
    assert_eq!(shared.from.as_deref(), Some("omni_allowed"));
    assert_eq!(by("omni_allowed").shadow.as_ref().unwrap().mode, ShadowMode::Map);
}

// ---------------------------------------------------------------------------------------------
// writing back

fn round_trip(rig: &Rig) {
    let text = rig_to_json(rig);
    let back = parse_rig(&text, "written.json", &synthetic).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(&back, rig, "written as:\n{text}");
    // Writing is stable.
    assert_eq!(rig_to_json(&back), text);
}

#[test]
fn example_rigs_round_trip() {
    for file in ["demo.json", "all_components.json"] {
        // parse_rig, not load_rig: the synthetic images are keyed by the path as written, and
        // the written rig must give the same paths.
        let text = std::fs::read_to_string(examples().join(file)).unwrap();
        let rig = parse_rig(&text, file, &synthetic).unwrap_or_else(|e| panic!("{e}"));
        round_trip(&rig);
    }
}

#[test]
fn a_rig_built_in_code_round_trips() {
    let mut spot = Light::new("quote \" and \\ back", LightType::Spot, [0.1, 2.0, 3.0]);
    spot.aim = [0.0, 1.0 / 3.0, -1.0];
    spot.color = [1.0e-7, 0.3, 123456.79];
    spot.exposure = -1.5;
    spot.shape = Some(Shape::default());
    spot.zrange = Some(ZRange::default());
    spot.falloff = Some(Falloff::default());
    spot.barndoors = Some(BarnDoors::default());
    spot.noise = Some(Noise::default());
    spot.shadow = Some(Shadow { shadowcolor: [0.1, 0.2, 0.3], ..Shadow::default() });
    spot.linking = Some(Linking::Exclude(vec![1, 2, 3]));
    spot.blockers = vec![
        Blocker {
            name: "b".into(),
            center: [1.0, 2.0, 3.0],
            xaxis: [1.0, 0.0, 0.0],
            yaxis: [0.0, 0.0, 1.0],
            width: 0.5,
            height: 0.25,
            wedge: 0.0,
            hedge: 0.1,
            roundness: 0.0,
        },
        Blocker {
            name: String::new(),
            center: [0.0; 3],
            xaxis: [0.0, 1.0, 0.0],
            yaxis: [0.0, 0.0, 1.0],
            width: 1.0,
            height: 1.0,
            wedge: 0.1,
            hedge: 0.1,
            roundness: 3.0,
        },
    ];
    let mut cookie = synthetic(Path::new("c.png")).unwrap();
    cookie.source = "c.png".into();
    spot.cookie = Some(cookie);
    spot.mute = true;
    let mut rect = Light::new("rect", LightType::Rect, [0.0, 3.0, 0.0]);
    rect.area_size = [2.0, 0.5];
    rect.up = [0.0, 0.0, 1.0];
    rect.shadow = Some(Shadow { samples: 7, origin: Some([0.25, 3.5, -0.125]), noncasters: vec![4, 1], ..Shadow::default() });
    let mut bulb = Light::new("bulb", LightType::Omni, [1.0, 2.0, 0.5]);
    bulb.shadow = Some(Shadow {
        shadowcolor: [0.2, 0.1, 0.0],
        radius: 0.05,
        samples: 4096,
        origin: Some([1.0, 2.5, 0.5]),
        mode: ShadowMode::Map,
        blur: 0.5,
        bias: 0.0,
        map_resolution: 8192,
        ..Shadow::default()
    });
    let mut sun = Light::new("sun", LightType::Distant, [5.0, 8.0, 3.0]);
    sun.shadow =
        Some(Shadow { angle: 0.004_65, samples: 1, noncasters: vec![9], blur: 0.0, bias: 0.25, map_resolution: 64, ..Shadow::default() });
    let mut kicker = Light::new("kicker", LightType::Spot, [1.0, 2.0, 3.0]);
    kicker.shadow = Some(Shadow { shadowcolor: [0.3, 0.3, 0.3], from: Some("bulb".into()), ..Shadow::default() });
    let mut dome = Light::new("dome", LightType::Dome, [0.0; 3]);
    dome.environment = Some(relit_compute::light::rig::constant_image([0.2, 0.3, 0.4]));
    dome.solo = true;
    dome.diffuse = 0.0;
    round_trip(&Rig { light_groups: Vec::new(), lights: vec![spot, rect, bulb, sun, kicker, dome] });
    round_trip(&Rig::default());
}

#[test]
fn the_example_in_docs_rig_md_parses() {
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/rig.md")).unwrap();
    let start = doc.find("```json\n").expect("docs/rig.md has a json example") + "```json\n".len();
    let text = &doc[start..start + doc[start..].find("```").unwrap()];
    let rig = parse_rig(text, "docs/rig.md", &synthetic).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(rig.lights.len(), 5);
    assert_eq!(rig.lights[0].components(), Components::ALL);
    round_trip(&rig);
    // Every other JSON example on the page is a whole rig that parses too.
    let blocks: Vec<&str> = doc.split("```json\n").skip(1).map(|b| &b[..b.find("```").unwrap()]).collect();
    assert!(blocks.len() >= 2, "docs/rig.md has a shadows example");
    for (i, text) in blocks.iter().enumerate() {
        let rig = parse_rig(text, "docs/rig.md", &synthetic).unwrap_or_else(|e| panic!("example {i} of docs/rig.md:\n{e}"));
        round_trip(&rig);
    }
}

refusal!(
    shadowwhilemoving_unknown_suggests,
    spot(r#", "shadowwhilemoving": "lst""#),
    [
        "light \"key\"",
        "field \"shadowwhilemoving\"",
        "unknown what to show while the light moves \"lst\" (did you mean \"last\"?); one of last, none"
    ]
);

#[test]
fn shadowwhilemoving_reads_switches_the_shadow_on_and_round_trips() {
    use relit_compute::light::model::WhileMoving;
    let l = only_light(&rig_of(&[&spot(r#", "shadowwhilemoving": "none""#)]));
    let s = l.shadow.as_ref().expect("shadowwhilemoving switches the shadow on");
    assert_eq!(s.while_moving, WhileMoving::None);
    let d = only_light(&rig_of(&[&spot(r#", "shadow": true"#)]));
    assert_eq!(d.shadow.unwrap().while_moving, WhileMoving::Last);
    let rig = parse_ok(&rig_of(&[&spot(r#", "shadowwhilemoving": "none""#)]));
    let text = relit_compute::light::rig::rig_to_json(&rig);
    assert!(text.contains("\"shadowwhilemoving\": \"none\""), "{text}");
    assert_eq!(parse_ok(&text), rig);
}

// ---------------------------------------------------------------------------------------------
// docs/rig.md's field tables come from the field table

/// The tables between docs/rig.md's `GENERATED TABLE` markers are what the field table renders;
/// `RELIT_WRITE_DOCS=1` rewrites them (the only way they change).
#[test]
fn docs_rig_md_field_tables_are_generated_from_the_field_table() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/rig.md");
    let doc = std::fs::read_to_string(&path).unwrap();
    let want = relit_compute::light::rig::update_doc_tables(&doc).unwrap_or_else(|e| panic!("docs/rig.md: {e}"));
    if std::env::var("RELIT_WRITE_DOCS").as_deref() == Ok("1") {
        if want != doc {
            // Written aside and renamed: the other tests read the page meanwhile.
            let tmp = path.with_extension("md.tmp");
            std::fs::write(&tmp, &want).unwrap();
            std::fs::rename(&tmp, &path).unwrap();
        }
        return;
    }
    if want != doc {
        let line = doc.lines().zip(want.lines()).position(|(a, b)| a != b).map_or(doc.lines().count().min(want.lines().count()), |i| i) + 1;
        panic!(
            "docs/rig.md's field tables differ from compute/src/light/rig/schema.rs (first at line {line}:\n  \
             docs:  {:?}\n  table: {:?}).\nRegenerate them (never by hand) with:\n  \
             RELIT_WRITE_DOCS=1 cargo test --release -p relit-compute --test rig docs_rig_md\n\
             in the environment CMake gives cargo (cmake/cargo.cmake: CARGO_TARGET_DIR, RELIT_ENGINE_LIB_DIR, RELIT_SPIRV_DIR)",
            doc.lines().nth(line - 1).unwrap_or(""),
            want.lines().nth(line - 1).unwrap_or("")
        );
    }
}

// ---------------------------------------------------------------------------------------------
// deltas (docs/rig.md, "Deltas"): a few fields of one light, on the model

use DeltaValue::{Clear, Flag, Links, Number, Text, Vector};

fn delta_with(light: &Light, fields: &[(&str, DeltaValue)], load: &dyn relit_compute::light::rig::Assets) -> Result<Light, RigError> {
    let fields: Vec<(String, DeltaValue)> = fields.iter().map(|(k, v)| (k.to_string(), v.clone())).collect();
    apply_delta(light, &fields, "delta", load)
}

fn delta(light: &Light, fields: &[(&str, DeltaValue)]) -> Result<Light, RigError> {
    delta_with(light, fields, &no_images)
}

fn delta_ok(light: &Light, fields: &[(&str, DeltaValue)]) -> Light {
    delta(light, fields).unwrap_or_else(|e| panic!("expected the delta to apply, got:\n{e}"))
}

/// The message of a refused delta, and how many problems it has.
fn delta_refused(light: &Light, fields: &[(&str, DeltaValue)]) -> (String, usize) {
    match delta(light, fields) {
        Ok(l) => panic!("expected the delta {fields:?} to be refused, got {l:?}"),
        Err(e) => (e.to_string(), e.problem_count()),
    }
}

/// A spot "key" with a shape, a shadow (soft, 16 samples), a blocker and linking.
fn rich_spot() -> Light {
    only_light(&rig_of(&[&spot(
        r#", "intensity": 20, "roundness": 0.5, "shadowradius": 0.1, "shadowsamples": 16,
        "blockers": [{"center": [0, 1.5, 2], "width": 0.3}], "include": [4, 5]"#,
    )]))
}

#[test]
fn a_delta_gives_what_editing_the_rig_file_gives() {
    // Set fields replace values; a field of an off component switches it on at its defaults.
    let edited = delta_ok(
        &rich_spot(),
        &[
            ("intensity", Number(7.5)),
            ("position", Vector(vec![1.0, 2.0, 3.0])),
            ("falloff", Number(2.0)),
            ("shadowmode", Text("map".into())),
            ("mute", Flag(true)),
            ("exclude", Clear),
        ],
    );
    let file = only_light(&rig_of(&[r#"{"name": "key", "type": "spot", "position": [1, 2, 3], "aim": [0, 1, 0],
        "intensity": 7.5, "roundness": 0.5, "shadowradius": 0.1, "shadowsamples": 16, "shadowmode": "map",
        "blockers": [{"center": [0, 1.5, 2], "width": 0.3}], "include": [4, 5], "falloff": 2, "mute": true}"#]));
    assert_eq!(edited, file);
    assert_eq!(edited.falloff, Some(Falloff::default()));
}

#[test]
fn blockers_in_a_delta_are_json_checked_as_in_a_rig_file() {
    let light = rich_spot();
    let two = r#"[{"name": "flag", "center": [0, 1, 2], "width": 0.5},
                  {"center": [1, 1, 1], "xaxis": [0, 0, 1], "roundness": 0}]"#;
    let edited = delta_ok(&light, &[("blockers", DeltaValue::Json(two.into()))]);
    let file = only_light(&rig_of(&[&spot(&format!(
        r#", "intensity": 20, "roundness": 0.5, "shadowradius": 0.1, "shadowsamples": 16,
        "blockers": {two}, "include": [4, 5]"#
    ))]));
    assert_eq!(edited, file);
    assert_eq!(edited.blockers.len(), 2);
    // Bad JSON names the field and where in the value; a bad blocker names its field, with no
    // position (a delta has no file), as any delta value's problem.
    let (e, n) = delta_refused(&light, &[("blockers", DeltaValue::Json("[{\"center\": [0, 1, 2],".into()))]);
    assert!(e.contains("\"blockers\"") && e.contains("not JSON") && e.contains("line 1"), "{e}");
    assert_eq!(n, 1);
    let (e, _) = delta_refused(&light, &[("blockers", DeltaValue::Json(r#"[{"center": [0, 1, 2], "width": -1}]"#.into()))]);
    assert!(e.contains("blockers[0].width") && !e.contains("line 1"), "{e}");
    // [] as JSON is blockers off, as the empty vector is.
    assert!(delta_ok(&light, &[("blockers", DeltaValue::Json("[]".into()))]).blockers.is_empty());
}

#[test]
fn shadow_false_in_a_delta_switches_the_shadow_off() {
    let light = rich_spot();
    assert!(light.shadow.is_some());
    let off = delta_ok(&light, &[("shadow", Flag(false))]);
    assert_eq!(off.shadow, None);
    assert_eq!(off.components() & Components::SHADOW, 0);
    // Everything else stays.
    assert_eq!(Light { shadow: light.shadow.clone(), ..off.clone() }, light);
    // Switched on again: the defaults, not the old fields (they were dropped).
    let on = delta_ok(&off, &[("shadow", Flag(true))]);
    assert_eq!(on.shadow, Some(Shadow::default()));
    // A shadow field beside "shadow": false in the same delta is refused, as in a file.
    let (m, n) = delta_refused(&light, &[("shadow", Flag(false)), ("shadowcolor", Vector(vec![0.1, 0.1, 0.1]))]);
    assert_line(&m, &["delta: light \"key\"", "field \"shadowcolor\"", "is given but \"shadow\" is false"]);
    assert_eq!(n, 1, "{m}");
    // Harmless on a light without a shadow, and on a dome.
    let dome = only_light(&rig_of(&[&self::light("dome", "")]));
    assert_eq!(delta_ok(&dome, &[("shadow", Flag(false))]), dome);
}

#[test]
fn empty_blockers_in_a_delta_switch_blockers_off() {
    let light = rich_spot();
    assert_eq!(light.blockers.len(), 1);
    for empty in [Vector(vec![]), Links(vec![], vec![])] {
        let off = delta_ok(&light, &[("blockers", empty)]);
        assert!(off.blockers.is_empty());
        assert_eq!(off.components() & Components::BLOCKERS, 0);
    }
    let (m, _) = delta_refused(&light, &[("blockers", Text("[]".into()))]);
    assert_line(&m, &["field \"blockers\"", "expected an array of blockers, found a string"]);
}

#[test]
fn clearing_a_field_gives_what_a_file_without_it_gives() {
    let light = rich_spot();
    // One field of a component: back to its default, the component stays on.
    let l = delta_ok(&light, &[("roundness", Clear)]);
    assert_eq!(l.shape, Some(Shape::default()));
    let l = delta_ok(&light, &[("shadowsamples", Clear)]);
    assert_eq!(l.shadow.as_ref().unwrap().samples, Shadow::default().samples);
    assert_eq!(l.shadow.as_ref().unwrap().radius, 0.1);
    // A base field: its default.
    let l = delta_ok(&light, &[("intensity", Clear), ("up", Clear)]);
    assert_eq!((l.intensity, l.up), (1.0, [0.0, 1.0, 0.0]));
    // A single-field component goes off.
    let l = delta_ok(&light, &[("include", Clear)]);
    assert_eq!(l.linking, None);
    let l = delta_ok(&light, &[("blockers", Clear)]);
    assert!(l.blockers.is_empty());
    // Every field of a component in one delta: off.
    let shape: Vec<(&str, DeltaValue)> =
        ["width", "height", "wedge", "hedge", "roundness", "shearx", "sheary", "beamdistribution"].iter().map(|k| (*k, Clear)).collect();
    assert_eq!(delta_ok(&light, &shape).shape, None);
    let shadow: Vec<(&str, DeltaValue)> = ["shadow", "shadowcolor", "shadowradius", "shadowsamples"].iter().map(|k| (*k, Clear)).collect();
    assert_eq!(delta_ok(&light, &shadow).shadow, None);
    // Only "shadow": the shadowcolor still switches it on (as in a file without "shadow").
    assert!(delta_ok(&light, &[("shadow", Clear)]).shadow.is_some());
    // A field the light does not have: nothing changes.
    assert_eq!(delta_ok(&light, &[("cookie", Clear), ("noiseamp", Clear)]), light);
    // A dome's position and an omni's aim are not required: their defaults.
    let bulb = only_light(&rig_of(&[&self::light("omni", r#", "aim": [3, 0, 0]"#)]));
    assert_eq!(delta_ok(&bulb, &[("aim", Clear)]).aim, [0.0, 2.0, 3.0]);
}

#[test]
fn a_required_field_cannot_be_cleared() {
    let light = rich_spot();
    for (key, why) in [
        ("name", "every light needs a unique, non-empty name"),
        ("type", "one of spot, omni, distant, rect, dome"),
        ("position", "required for a spot light"),
        ("aim", "required for a spot light"),
    ] {
        let (m, n) = delta_refused(&light, &[(key, Clear)]);
        assert_line(&m, &["delta: light \"key\"", &format!("field \"{key}\""), "cannot be cleared by a delta", why]);
        assert!(n >= 1, "{m}");
    }
    // A dome's only environment, whichever of the two it is.
    let dome = only_light(&rig_of(&[&self::light("dome", "")]));
    let (m, _) = delta_refused(&dome, &[("environment_color", Clear)]);
    assert_line(&m, &["field \"environment_color\"", "cannot be cleared by a delta", "a dome needs"]);
    // ... but it may be replaced by the other in the same delta.
    let l = delta_with(&dome, &[("environment_color", Clear), ("environment", Text("sky.png".into()))], &synthetic).unwrap();
    assert_eq!(l.environment.as_ref().unwrap().source, "sky.png");
    assert_eq!(delta_ok(&dome, &[("position", Clear)]).position, [0.0; 3]);
}

#[test]
fn a_delta_cannot_rename_a_light() {
    let light = rich_spot();
    let (m, n) = delta_refused(&light, &[("name", Text("fill".into()))]);
    assert_eq!(m, "delta: light \"key\": field \"name\": a delta cannot rename a light");
    assert_eq!(n, 1);
    // Its own name is no change.
    assert_eq!(delta_ok(&light, &[("name", Text("key".into()))]), light);
}

#[test]
fn a_delta_may_change_the_type_when_the_light_fits_the_new_one() {
    let light = rich_spot();
    // A spot with a shape becoming an omni: each shape field is named.
    let (m, n) = delta_refused(&light, &[("type", Text("omni".into()))]);
    for key in ["width", "height", "roundness", "beamdistribution"] {
        assert_line(&m, &[&format!("field \"{key}\""), "the shape component is not allowed on an omni light"]);
    }
    assert_eq!(n, 8, "{m}");
    // Cleared in the same delta, it fits.
    let mut fields: Vec<(&str, DeltaValue)> = vec![("type", Text("omni".into()))];
    fields.extend(["width", "height", "wedge", "hedge", "roundness", "shearx", "sheary", "beamdistribution"].iter().map(|k| (*k, Clear)));
    let omni = delta_ok(&light, &fields);
    assert_eq!((omni.kind, omni.shape.clone()), (LightType::Omni, None));
    assert_eq!(omni.shadow, light.shadow);
    // A spot becoming a rect: the rect's default size; radius is a spot's and omni's.
    let (m, _) = delta_refused(&omni, &[("type", Text("rect".into()))]);
    assert_line(&m, &["field \"shadowradius\"", "is for spot, omni and shader lights only, not a rect light"]);
    let rect = delta_ok(&omni, &[("type", Text("rect".into())), ("shadowradius", Clear)]);
    assert_eq!(rect.area_size, [1.0, 1.0]);
    // A rect becoming a spot keeps no size.
    let (m, _) = delta_refused(&rect, &[("type", Text("spot".into()))]);
    assert_line(&m, &["field \"size\"", "\"size\" is for rect lights only, not a spot light"]);
    assert_eq!(delta_ok(&rect, &[("type", Text("spot".into())), ("size", Clear)]).kind, LightType::Spot);
    // An unknown type, as in a file.
    let (m, _) = delta_refused(&light, &[("type", Text("sopt".into()))]);
    assert_line(&m, &["field \"type\"", "unknown light type \"sopt\" (did you mean \"spot\"?)"]);
}

#[test]
fn a_delta_s_problems_read_as_a_rig_file_s_all_at_once() {
    let light = rich_spot();
    let (m, n) = delta_refused(
        &light,
        &[
            ("intensity", Number(f64::NAN)),
            ("roundness", Number(-1.0)),
            ("colour", Vector(vec![1.0, 0.0, 0.0])),
            ("mute", Number(1.0)),
            ("color", Vector(vec![1.0, 0.0])),
            ("shadowsamples", Number(0.5)),
            ("include", Vector(vec![1.5])),
            ("falloff", Number(2.0)),
            ("falloff", Number(3.0)),
        ],
    );
    for parts in [
        &["delta: light \"key\": field \"intensity\": NaN is not a finite number"][..],
        &["field \"roundness\": -1 is out of range (must be >= 0)"],
        &["field \"colour\": unknown field (did you mean \"color\"?)"],
        &["field \"mute\": expected true or false, found a number"],
        &["field \"color\": expected 3 numbers, found 2"],
        &["field \"shadowsamples\": 0.5 is not an integer (must be an integer from 1 to 4096)"],
        &["field \"include\": element 0: 1.5 is not an object id"],
        &["field \"falloff\": given twice in the delta"],
    ] {
        assert_line(&m, parts);
    }
    assert_eq!(n, 8, "{m}");
    // The same values in a rig file give the same reasons.
    let (file, _) = refuse(&rig_of(&[&spot(r#", "intensity": NaN, "roundness": -1"#)]));
    assert_line(&file, &["field \"intensity\": NaN is not a finite number"]);
    assert_line(&file, &["field \"roundness\": -1 is out of range (must be >= 0)"]);
}

#[test]
fn a_delta_loads_new_images_and_keeps_the_light_s_own() {
    let light = only_light(&rig_of(&[&spot("")]));
    let with = delta_with(&light, &[("cookie", Text("c.png".into()))], &synthetic).unwrap();
    let cookie = with.cookie.clone().expect("the cookie switched on");
    assert_eq!(cookie.source, "c.png");
    assert_eq!(cookie.rgb, synthetic(Path::new("c.png")).unwrap().rgb);
    // A later delta does not load it again (no_images fails any load).
    let moved = delta_ok(&with, &[("intensity", Number(3.0))]);
    assert_eq!(moved.cookie, Some(cookie));
    // A loader's error names the field, as in a file.
    let (m, _) = delta_refused(&light, &[("cookie", Text("missing.png".into()))]);
    assert_line(&m, &["field \"cookie\"", "cannot load image \"missing.png\""]);
}

#[test]
fn shadowfrom_in_a_delta_is_checked_as_far_as_one_light_allows() {
    let rig = parse_ok(&rig_of(&[
        &spot(r#", "shadow": true"#),
        r#"{"name": "kicker", "type": "spot", "position": [1, 2, 4], "aim": [0, 1, 0], "shadowfrom": "key"}"#,
    ]));
    let kicker = &rig.lights[1];
    // A delta that leaves the sharing alone applies (it was checked with the rig).
    let moved = delta_ok(kicker, &[("position", Vector(vec![1.0, 3.0, 4.0]))]);
    assert_eq!(moved.shadow.as_ref().unwrap().from.as_deref(), Some("key"));
    // Itself, empty, or beside a mask field: refused with the rig file's messages.
    let (m, _) = delta_refused(kicker, &[("shadowfrom", Text("kicker".into()))]);
    assert_line(&m, &["field \"shadowfrom\"", "names the light itself"]);
    let (m, _) = delta_refused(kicker, &[("shadowfrom", Text(String::new()))]);
    assert_line(&m, &["field \"shadowfrom\"", "is empty"]);
    let (m, _) = delta_refused(kicker, &[("shadowradius", Number(0.2))]);
    assert_line(&m, &["field \"shadowradius\"", "is given but \"shadowfrom\" shares light \"key\"'s shadow mask"]);
    // Across the rig: the named light must have a shadow to share.
    let key_off = delta_ok(&rig.lights[0], &[("shadow", Flag(false))]);
    let e = check_shared_shadows_of(&[key_off, moved.clone()], "session").unwrap_err();
    assert_eq!(
        e.to_string(),
        "session: light \"kicker\": field \"shadowfrom\": light \"key\" has no shadow to share (give it \"shadow\": true)"
    );
    assert!(check_shared_shadows_of(&[rig.lights[0].clone(), moved], "session").is_ok());
}

/// The bound is not a benchmark: applying this delta is linear work of about 10 ms here (2
/// cores), while the JSON round trip this replaced took 15 s (a suggestion against every known
/// name for each unknown field, then a 5.4 MB message). 2 s leaves a 100x margin for a slow,
/// shared machine and still fails anything quadratic in the number of fields.
const HOSTILE_BOUND: std::time::Duration = std::time::Duration::from_secs(2);

#[test]
fn a_delta_of_100k_unknown_fields_is_refused_quickly_with_a_short_message() {
    let light = rich_spot();
    let fields: Vec<(String, DeltaValue)> = (0..100_000).map(|i| (format!("intensity{i}"), Number(1.0))).collect();
    let t = std::time::Instant::now();
    let e = apply_delta(&light, &fields, "delta", &no_images).unwrap_err();
    let message = e.to_string();
    let took = t.elapsed();
    assert!(took < HOSTILE_BOUND, "took {took:?}");
    assert_eq!(e.problem_count(), 100_000);
    assert_eq!(e.problems().len(), relit_compute::light::rig::MAX_PROBLEMS);
    assert_eq!(message.lines().count(), relit_compute::light::rig::SHOWN_PROBLEMS + 1, "{message}");
    assert!(message.ends_with("delta: ... and 99980 more problems (100000 in all)"), "{message}");
    // 21 lines of under 100 characters.
    assert!(message.len() < 2100, "{} bytes", message.len());
    assert_line(&message, &["field \"intensity0\"", "unknown field"]);
}

#[test]
fn a_rig_file_of_100k_unknown_fields_is_refused_quickly_with_a_short_message() {
    let fields: String = (0..100_000).map(|i| format!(", \"intensity{i}\": 1")).collect();
    let text = rig_of(&[&spot(&fields)]);
    let t = std::time::Instant::now();
    let e = parse(&text).unwrap_err();
    let message = e.to_string();
    let took = t.elapsed();
    assert!(took < HOSTILE_BOUND, "took {took:?}");
    assert_eq!(e.problem_count(), 100_000);
    assert_eq!(message.lines().count(), 21, "{message}");
    assert!(message.ends_with("rig.json: ... and 99980 more problems (100000 in all)"), "{message}");
}

#[test]
fn the_message_prints_twenty_problems_and_counts_the_rest() {
    let fields: String = (0..25).map(|i| format!(", \"x{i}\": 1")).collect();
    let e = parse(&rig_of(&[&spot(&fields)])).unwrap_err();
    assert_eq!(e.problems().len(), 25, "all kept (under MAX_PROBLEMS)");
    let message = e.to_string();
    let lines: Vec<&str> = message.lines().collect();
    assert_eq!(lines.len(), 21, "{message}");
    assert_eq!(lines[0], "rig.json: light \"key\": field \"x0\": unknown field");
    assert_eq!(lines[20], "rig.json: ... and 5 more problems (25 in all)");
    // At most 20: no count line.
    let fields: String = (0..20).map(|i| format!(", \"x{i}\": 1")).collect();
    let message = parse(&rig_of(&[&spot(&fields)])).unwrap_err().to_string();
    assert_eq!(message.lines().count(), 20);
    assert!(!message.contains("more problem"), "{message}");
}

/// Every light of the example rigs, through a delta that changes nothing and one that sets a
/// value of every plain field it has again: the light comes back as it was.
#[test]
fn a_delta_of_a_light_s_own_values_changes_nothing() {
    for file in ["demo.json", "all_components.json"] {
        let text = std::fs::read_to_string(examples().join(file)).unwrap();
        let rig = parse_rig(&text, file, &synthetic).unwrap();
        for light in &rig.lights {
            assert_eq!(&delta_ok(light, &[]), light);
            let mut fields = vec![("intensity", Number(light.intensity as f64)), ("up", Vector(light.up.map(f64::from).to_vec()))];
            if let Some(s) = &light.shadow {
                fields.push(("shadowcolor", Vector(s.shadowcolor.map(f64::from).to_vec())));
            }
            assert_eq!(&delta_ok(light, &fields), light, "{}", light.name);
        }
    }
}

/// A rig of the spots `names` with `groups` (the "light_groups" object's text).
fn rig_with_groups(names: &[&str], groups: &str) -> String {
    let lights: Vec<String> =
        names.iter().map(|n| format!(r#"{{"name": "{n}", "type": "spot", "position": [0, 2, 4], "aim": [0, 1, 0]}}"#)).collect();
    format!("{{\"relit_rig\": 1, \"lights\": [{}], \"light_groups\": {groups}}}", lights.join(", "))
}

#[test]
fn light_groups_name_lights_and_globs_and_round_trip() {
    let rig = parse_ok(&rig_with_groups(&["key", "lamp_a", "lamp_b", "rim"], r#"{"practicals": ["lamp*"], "key_rim": ["key", "rim"]}"#));
    let names: Vec<&str> = rig.light_groups.iter().map(|g| g.name.as_str()).collect();
    assert_eq!(names, ["practicals", "key_rim"], "file order");
    assert_eq!(rig.group_members(&rig.light_groups[0]), [1, 2]);
    assert_eq!(rig.group_members(&rig.light_groups[1]), [0, 3]);
    // A light named by two patterns is in the group once.
    let rig2 = parse_ok(&rig_with_groups(&["lamp_a", "lamp_b"], r#"{"all": ["lamp*", "lamp_a"]}"#));
    assert_eq!(rig2.group_members(&rig2.light_groups[0]), [0, 1]);
    round_trip(&rig);
    assert!(rig_to_json(&rig).contains(r#""light_groups": {"#), "{}", rig_to_json(&rig));
    // No groups: nothing written, as before groups existed.
    let plain = parse_ok(&rig_of(&[&spot("")]));
    assert!(plain.light_groups.is_empty() && !rig_to_json(&plain).contains("light_groups"));
}

#[test]
fn bad_light_groups_are_refused_by_name() {
    let lights = ["key", "fill"];
    for (groups, parts) in [
        (r#"["key"]"#, vec!["field \"light_groups\"", "expected an object of groups"]),
        (r#"{"warm": "key"}"#, vec!["field \"light_groups.warm\"", "expected a list of light names or globs, found a string"]),
        (r#"{"warm": []}"#, vec!["light_groups.warm", "an empty group"]),
        (r#"{"warm": ["kee"]}"#, vec!["field \"light_groups.warm[0]\"", "\"kee\" names no light of the rig"]),
        (r#"{"warm": ["key", 3]}"#, vec!["light_groups.warm[1]", "expected a light's name or a glob, found a number"]),
        (r#"{"a.b": ["key"]}"#, vec!["light_groups.a.b", "without '.'"]),
        (r#"{"": ["key"]}"#, vec!["an EXR layer name: non-empty"]),
        (r#"{"fill": ["key"]}"#, vec!["light_groups.fill", "a light is called \"fill\" too"]),
        (r#"{"emission": ["key"]}"#, vec!["light_groups.emission", "the emission layer's name"]),
        (r#"{"warm": ["key"], "warm": ["fill"]}"#, vec!["light_groups.warm", "given twice"]),
    ] {
        let (message, count) = refuse(&rig_with_groups(&lights, groups));
        assert_line(&message, &parts);
        assert_eq!(count, 1, "{groups}: expected one problem:\n{message}");
    }
}
