"""A small typed robot description and the URDF writer of the hand assets.

A :class:`RobotDesc` is links (inertial + primitive collision shapes: box, cylinder, sphere) and
joints (origin, axis, limits, mimic). :func:`to_urdf` validates it and renders deterministic,
collision-only URDF text (no ``<visual>``); :func:`write_urdf` saves it atomically.
:func:`with_wrist` prepends the 6-DoF virtual wrist every hand starts with (see
:data:`eadex.hands.config.WRIST_JOINTS`): root ``base`` (fixed to the world by the simulator),
prismatic ``wrist_x/y/z`` (±1 m), revolute ``wrist_roll/pitch/yaw`` (±6.2 rad) through 10 g dummy
links, then a fixed ``palm_mount`` into the hand's palm link. Each hand spec picks the mount
rotation (``mount_rpy``) so that at zero wrist joints its fingers point along world +x and its palm
faces −z, on both sides; the palm link's origin is the vendor hand base, so wrist joint values are
the palm origin's world position and ``Rx(roll) Ry(pitch) Rz(yaw)`` times the fixed mount rotation.

``eadex assets import-hand`` (:mod:`eadex.hands.importer`) builds a :class:`RobotDesc` from vendor
URDFs and a hand spec and writes the hand folder's URDFs with :func:`write_urdf`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np

from eadex.hands.config import WRIST_JOINTS
from eadex.io import atomic_write_text

Vec3 = tuple[float, float, float]
#: Inertia tensor entries (ixx, iyy, izz, ixy, ixz, iyz) in kg·m² about the centre of mass.
Inertia6 = tuple[float, float, float, float, float, float]
JointType = Literal["revolute", "prismatic", "fixed"]

#: Dummy wrist links: mass (kg) and diagonal inertia (kg·m²).
WRIST_LINK_MASS = 0.01
WRIST_LINK_INERTIA = 1e-6
#: Wrist joint ranges: ±1 m (prismatic), ±6.2 rad (revolute), and velocity limits.
WRIST_TRANS_RANGE = 1.0
WRIST_ROT_RANGE = 6.2
WRIST_TRANS_VELOCITY = 3.0
WRIST_ROT_VELOCITY = 10.0
_WRIST_AXES: tuple[Vec3, ...] = ((1, 0, 0), (0, 1, 0), (0, 0, 1)) * 2


@dataclass(frozen=True)
class Origin:
    """A URDF ``<origin>``: translation (m) and fixed-axis roll, pitch, yaw (rad)."""

    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Inertial:
    """Mass (kg), inertia about the centre of mass (kg·m²) and the COM position in the link."""

    mass: float
    inertia: Inertia6
    com: Vec3 = (0.0, 0.0, 0.0)

    def matrix(self) -> np.ndarray:
        """The symmetric 3×3 inertia tensor."""
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=np.float64)

    def problem(self) -> str | None:
        """Why this inertial is not physical (None when valid): mass > 0, PD, triangle inequality."""
        if not (math.isfinite(self.mass) and self.mass > 0):
            return f"mass must be > 0, got {self.mass}"
        ev = np.linalg.eigvalsh(self.matrix())
        if not np.all(np.isfinite(ev)) or ev[0] <= 0:
            return f"inertia must be positive definite, principal moments {ev.tolist()}"
        if ev[0] + ev[1] < ev[2] * (1 - 1e-9):
            return f"principal moments {ev.tolist()} violate the triangle inequality"
        return None

    def with_mass(self, mass: float) -> Inertial:
        """Same shape (radius of gyration), new mass: inertia scales with the mass."""
        k = mass / self.mass
        return replace(self, mass=mass, inertia=tuple(v * k for v in self.inertia))  # type: ignore[arg-type]


def box_inertial(mass: float, size: Vec3, com: Vec3 = (0.0, 0.0, 0.0)) -> Inertial:
    """Inertial of a solid box of ``size`` (m) and ``mass`` centred at ``com``."""
    x, y, z = size
    k = mass / 12.0
    return Inertial(mass, (k * (y * y + z * z), k * (x * x + z * z), k * (x * x + y * y), 0.0, 0.0, 0.0), com)


def sphere_inertial(mass: float, radius: float, com: Vec3 = (0.0, 0.0, 0.0)) -> Inertial:
    """Inertial of a solid sphere of ``radius`` (m) and ``mass`` centred at ``com``."""
    i = 0.4 * mass * radius * radius
    return Inertial(mass, (i, i, i, 0.0, 0.0, 0.0), com)


@dataclass(frozen=True)
class Box:
    """Box with full side lengths ``size`` (m)."""

    size: Vec3


@dataclass(frozen=True)
class Cylinder:
    """Cylinder along its local z axis."""

    radius: float
    length: float


@dataclass(frozen=True)
class Sphere:
    """Sphere of ``radius`` (m)."""

    radius: float


Geometry = Box | Cylinder | Sphere


@dataclass(frozen=True)
class Collision:
    """One primitive collision shape placed in its link's frame."""

    geometry: Geometry
    origin: Origin = Origin()


