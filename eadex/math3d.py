"""Batched rigid-body math in numpy. Quaternions are wxyz everywhere; ``xyzw`` helpers are for the edges.

Every function broadcasts over leading dimensions.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _rotation() -> Any:
    """scipy's ``Rotation``, imported on first use: a backend worker process needs none of scipy
    (~40 MB resident; :mod:`eadex.backends.subproc`)."""
    from scipy.spatial.transform import Rotation

    return Rotation


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """Reorder (..., 4) wxyz -> xyzw (PyBullet, scipy)."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """Reorder (..., 4) xyzw -> wxyz."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternion with non-negative w (canonical hemisphere)."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of (..., 4) wxyz quaternions."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion)."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of (..., 3) float64 arrays, the same operations without its small-array overhead."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors (..., 3) by unit wxyz quaternions (..., 4): ``v + 2w (u × v) + 2 u × (u × v)``
    with u = vec(q) (no normalisation, no scipy; NaN in, NaN out)."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u = q[..., 1:]
    t = 2.0 * cross(u, v)
    return v + q[..., :1] * t + cross(u, t)


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=np.float64)
    shape = q.shape[:-1]
    return _rotation().from_quat(wxyz_to_xyzw(q.reshape(-1, 4))).as_matrix().reshape(*shape, 3, 3)


def mat_to_quat(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) wxyz with w >= 0."""
    m = np.asarray(m, dtype=np.float64)
    shape = m.shape[:-2]
    return quat_normalize(xyzw_to_wxyz(_rotation().from_matrix(m.reshape(-1, 3, 3)).as_quat()).reshape(*shape, 4))


def axis_angle_to_quat(aa: np.ndarray) -> np.ndarray:
    """(..., 3) axis-angle (rotation vector, rad) -> (..., 4) wxyz."""
    aa = np.asarray(aa, dtype=np.float64)
    shape = aa.shape[:-1]
    return xyzw_to_wxyz(_rotation().from_rotvec(aa.reshape(-1, 3)).as_quat()).reshape(*shape, 4)


def quat_to_axis_angle(q: np.ndarray) -> np.ndarray:
    """(..., 4) wxyz -> (..., 3) rotation vector (angle in [0, π])."""
    q = np.asarray(q, dtype=np.float64)
    shape = q.shape[:-1]
    return _rotation().from_quat(wxyz_to_xyzw(q.reshape(-1, 4))).as_rotvec().reshape(*shape, 3)


def rpy_to_mat(rpy: np.ndarray) -> np.ndarray:
    """Wrist-joint angles (..., 3) -> R = Rx(roll) @ Ry(pitch) @ Rz(yaw) (chained joints x, y, z)."""
    rpy = np.asarray(rpy, dtype=np.float64)
    shape = rpy.shape[:-1]
    return _rotation().from_euler("XYZ", rpy.reshape(-1, 3)).as_matrix().reshape(*shape, 3, 3)


def rpy_to_quat(rpy: np.ndarray) -> np.ndarray:
    """Wrist-joint angles (..., 3) -> wxyz of Rx(roll) ⊗ Ry(pitch) ⊗ Rz(yaw): :func:`rpy_to_mat` as a
    quaternion (sign not canonicalised)."""
    rpy = np.asarray(rpy, dtype=np.float64)
    h = rpy / 2.0
    c, s = np.cos(h), np.sin(h)
    zeros = np.zeros_like(c[..., 0])
    qx = np.stack([c[..., 0], s[..., 0], zeros, zeros], -1)
    qy = np.stack([c[..., 1], zeros, s[..., 1], zeros], -1)
    qz = np.stack([c[..., 2], zeros, zeros, s[..., 2]], -1)
    return quat_mul(quat_mul(qx, qy), qz)


def mat_to_rpy(m: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rpy_to_mat` (intrinsic X-Y-Z angles)."""
    m = np.asarray(m, dtype=np.float64)
    shape = m.shape[:-2]
    return _rotation().from_matrix(m.reshape(-1, 3, 3)).as_euler("XYZ").reshape(*shape, 3)


def urdf_rpy_to_mat(rpy: np.ndarray) -> np.ndarray:
    """URDF ``<origin rpy>`` (fixed-axis roll, pitch, yaw) -> R = Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
    rpy = np.asarray(rpy, dtype=np.float64)
    shape = rpy.shape[:-1]
    return _rotation().from_euler("xyz", rpy.reshape(-1, 3)).as_matrix().reshape(*shape, 3, 3)


def quat_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle between orientations a and b: 2·asin(‖vec(a ⊗ b⁻¹)‖), in [0, π]."""
    d = quat_mul(a, quat_conj(b))
    return 2.0 * np.arcsin(np.clip(np.linalg.norm(d[..., 1:], axis=-1), 0.0, 1.0))


def transform_points(pos: np.ndarray, quat: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply pose (pos (..., 3), quat (..., 4)) to points (..., K, 3)."""
    r = quat_to_mat(quat)
    return np.einsum("...ij,...kj->...ki", r, points) + np.asarray(pos)[..., None, :]


def invert_transform_points(pos: np.ndarray, quat: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Express world points (..., K, 3) in the frame with pose (pos, quat)."""
    r = quat_to_mat(quat)
    return np.einsum("...ji,...kj->...ki", r, np.asarray(points) - np.asarray(pos)[..., None, :])
