//! Per-frame paths: each run of `#` or `@` in a path is replaced by the frame number,
//! zero-padded to one digit per character (`shot.####.exr` at 7 is `shot.0007.exr`, `@@` at 7
//! is `07`; Nuke's and RV's `#`, Houdini's and RV's `@`). A longer number is written whole
//! (`#` at 1001 is `1001`). Negative frames pad as printf's `%04d` does: the sign takes one of
//! the places (`####` at -5 is `-005`). Every run in the path is replaced (`v####/f.####.exr`).
use std::path::{Path, PathBuf};

/// A path pattern: literal text and padded frame fields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramePath {
    pattern: String,
}

impl FramePath {
    pub fn new(path: &Path) -> FramePath {
        FramePath { pattern: path.to_string_lossy().into_owned() }
    }

    /// Whether the path has a frame field (otherwise every frame has the same path).
    pub fn is_padded(&self) -> bool {
        self.pattern.contains(['#', '@'])
    }

    /// The path of `frame`.
    pub fn frame(&self, frame: i64) -> PathBuf {
        let mut out = String::with_capacity(self.pattern.len() + 4);
        let mut chars = self.pattern.chars().peekable();
        while let Some(c) = chars.next() {
            if c == '#' || c == '@' {
                let mut width = 1;
                while chars.peek().is_some_and(|&n| n == '#' || n == '@') {
                    chars.next();
                    width += 1;
                }
                out.push_str(&format!("{frame:0width$}"));
            } else {
                out.push(c);
            }
        }
        PathBuf::from(out)
    }
}

impl FramePath {
    /// The path with each frame field replaced by `text` (`shot.####.exr` with `1-10` is
    /// `shot.1-10.exr`): names for files about a chunk of frames, such as its summary.
    pub fn with_field(&self, text: &str) -> PathBuf {
        let mut out = String::with_capacity(self.pattern.len() + text.len());
        let mut in_field = false;
        for c in self.pattern.chars() {
            if c == '#' || c == '@' {
                if !in_field {
                    out.push_str(text);
                }
                in_field = true;
            } else {
                in_field = false;
                out.push(c);
            }
        }
        PathBuf::from(out)
    }
}

impl std::fmt::Display for FramePath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.pattern)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(p: &str, f: i64) -> String {
        FramePath::new(Path::new(p)).frame(f).to_string_lossy().into_owned()
    }

    #[test]
    fn fields_can_be_replaced_by_text() {
        let p = FramePath::new(Path::new("v##/shot.####.exr"));
        assert_eq!(p.with_field("1-10"), PathBuf::from("v1-10/shot.1-10.exr"));
        assert_eq!(FramePath::new(Path::new("still.exr")).with_field("1-10"), PathBuf::from("still.exr"));
    }

    #[test]
    fn hashes_and_ats_pad_one_digit_each() {
        assert_eq!(at("shot.####.exr", 7), "shot.0007.exr");
        assert_eq!(at("shot.####.exr", 1001), "shot.1001.exr");
        assert_eq!(at("shot.#.exr", 1001), "shot.1001.exr", "a longer number is written whole");
        assert_eq!(at("shot.@@@.png", 7), "shot.007.png");
        assert_eq!(at("v##/f.####.exr", 3), "v03/f.0003.exr");
        assert_eq!(at("shot.####.exr", -5), "shot.-005.exr", "printf %04d");
        assert_eq!(at("shot.####.exr", 0), "shot.0000.exr");
    }

    #[test]
    fn a_path_without_a_field_is_the_same_for_every_frame() {
        let p = FramePath::new(Path::new("dir/shot.exr"));
        assert!(!p.is_padded());
        assert_eq!(p.frame(1), p.frame(2));
        assert!(FramePath::new(Path::new("a.@.exr")).is_padded());
    }
}
