"""Simulator backends behind one protocol: ``make(name, spec, num_envs)``, ``available()``."""

from __future__ import annotations

import importlib
from typing import Any

from eadex.backends import _fork_template
from eadex.backends.base import CONTACT_TARGETS, ContactReport, SimBackend, SimState
from eadex.cores import usable_cores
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


#: fewest envs per worker process when ``make`` splits a GIL-bound backend's envs over processes
ENVS_PER_WORKER = 8


def auto_workers(name: str, num_envs: int) -> int:
    """Worker processes ``make`` uses by default: 1 (in-process) unless the backend class says its
    engine holds the GIL (``GIL_BOUND``); then one per usable core, at most one per
    :data:`ENVS_PER_WORKER` envs. Where its workers are forked from a template (``FORK_WORKERS``,
    Linux; :mod:`eadex.backends._fork_template`), one per :data:`ENVS_PER_WORKER` envs instead:
    each forked worker owns only the pages it writes, while the template's share of the memory
    grows with the envs per worker (``benchmarks/README.md``, "Forked workers")."""
    cls = backend_class(name)
    if not getattr(cls, "GIL_BOUND", False):
        return 1
    k = max(1, min(usable_cores(), num_envs // ENVS_PER_WORKER))
    if k > 1 and getattr(cls, "FORK_WORKERS", False) and _fork_template.usable():
        return -(-num_envs // ENVS_PER_WORKER)
    return k


def make(name: str, spec: SceneSpec, num_envs: int = 1, workers: int | None = None, **kwargs: Any) -> SimBackend:
    """Build backend ``name`` for ``spec`` with ``num_envs`` environments, in this process or, with
    ``workers`` > 1 (default :func:`auto_workers`), split over that many worker processes
    (:class:`~eadex.backends.subproc.SubprocBackend`). ``kwargs`` go to the backend's constructor."""
    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    k = auto_workers(name, num_envs) if workers is None else int(workers)
    if k > 1:
        from eadex.backends.subproc import SubprocBackend

        return SubprocBackend(backend_class(name), spec, num_envs, workers=k, **kwargs)
    return backend_class(name)(spec, num_envs, **kwargs)


__all__ = [
    "CONTACT_TARGETS",
    "ENVS_PER_WORKER",
    "ContactReport",
    "SimBackend",
    "SimState",
    "auto_workers",
    "available",
    "make",
    "names",
]
