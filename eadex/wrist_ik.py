"""Wrist angles that stay continuous through the X-Y-Z chain's singularity (damped least squares).

The robot wrist is a serial roll-pitch-yaw chain (joints about x, then y, then z; ``R = Rx Ry Rz``,
:func:`eadex.math3d.rpy_to_mat`). At pitch = ±90° roll and yaw turn about the same axis, so the
closed-form angles of a rotation that passes near that pose swing by up to π in one frame although
the rotation itself moves a few degrees — measured on the built-in xhand × box capture demo:
roll and yaw jump by 1.9 rad between two frames (a 56 rad/s reference) while the wrist turns 4.8°,
and a PD-driven hand following that reference diverges in simulation.

:func:`track_rpy` follows the rotations by differential inverse kinematics instead: per frame, from
the previous frame's angles, Gauss-Newton steps on the rotation error with damping (damped least
squares, Nakamura & Hanafusa 1986; Wampler 1986), each frame's joint change capped at
``max_speed / fps``. Away from the singularity it converges to the exact angles (the closed-form
branch nearest the previous frame); near it the tracked rotation lags by a few degrees instead of
the joints jumping. All angles in rad; rotations (T, 3, 3) in the wrist's parent frame.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from eadex.math3d import mat_to_rpy, rpy_to_mat

#: joint-speed cap of the reference (rad/s): one turn per second, above the wrist speeds of a
#: manipulation demo (assumption), far below the jumps of a singular crossing
MAX_WRIST_SPEED = 2.0 * np.pi
#: damping λ (rad) of the least-squares step: small next to a frame's rotation far from the singularity
DAMPING = 0.05


def chain_jacobian(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) map from joint rates of the X-Y-Z chain at angles ``q`` (..., 3) to the angular
    velocity in the parent frame: columns x, Rx(q0) y, Rx(q0) Ry(q1) z."""
    q = np.asarray(q, dtype=np.float64)
    c0, s0, c1, s1 = np.cos(q[..., 0]), np.sin(q[..., 0]), np.cos(q[..., 1]), np.sin(q[..., 1])
    one, zero = np.ones_like(c0), np.zeros_like(c0)
    ax = np.stack([one, zero, zero], -1)
    ay = np.stack([zero, c0, s0], -1)  # Rx(q0) y
    az = np.stack([s1, -s0 * c1, c0 * c1], -1)  # Rx(q0) Ry(q1) z
    return np.stack([ax, ay, az], -1)


def _dls_step(q: np.ndarray, target: np.ndarray, damping: float) -> np.ndarray:
    """One damped least-squares step (..., 3) of the chain at ``q`` towards rotations ``target``."""
    rel = target @ np.swapaxes(rpy_to_mat(q), -1, -2)
    err = Rotation.from_matrix(rel.reshape(-1, 3, 3)).as_rotvec().reshape(q.shape)
    j = chain_jacobian(q)
    jjt = j @ np.swapaxes(j, -1, -2) + damping**2 * np.eye(3)
    return np.einsum("...ji,...j->...i", j, np.linalg.solve(jjt, err[..., None])[..., 0])


def track_rpy(
    rotations: np.ndarray,
    start: np.ndarray,
    fps: float,
    max_speed: float = MAX_WRIST_SPEED,
    damping: float = DAMPING,
    iterations: int = 8,
    limit: float = 6.2,
) -> np.ndarray:
    """Joint angles (T, 3) of the X-Y-Z chain following ``rotations`` (T, 3, 3) from ``start`` (3,)
    (the angles of frame 0), by damped least squares with each frame's change capped at
    ``max_speed / fps`` (max-norm) and the angles kept within ±``limit``."""
    rot = np.asarray(rotations, dtype=np.float64)
    q = np.asarray(start, dtype=np.float64).copy()
    cap = max_speed / float(fps)
    out = np.empty((len(rot), 3))
    for t in range(len(rot)):
        q_prev = q.copy()
        for _ in range(iterations):
            q = q_prev + np.clip(q + _dls_step(q, rot[t], damping) - q_prev, -cap, cap)
        q = np.clip(q, -limit, limit)
        out[t] = q
    return out


def nearest_rpy(target: np.ndarray, init: np.ndarray) -> np.ndarray:
    """Exact angles (..., 3) of rotations ``target`` (..., 3, 3): of the chain's two closed-form
    branches and their 2π turns, the one nearest ``init`` (..., 3), entry by entry."""
    init = np.asarray(init, dtype=np.float64)
    a = mat_to_rpy(target)
    b = np.stack([a[..., 0] + np.pi, np.pi - a[..., 1], a[..., 2] + np.pi], -1)
    best, dist = init, np.full(init.shape[:-1], np.inf)
    for c in (a, b):
        c = c + 2 * np.pi * np.round((init - c) / (2 * np.pi))
        d = np.sum((c - init) ** 2, axis=-1)
        best = np.where((d < dist)[..., None], c, best)
        dist = np.minimum(d, dist)
    return best


def limit_speed(q: np.ndarray, max_step: float) -> np.ndarray:
    """Angles (..., T, 3) with every frame-to-frame change capped at ``max_step`` (rad, per joint):
    frame t moves from the capped frame t − 1 towards ``q[..., t, :]`` (it lags, then catches up).

    The recurrence ``out[t] = out[t-1] + clip(q[t] - out[t-1])`` runs only where it can differ from
    ``q``: while ``out`` has caught up with ``q`` (equal in every entry), frame t stays ``q[t]``
    when ``q[t-1] + (q[t] - q[t-1])`` is within the cap and rounds back to exactly ``q[t]`` (checked
    for every frame at once). The result is bit-identical to running it on every frame."""
    q = np.asarray(q, dtype=np.float64)
    out = q.copy()
    if q.shape[-2] < 2:
        return out
    dq = np.diff(q, axis=-2)
    keeps = (np.abs(dq) <= max_step) & (q[..., :-1, :] + dq == q[..., 1:, :])
    lead = tuple(i for i in range(q.ndim) if i != q.ndim - 2)
    breaks = np.flatnonzero(~np.all(keeps, axis=lead)) + 1  # frames a caught-up recurrence may leave q at
    step = np.empty(q.shape[:-2] + q.shape[-1:])
    t, n = (int(breaks[0]) if len(breaks) else q.shape[-2]), q.shape[-2]
    while t < n:  # ufuncs into one buffer: np.clip's per-call overhead dominated
        np.subtract(q[..., t, :], out[..., t - 1, :], out=step)
        np.minimum(np.maximum(step, -max_step, out=step), max_step, out=step)
        np.add(out[..., t - 1, :], step, out=out[..., t, :])
        if np.array_equal(out[..., t, :], q[..., t, :]):  # caught up: on to the next break
            k = int(np.searchsorted(breaks, t, side="right"))
            t = int(breaks[k]) if k < len(breaks) else n
        else:
            t += 1
    return out


def rotation_error_deg(rotations: np.ndarray, rpy: np.ndarray) -> np.ndarray:
    """(T,) angle (deg) between ``rotations`` (T, 3, 3) and the chain's rotations at ``rpy`` (T, 3)."""
    rel = np.einsum("tij,tkj->tik", np.asarray(rotations, np.float64), rpy_to_mat(rpy))
    return np.degrees(np.linalg.norm(Rotation.from_matrix(rel).as_rotvec(), axis=-1))
