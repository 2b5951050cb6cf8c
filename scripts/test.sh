#!/usr/bin/env bash
# Runs every test suite (GoogleTest, cargo test; Vulkan on Mesa lavapipe) after building, and
# the Rust workspace's lints (scripts/lint.sh: cargo fmt --check, clippy -D warnings).
# Extra arguments go to ctest, e.g. `-L cpp` or `-R Cache`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/build.sh"
bash "$root/scripts/lint.sh"
build="${RELIT_BUILD_DIR:-$root/build}"
ctest --test-dir "$build" --output-on-failure -j2 "$@"