@dataclass(frozen=True)
class Link:
    """A rigid body: inertial and zero or more primitive collision shapes."""

    name: str
    inertial: Inertial
    collisions: tuple[Collision, ...] = ()


@dataclass(frozen=True)
class Limit:
    """Joint position range (m or rad), effort (N or N·m) and velocity (m/s or rad/s) limits."""

    lower: float
    upper: float
    effort: float
    velocity: float


@dataclass(frozen=True)
class MimicTag:
    """URDF ``<mimic>``: ``q = multiplier * q[joint] + offset``."""

    joint: str
    multiplier: float
    offset: float = 0.0


@dataclass(frozen=True)
class Joint:
    """A joint from ``parent`` to ``child``; movable joints need ``limit``."""

    name: str
    type: JointType
    parent: str
    child: str
    origin: Origin = Origin()
    axis: Vec3 = (0.0, 0.0, 1.0)
    limit: Limit | None = None
    mimic: MimicTag | None = None


@dataclass(frozen=True)
class RobotDesc:
    """A kinematic tree of links and joints, renderable as URDF."""

    name: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]

    def link(self, name: str) -> Link:
        """The link called ``name``."""
        for lk in self.links:
            if lk.name == name:
                return lk
        raise KeyError(f"robot {self.name!r}: no link {name!r}")

    @property
    def root(self) -> str:
        """Name of the only link that is no joint's child."""
        children = {j.child for j in self.joints}
        roots = [lk.name for lk in self.links if lk.name not in children]
        if len(roots) != 1:
            raise ValueError(f"robot {self.name!r}: expected exactly one root link, found {roots}")
        return roots[0]

    def validate(self) -> None:
        """Raise ValueError naming the offending link/joint when the tree is malformed."""
        where = f"robot {self.name!r}"
        link_names = [lk.name for lk in self.links]
        _check_unique(link_names, f"{where}: duplicate link")
        _check_unique([j.name for j in self.joints], f"{where}: duplicate joint")
        _check_unique([j.child for j in self.joints], f"{where}: link with two parent joints")
        known = set(link_names)
        for lk in self.links:
            bad = lk.inertial.problem()
            if bad:
                raise ValueError(f"{where}: link {lk.name!r} inertial: {bad}")
            for c in lk.collisions:
                _check_geometry(c.geometry, f"{where}: link {lk.name!r} collision")
        movable = {j.name: j for j in self.joints if j.type != "fixed"}
        for j in self.joints:
            _check_joint(j, known, movable, where)
        root = self.root
        children: dict[str, list[str]] = {}
        for j in self.joints:
            children.setdefault(j.parent, []).append(j.child)
        seen, stack = {root}, [root]
        while stack:
            for child in children.get(stack.pop(), []):
                if child not in seen:
                    seen.add(child)
                    stack.append(child)
        if seen != known:
            raise ValueError(f"{where}: links not reachable from root {root!r}: {sorted(known - seen)}")


def _check_unique(names: Iterable[str], msg: str) -> None:
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise ValueError(f"{msg} {n!r}")
        seen.add(n)


