"""Temporal Gaussian smoothing of demonstrations (paper eq. 3), rotations on the manifold.

``x̂_t = Σ_{k=-r}^{r} g(k) x_{clip(t+k, 0, T-1)}`` with a normalised Gaussian ``g`` (σ in frames):
borders repeat the first/last frame. Rotations are smoothed as unit quaternions: every window is
sign-aligned to its centre quaternion (one hemisphere), averaged with ``g`` and renormalised, so a
rotation crossing the axis-angle π boundary (where the rotation vector flips) is smoothed correctly.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from eadex.demo.arctic import ArcticSequence, ManoTrack, ObjectTrack
from eadex.math3d import axis_angle_to_quat, quat_to_axis_angle


def gaussian_kernel(sigma: float, radius: int | None = None) -> np.ndarray:
    """Normalised 1-D Gaussian g(k), k = -r..r (r defaults to ceil(3σ)); sums to 1."""
    if sigma <= 0:
        raise ValueError(f"sigma must be > 0 frames, got {sigma}")
    r = int(math.ceil(3.0 * sigma)) if radius is None else int(radius)
    if r < 0:
        raise ValueError(f"radius must be >= 0, got {radius}")
    k = np.arange(-r, r + 1, dtype=np.float64)
    g = np.exp(-0.5 * (k / sigma) ** 2)
    return g / g.sum()


def _window_index(t: int, r: int) -> np.ndarray:
    """(T, 2r+1) indices clip(t+k, 0, T-1)."""
    return np.clip(np.arange(t)[:, None] + np.arange(-r, r + 1)[None, :], 0, t - 1)


def smooth_array(x: np.ndarray, sigma: float, radius: int | None = None) -> np.ndarray:
    """Smooth (T, ...) along time with clipped borders, exactly paper eq. 3."""
    x = np.asarray(x, dtype=np.float64)
    if x.shape[0] == 0:
        return x.copy()
    g = gaussian_kernel(sigma, radius)
    idx = _window_index(x.shape[0], (len(g) - 1) // 2)
    return np.tensordot(x[idx], g, axes=([1], [0])) if x.ndim == 1 else np.einsum("tk...,k->t...", x[idx], g)


def smooth_quat(q: np.ndarray, sigma: float, radius: int | None = None) -> np.ndarray:
    """Smooth (T, ..., 4) wxyz unit quaternions on SO(3): hemisphere-aligned weighted mean, renormalised."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape[0] == 0:
        return q.copy()
    g = gaussian_kernel(sigma, radius)
    r = (len(g) - 1) // 2
    win = q[_window_index(q.shape[0], r)]  # (T, K, ..., 4)
    centre = q[:, None]
    sign = np.where(np.sum(win * centre, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    avg = np.einsum("tk...d,k->t...d", win * sign, g)
    return avg / np.linalg.norm(avg, axis=-1, keepdims=True)


def smooth_axis_angle(aa: np.ndarray, sigma: float, radius: int | None = None) -> np.ndarray:
    """Smooth (T, ..., 3) rotation vectors via :func:`smooth_quat`; returns rotation vectors."""
    aa = np.asarray(aa, dtype=np.float64)
    return quat_to_axis_angle(smooth_quat(axis_angle_to_quat(aa), sigma, radius))


def smooth_track(h: ManoTrack, sigma: float, radius: int | None = None) -> ManoTrack:
    """Smooth one hand: trans linearly, global rotation and the 15 joint rotations on SO(3)."""
    t = h.num_frames
    pose = smooth_axis_angle(h.pose.reshape(t, 15, 3), sigma, radius).reshape(t, 45)
    return replace(
        h, rot=smooth_axis_angle(h.rot, sigma, radius), pose=pose, trans=smooth_array(h.trans, sigma, radius)
    )


def smoothing_meta(sigma: float, radius: int | None = None) -> dict[str, Any]:
    """The ``meta["smoothing"]`` record of a smoothing with σ and r (frames; r = ⌈3σ⌉ by default),
    which :func:`smoothed_sigma` reads."""
    return {"sigma_frames": float(sigma), "radius_frames": (len(gaussian_kernel(sigma, radius)) - 1) // 2}


def smoothed_sigma(meta: dict[str, Any], where: str) -> float:
    """σ (frames) of the smoothing ``meta`` records (``meta["smoothing"]``, as
    :func:`smooth_sequence` writes it); 0 when it records none. ``where`` names the sequence in
    the error for a malformed record."""
    done = meta.get("smoothing")
    if done is None:
        return 0.0
    sigma = done.get("sigma_frames") if isinstance(done, dict) else None
    if not isinstance(sigma, int | float) or isinstance(sigma, bool) or not np.isfinite(sigma):
        raise ValueError(f"{where}: meta.smoothing must hold sigma_frames (a number), got {done!r}")
    return float(sigma)


def smooth_sequence(seq: ArcticSequence, sigma: float = 2.0, radius: int | None = None) -> ArcticSequence:
    """Smooth both hands and the object of ``seq`` (σ and r in frames); shape and errors untouched."""
    obj = ObjectTrack(
        arti=smooth_array(seq.obj.arti, sigma, radius),
        rot=smooth_axis_angle(seq.obj.rot, sigma, radius),
        trans=smooth_array(seq.obj.trans, sigma, radius),
    )
    meta = {
        **dict(seq.meta),
        "smoothing": smoothing_meta(sigma, radius),
    }
    return replace(
        seq,
        right=smooth_track(seq.right, sigma, radius),
        left=smooth_track(seq.left, sigma, radius),
        obj=obj,
        meta=meta,
    )
