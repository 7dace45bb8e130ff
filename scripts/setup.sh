#!/usr/bin/env bash
# Installs what pmsgp needs beyond cargo on a fresh Debian machine with Rust. Idempotent: it
# checks before it installs, so running it again is a no-op. The README's two commands call it;
# nobody needs to run it by hand.
#
# Today the crate needs nothing outside cargo: rapier, parry, the mesh loaders and the CLI are
# pure Rust. Later stages add the software Vulkan driver (mesa-vulkan-drivers, libvulkan1) for
# the headless renderer and the ONNX Runtime library for learned models; they belong here.
set -euo pipefail

need() { command -v "$1" >/dev/null 2>&1; }

if ! need cargo; then
    echo "setup: cargo not found; install Rust (rustup) first" >&2
    exit 1
fi

# Debian packages the project needs, installed only when missing.
PACKAGES=()
missing=()
for p in "${PACKAGES[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
fi
