#!/usr/bin/env bash
# Installs every system package relit needs on a fresh Debian 12 (bookworm) machine.
# Idempotent and fast when everything is already present: apt is only touched when a
# package is missing. Run as root (CI and the dev machines are root); with sudo otherwise.
set -euo pipefail

PACKAGES=(
  mesa-vulkan-drivers libvulkan1 libvulkan-dev vulkan-tools
  glslang-tools glslang-dev spirv-tools
  libembree-dev libtbb-dev libopenexr-dev libimath-dev libglm-dev nlohmann-json3-dev
  libspng-dev libturbojpeg0-dev
  protobuf-compiler libgtest-dev libgmock-dev cmake ninja-build pkg-config g++ make
  python3 python3-venv python3-pip curl ca-certificates
  chromium
  slurm-wlm munge   # the farm tests' single-node cluster (scripts/slurm.sh, docs/farm.md)
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

if [ "${#missing[@]}" -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# Node.js and npm build the web client (clients/web) and drive its browser tests. A machine
# with its own Node (NodeSource's, say) keeps it; a bare one gets Debian's.
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  echo "setup: installing Debian's nodejs and npm"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends nodejs npm >/dev/null
fi

# Rust: use the rustup toolchain when the machine has one. Debian 12's own `cargo`
# (1.63) is too old for ash 0.38 and tokio, so a bare machine gets `cargo-web` /
# `rustc-web` (bookworm's security-supported 1.9x toolchain, built for Firefox).
if ! command -v cargo >/dev/null 2>&1 && [ ! -x "$HOME/.cargo/bin/cargo" ]; then
  echo "setup: installing Debian's cargo-web/rustc-web"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends cargo-web rustc-web >/dev/null
fi
