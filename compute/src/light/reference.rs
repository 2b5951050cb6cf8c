//! The CPU reference of the whole light model (docs/lights.md), used by the tests.
