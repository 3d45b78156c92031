"""Typed articulated-object configuration: two parts, ``bottom`` (root) and ``top`` on a hinge."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

PARTS: tuple[str, str] = ("bottom", "top")


@dataclass(frozen=True)
class ObjectConfig:
    """One articulated object asset.

    Attributes:
        name: object name (``"box"``, ``"waffleiron"``, ``"mixer"``).
        urdf: collision-only URDF: link ``bottom`` (root), link ``top``, revolute joint ``hinge``;
            every convex collision piece is its own ``<collision>`` element.
        hinge_limits: (lower, upper) articulation angle in rad.
        masses: (bottom, top) in kg.
        part_meshes: (bottom, top) watertight surface meshes in the part frames (for contacts, ADD).
        rest_height: height (m) of the bottom frame above the surface the object stands on, when
            resting with identity orientation.
        joint: name of the hinge joint.
        hinge_axis / hinge_origin: the URDF hinge: axis (positive angle opens the lid) and joint
            origin (the top frame's origin in the bottom frame, no rotation), so
            ``T_top = T_bottom · Trans(hinge_origin) · Rot(hinge_axis, angle)``.
    """

    name: str
    urdf: Path
    hinge_limits: tuple[float, float]
    masses: tuple[float, float]
    part_meshes: tuple[Path, Path]
    rest_height: float = 0.0
    joint: str = "hinge"
    hinge_axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    hinge_origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def parts(self) -> tuple[str, str]:
        """Part (link) names, root first."""
        return PARTS
