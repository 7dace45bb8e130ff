#!/usr/bin/env bash
# Installs what pmsgp needs beyond cargo on a fresh Debian machine with Rust. Idempotent: it
# checks before it installs, so running it again is a no-op. The README's two commands call it;
# nobody needs to run it by hand.
#
# - mesa-vulkan-drivers, libvulkan1: the Vulkan loader and Mesa's software rasteriser (llvmpipe),
#   so the wgpu renderer runs headless on machines without a GPU (and on CI); where a real GPU
#   and its driver exist, wgpu picks that instead.
# Later stages add the ONNX Runtime library for learned models here.
set -euo pipefail

need() { command -v "$1" >/dev/null 2>&1; }

if ! need cargo; then
    echo "setup: cargo not found; install Rust (rustup) first" >&2
    exit 1
fi

# Debian packages the project needs, installed only when missing.
PACKAGES=(mesa-vulkan-drivers libvulkan1)
missing=()
for p in "${PACKAGES[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi
