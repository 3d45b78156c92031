"""Device-side helpers of the MuJoCo Warp backend, written in torch on zero-copy views of the
Warp arrays (``wp.to_torch``): quaternion rotation and the batched contact aggregation.

Everything here runs on the arrays' own device (the CPU or a CUDA GPU) without a host
synchronisation: the number of contacts is applied as a mask, not read back.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

#: float64 accumulator layout of one contact cell: force (3), weighted position (3), weight (1)
CELL_WIDTH = 7


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate (..., 3) vectors by (..., 4) wxyz quaternions, normalised here (NaN in, NaN out)."""
    q = q / torch.linalg.vector_norm(q, dim=-1, keepdim=True)
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * torch.linalg.cross(u, v, dim=-1)
    return v + w * t + torch.linalg.cross(u, t, dim=-1)


@dataclass
class ContactViews:
    """Zero-copy torch views of the Warp contact and constraint arrays, and the maps of the scene.

    Attributes:
        nacon: (1,) detected contacts over all worlds (may exceed the capacity on overflow).
        worldid, dim: (C,) world and contact dimensionality of each contact slot.
        geom: (C, 2) geom pair; efc_address: (C, P) first constraint row of each contact (column 0).
        frame: (C, 3, 3) contact frame, rows = axes (row 0 the normal, geom 0 -> geom 1).
        pos: (C, 3) contact point. efc_force: (N, njmax) constraint forces.
        geom_row, geom_col: (ngeom,) report row of a geom's body / column when it is the target.
    """

    nacon: torch.Tensor
    worldid: torch.Tensor
    dim: torch.Tensor
    geom: torch.Tensor
    efc_address: torch.Tensor
    frame: torch.Tensor
    pos: torch.Tensor
    efc_force: torch.Tensor
    geom_row: torch.Tensor
    geom_col: torch.Tensor


def contact_cells(v: ContactViews, num_envs: int, nbody: int, ntarget: int, max_rows: int) -> torch.Tensor:
    """(N * B * T, 7) float64 sums per (env, row body, target): world force on the row body (N),
    ``|fn|``-weighted contact point and the weight ``|fn|``, as the MuJoCo backend aggregates them.

    A contact's normal force is the sum of its pyramid facet forces (``2 (dim - 1)`` rows from its
    ``efc_address``, one row when ``dim == 1``); the normal (frame row 0) points from geom 0 to
    geom 1, so geom 1's body gets ``+fn * normal`` and geom 0's body the opposite. Slots past
    ``nacon``, contacts without constraint rows (sensor-only or beyond ``njmax``) and pairs
    without a report row/column are added to a dump cell that is dropped.
    """
    cap = int(v.worldid.shape[0])
    ncell = num_envs * nbody * ntarget
    acc = torch.zeros((ncell + 1, CELL_WIDTH), dtype=torch.float64, device=v.worldid.device)
    if cap == 0:
        return acc[:ncell]
    dev = acc.device
    slot = torch.arange(cap, device=dev)
    adr = v.efc_address[:, 0].long()
    njmax = int(v.efc_force.shape[1])
    world = v.worldid.long()
    valid = (slot < v.nacon[0].long()) & (adr >= 0) & (adr < njmax) & (world >= 0) & (world < num_envs)
    world = torch.where(valid, world, torch.zeros_like(world))
    dim = v.dim.long()
    nrow = torch.where(dim > 1, 2 * (dim - 1), torch.ones_like(dim))
    k = torch.arange(max_rows, device=dev)
    rows = adr[:, None] + k[None, :]
    use = valid[:, None] & (k[None, :] < nrow[:, None]) & (rows < njmax)
    rows = torch.where(use, rows, torch.zeros_like(rows))
    facet = v.efc_force[world[:, None], rows].double()
    fn = torch.where(use, facet, torch.zeros_like(facet)).sum(dim=1)
    normal = v.frame[:, 0, :].double()
    pos = v.pos.double()
    g = v.geom.long().clamp(min=0)
    row, col = v.geom_row, v.geom_col
    cells, vals = [], []
    for body, other, sgn in ((g[:, 1], g[:, 0], 1.0), (g[:, 0], g[:, 1], -1.0)):
        r, t = row[body], col[other]
        keep = valid & (r >= 0) & (t >= 0)
        cell = torch.where(keep, (world * nbody + r) * ntarget + t, torch.full_like(world, ncell))
        w = fn.abs()
        vals.append(torch.cat([sgn * fn[:, None] * normal, w[:, None] * pos, w[:, None]], dim=1))
        cells.append(cell)
    acc.index_add_(0, torch.cat(cells), torch.cat(vals))
    return acc[:ncell]


def report_arrays(acc: torch.Tensor, num_envs: int, nbody: int, ntarget: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(force, position), each (N, B, T, 3) float64, from :func:`contact_cells` sums (zero position
    where no force)."""
    wsum = acc[:, 6:7]
    has = wsum > 0
    pos = torch.where(has, acc[:, 3:6] / torch.where(has, wsum, torch.ones_like(wsum)), torch.zeros_like(wsum))
    shape = (num_envs, nbody, ntarget, 3)
    return acc[:, 0:3].reshape(shape), pos.reshape(shape)
