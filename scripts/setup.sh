#!/usr/bin/env bash
# Set up EaDex in ./.venv on a fresh machine with Python 3.11.
# torch==2.13.0 (CPU) goes in first, so nothing pulls a multi-GB CUDA build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
VPY=.venv/bin/python
$VPY -m pip install -q --upgrade pip
$VPY -m pip install -q "torch==2.13.0"
# System libraries (Debian), best effort: libusb for pyrealsense2 (RealSense capture), Mesa for
# MuJoCo's software offscreen rendering (`eadex render`, MUJOCO_GL=osmesa or egl).
APT_PKGS="libusb-1.0-0 libosmesa6 libgl1-mesa-dri libegl1 libegl-mesa0"
missing=""
for pkg in $APT_PKGS; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing="$missing $pkg"
done
if [ -n "$missing" ]; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = "0" ]; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing) >/dev/null 2>&1 \
      || echo "setup: could not install$missing (only capture and rendering need them)"
  else
    echo "setup: missing system packages:$missing (install them for RealSense capture / rendering)"
  fi
fi
$VPY -m pip install -q -e ".[dev,capture,sweep]"
echo "setup: done ($($VPY -c 'import torch, mujoco; print("torch", torch.__version__, "mujoco", mujoco.__version__)'))"
