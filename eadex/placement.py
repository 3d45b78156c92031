"""Randomised set-ups: a per-env planar rigid displacement of the object, and what it does to the demo.

At reset each env draws a :class:`Placement`: the object is rotated by ``yaw`` (rad) about the
world-vertical axis through ``pivot`` (the demo's initial object position on the platform, m) and
then shifted by ``offset`` (m, in x/y). The object stays upright on the platform.

How the demonstration relates to the displaced object (``TaskConfig.reference_follows_object``):

* ``True`` (default): the whole demonstration is re-expressed for the displaced object — the same
  rigid displacement is applied to the object target trajectory, the wrist reference (positions
  and orientations) and the demo keypoints, as if the human had demonstrated on the object where
  it now stands. Contact targets live in the object parts' frames and are unchanged. Finger joint
  references are unchanged. The demo's own errors (capture noise, retargeting) are kept.
* ``False``: the reference stays where it was recorded (world frame); only the object moves, so the
  demo is additionally misaligned with the object by the displacement and the policy must correct.

All functions are pure, vectorised over envs, SI units, quaternions wxyz, world z-up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eadex.math3d import quat_mul, rpy_to_mat
from eadex.wrist_ik import MAX_WRIST_SPEED, limit_speed, nearest_rpy


def _yaw_quat(yaw: np.ndarray) -> np.ndarray:
    h = np.asarray(yaw, dtype=np.float64) / 2.0
    z = np.zeros_like(h)
    return np.stack([np.cos(h), z, z, np.sin(h)], axis=-1)


@dataclass(frozen=True)
class Placement:
    """Planar displacements of ``N`` envs (see module docstring).

    Attributes:
        pivot: (3,) world point the yaw turns about (m).
        offset: (N, 2) translation in x, y after the turn (m).
        yaw: (N,) rotation about world z (rad).
    """

    pivot: np.ndarray
    offset: np.ndarray
    yaw: np.ndarray

    @classmethod
    def identity(cls, n: int, pivot: np.ndarray) -> Placement:
        """No displacement for ``n`` envs."""
        return cls(np.asarray(pivot, dtype=np.float64), np.zeros((n, 2)), np.zeros(n))

    @classmethod
    def sample(
        cls, rng: np.random.Generator, n: int, pivot: np.ndarray, xy_range: float, yaw_range: float
    ) -> Placement:
        """Uniform offsets in ±``xy_range`` (m) per axis and yaw in ±``yaw_range`` (rad)."""
        offset = rng.uniform(-xy_range, xy_range, (n, 2)) if xy_range > 0 else np.zeros((n, 2))
        yaw = rng.uniform(-yaw_range, yaw_range, n) if yaw_range > 0 else np.zeros(n)
        return cls(np.asarray(pivot, dtype=np.float64), offset, yaw)

    def points(self, p: np.ndarray) -> np.ndarray:
        """Displace world points ``p`` (N, ..., 3), row i by env i's placement."""
        p = np.asarray(p, dtype=np.float64)
        extra = (1,) * (p.ndim - 2)
        c, s = np.cos(self.yaw).reshape(-1, *extra), np.sin(self.yaw).reshape(-1, *extra)
        d = p - self.pivot
        out = p.copy()
        out[..., 0] = self.pivot[0] + c * d[..., 0] - s * d[..., 1] + self.offset[:, 0].reshape(-1, *extra)
        out[..., 1] = self.pivot[1] + s * d[..., 0] + c * d[..., 1] + self.offset[:, 1].reshape(-1, *extra)
        return out

    def quats(self, q: np.ndarray) -> np.ndarray:
        """Rotate world orientations ``q`` (N, ..., 4) wxyz by env i's yaw (premultiplied)."""
        q = np.asarray(q, dtype=np.float64)
        qz = _yaw_quat(self.yaw).reshape(-1, *((1,) * (q.ndim - 2)), 4)
        return quat_mul(np.broadcast_to(qz, q.shape), q)

    def wrist_rpy(self, rpy: np.ndarray, fps: float | None = None, mats: np.ndarray | None = None) -> np.ndarray:
        """Wrist-joint angles (N, ..., 3) (R = Rx Ry Rz, see :func:`eadex.math3d.rpy_to_mat`) of the
        wrist turned by env i's yaw about world z: per frame the exact angles nearest the input
        (:func:`eadex.wrist_ik.nearest_rpy`, so each angle stays on the input's branch). With ``fps``
        (frames along axis −2) the result's joint speed is capped at
        :data:`~eadex.wrist_ik.MAX_WRIST_SPEED` (:func:`~eadex.wrist_ik.limit_speed`): near the
        singularity a small turn can need a large joint change, which the reference then spreads
        over a few frames. ``mats``: ``rpy_to_mat(rpy)`` where the caller already has it (any shape
        that broadcasts against rpy's (N, ..., 3, 3), e.g. one demo's for every env)."""
        rpy = np.asarray(rpy, dtype=np.float64)
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        z, o = np.zeros_like(c), np.ones_like(c)
        rz = np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)
        rz = rz.reshape(-1, *((1,) * (rpy.ndim - 2)), 3, 3)
        new = nearest_rpy(rz @ (rpy_to_mat(rpy) if mats is None else mats), rpy)
        return new if fps is None or rpy.ndim < 3 else limit_speed(new, MAX_WRIST_SPEED / fps)


__all__ = ["Placement"]
