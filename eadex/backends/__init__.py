"""Simulator backends behind one protocol: ``make(name, spec, num_envs)``, ``available()``."""

from __future__ import annotations

import importlib
from typing import Any

from eadex.backends.base import CONTACT_TARGETS, ContactReport, SimBackend, SimState
from eadex.scene import SceneSpec

#: backend name -> "module:Class"
_BACKENDS: dict[str, str] = {
    "mujoco": "eadex.backends.mujoco_backend:MujocoBackend",
    "pybullet": "eadex.backends.pybullet_backend:PybulletBackend",
    "sapien": "eadex.backends.sapien_backend:SapienBackend",
    "mujoco_warp": "eadex.backends.mujoco_warp_backend:MujocoWarpBackend",
}


def names() -> tuple[str, ...]:
    """Every backend EaDex knows, importable or not."""
    return tuple(_BACKENDS)


def backend_class(name: str) -> type:
    """Import and return the backend class for ``name``."""
    if name not in _BACKENDS:
        raise KeyError(f"unknown backend {name!r}; known backends: {list(_BACKENDS)}")
    mod, cls = _BACKENDS[name].split(":")
    return getattr(importlib.import_module(mod), cls)


def available() -> tuple[str, ...]:
    """Backends whose simulator and implementation import on this machine."""
    out = []
    for n in _BACKENDS:
        try:
            backend_class(n)
        except Exception:
            continue
        out.append(n)
    return tuple(out)


def make(name: str, spec: SceneSpec, num_envs: int = 1, **kwargs: Any) -> SimBackend:
    """Build backend ``name`` for ``spec`` with ``num_envs`` environments."""
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    return backend_class(name)(spec, num_envs, **kwargs)


__all__ = ["CONTACT_TARGETS", "ContactReport", "SimBackend", "SimState", "available", "make", "names"]
