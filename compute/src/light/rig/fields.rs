//! Reading the fields of one object of a rig (the top level, a light, a blocker): unknown and
//! repeated names, value types, finiteness and ranges. Every problem is recorded and reading
//! goes on, so a file's whole list of problems comes out of one pass.
//!
//! A field's value comes from the rig file's JSON, or, for a delta's unchanged fields, from the
//! light the delta applies to ([`Raw::Model`]): the same checks and messages serve both.

use super::error::{LightRef, Problem, RigError, MAX_PROBLEMS};
use super::json::{Member, Node, Pos, Value};
use super::schema::{Kind, Range, Val};

/// A field's value: absent, present but unusable (a problem was recorded), or good.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Got<T> {
    Missing,
    Bad,
    Good(T),
}

impl<T> Got<T> {
    /// The value, or `default` when the field is missing or bad (a bad one has been reported,
    /// so the default only lets checking go on).
    pub fn or(self, default: T) -> T {
        match self {
            Got::Good(v) => v,
            _ => default,
        }
    }

    pub fn good(self) -> Option<T> {
        match self {
            Got::Good(v) => Some(v),
            _ => None,
        }
    }

    pub fn is_bad(&self) -> bool {
        matches!(self, Got::Bad)
    }

    pub fn is_missing(&self) -> bool {
        matches!(self, Got::Missing)
    }
}

/// The problems found so far: the first [`MAX_PROBLEMS`] are kept, the rest only counted, so a
/// hostile input (100 000 unknown fields) costs a bounded amount of work and message.
#[derive(Debug, Default)]
pub(super) struct Problems {
    list: Vec<Problem>,
    more: usize,
}

impl Problems {
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether the next problem will only be counted: work that only serves its message (a
    /// "did you mean" suggestion) can be skipped.
    pub fn is_full(&self) -> bool {
        self.list.len() >= MAX_PROBLEMS
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty() && self.more == 0
    }

    fn push(&mut self, p: Problem) {
        if self.is_full() {
            self.more += 1;
        } else {
            self.list.push(p);
        }
    }

    /// Counts a problem without its message (the list is full).
    pub fn count_dropped(&mut self) {
        self.more += 1;
    }

    /// The error for `file`, None when there is no problem. The kept problems come in file
    /// order, as a TD reads the file (stable: problems at one place keep their order).
    pub fn into_error(mut self, file: &str) -> Option<RigError> {
        if self.is_empty() {
            return None;
        }
        self.list.sort_by_key(|p| (p.line, p.column));
        Some(RigError::Invalid { file: file.to_string(), problems: self.list, more: self.more })
    }
}

pub(super) fn record(problems: &mut Problems, light: Option<&LightRef>, field: Option<String>, pos: Pos, reason: String) {
    problems.push(Problem { light: light.cloned(), field, reason, line: pos.line, column: pos.column });
}

/// Where a field's value comes from.
#[derive(Debug, Clone)]
pub(super) enum Raw<'a> {
    /// The rig file (or a delta's value, as an in-memory JSON value).
    Json(&'a Node),
    /// The light a delta applies to: a field the delta leaves as it is.
    Model(Val<'a>),
}

/// One object's fields, first occurrence of each name, in file order.
pub(super) struct Fields<'a, 'p> {
    light: Option<LightRef>,
    /// Prepended to field names in messages: "" or "blockers[0].".
    prefix: String,
    /// Where the object starts (for "missing" problems, and for every problem of a delta).
    pos: Pos,
    fields: Vec<(&'a str, Raw<'a>)>,
    /// Known names suggested for unknown fields: a "missing" problem for one of them would
    /// repeat the same mistake.
    suggested: Vec<&'static str>,
    /// Fields a delta cleared: a required one among them is refused as "cannot be cleared".
    cleared: Vec<&'a str>,
    pub problems: &'p mut Problems,
}

impl<'a, 'p> Fields<'a, 'p> {
    /// Takes an object's members, reporting names not in `known` (with the closest known name
    /// as a suggestion) and names given twice.
    pub fn new(
        members: &'a [Member],
        known: &[&'static str],
        light: Option<LightRef>,
        prefix: &str,
        pos: Pos,
        problems: &'p mut Problems,
    ) -> Self {
        let mut fields: Vec<(&'a str, Raw<'a>)> = Vec::new();
        let mut suggested = Vec::new();
        for m in members {
            let unknown = !known.contains(&m.key.as_str());
            let first = if unknown { None } else { fields.iter().find(|(k, _)| *k == m.key) };
            if !unknown && first.is_none() {
                fields.push((m.key.as_str(), Raw::Json(&m.value)));
                continue;
            }
            if problems.is_full() {
                problems.count_dropped();
                continue;
            }
            let field = Some(format!("{prefix}{}", m.key));
            let reason = match first {
                Some((_, Raw::Json(first))) => format!("given twice (first at line {}, column {})", first.pos.line, first.pos.column),
                Some(_) => "given twice".to_string(),
                None => match closest(&m.key, known) {
                    Some(s) => {
                        suggested.push(s);
                        format!("unknown field (did you mean \"{s}\"?)")
                    }
                    None => "unknown field".to_string(),
                },
            };
            record(problems, light.as_ref(), field, m.key_pos, reason);
        }
        Fields { light, prefix: prefix.to_string(), pos, fields, suggested, cleared: Vec::new(), problems }
    }

    /// Fields whose names are already checked (a delta's), with the names a delta cleared.
    pub fn from_values(
        fields: Vec<(&'a str, Raw<'a>)>,
        cleared: Vec<&'a str>,
        light: Option<LightRef>,
        pos: Pos,
        problems: &'p mut Problems,
    ) -> Self {
        Fields { light, prefix: String::new(), pos, fields, suggested: Vec::new(), cleared, problems }
    }

    pub fn light(&self) -> Option<&LightRef> {
        self.light.as_ref()
    }

    /// The present known fields, in file order.
    pub fn names(&self) -> Vec<&'a str> {
        self.fields.iter().map(|(k, _)| *k).collect()
    }

    pub fn raw(&self, key: &str) -> Option<&Raw<'a>> {
        self.fields.iter().find(|(k, _)| *k == key).map(|(_, r)| r)
    }

    /// The JSON value of `key` (None when it is missing or comes from the model).
    pub fn node(&self, key: &str) -> Option<&'a Node> {
        match self.raw(key) {
            Some(Raw::Json(n)) => Some(n),
            _ => None,
        }
    }

