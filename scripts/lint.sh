#!/usr/bin/env bash
# Checks the Rust workspace's style and lints: `cargo fmt --check` (rustfmt.toml) and
# `cargo clippy -D warnings` on every target. Run after scripts/build.sh (clippy runs the
# crates' build scripts, which need the engine library and the SPIR-V CMake built).
# A toolchain without rustfmt or clippy (Debian's cargo-web fallback in setup.sh) skips the
# check it cannot run and says so.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PATH="$HOME/.cargo/bin:$PATH"
build="${RELIT_BUILD_DIR:-$root/build}"
cd "$root"
if cargo fmt --version >/dev/null 2>&1; then
  cargo fmt --all -- --check || { echo "lint: cargo fmt --all would change the files above; run it" >&2; exit 1; }
else
  echo "lint: SKIPPED cargo fmt --check (this toolchain has no rustfmt)"
fi
if cargo clippy --version >/dev/null 2>&1; then
  CARGO_TARGET_DIR="$build/cargo" RELIT_ENGINE_LIB_DIR="$build/lib" RELIT_SPIRV_DIR="$build/spirv" \
    cargo clippy --release --workspace --all-targets --quiet -- -D warnings
else
  echo "lint: SKIPPED cargo clippy (this toolchain has no clippy)"
fi
