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
# pyrealsense2 needs libusb at import time (Debian: libusb-1.0-0). Best effort: capture is optional.
if ! ldconfig -p 2>/dev/null | grep -q libusb-1.0; then
  if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = "0" ]; then
    (apt-get update -qq && apt-get install -y -qq libusb-1.0-0) >/dev/null 2>&1 || echo "setup: could not install libusb-1.0-0 (only RealSense capture needs it)"
  fi
fi
$VPY -m pip install -q -e ".[dev,capture]"
echo "setup: done ($($VPY -c 'import torch, mujoco; print("torch", torch.__version__, "mujoco", mujoco.__version__)'))"
