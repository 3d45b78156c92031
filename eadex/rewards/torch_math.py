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


def _same_ndim(a: Tensor, b: Tensor) -> tuple[Tensor, Tensor]:
    """``a``, ``b`` with leading size-1 dims added to the one with fewer (views): ``linalg.cross``
    broadcasts batch dims but refuses operands of different ndim."""
    if a.ndim < b.ndim:
        a = a.reshape((1,) * (b.ndim - a.ndim) + tuple(a.shape))
    elif b.ndim < a.ndim:
        b = b.reshape((1,) * (a.ndim - b.ndim) + tuple(b.shape))
    return a, b


def quat_mul(a: Tensor, b: Tensor) -> Tensor:
    """Hamilton product a ⊗ b of (..., 4) wxyz quaternions.

    In scalar–vector form, (a_w b_w − a_v·b_v, a_w b_v + b_w a_v + a_v × b_v): 14 torch calls
    where the sixteen component products take 31, and at small batches a step's cost is its calls
    (``benchmarks/env_overhead.py``); no constant tensor, so nothing is copied to the inputs'
    device. Agrees with the component formula to round-off (``tests/test_rewards.py``)."""
    a, b = _same_ndim(a, b)
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    w = aw * bw - (av * bv).sum(dim=-1, keepdim=True)
    return torch.cat((w, aw * bv + bw * av + torch.linalg.cross(av, bv, dim=-1)), dim=-1)


def quat_conj(q: Tensor) -> Tensor:
    """Conjugate of (..., 4) wxyz quaternions (the inverse of a unit quaternion)."""
    return torch.cat((q[..., :1], -q[..., 1:]), dim=-1)


def quat_rotate(q: Tensor, v: Tensor) -> Tensor:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4): q ⊗ v ⊗ q* (leading dims broadcast)."""
    q, v = _same_ndim(q, v)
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
