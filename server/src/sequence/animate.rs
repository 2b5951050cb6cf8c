//! Animated rigs: a rig file (docs/rig.md) whose light fields may be keyframed. A keyframed
//! field is an object in place of the value:
//!
//! ```json
//! "intensity": {"keys": [[1001, 10], [1050, 20]], "interp": "linear"}
//! ```
//!
//! Evaluating the file at a frame replaces every such object by its value there and gives a
//! static rig file, which the rig reader (`relit_compute::light::rig::parse_rig`) then checks
//! exactly as it checks any rig file: every frame's rig is a valid rig or a named error.
//!
//! - `keys`: `[frame, value]` pairs with strictly increasing frames (any numbers, not only
//!   whole frames). Before the first key and after the last the value holds.
//! - `interp` (default `linear`):
//!   - `step`: the value of the last key at or before the frame. Any JSON value may be
//!     stepped (booleans such as `mute`, strings such as a `cookie` path).
//!   - `linear`: straight lines between keys.
//!   - `smooth`: each segment eased with smoothstep, `3t^2 - 2t^3` (a cubic Hermite with zero
//!     tangents at both keys): it starts and ends every segment at rest, so motion slows into
//!     and out of each key (After Effects' "easy ease"), and it never leaves the range of the two
//!     keys around it (no overshoot, monotone between monotone keys).
//!
//!   `linear` and `smooth` need numbers, or arrays of numbers of one length (vectors, interpolated
//!   per component).
//!
//! Only light fields can be keyframed (anywhere inside a light, blockers included), except
//! `name` and `type`, which keep a light what it is across frames.
use serde_json::{Map, Value};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interp {
    Step,
    Linear,
    Smooth,
}

/// A rig file, possibly animated, ready to be evaluated frame by frame.
#[derive(Debug, Clone)]
pub struct AnimatedRig {
    text: String,
    /// The parsed file when it has at least one keyframed field.
    root: Option<Value>,
}

impl AnimatedRig {
    /// Reads the rig's text and checks every keyframed field once (keys, interpolation, value
    /// kinds); messages name the light and the field. A file without keyframes (or that is not
    /// plain JSON) is kept as written, for the rig reader to judge.
    pub fn parse(text: &str) -> Result<AnimatedRig, String> {
        let Ok(root) = serde_json::from_str::<Value>(text) else {
            return Ok(AnimatedRig { text: text.to_string(), root: None });
        };
        let mut problems = Vec::new();
        let mut animated = false;
        walk_rig(&root, &mut |label, field, curve| {
            animated = true;
            if let Err(e) = check_curve(curve) {
                problems.push(format!("{label}: {field}: {e}"));
            }
        })?;
        if !problems.is_empty() {
            return Err(problems.join("; "));
        }
        Ok(AnimatedRig { text: text.to_string(), root: animated.then_some(root) })
    }

    pub fn is_animated(&self) -> bool {
        self.root.is_some()
    }

    /// The static rig file at `frame`.
    pub fn json_at(&self, frame: f64) -> String {
        match &self.root {
            None => self.text.clone(),
            Some(root) => {
                let mut v = root.clone();
                if let Some(lights) = v.get_mut("lights").and_then(Value::as_array_mut) {
                    for light in lights {
                        evaluate_in(light, frame);
                    }
                }
                serde_json::to_string(&v).expect("a JSON value serialises")
            }
        }
    }
}

fn is_curve(v: &Value) -> bool {
    matches!(v, Value::Object(m) if m.contains_key("keys"))
}

/// Calls `f(light label, field path, curve)` for every keyframed field; refuses keyframes
/// outside lights and on `name` / `type`.
/// What [`walk_rig`] calls for each keyframed field: (light label, field path, curve).
type CurveVisitor<'a> = dyn FnMut(&str, &str, &Map<String, Value>) + 'a;

