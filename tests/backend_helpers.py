"""Helpers shared by the backend test modules: built-in scenes and backend availability."""

from __future__ import annotations

import pytest

from eadex.backends import backend_class
from eadex.scene import SceneSpec, make_scene


def scene(hand: str = "allegro", obj: str = "box", **overrides: object) -> SceneSpec:
    """A built-in bimanual scene, or skip when its assets are not there."""
    try:
        spec = make_scene(hand, obj, ("left", "right"), **overrides)
    except (FileNotFoundError, KeyError, ImportError, ModuleNotFoundError) as e:
        pytest.skip(f"built-in assets for {hand}/{obj} unavailable: {e}")
    missing = [str(p) for p in [*(h.urdf for h in spec.hands), spec.object.urdf] if not p.is_file()]
    if missing:
        pytest.skip(f"asset files missing: {missing}")
    return spec


def require_backend(name: str) -> None:
    """Skip unless backend ``name`` imports."""
    try:
        backend_class(name)
    except Exception as e:  # missing simulator or implementation module
        pytest.skip(f"backend {name!r} unavailable: {type(e).__name__}: {e}")
