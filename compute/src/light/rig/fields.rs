//! Reading the fields of one JSON object of a rig (the top level, a light, a blocker): unknown
//! and repeated names, JSON types, finiteness and ranges. Every problem is recorded and reading
//! goes on, so a file's whole list of problems comes out of one pass.

use super::error::{LightRef, Problem};
use super::json::{Member, Node, Pos, Value};

/// The range a number must lie in. Nothing is clamped: a value outside is a problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Range {
    Any,
    /// `>= 0`
    NonNegative,
    /// `> 0`
    Positive,
    /// `lo <= v <= hi`
    Between(f32, f32),
}

impl Range {
    fn admits(self, v: f32) -> bool {
        match self {
            Range::Any => true,
            Range::NonNegative => v >= 0.0,
            Range::Positive => v > 0.0,
            Range::Between(lo, hi) => (lo..=hi).contains(&v),
        }
    }

    fn rule(self) -> String {
        match self {
            Range::Any => String::new(),
            Range::NonNegative => "must be >= 0".to_string(),
            Range::Positive => "must be > 0".to_string(),
            Range::Between(lo, hi) => format!("must be between {lo} and {hi}"),
        }
    }
}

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

/// The problems found so far, and the helper that records one.
pub(super) type Problems = Vec<Problem>;

pub(super) fn record(
    problems: &mut Problems,
    light: Option<&LightRef>,
    field: Option<String>,
    pos: Pos,
    reason: String,
) {
    problems.push(Problem {
        light: light.cloned(),
        field,
        reason,
        line: pos.line,
        column: pos.column,
    });
}

/// One object's fields, first occurrence of each name, in file order.
pub(super) struct Fields<'a, 'p> {
    light: Option<LightRef>,
    /// Prepended to field names in messages: "" or "blockers[0].".
    prefix: String,
    /// Where the object starts (for "missing" problems).
    pos: Pos,
    fields: Vec<(&'a str, &'a Node)>,
    /// Known names suggested for unknown fields: a "missing" problem for one of them would
    /// repeat the same mistake.
    suggested: Vec<String>,
    pub problems: &'p mut Problems,
}

impl<'a, 'p> Fields<'a, 'p> {
    /// Takes an object's members, reporting names not in `known` (with the closest known name
    /// as a suggestion) and names given twice.
    pub fn new(
        members: &'a [Member],
        known: &[&str],
        light: Option<LightRef>,
        prefix: &str,
        pos: Pos,
        problems: &'p mut Problems,
    ) -> Self {
        let mut fields: Vec<(&'a str, &'a Node)> = Vec::new();
        let mut suggested = Vec::new();
        for m in members {
            let field = Some(format!("{prefix}{}", m.key));
            if !known.contains(&m.key.as_str()) {
                let reason = match closest(&m.key, known) {
                    Some(s) => {
                        suggested.push(s.to_string());
                        format!("unknown field (did you mean \"{s}\"?)")
                    }
                    None => "unknown field".to_string(),
                };
                record(problems, light.as_ref(), field, m.key_pos, reason);
            } else if let Some(first) = fields.iter().find(|(k, _)| *k == m.key) {
                let reason = format!(
                    "given twice (first at line {}, column {})",
                    first.1.pos.line, first.1.pos.column
                );
                record(problems, light.as_ref(), field, m.key_pos, reason);
            } else {
                fields.push((m.key.as_str(), &m.value));
            }
        }
        Fields {
            light,
            prefix: prefix.to_string(),
            pos,
            fields,
            suggested,
            problems,
        }
    }

    pub fn light(&self) -> Option<&LightRef> {
        self.light.as_ref()
    }

