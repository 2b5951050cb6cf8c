#!/usr/bin/env bash
# Installs the build into a fresh prefix inside it and checks what landed: the tool runs from
# there (its engine library found beside it, not in the build tree), names the version and the
# git revision it was built from, and bakes and renders the demo; the docs and examples are in
# share/. Usage: check_install.sh BUILD_DIR (ctest's install_tree test).
set -euo pipefail
build="$(cd "$1" && pwd)"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
prefix="$build/install-test"
rm -rf "$prefix"
cmake --install "$build" --prefix "$prefix" >/dev/null
fail() { echo "check_install: $*" >&2; exit 1; }
for f in bin/relit lib/librelit_engine.so share/doc/relit/README.md share/doc/relit/LICENSE \
         share/doc/relit/docs/textures.md share/relit/examples; do
  [ -e "$prefix/$f" ] || fail "$f was not installed"
done
# The installed tool must load the installed library: hide the build tree's copy from it.
lib="$(ldd "$prefix/bin/relit" | awk '/librelit_engine/ {print $3}')"
[ "$lib" = "$prefix/bin/../lib/librelit_engine.so" ] || fail "bin/relit loads its engine from '$lib', not the prefix"
version="$("$prefix/bin/relit" --version)"
want_rev=unknown
if git -C "$root" rev-parse HEAD >/dev/null 2>&1; then want_rev="$(git -C "$root" rev-parse --short=12 HEAD)"; fi
case "$version" in
  "relit "[0-9]*" (git $want_rev)") ;;
  *) fail "--version says '$version', expected 'relit X.Y.Z (git $want_rev)'" ;;
esac
work="$(mktemp -d)"
trap 'rm -rf "$work" "$prefix"' EXIT
"$prefix/bin/relit" bake --quiet --scene demo --res 48x20 --ao-samples 0 --out "$work/demo.exr"
"$prefix/bin/relit" render --cache "$work/demo.exr" --rig "$prefix/share/relit/examples/rigs/demo.json" --no-shadows \
  --out "$work/frame.png" >/dev/null
[ -s "$work/frame.png" ] || fail "the installed tool rendered no frame"
echo "check_install: $version installed and ran from $prefix"
