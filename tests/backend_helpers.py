"""Helpers shared by the backend test modules: built-in scenes, backend availability, object
assistance trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from eadex.backends import backend_class
from eadex.backends.base import SimBackend
from eadex.math3d import axis_angle_to_quat, quat_angle, quat_mul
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


def ramp_trajectory(
    pos0: np.ndarray, quat0: np.ndarray, angle0: float, steps: int, dpos: np.ndarray, rotvec: np.ndarray, dangle: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An object trajectory of ``steps + 1`` frames moving linearly from (pos0, quat0, angle0) by
    ``dpos`` (m), the world rotation vector ``rotvec`` (rad) and ``dangle`` (rad): (T, 3), (T, 4), (T,)."""
    u = np.linspace(0.0, 1.0, steps + 1)[:, None]
    quat = quat_mul(axis_angle_to_quat(u * np.asarray(rotvec)), np.broadcast_to(quat0, (steps + 1, 4)))
    return pos0 + u * np.asarray(dpos), quat, angle0 + u[:, 0] * dangle


def follow(
    b: SimBackend, pos: np.ndarray, quat: np.ndarray, angle: np.ndarray, settle: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drive every env's object along one trajectory with the assistance (gains as set): at step t
    the target is frame t + 1 (then the last frame for ``settle`` more steps); per step the errors
    against that frame: position (T, N) m, orientation (T, N) deg, articulation (T, N) deg."""
    n = b.num_envs
    errs: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for t in range(len(pos) - 1 + settle):
        f = min(t + 1, len(pos) - 1)
        b.set_object_assist_target(np.tile(pos[f], (n, 1)), np.tile(quat[f], (n, 1)), np.full(n, angle[f]))
        bad = b.step()
        assert not bad.any(), f"diverged at step {t}"
        s = b.get_state()
        errs.append(
            (
                np.linalg.norm(s.object_pos - pos[f], axis=1),
                np.degrees(quat_angle(s.object_quat, np.tile(quat[f], (n, 1)))),
                np.degrees(np.abs(s.object_angle - angle[f])),
            )
        )
    p, r, a = (np.array(x) for x in zip(*errs))
    return p, r, a