fn walk_rig(root: &Value, f: &mut CurveVisitor<'_>) -> Result<(), String> {
    let Value::Object(top) = root else { return Ok(()) };
    for (k, v) in top {
        if k != "lights" && contains_curve(v) {
            return Err(format!("{k}: only light fields can be keyframed"));
        }
    }
    let Some(Value::Array(lights)) = top.get("lights") else { return Ok(()) };
    for (i, light) in lights.iter().enumerate() {
        let label = match light.get("name").and_then(Value::as_str) {
            Some(n) => format!("lights[{i}] \"{n}\""),
            None => format!("lights[{i}]"),
        };
        let Value::Object(fields) = light else { continue };
        for key in ["name", "type"] {
            if fields.get(key).is_some_and(is_curve) {
                return Err(format!("{label}: {key}: cannot be keyframed (a light keeps its {key} across frames)"));
            }
        }
        for (k, v) in fields {
            walk_value(v, k, &label, f)?;
        }
    }
    Ok(())
}

fn walk_value(v: &Value, path: &str, label: &str, f: &mut CurveVisitor<'_>) -> Result<(), String> {
    match v {
        Value::Object(m) if m.contains_key("keys") => {
            if m.values().any(contains_curve) {
                return Err(format!("{label}: {path}: a keyframed value cannot hold keyframes itself"));
            }
            f(label, path, m);
        }
        Value::Object(m) => {
            for (k, v) in m {
                walk_value(v, &format!("{path}.{k}"), label, f)?;
            }
        }
        Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                walk_value(v, &format!("{path}[{i}]"), label, f)?;
            }
        }
        _ => {}
    }
    Ok(())
}

fn contains_curve(v: &Value) -> bool {
    match v {
        Value::Object(m) => m.contains_key("keys") || m.values().any(contains_curve),
        Value::Array(items) => items.iter().any(contains_curve),
        _ => false,
    }
}

/// A checked curve: its interpolation and keys.
struct Curve<'a> {
    interp: Interp,
    keys: Vec<(f64, &'a Value)>,
}

fn check_curve(m: &Map<String, Value>) -> Result<Curve<'_>, String> {
    if let Some(k) = m.keys().find(|k| *k != "keys" && *k != "interp") {
        return Err(format!("unknown member \"{k}\" of a keyframed value (it takes \"keys\" and \"interp\")"));
    }
    let interp = match m.get("interp") {
        None => Interp::Linear,
        Some(Value::String(s)) => match s.as_str() {
            "step" => Interp::Step,
            "linear" => Interp::Linear,
            "smooth" => Interp::Smooth,
            other => return Err(format!("interp \"{other}\": expected \"step\", \"linear\" or \"smooth\"")),
        },
        Some(other) => return Err(format!("interp: expected \"step\", \"linear\" or \"smooth\", found {other}")),
    };
    let Some(Value::Array(items)) = m.get("keys") else {
        return Err("keys: expected an array of [frame, value] pairs".into());
    };
    if items.is_empty() {
        return Err("keys: needs at least one [frame, value] pair".into());
    }
    let mut keys = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let pair = match item {
            Value::Array(p) if p.len() == 2 => p,
            _ => return Err(format!("keys[{i}]: expected a [frame, value] pair, found {item}")),
        };
        let Some(frame) = pair[0].as_f64() else {
            return Err(format!("keys[{i}]: the frame {} is not a number", pair[0]));
        };
        if let Some(&(prev, _)) = keys.last() {
            if frame <= prev {
                return Err(format!("keys[{i}]: frames must increase ({frame} comes after {prev})"));
            }
        }
        keys.push((frame, &pair[1]));
    }
    if interp != Interp::Step {
        let len = numbers(keys[0].1).map(|v| v.len());
        for (i, (_, v)) in keys.iter().enumerate() {
            match numbers(v) {
                None => {
                    return Err(format!(
                    "keys[{i}]: {v} cannot be interpolated (a number or an array of numbers; use \"interp\": \"step\" for other values)"
                ))
                }
                Some(n) if Some(n.len()) != len => {
                    return Err(format!("keys[{i}]: {} components where keys[0] has {}", n.len(), len.unwrap_or(0)))
                }
                _ => {}
            }
        }
    }
    Ok(Curve { interp, keys })
}

