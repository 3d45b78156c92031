"""Trimesh generators of the built-in objects' part meshes (unions of boxes and cylinders).

All parts are given in the ``bottom`` frame at hinge angle 0 (lid closed): z up, origin at the
centre of the bottom face of the bottom part, footprint inside 0.2 × 0.2 m. Every hinge lies
along +y at the rear (+x) edge, with the lid extending towards -x, so a positive angle about
+y lifts the lid.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh

PLATFORM_FOOTPRINT: tuple[float, float] = (0.2, 0.2)
#: longest edge (m) of the stored part meshes: about 250-600 vertices a part, like ARCTIC's tiny meshes.
MAX_EDGE = 0.03


@dataclass(frozen=True)
class BuiltinSpec:
    """Hinge, limits and ARCTIC masses of one built-in object; ``make`` builds (bottom, top)."""

    name: str
    hinge_limits: tuple[float, float]
    masses: tuple[float, float]
    hinge_axis: tuple[float, float, float]
    hinge_origin: tuple[float, float, float]
    make: Callable[[], tuple[trimesh.Trimesh, trimesh.Trimesh]]


def _box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> trimesh.Trimesh:
    """Axis-aligned box between corners ``lo`` and ``hi``."""
    lo_a, hi_a = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(
        extents=hi_a - lo_a, transform=trimesh.transformations.translation_matrix((lo_a + hi_a) / 2)
    )


def _zcyl(center_xy: tuple[float, float], radius: float, z0: float, z1: float, sections: int = 24) -> trimesh.Trimesh:
    """Vertical cylinder from height ``z0`` to ``z1``."""
    t = trimesh.transformations.translation_matrix((center_xy[0], center_xy[1], (z0 + z1) / 2))
    return trimesh.creation.cylinder(radius=radius, height=z1 - z0, sections=sections, transform=t)


def _ycyl(center_xz: tuple[float, float], radius: float, y0: float, y1: float, sections: int = 16) -> trimesh.Trimesh:
    """Cylinder along y from ``y0`` to ``y1``."""
    rot = trimesh.transformations.rotation_matrix(np.pi / 2, (1.0, 0.0, 0.0))
    t = trimesh.transformations.translation_matrix((center_xz[0], (y0 + y1) / 2, center_xz[1])) @ rot
    return trimesh.creation.cylinder(radius=radius, height=y1 - y0, sections=sections, transform=t)


def _solid(parts: list[trimesh.Trimesh], what: str) -> trimesh.Trimesh:
    """Boolean union (manifold3d) of ``parts``, subdivided to ``MAX_EDGE``; checked watertight."""
    mesh = parts[0] if len(parts) == 1 else trimesh.boolean.union(parts, engine="manifold")
    mesh.merge_vertices()
    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=MAX_EDGE)
    mesh = trimesh.Trimesh(v, f, process=True)
    if not mesh.is_watertight or mesh.volume <= 0:
        raise RuntimeError(f"generated {what} mesh is not a watertight solid")
    return mesh


def box_parts() -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """Box: an open tray (0.18 × 0.14 × 0.07 m, 8 mm walls) and a flat lid overhanging the front by 7 mm."""
    lx, ly, h, wall = 0.18, 0.14, 0.07, 0.008
    outer = _box((-lx / 2, -ly / 2, 0.0), (lx / 2, ly / 2, h))
    inner = _box((-lx / 2 + wall, -ly / 2 + wall, wall), (lx / 2 - wall, ly / 2 - wall, h + 0.01))
    tray = trimesh.boolean.difference([outer, inner], engine="manifold")
    tray = _solid([tray], "box bottom")
    lid = _solid([_box((-lx / 2 - 0.007, -ly / 2, h), (lx / 2, ly / 2, h + 0.012))], "box top")
    return tray, lid


def mixer_parts() -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """Stand mixer: base plate, rear column and bowl; a head box with a beater, hinged at the column top."""
    base = _box((-0.09, -0.05, 0.0), (0.09, 0.05, 0.03))
    column = _box((0.04, -0.035, 0.025), (0.09, 0.035, 0.13))
    bowl = _zcyl((-0.025, 0.0), 0.045, 0.025, 0.08)
    head = _box((-0.09, -0.04, 0.13), (0.09, 0.04, 0.19))
    beater = _zcyl((-0.025, 0.0), 0.008, 0.09, 0.135, sections=12)
    return _solid([base, column, bowl], "mixer bottom"), _solid([head, beater], "mixer top")


def waffleiron_parts() -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """Waffle iron: a 0.15 × 0.17 × 0.02 m base plate and a lid plate with a front handle bar."""
    base = _box((-0.075, -0.085, 0.0), (0.075, 0.085, 0.02))
    lid = _box((-0.075, -0.085, 0.02), (0.075, 0.085, 0.038))
    bridge = _box((-0.085, -0.035, 0.026), (-0.07, 0.035, 0.036))
    grip = _ycyl((-0.089, 0.031), 0.007, -0.045, 0.045)
    return _solid([base], "waffleiron bottom"), _solid([lid, bridge, grip], "waffleiron top")


SPECS: dict[str, BuiltinSpec] = {
    "box": BuiltinSpec("box", (0.0, 2.6), (0.964, 0.13), (0.0, 1.0, 0.0), (0.09, 0.0, 0.07), box_parts),
    "mixer": BuiltinSpec("mixer", (0.0, float(np.pi)), (0.59, 0.183), (0.0, 1.0, 0.0), (0.09, 0.0, 0.13), mixer_parts),
    "waffleiron": BuiltinSpec(
        "waffleiron", (0.0, 2.8), (1.068, 0.145), (0.0, 1.0, 0.0), (0.075, 0.0, 0.02), waffleiron_parts
    ),
}


def parts(name: str) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """(bottom, top) meshes of built-in object ``name`` in the bottom frame at angle 0."""
    if name not in SPECS:
        raise KeyError(f"unknown built-in object {name!r}; known: {', '.join(sorted(SPECS))}")
    return SPECS[name].make()