def _check_geometry(g: Geometry, where: str) -> None:
    dims = g.size if isinstance(g, Box) else (g.radius, g.length) if isinstance(g, Cylinder) else (g.radius,)
    if not all(math.isfinite(d) and d > 0 for d in dims):
        raise ValueError(f"{where}: {type(g).__name__} dimensions must be > 0, got {dims}")


def _check_joint(j: Joint, known: set[str], movable: dict[str, Joint], where: str) -> None:
    w = f"{where}: joint {j.name!r}"
    if j.type not in ("revolute", "prismatic", "fixed"):
        raise ValueError(f"{w}: type must be revolute, prismatic or fixed, got {j.type!r}")
    for role, link in (("parent", j.parent), ("child", j.child)):
        if link not in known:
            raise ValueError(f"{w}: {role} link {link!r} does not exist")
    if j.type == "fixed":
        if j.limit is not None or j.mimic is not None:
            raise ValueError(f"{w}: a fixed joint takes no limit or mimic")
        return
    if abs(float(np.linalg.norm(j.axis)) - 1.0) > 1e-6:
        raise ValueError(f"{w}: axis must be a unit vector, got {j.axis}")
    lim = j.limit
    if lim is None:
        raise ValueError(f"{w}: a {j.type} joint needs a limit (lower, upper, effort, velocity)")
    if not (lim.lower < lim.upper and lim.effort > 0 and lim.velocity > 0):
        raise ValueError(f"{w}: need lower < upper, effort > 0, velocity > 0, got {lim}")
    if j.mimic is not None:
        src = movable.get(j.mimic.joint)
        if src is None:
            raise ValueError(f"{w}: mimic source {j.mimic.joint!r} is not a movable joint")
        if src.mimic is not None:
            raise ValueError(f"{w}: mimic source {src.name!r} is itself a mimic (flatten the chain)")


def _f(v: float) -> str:
    s = f"{float(v):.9g}"
    return "0" if s in ("-0", "0") else s


def _v(vs: Sequence[float]) -> str:
    return " ".join(_f(v) for v in vs)


def _origin_xml(o: Origin) -> str:
    return f'<origin xyz="{_v(o.xyz)}" rpy="{_v(o.rpy)}"/>'


def _geometry_xml(g: Geometry) -> str:
    if isinstance(g, Box):
        return f'<box size="{_v(g.size)}"/>'
    if isinstance(g, Cylinder):
        return f'<cylinder radius="{_f(g.radius)}" length="{_f(g.length)}"/>'
    return f'<sphere radius="{_f(g.radius)}"/>'


def _link_xml(lk: Link) -> list[str]:
    i = lk.inertial
    ixx, iyy, izz, ixy, ixz, iyz = i.inertia
    out = [
        f'  <link name="{lk.name}">',
        "    <inertial>",
        f"      {_origin_xml(Origin(i.com))}",
        f'      <mass value="{_f(i.mass)}"/>',
        f'      <inertia ixx="{_f(ixx)}" ixy="{_f(ixy)}" ixz="{_f(ixz)}" '
        f'iyy="{_f(iyy)}" iyz="{_f(iyz)}" izz="{_f(izz)}"/>',
        "    </inertial>",
    ]
    for c in lk.collisions:
        out += [
            "    <collision>",
            f"      {_origin_xml(c.origin)}",
            f"      <geometry>{_geometry_xml(c.geometry)}</geometry>",
            "    </collision>",
        ]
    return out + ["  </link>"]


def _joint_xml(j: Joint) -> list[str]:
    out = [
        f'  <joint name="{j.name}" type="{j.type}">',
        f'    <parent link="{j.parent}"/>',
        f'    <child link="{j.child}"/>',
        f"    {_origin_xml(j.origin)}",
    ]
    if j.limit is not None:
        lim = j.limit
        out.append(f'    <axis xyz="{_v(j.axis)}"/>')
        out.append(
            f'    <limit lower="{_f(lim.lower)}" upper="{_f(lim.upper)}" '
            f'effort="{_f(lim.effort)}" velocity="{_f(lim.velocity)}"/>'
        )
    if j.mimic is not None:
        m = j.mimic
        out.append(f'    <mimic joint="{m.joint}" multiplier="{_f(m.multiplier)}" offset="{_f(m.offset)}"/>')
    return out + ["  </joint>"]


