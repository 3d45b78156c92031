"""Headless MuJoCo rendering in tests: the environment subprocesses render with, and a probe."""

from __future__ import annotations

import os
import subprocess
import sys

_PROBE = """
import os
os.environ.setdefault("MUJOCO_GL", "egl")
import mujoco
m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
r = mujoco.Renderer(m, 32, 32)
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
r.update_scene(d)
r.render()
"""


def gl_env() -> dict[str, str]:
    """This process's environment with ``MUJOCO_GL`` defaulting to EGL."""
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    return env


def gl_unavailable() -> str | None:
    """None when a subprocess can render offscreen, else why not (the probe's last stderr line)."""
    p = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=60, env=gl_env())
    if p.returncode == 0:
        return None
    tail = (p.stderr.strip().splitlines() or ["?"])[-1]
    return f"no OpenGL backend for MuJoCo offscreen rendering (MUJOCO_GL={gl_env()['MUJOCO_GL']}): {tail}"
