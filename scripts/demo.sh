#!/usr/bin/env bash
# The main job on the built-in demo scene, after building. Extra arguments go to `relit demo`.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/build.sh"
build="${RELIT_BUILD_DIR:-$root/build}"
cd "$root"
exec "$build/bin/relit" demo --out-dir "$root/out" "$@"
