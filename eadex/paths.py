"""Where EaDex finds its assets, caches and the optional shared test data."""

from __future__ import annotations

import os
from pathlib import Path

_PKG = Path(__file__).resolve().parent


def assets_dir() -> Path:
    """Directory holding ``hands/`` and ``objects/`` (env ``EADEX_ASSETS`` overrides)."""
    env = os.environ.get("EADEX_ASSETS")
    if env:
        return Path(env)
    for cand in (_PKG / "_assets", _PKG.parent / "assets"):
        if cand.is_dir():
            return cand
    raise FileNotFoundError(f"EaDex assets not found next to {_PKG}; set EADEX_ASSETS")


def cache_dir() -> Path:
    """Writable cache (coacd pieces, retargeted demos, models); env ``EADEX_CACHE`` overrides."""
    env = os.environ.get("EADEX_CACHE")
    base = Path(env) if env else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "eadex"
    base.mkdir(parents=True, exist_ok=True)
    return base


#: the file names of those packages (``post_step_<key>.pt2``)
AOT_STEP_GLOB = "post_step_*.pt2"


def aot_step_dir() -> Path:
    """Where the env's ahead-of-time compiled step packages are kept (:mod:`eadex.step_aot`),
    named as :data:`AOT_STEP_GLOB`."""
    return cache_dir() / "aot_step"


def shared_dir() -> Path | None:
    """The shared test-data folder from env ``EADEX_SHARED``, or None when it is not set/present."""
    env = os.environ.get("EADEX_SHARED")
    if env and Path(env).is_dir():
        return Path(env)
    return None
