#!/usr/bin/env bash
# Runs every test suite (GoogleTest, cargo test; Vulkan on Mesa lavapipe) after building.
# Extra arguments go to ctest, e.g. `-L cpp` or `-R Cache`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/build.sh"
build="${RELIT_BUILD_DIR:-$root/build}"
ctest --test-dir "$build" --output-on-failure -j2 "$@"
