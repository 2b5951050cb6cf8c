//! What a rig file did wrong, said so that a TD can fix it without reading code: the file, the
//! light, the field and the reason, one problem per line, every problem of the file at once
//! (up to [`MAX_PROBLEMS`]; Display prints the first [`SHOWN_PROBLEMS`] and counts the rest).

use std::fmt;

/// The most problems a [`RigError`] keeps; the rest are counted (`RigError::problem_count`).
/// A TD fixes a file long before a thousand problems; a hostile input (a delta with 100 000
/// unknown fields) then costs a bounded amount of work and memory.
pub const MAX_PROBLEMS: usize = 1000;

/// How many problems Display prints before "... and N more problems": a screenful, so that the
/// message a service sends back stays short.
pub const SHOWN_PROBLEMS: usize = 20;

/// Which light a problem is about. A light is named by its `name` when it has a usable one,
/// otherwise by its 0-based place in `lights` (`lights[3]`); a light whose name repeats an
/// earlier one's gets both (`light "key" (lights[3])`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LightRef {
    pub index: usize,
    pub name: Option<String>,
    /// Whether Display adds the index (the name alone is ambiguous).
    pub show_index: bool,
}

impl fmt::Display for LightRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.name, self.show_index) {
            (Some(name), false) => write!(f, "light \"{name}\""),
            (Some(name), true) => write!(f, "light \"{name}\" (lights[{}])", self.index),
            (None, _) => write!(f, "lights[{}]", self.index),
        }
    }
}

/// One thing wrong with a rig file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// None for the file's top level (`relit_rig`, `lights`).
    pub light: Option<LightRef>,
    /// The field as a path inside the light (`roundness`, `blockers[0].width`), or at the top
    /// level; None when the problem is the light itself (e.g. not an object).
    pub field: Option<String>,
    pub reason: String,
    /// Where in the file (1-based; columns count characters): the value, or the light or
    /// object a missing field belongs in. Not part of Display (editors and services can use it).
    pub line: u32,
    pub column: u32,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(light) = &self.light {
            write!(f, "{light}: ")?;
        }
        if let Some(field) = &self.field {
            write!(f, "field \"{field}\": ")?;
        }
        f.write_str(&self.reason)
    }
}

/// Why a rig could not be read. Display starts every line with the file's name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RigError {
    /// The file itself could not be read.
    #[error("{file}: cannot read the rig file: {message}")]
    Read { file: String, message: String },
    /// The text is not JSON; nothing past this point was read.
    #[error("{file}: line {line}, column {column}: JSON syntax error: {message}")]
    Syntax { file: String, line: u32, column: u32, message: String },
    /// Valid JSON, not a valid rig (or a refused delta): the problems found, in file order,
    /// up to [`MAX_PROBLEMS`], and how many more there were.
    #[error("{}", problem_lines(.file, .problems, *.more))]
    Invalid {
        file: String,
        problems: Vec<Problem>,
        /// Problems found beyond the first [`MAX_PROBLEMS`] (counted, not kept).
        more: usize,
    },
}

impl RigError {
    /// The problems of an `Invalid` error (empty for the other kinds).
    pub fn problems(&self) -> &[Problem] {
        match self {
            RigError::Invalid { problems, .. } => problems,
            _ => &[],
        }
    }

    /// How many problems were found, kept or not (0 for the other kinds).
    pub fn problem_count(&self) -> usize {
        match self {
            RigError::Invalid { problems, more, .. } => problems.len() + more,
            _ => 0,
        }
    }
}

fn problem_lines(file: &str, problems: &[Problem], more: usize) -> String {
    let mut lines: Vec<String> = problems.iter().take(SHOWN_PROBLEMS).map(|p| format!("{file}: {p}")).collect();
    let rest = problems.len().saturating_sub(SHOWN_PROBLEMS) + more;
    if rest > 0 {
        let s = if rest == 1 { "" } else { "s" };
        let all = problems.len() + more;
        lines.push(format!("{file}: ... and {rest} more problem{s} ({all} in all)"));
    }
    lines.join("\n")
}