    pub fn has(&self, key: &str) -> bool {
        self.raw(key).is_some()
    }

    /// Where `key`'s value is (the object itself when it is missing or from the model).
    pub fn pos_of(&self, key: &str) -> Pos {
        self.node(key).map_or(self.pos, |n| n.pos)
    }

    /// Drops a field (after it was reported as not allowed), so it is not read or reported again.
    pub fn forget(&mut self, key: &str) {
        self.fields.retain(|(k, _)| *k != key);
    }

    /// Records a problem with `key` at its value (or at the object when it is missing).
    pub fn problem(&mut self, key: &str, reason: String) {
        if self.problems.is_full() {
            self.problems.count_dropped();
            return;
        }
        let pos = self.pos_of(key);
        let field = Some(format!("{}{key}", self.prefix));
        record(self.problems, self.light.as_ref(), field, pos, reason);
    }

    /// Records a problem with a part of a field (`params.radius`) at `pos`.
    pub fn problem_at(&mut self, field: &str, pos: Pos, reason: String) {
        if self.problems.is_full() {
            self.problems.count_dropped();
            return;
        }
        let field = Some(format!("{}{field}", self.prefix));
        record(self.problems, self.light.as_ref(), field, pos, reason);
    }

    /// Records that a required field is missing, unless a misspelling of it was reported; a
    /// delta that cleared it is told it cannot.
    pub fn missing(&mut self, key: &str, why: &str) {
        if self.suggested.contains(&key) {
            return;
        }
        if self.cleared.contains(&key) {
            self.problem(key, format!("cannot be cleared by a delta ({why})"));
        } else {
            self.problem(key, format!("missing ({why})"));
        }
    }

    /// Whether a delta cleared `key`.
    pub fn was_cleared(&self, key: &str) -> bool {
        self.cleared.contains(&key)
    }

