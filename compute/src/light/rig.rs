//! Rig files (JSON): parsing and validation. See docs/rig.md.