/// A number as [x], an array of numbers as itself.
fn numbers(v: &Value) -> Option<Vec<f64>> {
    match v {
        Value::Number(n) => Some(vec![n.as_f64()?]),
        Value::Array(items) => items.iter().map(Value::as_f64).collect(),
        _ => None,
    }
}

/// Replaces every curve under `v` by its value at `frame` (curves are checked already).
fn evaluate_in(v: &mut Value, frame: f64) {
    if let Value::Object(m) = v {
        if m.contains_key("keys") {
            let curve = check_curve(m).expect("curves are checked when the rig is read");
            *v = curve.at(frame);
            return;
        }
    }
    match v {
        Value::Object(m) => m.values_mut().for_each(|x| evaluate_in(x, frame)),
        Value::Array(items) => items.iter_mut().for_each(|x| evaluate_in(x, frame)),
        _ => {}
    }
}

impl Curve<'_> {
    fn at(&self, frame: f64) -> Value {
        // The segment starting at the last key at or before `frame`; before the first, hold it.
        let i = match self.keys.iter().rposition(|&(f, _)| f <= frame) {
            None => return self.keys[0].1.clone(),
            Some(i) => i,
        };
        let (f0, v0) = self.keys[i];
        // At a key, after the last one, or stepping: the key's value exactly.
        if f0 == frame || i + 1 == self.keys.len() || self.interp == Interp::Step {
            return v0.clone();
        }
        let (f1, v1) = self.keys[i + 1];
        let t = (frame - f0) / (f1 - f0);
        let s = match self.interp {
            Interp::Smooth => t * t * (3.0 - 2.0 * t),
            _ => t,
        };
        let (a, b) = (numbers(v0).expect("checked"), numbers(v1).expect("checked"));
        let mix: Vec<Value> = a.iter().zip(&b).map(|(a, b)| number(a + (b - a) * s)).collect();
        match v0 {
            Value::Array(_) => Value::Array(mix),
            _ => mix.into_iter().next().expect("one component"),
        }
    }
}

