"""Batched torch quaternion and frame helpers (wxyz), the torch twin of :mod:`eadex.math3d`.

Every function broadcasts over leading dimensions and keeps the dtype/device of its inputs.
"""

from __future__ import annotations

import torch
from torch import Tensor


def as_index(ids: Tensor | slice) -> Tensor | slice:
    """A constant 1-D index: ``slice(a, b)`` where ``ids`` is the range a, a+1, …, b−1, else ``ids``
    (a slice is returned as it is).

    Indexing with either selects the same elements (bit-identical results). The slice is a view,
    not a gather: TorchInductor's CPU code reads a gathered operand of a reduction ~6x slower
    (the contact reward's norm over 64 envs: 361 against 54 µs per call, ``benchmarks/README.md``,
    "An index that TorchInductor gathered"), and eager indexing copies."""
    if isinstance(ids, slice) or ids.ndim != 1 or ids.numel() == 0 or ids.dtype not in (torch.int64, torch.int32):
        return ids
    start = int(ids[0])
    if start < 0 or not torch.equal(ids, torch.arange(start, start + ids.numel(), dtype=ids.dtype, device=ids.device)):
        return ids
    return slice(start, start + ids.numel())


def _hamilton_table() -> Tensor:
    """(16, 4): row 4·i + j holds the sign (±1, else 0) of a_i·b_j in each component of a ⊗ b."""
    t = torch.zeros(4, 4, 4, dtype=torch.float64)
    signs = {  # component: (i, j, sign) of a_i·b_j, indices 0..3 = w, x, y, z
        0: ((0, 0, 1), (1, 1, -1), (2, 2, -1), (3, 3, -1)),
        1: ((0, 1, 1), (1, 0, 1), (2, 3, 1), (3, 2, -1)),
        2: ((0, 2, 1), (1, 3, -1), (2, 0, 1), (3, 1, 1)),
        3: ((0, 3, 1), (1, 2, 1), (2, 1, -1), (3, 0, 1)),
    }
    for k, entries in signs.items():
        for i, j, sign in entries:
            t[i, j, k] = sign
    return t.reshape(16, 4)


_HAMILTON = _hamilton_table()


def quat_mul(a: Tensor, b: Tensor) -> Tensor:
    """Hamilton product a ⊗ b of (..., 4) wxyz quaternions.

    As the 16 products a_i·b_j times a constant sign table (one matmul): five torch calls instead
    of thirty-one for the component-wise formula, which is what a step's cost is made of at small
    batches (``benchmarks/env_overhead.py``); the products are the same and each component sums
    the same four of them (the table's zeros add nothing), so results agree with it to round-off
    (``tests/test_rewards.py``)."""
    outer = (a[..., :, None] * b[..., None, :]).flatten(-2)
    return outer @ _HAMILTON.to(dtype=outer.dtype, device=outer.device)


_CONJ = torch.tensor([1.0, -1.0, -1.0, -1.0], dtype=torch.float64)


def quat_conj(q: Tensor) -> Tensor:
    """Conjugate of (..., 4) wxyz quaternions (the inverse of a unit quaternion)."""
    return q * _CONJ.to(dtype=q.dtype, device=q.device)  # exact: a sign flip


def quat_rotate(q: Tensor, v: Tensor) -> Tensor:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4): q ⊗ v ⊗ q* (leading dims
    broadcast, as ``torch.linalg.cross`` does)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * torch.linalg.cross(u, v, dim=-1)
    return v + w * t + torch.linalg.cross(u, t, dim=-1)


def quat_rotate_inverse(q: Tensor, v: Tensor) -> Tensor:
    """Rotate vectors v (..., 3) by the inverse of unit quaternions q (..., 4)."""
    return quat_rotate(quat_conj(q), v)


def quat_angle(a: Tensor, b: Tensor) -> Tensor:
    """Rotation angle (...,) between orientations a, b (..., 4): 2·asin(‖vec(a ⊗ b⁻¹)‖), in [0, π].

    Inputs are normalised first; the asin argument is clamped to [0, 1] against round-off.
    Sign-invariant: q and −q give the same angle.
    """
    a = a / torch.linalg.vector_norm(a, dim=-1, keepdim=True)
    b = b / torch.linalg.vector_norm(b, dim=-1, keepdim=True)
    d = quat_mul(a, quat_conj(b))
    s = torch.linalg.vector_norm(d[..., 1:], dim=-1)
    return 2.0 * torch.asin(torch.clamp(s, 0.0, 1.0))


def world_to_frame(points: Tensor, frame_pos: Tensor, frame_quat: Tensor) -> Tensor:
    """Express world points (..., 3) in frames with world pose (frame_pos (..., 3), frame_quat (..., 4)).

    Leading dims broadcast; e.g. points (N, K, 3) with frames (N, 1, 3)/(N, 1, 4).
    """
    return quat_rotate_inverse(frame_quat, points - frame_pos)


def frame_to_world(points: Tensor, frame_pos: Tensor, frame_quat: Tensor) -> Tensor:
    """Inverse of :func:`world_to_frame`: frame-local points (..., 3) to world."""
    return quat_rotate(frame_quat, points) + frame_pos


def rpy_to_quat(rpy: Tensor) -> Tensor:
    """Wrist-joint angles (..., 3) -> wxyz of Rx(roll) ⊗ Ry(pitch) ⊗ Rz(yaw) (the torch twin of
    :func:`eadex.math3d.rpy_to_quat`; sign not canonicalised)."""
    c, s = torch.cos(rpy / 2.0), torch.sin(rpy / 2.0)
    z = torch.zeros_like(c[..., 0])
    qx = torch.stack((c[..., 0], s[..., 0], z, z), dim=-1)
    qy = torch.stack((c[..., 1], z, s[..., 1], z), dim=-1)
    qz = torch.stack((c[..., 2], z, z, s[..., 2]), dim=-1)
    return quat_mul(quat_mul(qx, qy), qz)