def to_urdf(desc: RobotDesc, comment: str = "") -> str:
    """Validate ``desc`` and render it as collision-only URDF text (deterministic)."""
    desc.validate()
    lines = ['<?xml version="1.0" encoding="utf-8"?>']
    if comment:
        lines.append(f"<!-- {comment.replace('--', '-')} -->")
    lines.append(f'<robot name="{desc.name}">')
    for lk in desc.links:
        lines += _link_xml(lk)
    for j in desc.joints:
        lines += _joint_xml(j)
    return "\n".join(lines + ["</robot>", ""])


def write_urdf(desc: RobotDesc, path: str | Path, comment: str = "") -> Path:
    """Render ``desc`` (see :func:`to_urdf`) and write it to ``path`` atomically."""
    return atomic_write_text(path, to_urdf(desc, comment))


def with_wrist(
    name: str,
    links: Sequence[Link],
    joints: Sequence[Joint],
    palm_link: str,
    mount_rpy: Vec3,
    trans_effort: float,
    rot_effort: float,
) -> RobotDesc:
    """Prepend root ``base`` + the six wrist joints, then a fixed ``palm_mount`` into ``palm_link``."""
    i = WRIST_LINK_INERTIA
    dummy = Inertial(WRIST_LINK_MASS, (i, i, i, 0.0, 0.0, 0.0))
    names = ["base"] + [f"{j}_link" for j in WRIST_JOINTS]
    wrist_links = [Link(n, dummy) for n in names]
    wrist_joints: list[Joint] = []
    for k, (jn, axis) in enumerate(zip(WRIST_JOINTS, _WRIST_AXES, strict=True)):
        trans = k < 3
        rng, eff = (WRIST_TRANS_RANGE, trans_effort) if trans else (WRIST_ROT_RANGE, rot_effort)
        vel = WRIST_TRANS_VELOCITY if trans else WRIST_ROT_VELOCITY
        kind: JointType = "prismatic" if trans else "revolute"
        wrist_joints.append(Joint(jn, kind, names[k], names[k + 1], axis=axis, limit=Limit(-rng, rng, eff, vel)))
    mount = Joint("palm_mount", "fixed", names[-1], palm_link, Origin(rpy=mount_rpy))
    return RobotDesc(name, tuple(wrist_links) + tuple(links), tuple(wrist_joints) + (mount,) + tuple(joints))


#: Lightest link with collision geometry (kg); the importer scales lighter vendor links up to it.
MIN_LINK_MASS = 0.005


def geometry(kind: str, dims: Sequence[float], where: str) -> Geometry:
    """A primitive from its kind and dimensions: box (3 sizes), cylinder (radius, length), sphere (radius)."""
    if kind == "box" and len(dims) == 3:
        return Box((dims[0], dims[1], dims[2]))
    if kind == "cylinder" and len(dims) == 2:
        return Cylinder(dims[0], dims[1])
    if kind == "sphere" and len(dims) == 1:
        return Sphere(dims[0])
    raise ValueError(
        f"{where}: expected box (3 sizes), cylinder (radius, length) or sphere (radius), got {kind} {tuple(dims)}"
    )


def fingertip_link(name: str, tip_xyz: Vec3, flex_axis: Vec3, radius: float, mass: float = MIN_LINK_MASS) -> Link:
    """A fingertip link whose sphere (solid, ``mass``) touches the tip frame from inside the finger.

    The sphere centre lies ``radius`` back along the finger: the direction of ``tip_xyz`` (the tip
    joint's offset from its parent) with its component along the parent's ``flex_axis`` removed.
    Both vectors are expressed in the tip link's frame (where the sphere's origin is written).
    """
    d, a = np.asarray(tip_xyz, dtype=np.float64), np.asarray(flex_axis, dtype=np.float64)
    d = d - a * (d @ a) / (a @ a)
    centre = tuple(float(v) for v in -radius * d / np.linalg.norm(d))
    c3 = (centre[0], centre[1], centre[2])
    return Link(name, sphere_inertial(mass, radius, c3), (Collision(Sphere(radius), Origin(c3)),))
