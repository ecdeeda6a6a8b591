#!/usr/bin/env bash
# Install everything VG-Nav Workbench needs on a fresh Debian/Ubuntu machine: the system libraries open3d
# loads at import time, Chromium for the browser tests, a virtual environment in .venv with the project and its
# test dependencies. Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(libusb-1.0-0 libgl1 libgomp1 chromium)
missing=()
for p in "${packages[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if ((${#missing[@]})); then
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -q
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

python=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$python" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
# torch first and pinned below 2.14: where a CPU wheel lies on disk pip takes it instead of a CUDA build.
.venv/bin/python -m pip install -q "torch>=2.2,<2.14"
.venv/bin/python -m pip install -q -e ".[dev]"
echo "installed: $(.venv/bin/python -c 'import torch, viser, open3d; print("torch", torch.__version__, "| viser", viser.__version__, "| open3d", open3d.__version__)')"