fn number(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

/// A curve's value at `frame`, for tests and tools: `interp` over `keys`.
pub fn evaluate(interp: Interp, keys: &[(f64, f64)], frame: f64) -> f64 {
    let values: Vec<Value> = keys.iter().map(|&(_, v)| number(v)).collect();
    let curve = Curve { interp, keys: keys.iter().zip(&values).map(|(&(f, _), v)| (f, v)).collect() };
    curve.at(frame).as_f64().expect("a number")
}

#[cfg(test)]
mod tests {
    use super::*;

    const KEYS: [(f64, f64); 3] = [(1001.0, 10.0), (1050.0, 20.0), (1100.0, 5.0)];

    #[test]
    fn exact_at_keys_and_hold_outside() {
        for interp in [Interp::Step, Interp::Linear, Interp::Smooth] {
            for (f, v) in KEYS {
                assert_eq!(evaluate(interp, &KEYS, f), v, "{interp:?} at key {f}");
            }
            assert_eq!(evaluate(interp, &KEYS, 900.0), 10.0, "{interp:?} holds before the first key");
            assert_eq!(evaluate(interp, &KEYS, 2000.0), 5.0, "{interp:?} holds after the last key");
        }
    }

    #[test]
    fn linear_midpoints_step_and_smooth() {
        assert_eq!(evaluate(Interp::Linear, &KEYS, 1025.5), 15.0);
        assert_eq!(evaluate(Interp::Linear, &KEYS, 1075.0), 12.5);
        assert_eq!(evaluate(Interp::Step, &KEYS, 1049.9), 10.0);
        assert_eq!(evaluate(Interp::Step, &KEYS, 1050.0), 20.0);
        // smoothstep is symmetric: the midpoint of a segment is the mean of its keys.
        assert_eq!(evaluate(Interp::Smooth, &KEYS, 1025.5), 15.0);
        // Eased: a quarter of the way in it has moved less than linear (0.15625 of the rise).
        assert_eq!(evaluate(Interp::Smooth, &[(0.0, 0.0), (4.0, 1.0)], 1.0), 0.15625);
    }

    #[test]
    fn smooth_is_monotone_between_monotone_keys_and_never_overshoots() {
        let keys = [(0.0, 0.0), (10.0, 1.0), (12.0, 5.0), (40.0, 5.5)];
        let mut last = f64::NEG_INFINITY;
        for k in 0..=4000 {
            let v = evaluate(Interp::Smooth, &keys, k as f64 / 100.0);
            assert!(v >= last, "decreases at {}", k as f64 / 100.0);
            assert!((0.0..=5.5).contains(&v));
            last = v;
        }
        // Falling keys: stays within each segment's two keys.
        for k in 1000..1100 {
            let v = evaluate(Interp::Smooth, &KEYS, k as f64 + 50.0);
            assert!((5.0..=20.0).contains(&v), "{v}");
        }
    }

    #[test]
    fn a_rig_evaluates_to_static_json() {
        let text = r#"{"relit_rig": 1, "lights": [
            {"name": "key", "type": "omni", "position": {"keys": [[1, [0, 0, 0]], [3, [2, 4, 6]]]},
             "intensity": {"keys": [[1, 10], [3, 20]], "interp": "smooth"},
             "mute": {"keys": [[1, false], [3, true]], "interp": "step"}}]}"#;
        let rig = AnimatedRig::parse(text).unwrap();
        assert!(rig.is_animated());
        let at2: Value = serde_json::from_str(&rig.json_at(2.0)).unwrap();
        let light = &at2["lights"][0];
        assert_eq!(light["position"], serde_json::json!([1.0, 2.0, 3.0]));
        assert_eq!(light["intensity"], serde_json::json!(15.0));
        assert_eq!(light["mute"], serde_json::json!(false));
        let at3: Value = serde_json::from_str(&rig.json_at(3.0)).unwrap();
        assert_eq!(at3["lights"][0]["mute"], serde_json::json!(true));
    }

    #[test]
    fn a_static_rig_is_passed_through_as_written() {
        let text = "{\"relit_rig\": 1, \"lights\": [{\"name\": \"a\", \"intensity\": NaN}]}";
        let rig = AnimatedRig::parse(text).unwrap();
        assert!(!rig.is_animated());
        assert_eq!(rig.json_at(7.0), text);
    }

    #[test]
    fn bad_curves_name_the_light_and_field() {
        let err = |light: &str| AnimatedRig::parse(&format!("{{\"relit_rig\": 1, \"lights\": [{light}]}}")).unwrap_err();
        assert_eq!(
            err(r#"{"name": "key", "intensity": {"keys": [[5, 1], [5, 2]]}}"#),
            "lights[0] \"key\": intensity: keys[1]: frames must increase (5 comes after 5)"
        );
        assert!(err(r#"{"name": "key", "intensity": {"keys": []}}"#).contains("at least one"));
        assert!(err(r#"{"name": "key", "intensity": {"keys": [[1, 2]], "interp": "cubic"}}"#).contains("interp \"cubic\""));
        assert!(err(r#"{"name": "key", "mute": {"keys": [[1, true]]}}"#).contains("mute: keys[0]: true cannot be interpolated"));
        assert!(err(r#"{"name": "key", "aim": {"keys": [[1, [0, 0]], [2, [0, 0, 1]]]}}"#).contains("3 components where keys[0] has 2"));
        assert!(err(r#"{"name": "key", "intensity": {"keys": [[1, 2]], "ease": 1}}"#).contains("unknown member \"ease\""));
        assert!(err(r#"{"name": "key", "type": {"keys": [[1, "omni"]], "interp": "step"}}"#).contains("type: cannot be keyframed"));
        assert!(
            err(r#"{"name": "k", "blockers": [{"width": {"keys": [[1, "x"]]}}]}"#).contains("lights[0] \"k\": blockers[0].width: keys[0]")
        );
    }
}
