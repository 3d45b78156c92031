"""Batched, differentiable forward kinematics of a URDF in torch (revolute, prismatic, fixed, mimic).

``Kinematics.from_urdf(path)`` parses the joint tree once; ``fk(q)`` maps actuated joint values
(B, A) — mimic joints expanded as ``multiplier * q[source] + offset`` — to the world poses of the
requested links, (B, K, 3) positions and (B, K, 3, 3) rotations, with the URDF root at the world
origin. Collision shapes are kept (centres and a bounding radius per link) for contact mapping.
The URDF is read (and validated) by :func:`eadex.urdf_model.load_urdf`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from eadex.urdf_model import load_urdf, mimic_multiplier


@dataclass(frozen=True)
class JointSpec:
    """One URDF joint: parent/child link, fixed origin, type, unit axis, limits and mimic coupling."""

    name: str
    parent: str
    child: str
    origin: np.ndarray  # (4, 4)
    kind: str  # revolute | continuous | prismatic | fixed
    axis: np.ndarray  # (3,)
    lower: float
    upper: float
    mimic: tuple[str, float, float] | None  # (source joint, multiplier, offset)


@dataclass(frozen=True)
class CollisionShape:
    """A collision primitive of a link: kind, centre in the link frame, half-extent radius (m)."""

    link: str
    kind: str
    center: np.ndarray  # (3,)
    radius: float


def _shape_radius(geom: Any) -> tuple[str, float]:
    """Kind and bounding radius of a yourdfpy ``Geometry`` (mesh: unknown, radius 0)."""
    if geom.box is not None:
        return "box", 0.5 * float(np.linalg.norm(geom.box.size))
    if geom.sphere is not None:
        return "sphere", float(geom.sphere.radius)
    if geom.cylinder is not None:
        return "cylinder", math.hypot(float(geom.cylinder.radius), float(geom.cylinder.length) / 2)
    if geom.mesh is not None:
        return "mesh", 0.0
    return "unknown", 0.0


def _joint_spec(j: Any) -> JointSpec:
    """A :class:`JointSpec` from a yourdfpy joint (continuous: unbounded; no limit: unbounded)."""
    axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
    axis = axis / max(float(np.linalg.norm(axis)), 1e-12)
    lim = j.limit
    lo = float(lim.lower) if lim is not None and lim.lower is not None else -math.inf
    hi = float(lim.upper) if lim is not None and lim.upper is not None else math.inf
    if j.type == "continuous":
        lo, hi = -math.inf, math.inf
    mimic = None
    if j.mimic is not None:
        m = j.mimic
        mimic = (str(m.joint), mimic_multiplier(m), float(m.offset or 0.0))
    origin = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=float)
    return JointSpec(j.name, j.parent, j.child, origin, j.type, axis, lo, hi, mimic)


def parse_urdf(path: str | Path) -> tuple[str, list[JointSpec], list[CollisionShape]]:
    """Root link, joints in topological (parent-first) order and collision shapes of a URDF file,
    read through :func:`eadex.urdf_model.load_urdf` (FileNotFoundError, or URDFError listing defects)."""
    model = load_urdf(path)
    by_parent: dict[str, list[JointSpec]] = {}
    for j in model.robot.joints:
        by_parent.setdefault(j.parent, []).append(_joint_spec(j))
    order: list[JointSpec] = []
    stack = [model.root]
    while stack:
        link = stack.pop()
        for js in by_parent.get(link, []):
            order.append(js)
            stack.append(js.child)
    shapes: list[CollisionShape] = []
    for lk in model.robot.links:
        for col in lk.collisions:
            kind, rad = _shape_radius(col.geometry)
            center = np.zeros(3) if col.origin is None else np.asarray(col.origin, dtype=float)[:3, 3]
            shapes.append(CollisionShape(lk.name, kind, center, rad))
    return model.root, order, shapes


def _rodrigues(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """(B, 3, 3) rotations about a fixed unit ``axis`` (3,) by ``angle`` (B,)."""
    x, y, z = axis.unbind()
    zero = torch.zeros((), dtype=axis.dtype)
    k = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero]).reshape(3, 3)
    s, c = torch.sin(angle)[:, None, None], torch.cos(angle)[:, None, None]
    eye = torch.eye(3, dtype=axis.dtype)
    return eye + s * k + (1 - c) * (k @ k)


class Kinematics:
    """Forward kinematics of one URDF for a chosen actuated joint order (see module docstring)."""

    def __init__(
        self,
        root: str,
        joints: list[JointSpec],
        shapes: list[CollisionShape],
        actuated: Sequence[str] | None = None,
        dtype: torch.dtype = torch.float64,
    ) -> None:
        self.root, self.joints, self.shapes, self.dtype = root, joints, shapes, dtype
        by_name = {j.name: j for j in joints}
        movable = [j.name for j in joints if j.kind != "fixed" and j.mimic is None]
        self.actuated: tuple[str, ...] = tuple(actuated) if actuated is not None else tuple(movable)
        for n in self.actuated:
            if n not in by_name or by_name[n].kind == "fixed":
                raise KeyError(f"{n!r} is not a movable joint of the URDF; movable: {movable}")
        self.links: tuple[str, ...] = (root,) + tuple(j.child for j in joints)
        self._link_index = {n: i for i, n in enumerate(self.links)}
        # per joint: (parent link idx, origin R, origin p, kind, axis, source column, multiplier, offset)
        col = {n: i for i, n in enumerate(self.actuated)}
        self._plan: list[tuple[int, torch.Tensor, torch.Tensor, str, torch.Tensor, int, float, float]] = []
        for j in joints:
            src, mult, off = col.get(j.name, -1), 1.0, 0.0
            if j.mimic is not None and j.kind != "fixed":
                if j.mimic[0] not in col:
                    raise KeyError(f"mimic joint {j.name!r}: source {j.mimic[0]!r} is not actuated")
                src, mult, off = col[j.mimic[0]], j.mimic[1], j.mimic[2]
            elif j.kind != "fixed" and src < 0:
                raise KeyError(f"movable joint {j.name!r} is neither actuated nor a mimic joint")
            o = torch.as_tensor(j.origin, dtype=dtype)
            self._plan.append(
                (
                    self._link_index[j.parent],
                    o[:3, :3],
                    o[:3, 3],
                    j.kind,
                    torch.as_tensor(j.axis, dtype=dtype),
                    src,
                    mult,
                    off,
                )
            )
        self.lower = np.array([by_name[n].lower for n in self.actuated])
        self.upper = np.array([by_name[n].upper for n in self.actuated])

    @classmethod
    def from_urdf(
        cls, path: str | Path, actuated: Sequence[str] | None = None, dtype: torch.dtype = torch.float64
    ) -> Kinematics:
        """Parse ``path``; ``actuated`` fixes the column order of ``q`` (default: URDF order)."""
        root, joints, shapes = parse_urdf(path)
        return cls(root, joints, shapes, actuated, dtype)

    def link_index(self, names: Sequence[str]) -> list[int]:
        """Indices of links in :attr:`links`; KeyError naming the known links."""
        try:
            return [self._link_index[n] for n in names]
        except KeyError as e:
            raise KeyError(f"unknown link {e.args[0]!r}; known: {self.links}") from None

    def fk(self, q: torch.Tensor, links: Sequence[str] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """World positions (B, K, 3) and rotations (B, K, 3, 3) of ``links`` (all by default) for q (B, A)."""
        if q.ndim != 2 or q.shape[1] != len(self.actuated):
            raise ValueError(f"q: expected shape (B, {len(self.actuated)}), got {tuple(q.shape)}")
        b = q.shape[0]
        eye = torch.eye(3, dtype=q.dtype).expand(b, 3, 3)
        rots: list[torch.Tensor] = [eye]
        pos: list[torch.Tensor] = [q.new_zeros(b, 3)]
        for par, o_r, o_p, kind, axis, src, mult, off in self._plan:
            r = rots[par] @ o_r
            p = pos[par] + rots[par] @ o_p
            if kind in ("revolute", "continuous"):
                r = r @ _rodrigues(axis, mult * q[:, src] + off)
            elif kind == "prismatic":
                p = p + (r @ axis) * (mult * q[:, src] + off)[:, None]
            rots.append(r)
            pos.append(p)
        idx = list(range(len(self.links))) if links is None else self.link_index(links)
        return torch.stack([pos[i] for i in idx], 1), torch.stack([rots[i] for i in idx], 1)

    def collision_links(self) -> tuple[str, ...]:
        """Links that carry at least one collision shape, in URDF order."""
        seen: dict[str, None] = {}
        for s in self.shapes:
            seen.setdefault(s.link, None)
        return tuple(seen)

    def collision_centers(self, links: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Per link: mean collision-shape centre (K, 3) in the link frame and the largest radius (K,)."""
        c = np.zeros((len(links), 3))
        r = np.zeros(len(links))
        for i, link in enumerate(links):
            own = [s for s in self.shapes if s.link == link]
            if own:
                c[i] = np.mean([s.center for s in own], axis=0)
                r[i] = max(s.radius for s in own)
        return c, r
