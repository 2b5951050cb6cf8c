#!/usr/bin/env bash
# Installs what is missing (scripts/setup.sh), then configures and builds everything into
# build/ (C++ engine, SPIR-V kernels, Rust workspace). The tool ends up at build/bin/relit.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
export PATH="$HOME/.cargo/bin:$PATH"
build="${RELIT_BUILD_DIR:-$root/build}"
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
cmake --build "$build"