    /// A plain field's value (one with a `set` in the table), checked against its kind and
    /// range; None when it is missing or bad.
    pub fn value(&mut self, key: &str, kind: Kind, range: Range) -> Option<Val<'a>> {
        match kind {
            Kind::Number => self.number(key, range).good().map(Val::Number),
            Kind::Vector2 => self.vector::<2>(key, range).good().map(Val::Vec2),
            Kind::Vector3 => self.vector::<3>(key, range).good().map(Val::Vec3),
            Kind::Flag => self.boolean(key).good().map(Val::Flag),
            Kind::Text => self.string(key).good().map(Val::Text),
            Kind::Choice { what, names } => self.choice(key, what, names).good().map(Val::Text),
            Kind::Integer(lo, hi) => self.integer(key, lo, hi).good().map(Val::Integer),
            Kind::Links => {
                self.links(key).good().map(|(ids, names)| Val::Links(std::borrow::Cow::Owned(ids), std::borrow::Cow::Owned(names)))
            }
            Kind::Degrees => self.angle(key, range).good().map(Val::Angle),
            Kind::Image | Kind::Blockers | Kind::Shader | Kind::Params => None,
        }
    }

    pub fn number(&mut self, key: &str, range: Range) -> Got<f32> {
        let checked = match self.raw(key) {
            None => return Got::Missing,
            Some(Raw::Json(node)) => number_of(node, range),
            Some(Raw::Model(Val::Number(v))) => model_number(*v, range),
            Some(Raw::Model(_)) => Err("expected a number".to_string()),
        };
        match checked {
            Ok(v) => Got::Good(v),
            Err(reason) => {
                self.problem(key, reason);
                Got::Bad
            }
        }
    }

    /// A fixed-size vector of numbers, each in `range`.
    pub fn vector<const N: usize>(&mut self, key: &str, range: Range) -> Got<[f32; N]> {
        let items: Vec<Result<f32, String>> = match self.raw(key) {
            None => return Got::Missing,
            Some(Raw::Json(node)) => match &node.value {
                Value::Array(items) if items.len() == N => items.iter().map(|item| number_of(item, range)).collect(),
                Value::Array(items) => {
                    let reason = format!("expected {N} numbers, found {}", items.len());
                    self.problem(key, reason);
                    return Got::Bad;
                }
                other => {
                    let reason = format!("expected an array of {N} numbers, found {}", other.kind());
                    self.problem(key, reason);
                    return Got::Bad;
                }
            },
            Some(Raw::Model(v)) => {
                let values: &[f32] = match v {
                    Val::Vec2(a) => a,
                    Val::Vec3(a) => a,
                    _ => &[],
                };
                if values.len() != N {
                    self.problem(key, format!("expected {N} numbers"));
                    return Got::Bad;
                }
                values.iter().map(|x| model_number(*x, range)).collect()
            }
        };
        let mut out = [0.0f32; N];
        let mut bad = false;
        for (i, item) in items.into_iter().enumerate() {
            match item {
                Ok(v) => out[i] = v,
                Err(reason) => {
                    self.problem(key, format!("element {i}: {reason}"));
                    bad = true;
                }
            }
        }
        if bad {
            Got::Bad
        } else {
            Got::Good(out)
        }
    }

    pub fn boolean(&mut self, key: &str) -> Got<bool> {
        let reason = match self.raw(key) {
            None => return Got::Missing,
            Some(Raw::Json(Node { value: Value::Bool(b), .. })) => return Got::Good(*b),
            Some(Raw::Model(Val::Flag(b))) => return Got::Good(*b),
            Some(Raw::Json(node)) => format!("expected true or false, found {}", node.value.kind()),
            Some(Raw::Model(_)) => "expected true or false".to_string(),
        };
        self.problem(key, reason);
        Got::Bad
    }

    pub fn string(&mut self, key: &str) -> Got<&'a str> {
        let reason = match self.raw(key) {
            None => return Got::Missing,
            Some(Raw::Json(Node { value: Value::String(s), .. })) => return Got::Good(s.as_str()),
            Some(Raw::Model(Val::Text(s))) => return Got::Good(s),
            Some(Raw::Json(node)) => format!("expected a string, found {}", node.value.kind()),
            Some(Raw::Model(_)) => "expected a string".to_string(),
        };
        self.problem(key, reason);
        Got::Bad
    }

    /// A string naming one of `names`; an unknown name is a problem with the closest name
    /// suggested and all of them listed.
    pub fn choice(&mut self, key: &str, what: &str, names: &[&str]) -> Got<&'a str> {
        let s = match self.string(key) {
            Got::Good(s) => s,
            Got::Missing => return Got::Missing,
            Got::Bad => return Got::Bad,
        };
        if names.contains(&s) {
            return Got::Good(s);
        }
        let hint = match closest(s, names) {
            Some(c) => format!(" (did you mean \"{c}\"?)"),
            None => String::new(),
        };
        self.problem(key, format!("unknown {what} \"{s}\"{hint}; one of {}", names.join(", ")));
        Got::Bad
    }

    /// A whole number in `min ..= max` (a count or a resolution).
    pub fn integer(&mut self, key: &str, min: u32, max: u32) -> Got<u32> {
        let rule = format!("must be an integer from {min} to {max}");
        let (text, value) = match self.raw(key) {
            None => return Got::Missing,
            Some(Raw::Json(Node { value: Value::Number(n), .. })) => (n.text.clone(), n.value),
            Some(Raw::Model(Val::Integer(v))) => (v.to_string(), *v as f64),
            Some(Raw::Json(node)) => {
                let reason = format!("expected an integer, found {}", node.value.kind());
                self.problem(key, reason);
                return Got::Bad;
            }
            Some(Raw::Model(_)) => {
                self.problem(key, "expected an integer".to_string());
                return Got::Bad;
            }
        };
        let reason = if !value.is_finite() {
            format!("{text} is not a finite number")
        } else if value.fract() != 0.0 {
            format!("{text} is not an integer ({rule})")
        } else if (min as f64..=max as f64).contains(&value) {
            return Got::Good(value as u32);
        } else {
            format!("{text} is out of range ({rule})")
        };
        self.problem(key, reason);
        Got::Bad
    }

    /// A linking list: object ids (as [`Fields::ids`]) and object names or glob patterns
    /// (non-empty strings of at most 256 bytes), in any order.
    pub fn links(&mut self, key: &str) -> Got<(Vec<u32>, Vec<String>)> {
        let node: &'a Node = match self.raw(key) {
            None => return Got::Missing,
            Some(Raw::Model(Val::Links(ids, names))) => return Got::Good((ids.to_vec(), names.to_vec())),
            Some(Raw::Json(node)) => node,
            Some(Raw::Model(_)) => {
                self.problem(key, "expected an array of object ids and names".to_string());
                return Got::Bad;
            }
        };
        let Value::Array(items) = &node.value else {
            let reason = format!("expected an array of object ids and names, found {}", node.value.kind());
            self.problem(key, reason);
            return Got::Bad;
        };
        let (mut ids, mut names) = (Vec::new(), Vec::new());
        let mut bad = false;
        for (i, item) in items.iter().enumerate() {
            let reason = match &item.value {
                Value::Number(n) if n.value.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&n.value) => {
                    ids.push(n.value as u32);
                    continue;
                }
                Value::String(s) if !s.is_empty() && s.len() <= 256 => {
                    names.push(s.clone());
                    continue;
                }
                Value::String(s) if s.is_empty() => format!("element {i}: an empty object name"),
                Value::String(s) => format!("element {i}: an object name of {} bytes (at most 256)", s.len()),
                Value::Number(n) => format!("element {i}: {} is not an object id (ids are non-negative integers)", n.text),
                other => format!("element {i}: expected an object id or name, found {}", other.kind()),
            };
            self.problem(key, reason);
            bad = true;
        }
        if bad {
            Got::Bad
        } else {
            Got::Good((ids, names))
        }
    }

    /// An angle given in degrees (in `range`), as radians. The radians are computed from the
    /// literal's f64 value rather than from its f32 rounding, so that every f32 angle has a
    /// degree literal that reads back to it exactly (`write::degrees`).
    pub fn angle(&mut self, key: &str, range: Range) -> Got<f32> {
        if let Some(Raw::Model(Val::Angle(radians))) = self.raw(key) {
            let r = *radians;
            if r.is_finite() {
                return Got::Good(r);
            }
            self.problem(key, format!("{} is not a finite number", number_text(r)));
            return Got::Bad;
        }
        match self.number(key, range) {
            Got::Good(degrees) => match self.node(key).map(|n| &n.value) {
                Some(Value::Number(n)) => Got::Good(angle_from_degrees(n.value)),
                _ => Got::Good(angle_from_degrees(degrees as f64)),
            },
            other => other,
        }
    }
}

/// The model's angle (radians, f32) for a rig file's degrees.
pub(super) fn angle_from_degrees(degrees: f64) -> f32 {
    degrees.to_radians() as f32
}

/// The shortest decimal that reads back as the same f32, without a needless ".0".
pub(super) fn number_text(v: f32) -> String {
    let s = format!("{v:?}");
    match s.strip_suffix(".0") {
        Some(t) => t.to_string(),
        None => s,
    }
}

/// A model value (a delta's unchanged field) checked as a rig file's would be.
fn model_number(v: f32, range: Range) -> Result<f32, String> {
    if !v.is_finite() {
        return Err(format!("{} is not a finite number", number_text(v)));
    }
    if !range.admits(v) {
        return Err(format!("{} is out of range ({})", number_text(v), range.rule()));
    }
    Ok(v)
}

/// A JSON value as a finite f32 in `range`, or the reason it is not one.
fn number_of(node: &Node, range: Range) -> Result<f32, String> {
    let n = match &node.value {
        Value::Number(n) => n,
        other => return Err(format!("expected a number, found {}", other.kind())),
    };
    if !n.value.is_finite() {
        return Err(format!("{} is not a finite number", n.text));
    }
    // Parse the literal itself as f32 (correctly rounded) rather than rounding the f64 again.
    let v: f32 = n.text.parse().unwrap_or(n.value as f32);
    if !v.is_finite() {
        return Err(format!("{} is not a finite number (beyond the 32-bit float range)", n.text));
    }
    if !range.admits(v) {
        return Err(format!("{} is out of range ({})", n.text, range.rule()));
    }
    Ok(v)
}

