#!/usr/bin/env bash
# Compiles one GLSL kernel to SPIR-V and validates it before publishing it under its final name,
# so an invalid module never reaches the crate (glslang 12 can emit invalid SPIR-V, e.g. for &&
# between specialization constants, and lavapipe crashes on it).
#   compile_kernel.sh GLSLANG SPIRV_VAL INCLUDE_DIR DEPFILE OUT.spv SOURCE.comp
set -euo pipefail
glslang=$1 spirv_val=$2 include_dir=$3 depfile=$4 out=$5 source=$6
tmp="$out.tmp"
"$glslang" -V --target-env vulkan1.2 --quiet "-I$include_dir" --depfile "$depfile" -o "$tmp" "$source"
# The depfile must name the final output for the build tool.
sed -i "s|^$tmp:|$out:|" "$depfile"
if ! "$spirv_val" --target-env vulkan1.2 "$tmp"; then
  rm -f "$tmp"
  echo "spirv-val rejected the SPIR-V glslang made from $source" >&2
  exit 1
fi
mv -f "$tmp" "$out"
