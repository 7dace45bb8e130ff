#!/usr/bin/env bash
# Installs what pmsgp needs beyond cargo on a fresh Debian machine with Rust. Idempotent: it
# checks before it installs, so running it again is a no-op. The README's two commands call it;
# nobody needs to run it by hand.
#
# - mesa-vulkan-drivers, libvulkan1: the Vulkan loader and Mesa's software rasteriser (llvmpipe),
#   so the wgpu renderer runs headless on machines without a GPU (and on CI); where a real GPU
#   and its driver exist, wgpu picks that instead.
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

# - ONNX Runtime's shared library, for the learned back-ends (sam-onnx, grconvnet-onnx). pmsgp
#   loads it at run time (ort's load-dynamic), so nothing is linked at build time and nothing is
#   downloaded from outside the package registries: the library comes out of the official
#   `onnxruntime` wheel on PyPI (pip download + unzip; no Python package is installed). The binary
#   looks for it in .cache/onnxruntime/ (or wherever ORT_DYLIB_PATH points).
ORT_VERSION=1.32.0
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ORT_DIR="$ROOT/.cache/onnxruntime"
ORT_LIB="$ORT_DIR/libonnxruntime.so.$ORT_VERSION"
if [ ! -s "$ORT_LIB" ]; then
    PIP=""
    if need pip3; then PIP="pip3"; elif need pip; then PIP="pip"; elif need python3; then PIP="python3 -m pip"; fi
    if [ -z "$PIP" ]; then
        echo "setup: pip not found; install python3-pip, or set ORT_DYLIB_PATH to a libonnxruntime.so >= 1.31" >&2
        exit 1
    fi
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' EXIT
    $PIP download --quiet --no-deps --only-binary :all: "onnxruntime==$ORT_VERSION" -d "$tmp" >&2
    wheel="$(ls "$tmp"/onnxruntime-*.whl | head -n1)"
    python3 - "$wheel" "$tmp/lib" <<'PY'
import sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as z:
    for name in z.namelist():
        if name.startswith("onnxruntime/capi/libonnxruntime.so"):
            z.extract(name, sys.argv[2])
PY
    mkdir -p "$ORT_DIR"
    # Written under a temporary name and moved, so an interrupted setup leaves no half library.
    cp "$tmp/lib/onnxruntime/capi/libonnxruntime.so.$ORT_VERSION" "$ORT_LIB.part"
    mv "$ORT_LIB.part" "$ORT_LIB"
fi

# - ONNX Runtime's GPU build, where there is an NVIDIA GPU (`nvidia-smi` answers; PMSGP_ORT_GPU=1
#   forces it, =0 skips it): the libraries of PyPI's onnxruntime-gpu wheel (the same version,
#   built for CUDA 13) and of NVIDIA's CUDA 13 and cuDNN 9 wheels that its CUDA provider needs,
#   all in one folder, .cache/onnxruntime-gpu/ (about 2 GB), where `--ort-provider cuda` (and
#   `auto` on a machine with a GPU) looks. pip download + unzip again: nothing is installed.
ORT_GPU_WHEELS=(
    "onnxruntime-gpu==$ORT_VERSION"
    nvidia-cuda-runtime==13.5.76
    nvidia-cublas==13.11.0.59
    nvidia-cuda-nvrtc==13.5.79
    nvidia-curand==10.4.5.76
    nvidia-cufft==12.5.0.65
    nvidia-cudnn-cu13==9.29.0.40
)
ORT_GPU_DIR="$ROOT/.cache/onnxruntime-gpu"
gpu=${PMSGP_ORT_GPU:-}
if [ -z "$gpu" ]; then
    gpu=0
    need nvidia-smi && nvidia-smi -L >/dev/null 2>&1 && gpu=1
fi
if [ "$gpu" = 1 ] && [ "$(cat "$ORT_GPU_DIR/.stamp" 2>/dev/null)" != "${ORT_GPU_WHEELS[*]}" ]; then
    PIP=""
    if need pip3; then PIP="pip3"; elif need pip; then PIP="pip"; elif need python3; then PIP="python3 -m pip"; fi
    [ -n "$PIP" ] || { echo "setup: pip not found; cannot fetch the GPU runtime" >&2; exit 1; }
    gtmp="$(mktemp -d)"
    $PIP download --quiet --no-deps --only-binary :all: "${ORT_GPU_WHEELS[@]}" -d "$gtmp" >&2
    rm -rf "$ORT_GPU_DIR.part"
    mkdir -p "$ORT_GPU_DIR.part"
    python3 - "$ORT_GPU_DIR.part" "$gtmp"/*.whl <<'PY'
import os, sys, zipfile
out = sys.argv[1]
for wheel in sys.argv[2:]:
    with zipfile.ZipFile(wheel) as z:
        for name in z.namelist():
            base = os.path.basename(name)
            # The shared libraries only (the Python extension of onnxruntime-gpu is not needed).
            if ".so" in base and not base.endswith(".py") and "pybind11" not in base:
                with z.open(name) as src, open(os.path.join(out, base), "wb") as dst:
                    dst.write(src.read())
PY
    rm -rf "$gtmp"
    echo "${ORT_GPU_WHEELS[*]}" > "$ORT_GPU_DIR.part/.stamp"
    rm -rf "$ORT_GPU_DIR"
    mv "$ORT_GPU_DIR.part" "$ORT_GPU_DIR"
fi

# - Small ONNX models with the signatures of SAM's encoder and decoder and of GR-ConvNet (and a
#   full-size GR-ConvNet with random weights for the inference benchmark), for the tests of the
#   learned back-ends: no such weights can be downloaded here. Standard-library Python only;
#   remade when the script changes.
MODELS="$ROOT/.cache/models"
if [ ! -f "$MODELS/.stamp" ] || [ "$ROOT/scripts/make_onnx_models.py" -nt "$MODELS/.stamp" ]; then
    python3 "$ROOT/scripts/make_onnx_models.py" "$MODELS"
    touch "$MODELS/.stamp"
fi

# The Python package's environment (<repo>/.venv): maturin, numpy, pytest, pinned in
# python/requirements.txt. `scripts/python.sh` builds the package into it (`pip install .`).
if need python3 && python3 -c 'import venv, ensurepip' >/dev/null 2>&1; then
    "$ROOT/scripts/venv.sh" "$ROOT/.venv" "$ROOT/python/requirements.txt"
else
    echo "setup: python3 with venv and ensurepip not found; skipping .venv (the Python package)" >&2
fi