/// The known name closest to `key` by edit distance (adjacent transpositions count 1), if it
/// is within 2 edits and the key is not so short that any name would be "close".
pub(super) fn closest<'k>(key: &str, known: &[&'k str]) -> Option<&'k str> {
    let key: Vec<char> = key.to_lowercase().chars().collect();
    let mut name = Vec::new();
    let mut best: Option<(usize, &'k str)> = None;
    for &known_name in known {
        name.clear();
        name.extend(known_name.chars().flat_map(char::to_lowercase));
        let Some(d) = distance_within(&key, &name, 2) else { continue };
        if d < key.len() && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, known_name));
        }
    }
    best.map(|(_, n)| n)
}

/// Optimal string alignment distance (Levenshtein plus adjacent transposition).
#[cfg(test)]
fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    distance_within(&a, &b, usize::MAX).unwrap_or(usize::MAX)
}

/// The optimal string alignment distance of `a` and `b` when it is at most `limit`. Three
/// rolling rows, and it stops as soon as two rows in a row exceed `limit` (no later row can
/// come back under it), so an unknown field costs little however long its name (the service
/// suggests names for up to `MAX_PROBLEMS` unknown fields of a delta).
fn distance_within(a: &[char], b: &[char], limit: usize) -> Option<usize> {
    if a.len().abs_diff(b.len()) > limit {
        return None;
    }
    let m = b.len();
    let mut two_back: Vec<usize> = Vec::new();
    let mut prev: Vec<usize> = (0..=m).collect();
    let mut row = vec![0usize; m + 1];
    let mut prev_over = false;
    for i in 1..=a.len() {
        row[0] = i;
        for j in 1..=m {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut v = (prev[j] + 1).min(row[j - 1] + 1).min(prev[j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                v = v.min(two_back[j - 2] + 1);
            }
            row[j] = v;
        }
        let over = row.iter().all(|&v| v > limit);
        if over && prev_over {
            return None;
        }
        prev_over = over;
        std::mem::swap(&mut two_back, &mut prev);
        std::mem::swap(&mut prev, &mut row);
        if row.len() != m + 1 {
            row = vec![0; m + 1];
        }
    }
    (prev[m] <= limit).then_some(prev[m])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_counts_transpositions_once() {
        assert_eq!(edit_distance("roundness", "roundness"), 0);
        assert_eq!(edit_distance("roudnness", "roundness"), 1);
        assert_eq!(edit_distance("rondness", "roundness"), 1);
        assert_eq!(edit_distance("intensty", "intensity"), 1);
        assert_eq!(edit_distance("abc", "xyz"), 3);
    }

    #[test]
    fn closest_suggests_only_near_names() {
        let known = ["roundness", "width", "up", "aim"];
        assert_eq!(closest("roudness", &known), Some("roundness"));
        assert_eq!(closest("Width", &known), Some("width"));
        assert_eq!(closest("colour_temperature", &known), None);
        // One-letter keys are close to every two-letter name: no suggestion.
        assert_eq!(closest("x", &known), None);
    }
}