    /// The present known fields, in file order.
    pub fn names(&self) -> Vec<&'a str> {
        self.fields.iter().map(|(k, _)| *k).collect()
    }

    pub fn node(&self, key: &str) -> Option<&'a Node> {
        self.fields.iter().find(|(k, _)| *k == key).map(|(_, n)| *n)
    }

    pub fn has(&self, key: &str) -> bool {
        self.node(key).is_some()
    }

    /// Drops a field (after it was reported as not allowed), so it is not read or reported again.
    pub fn forget(&mut self, key: &str) {
        self.fields.retain(|(k, _)| *k != key);
    }

    /// Records a problem with `key` at its value (or at the object when it is missing).
    pub fn problem(&mut self, key: &str, reason: String) {
        let pos = self.node(key).map_or(self.pos, |n| n.pos);
        let field = Some(format!("{}{key}", self.prefix));
        record(self.problems, self.light.as_ref(), field, pos, reason);
    }

    /// Records that a required field is missing, unless a misspelling of it was reported.
    pub fn missing(&mut self, key: &str, why: &str) {
        if self.suggested.iter().any(|s| s == key) {
            return;
        }
        self.problem(key, format!("missing ({why})"));
    }

    pub fn number(&mut self, key: &str, range: Range) -> Got<f32> {
        let Some(node) = self.node(key) else {
            return Got::Missing;
        };
        match number_of(node, range) {
            Ok(v) => Got::Good(v),
            Err(reason) => {
                self.problem(key, reason);
                Got::Bad
            }
        }
    }

    /// A fixed-size vector of numbers, each in `range`.
    pub fn vector<const N: usize>(&mut self, key: &str, range: Range) -> Got<[f32; N]> {
        let Some(node) = self.node(key) else {
            return Got::Missing;
        };
        let items = match &node.value {
            Value::Array(items) if items.len() == N => items,
            Value::Array(items) => {
                self.problem(key, format!("expected {N} numbers, found {}", items.len()));
                return Got::Bad;
            }
            other => {
                self.problem(
                    key,
                    format!("expected an array of {N} numbers, found {}", other.kind()),
                );
                return Got::Bad;
            }
        };
        let mut out = [0.0f32; N];
        let mut bad = false;
        for (i, item) in items.iter().enumerate() {
            match number_of(item, range) {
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
        let Some(node) = self.node(key) else {
            return Got::Missing;
        };
        match &node.value {
            Value::Bool(b) => Got::Good(*b),
            other => {
                self.problem(
                    key,
                    format!("expected true or false, found {}", other.kind()),
                );
                Got::Bad
            }
        }
    }

    pub fn string(&mut self, key: &str) -> Got<&'a str> {
        let Some(node) = self.node(key) else {
            return Got::Missing;
        };
        match &node.value {
            Value::String(s) => Got::Good(s.as_str()),
            other => {
                self.problem(key, format!("expected a string, found {}", other.kind()));
                Got::Bad
            }
        }
    }

    /// A whole number in `min ..= max` (a count or a resolution).
    pub fn integer(&mut self, key: &str, min: u32, max: u32) -> Got<u32> {
        let Some(node) = self.node(key) else {
            return Got::Missing;
        };
        let rule = format!("must be an integer from {min} to {max}");
        let reason = match &node.value {
            Value::Number(n) if !n.value.is_finite() => {
                format!("{} is not a finite number", n.text)
            }
            Value::Number(n) if n.value.fract() != 0.0 => {
                format!("{} is not an integer ({rule})", n.text)
            }
            Value::Number(n) if (min as f64..=max as f64).contains(&n.value) => {
                return Got::Good(n.value as u32);
            }
            Value::Number(n) => format!("{} is out of range ({rule})", n.text),
            other => format!("expected an integer, found {}", other.kind()),
        };
        self.problem(key, reason);
        Got::Bad
    }

    /// A list of object ids: non-negative integers that fit 32 bits (the cache's `id` channel).
    pub fn ids(&mut self, key: &str) -> Got<Vec<u32>> {
        let Some(node) = self.node(key) else {
            return Got::Missing;
        };
        let items = match &node.value {
            Value::Array(items) => items,
            other => {
                self.problem(
                    key,
                    format!("expected an array of object ids, found {}", other.kind()),
                );
                return Got::Bad;
            }
        };
        let mut out = Vec::with_capacity(items.len());
        let mut bad = false;
        for (i, item) in items.iter().enumerate() {
            let id = match &item.value {
                Value::Number(n)
                    if n.value.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&n.value) =>
                {
                    Ok(n.value as u32)
                }
                Value::Number(n) => Err(format!(
                    "element {i}: {} is not an object id (ids are non-negative integers)",
                    n.text
                )),
                other => Err(format!(
                    "element {i}: expected an object id (a non-negative integer), found {}",
                    other.kind()
                )),
            };
            match id {
                Ok(id) => out.push(id),
                Err(reason) => {
                    self.problem(key, reason);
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
        return Err(format!(
            "{} is not a finite number (beyond the 32-bit float range)",
            n.text
        ));
    }
    if !range.admits(v) {
        return Err(format!("{} is out of range ({})", n.text, range.rule()));
    }
    Ok(v)
}

/// The known name closest to `key` by edit distance (adjacent transpositions count 1), if it
/// is within 2 edits and the key is not so short that any name would be "close".
pub(super) fn closest<'k>(key: &str, known: &[&'k str]) -> Option<&'k str> {
    let key_l = key.to_lowercase();
    let mut best: Option<(usize, &'k str)> = None;
    for &name in known {
        let d = edit_distance(&key_l, &name.to_lowercase());
        if d <= 2 && d < key_l.chars().count() && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, name));
        }
    }
    best.map(|(_, n)| n)
}

/// Optimal string alignment distance (Levenshtein plus adjacent transposition).
fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let (n, m) = (a.len(), b.len());
    let mut d = vec![vec![0usize; m + 1]; n + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, cell) in d[0].iter_mut().enumerate() {
        *cell = j;
    }
    for i in 1..=n {
        for j in 1..=m {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut v = (d[i - 1][j] + 1)
                .min(d[i][j - 1] + 1)
                .min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                v = v.min(d[i - 2][j - 2] + 1);
            }
            d[i][j] = v;
        }
    }
    d[n][m]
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
