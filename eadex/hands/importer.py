"""``eadex assets import-hand``: vendor URDFs (left, right) + a hand spec -> a hand folder.

Per side, the vendor URDF is read with the validating loader (:func:`eadex.urdf_model.load_urdf`;
missing *visual* meshes are only warnings) and turned into the collision-primitive URDF every
backend loads (:mod:`eadex.hands.urdfgen`):

* the hand is the subtree of the spec's ``palm_link`` (minus ``import.drop_links``): a vendor's own
  wrist or arm chain above it and any extra root are left out, and EaDex's six virtual wrist joints
  plus the fixed ``palm_mount`` (``mount_rpy``) are put in their place (:func:`with_wrist`);
* names are the vendor's, except those ``import.rename`` maps (names EaDex's wrist uses — ``base``,
  ``wrist_*``, ``palm_mount`` — must be renamed); every other spec field uses the new names;
* collision geometry: vendor boxes, cylinders and spheres are kept, each collision mesh becomes its
  oriented bounding box (``import.mesh_collision``), ``import.collisions`` replaces a link's shapes,
  and fingertip links without geometry get a sphere touching the tip from inside
  (``import.fingertip_radius``);
* inertials per ``import.inertia``, ``import.masses`` and ``import.min_link_mass``
  (:class:`~eadex.hands.spec.ImportOptions`); links without mass become 1 g markers;
* joints keep the vendor origins, axes, limits (or ``import.joint_limits``) and velocities; their
  effort is the spec's finger force limit; ``<mimic>`` comes from the spec's ``mimic`` table or,
  without one, from the vendor's tags (chains flattened); damping/friction tags are dropped.

The spec file is copied into the folder unchanged, and the folder is checked with
:func:`eadex.hands.spec.load_hand_spec` before anything is moved into place: a folder that
``import_hand`` returns loads wherever a hand name does.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from eadex.hands.config import SIDES, WRIST_JOINTS, HandConfig, Side
from eadex.hands.spec import (
    SPEC_FILE,
    HandSpec,
    HandSpecError,
    Primitive,
    load_hand_spec,
    read_hand_spec,
    spec_path,
)
from eadex.hands.urdfgen import (
    Box,
    Collision,
    Cylinder,
    Inertial,
    Joint,
    JointType,
    Limit,
    Link,
    MimicTag,
    Origin,
    RobotDesc,
    Sphere,
    Vec3,
    box_inertial,
    fingertip_link,
    geometry,
    sphere_inertial,
    to_urdf,
    with_wrist,
)
from eadex.io import staged_folder, swap_in

#: Link and joint names EaDex's virtual wrist uses (a vendor name among them must be renamed).
RESERVED_LINKS = ("base", *(f"{j}_link" for j in WRIST_JOINTS))
RESERVED_JOINTS = (*WRIST_JOINTS, "palm_mount")
#: A link without mass or geometry (a frame marker): 1 g, tiny inertia.
MARKER = Inertial(0.001, (1e-9, 1e-9, 1e-9, 0.0, 0.0, 0.0))
#: Velocity limit given to a movable vendor joint without one (rad/s or m/s).
DEFAULT_VELOCITY = 10.0


@dataclass(frozen=True)
class ImportResult:
    """What :func:`import_hand` wrote: the folder, its files, both configs and what it changed."""

    folder: Path
    files: tuple[Path, ...]
    configs: dict[Side, HandConfig]
    notes: tuple[str, ...]


def _rpy(r: np.ndarray) -> Vec3:
    """URDF rpy (fixed-axis x, y, z) of a rotation matrix (at pitch ±π/2 any valid split of roll/yaw)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy's gimbal-lock notice: the result is still exact
        a = Rotation.from_matrix(np.asarray(r, dtype=np.float64)).as_euler("xyz")
    return (float(a[0]), float(a[1]), float(a[2]))


def _origin(t: Any) -> Origin:
    m = np.eye(4) if t is None else np.asarray(t, dtype=np.float64)
    return Origin(tuple(float(v) for v in m[:3, 3]), _rpy(m[:3, :3]))  # type: ignore[arg-type]


def _matrix(o: Origin) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("xyz", o.rpy).as_matrix()
    m[:3, 3] = o.xyz
    return m


class _Side:
    """The conversion of one vendor URDF (one side)."""

    def __init__(self, vendor: Path, spec: HandSpec) -> None:
        from eadex.urdf_model import load_urdf

        self.vendor, self.spec, self.opts = vendor, spec, spec.import_options
        self.model = load_urdf(vendor)
        visual = [w for w in self.model.warnings if " visual " in w.element and "not found" in w.problem]
        self.notes: list[str] = [f"{vendor.name}: {w}" for w in self.model.warnings if w not in visual]
        if visual:
            self.notes.append(f"{vendor.name}: {len(visual)} visual mesh(es) not found (visuals are not simulated)")
        self.boxed: list[str] = []  # links given the inertia of a box over their collision shapes
        self.tips: list[str] = []  # fingertip links given a sphere
        self.raised: list[str] = []  # links whose mass was raised to min_link_mass
        self.rename = dict(self.opts.rename)
        self.vendor_of = {v: k for k, v in self.rename.items()}

    def fail(self, field_: str, problem: str) -> HandSpecError:
        return HandSpecError(self.spec.path, field_, f"{problem} (vendor URDF {self.vendor})")

    def name(self, vendor_name: str) -> str:
        return self.rename.get(vendor_name, vendor_name)

    # ------------------------------------------------------------ tree
    def subtree(self) -> tuple[list[str], list[Any]]:
        """Vendor links and the joints between them, depth first from the palm."""
        links = self.model.links
        for k in self.rename:
            if k not in links and k not in self.model.joints:
                raise self.fail(f"import.rename.{k}", "no link or joint of that name")
        palm = self.vendor_of.get(self.spec.palm_link, self.spec.palm_link)
        if palm not in links:
            raise self.fail("palm_link", f"link {palm!r} does not exist; links: {sorted(links)}")
        drop = set()
        for i, d in enumerate(self.opts.drop_links):
            vd = self.vendor_of.get(d, d)
            if vd not in links:
                raise self.fail(f"import.drop_links[{i}]", f"link {d!r} does not exist")
            drop.add(vd)
        children = self.model.child_joints()
        below = lambda link: [j for j in children.get(link, []) if j.child not in drop][::-1]  # noqa: E731
        kept, joints, stack = [palm], [], below(palm)
        while stack:  # depth first, each joint followed by its subtree (a finger after another)
            j = stack.pop()
            joints.append(j)
            kept.append(j.child)
            stack += below(j.child)
        outside = sorted(set(links) - set(kept))
        if outside:
            self.notes.append(f"{self.spec.side}: left out {len(outside)} link(s) outside the hand: {outside}")
        for n in kept:
            if self.name(n) in RESERVED_LINKS:
                raise self.fail("import.rename", f"link {n!r} clashes with EaDex's virtual wrist: rename it")
        for j in joints:
            if self.name(j.name) in RESERVED_JOINTS:
                raise self.fail("import.rename", f"joint {j.name!r} clashes with EaDex's virtual wrist: rename it")
        return kept, joints

    # ------------------------------------------------------------ joints
    def joints(self, vendor_joints: list[Any]) -> tuple[Joint, ...]:
        spec, opts = self.spec, self.opts
        effort = spec.gains_fingers.force_limit
        movable = [self.name(j.name) for j in vendor_joints if j.type != "fixed"]
        vendor_mimic = self._vendor_mimic(vendor_joints)
        if spec.mimic is not None:
            tags = {m.joint: MimicTag(m.source, m.multiplier, m.offset) for m in spec.mimic}
            for i, m in enumerate(spec.mimic):
                for key, j in (("joint", m.joint), ("source", m.source)):
                    if j not in movable:
                        raise self.fail(f"mimic[{i}].{key}", f"{j!r} is not a movable joint of the hand: {movable}")
        else:
            tags = vendor_mimic
        if spec.finger_joints is not None:
            for i, j in enumerate(spec.finger_joints):
                if j not in movable or j in tags:
                    why = "a mimic joint" if j in tags else "not a movable joint of the hand"
                    raise self.fail(f"finger_joints[{i}]", f"{j!r} is {why}; movable joints: {movable}")
            loose = [j for j in movable if j not in tags and j not in spec.finger_joints]
            if loose:
                raise self.fail("finger_joints", f"movable joints neither actuated nor mimic: {loose}")
        for j in set(vendor_mimic) - set(tags):
            if spec.finger_joints is None or j not in spec.finger_joints:
                raise self.fail("mimic", f"vendor joint {j!r} has a <mimic>: list it in mimic or in finger_joints")
        for k in opts.joint_limits:
            if k not in movable:
                raise self.fail(f"import.joint_limits.{k}", f"not a movable joint of the hand: {movable}")
        out = []
        for j in vendor_joints:
            name = self.name(j.name)
            kind: JointType
            if j.type in ("revolute", "prismatic", "fixed"):
                kind = j.type
            elif j.type == "continuous" and name in opts.joint_limits:
                kind = "revolute"
            else:
                raise self.fail(
                    "import.joint_limits", f"joint {j.name!r} is {j.type}: give it limits (it becomes revolute)"
                )
            limit = None
            axis: Vec3 = (0.0, 0.0, 1.0)
            if kind != "fixed":
                a = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=np.float64)
                axis = tuple(float(v) for v in a / np.linalg.norm(a))  # type: ignore[assignment]
                # a continuous joint has its limits here (above); load_urdf refused a revolute or
                # prismatic one without lower and upper
                lo, hi = opts.joint_limits[name] if name in opts.joint_limits else (j.limit.lower, j.limit.upper)
                vel = float(j.limit.velocity or 0.0) if j.limit is not None else 0.0
                if vel <= 0:
                    vel = DEFAULT_VELOCITY
                    self.notes.append(f"{spec.side}: joint {name!r} has no velocity limit; {vel} used")
                limit = Limit(float(lo), float(hi), effort, vel)
            parent, child = self.name(j.parent), self.name(j.child)
            out.append(Joint(name, kind, parent, child, _origin(j.origin), axis, limit, tags.get(name)))
        self._check_mimic_ranges(out)
        return tuple(out)

    def _check_mimic_ranges(self, joints: list[Joint]) -> None:
        """A mimic joint's range must hold its coupling's image of the source's range, to 1 % (else
        the simulators' joint limit and coupling constraint fight)."""
        by_name = {j.name: j for j in joints}
        for j in joints:
            src = by_name[j.mimic.joint].limit if j.mimic is not None else None
            if j.mimic is None or j.limit is None or src is None:
                continue
            lo, hi = sorted(j.mimic.multiplier * q + j.mimic.offset for q in (src.lower, src.upper))
            tol = 0.01 * (j.limit.upper - j.limit.lower)  # e.g. Inspire's 1.334 x 0.6 = 0.8004 > 0.8 is fine
            if lo < j.limit.lower - tol or hi > j.limit.upper + tol:
                raise self.fail(
                    f"import.joint_limits.{j.name}",
                    f"mimic joint {j.name!r} reaches [{lo:.6g}, {hi:.6g}] over {j.mimic.joint!r}'s range, outside "
                    f"its limits [{j.limit.lower:.6g}, {j.limit.upper:.6g}]: widen them (or narrow the source's)",
                )

    def _vendor_mimic(self, vendor_joints: list[Any]) -> dict[str, MimicTag]:
        """The vendor's ``<mimic>`` tags of the hand's joints, chains flattened onto their root source."""
        from eadex.urdf_model import mimic_multiplier

        raw = {j.name: j.mimic for j in vendor_joints if j.type != "fixed" and j.mimic is not None}
        out = {}
        for name, m in raw.items():
            mult, off, src = mimic_multiplier(m), float(m.offset or 0.0), m.joint
            while src in raw:  # q = mult * (m2 q_s + o2) + off
                m2 = raw[src]
                mult, off, src = mult * mimic_multiplier(m2), mult * float(m2.offset or 0.0) + off, m2.joint
            out[self.name(name)] = MimicTag(self.name(src), mult, off)
        return out

    # ------------------------------------------------------------ links
    def links(self, vendor_links: list[str], joints: tuple[Joint, ...]) -> list[Link]:
        parent_joint = {j.child: j for j in joints}
        out = []
        for vname in vendor_links:
            name = self.name(vname)
            cols = self._collisions(vname, name)
            if not cols and name in self.spec.fingertip_links and self.opts.fingertip_radius is not None:
                out.append(self._fingertip(name, parent_joint))
                continue
            out.append(Link(name, self._inertial(vname, name, cols), cols))
        return out

    def _fingertip(self, name: str, parent_joint: dict[str, Joint]) -> Link:
        j = parent_joint.get(name)
        if j is None or not any(j.origin.xyz):
            raise self.fail("import.fingertip_radius", f"fingertip {name!r} has no offset from its parent link")
        up = parent_joint.get(j.parent)
        radius = float(self.opts.fingertip_radius or 0.0)
        d = np.asarray(j.origin.xyz, dtype=np.float64)  # the tip direction, in the parent link's frame
        if up is not None and up.type != "fixed":
            flex = np.asarray(up.axis, dtype=np.float64)  # the parent's joint axis: in the parent's frame
        else:  # no flexion axis to take out of the tip direction: any axis normal to it
            flex = np.cross(d, np.eye(3)[int(np.argmin(np.abs(d)))])
        to_tip = _matrix(j.origin)[:3, :3].T  # parent-frame vectors into the tip link's frame
        tip_d, tip_flex = (tuple(float(v) for v in to_tip @ x) for x in (d, flex))
        self.tips.append(name)
        return fingertip_link(name, tip_d, tip_flex, radius, self.opts.min_link_mass)  # type: ignore[arg-type]

    def _collisions(self, vname: str, name: str) -> tuple[Collision, ...]:
        if name in self.opts.collisions:
            return tuple(_collision(p) for p in self.opts.collisions[name])
        out: list[Collision] = []
        for i, c in enumerate(self.model.links[vname].collisions):
            g, origin = c.geometry, _origin(c.origin)
            if g.box is not None:
                out.append(Collision(Box(tuple(float(v) for v in g.box.size)), origin))  # type: ignore[arg-type]
            elif g.cylinder is not None:
                out.append(Collision(Cylinder(float(g.cylinder.radius), float(g.cylinder.length)), origin))
            elif g.sphere is not None:
                out.append(Collision(Sphere(float(g.sphere.radius)), origin))
            elif g.mesh is not None and self.opts.mesh_collision != "drop":
                out.append(self._mesh_box(vname, i, g.mesh, c.origin))
        return tuple(out)

    def _mesh_box(self, vname: str, index: int, mesh: Any, origin: Any) -> Collision:
        import trimesh

        ref = next(m for m in self.model.meshes if m.link == vname and m.kind == "collision" and m.index == index)
        assert ref.path is not None  # load_urdf refuses unresolved collision meshes
        tm: Any = trimesh.load(str(ref.path), force="mesh", process=False)
        scale = np.broadcast_to(np.asarray(1.0 if mesh.scale is None else mesh.scale, dtype=np.float64), 3)
        pts = np.asarray(tm.vertices, dtype=np.float64) * scale
        t = np.eye(4) if origin is None else np.asarray(origin, dtype=np.float64)
        pts = pts @ t[:3, :3].T + t[:3, 3]
        if self.opts.mesh_collision == "aabb":
            lo, hi = pts.min(0), pts.max(0)
            box, frame = hi - lo, np.eye(4)
            frame[:3, 3] = (lo + hi) / 2
        else:
            obb = trimesh.Trimesh(pts, process=False).bounding_box_oriented
            box, frame = np.asarray(obb.primitive.extents), np.asarray(obb.primitive.transform)
        size = tuple(float(max(v, 1e-4)) for v in box)
        self.notes.append(
            f"{self.spec.side}: link {self.name(vname)!r}: mesh {ref.filename} -> {self.opts.mesh_collision} box "
            f"{' x '.join(f'{v * 1000:.1f}' for v in size)} mm"
        )
        return Collision(Box(size), _origin(frame))  # type: ignore[arg-type]

    def _inertial(self, vname: str, name: str, cols: tuple[Collision, ...]) -> Inertial:
        opts = self.opts
        v = self.model.links[vname].inertial
        mass = opts.masses.get(name, float(v.mass) if v is not None and v.mass is not None else 0.0)
        if mass <= 0:
            if not cols:
                return MARKER
            mass = opts.min_link_mass
            self.notes.append(f"{self.spec.side}: link {name!r} has geometry but no mass; {mass} kg used")
        inertial: Inertial | None = None
        if v is not None and v.inertia is not None and opts.inertia != "box":
            t = np.eye(4) if v.origin is None else np.asarray(v.origin, dtype=np.float64)
            i = t[:3, :3] @ np.asarray(v.inertia, dtype=np.float64) @ t[:3, :3].T
            vend = Inertial(v.mass, (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]), tuple(t[:3, 3]))  # type: ignore[arg-type]
            bad = vend.problem()
            if bad is None:
                inertial = vend.with_mass(mass)
            elif opts.inertia == "vendor":
                raise self.fail("import.inertia", f"link {name!r}: vendor inertial not physical ({bad})")
        if inertial is None:
            inertial = _box_of(mass, cols) if cols else sphere_inertial(mass, 0.01)
            self.boxed.append(name)
        if cols and inertial.mass < opts.min_link_mass:
            self.raised.append(f"{name} ({1000 * inertial.mass:.3g} g)")
            inertial = inertial.with_mass(opts.min_link_mass)
        return inertial

    # ------------------------------------------------------------ all
    def description(self) -> RobotDesc:
        spec = self.spec
        if spec.mount_rpy is None:
            raise self.fail("mount_rpy", "required by import-hand: the palm_mount rotation (URDF rpy, rad)")
        vendor_links, vendor_joints = self.subtree()
        joints = self.joints(vendor_joints)
        links = self.links(vendor_links, joints)
        if self.boxed:
            self.notes.append(f"{spec.side}: inertia of a solid box over the collision shapes: {self.boxed}")
        if self.raised:
            kg = self.opts.min_link_mass
            self.notes.append(f"{spec.side}: mass raised to {kg:g} kg (inertia scaled alike): {', '.join(self.raised)}")
        if self.tips:
            r = 1000 * float(self.opts.fingertip_radius or 0.0)
            self.notes.append(f"{spec.side}: fingertip spheres (r = {r:g} mm) on {self.tips}")
        return with_wrist(
            f"{spec.name}_{spec.side}",
            links,
            joints,
            spec.palm_link,
            spec.mount_rpy,
            spec.gains_wrist_trans.force_limit,
            spec.gains_wrist_rot.force_limit,
        )


def _collision(p: Primitive) -> Collision:
    return Collision(geometry(p.kind, p.dims, f"{p.kind} primitive"), Origin(p.xyz, p.rpy))


def _bounds(c: Collision) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds (link frame) of one primitive."""
    g, m = c.geometry, _matrix(c.origin)
    if isinstance(g, Sphere):
        return m[:3, 3] - g.radius, m[:3, 3] + g.radius
    half = np.asarray(g.size) / 2 if isinstance(g, Box) else np.array([g.radius, g.radius, g.length / 2])
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    pts = corners @ m[:3, :3].T + m[:3, 3]
    return pts.min(0), pts.max(0)


def _box_of(mass: float, cols: tuple[Collision, ...]) -> Inertial:
    """A solid box of ``mass`` over the union of the primitives' bounds, centred on it."""
    b = [_bounds(c) for c in cols]
    lo, hi = np.min([x[0] for x in b], 0), np.max([x[1] for x in b], 0)
    size = tuple(float(v) for v in hi - lo)
    return box_inertial(mass, size, tuple(float(v) for v in (lo + hi) / 2))  # type: ignore[arg-type]


def generated_text(vendor: str | Path, spec: HandSpec) -> tuple[str, list[str]]:
    """The collision-primitive URDF text of ``vendor`` under ``spec`` (one side) and the notes."""
    vendor = Path(vendor)
    conv = _Side(vendor, spec)
    desc = conv.description()
    digest = hashlib.sha256(vendor.read_bytes()).hexdigest()[:16]
    comment = (
        f"Generated by `eadex assets import-hand` from {vendor.name} (sha256 {digest}...) and the "
        f"{spec.name} hand spec ({spec.path.name}); do not edit."
    )
    return to_urdf(desc, comment), conv.notes


def import_hand(urdf_left: str | Path, urdf_right: str | Path, spec: str | Path, out: str | Path) -> ImportResult:
    """Build the hand folder ``out`` (the spec copied as ``spec.yaml`` + the two URDFs it names) from
    two vendor URDFs.

    ``out`` may be the spec's own folder (regeneration). Nothing in ``out`` changes unless the
    new folder loads (both sides) with :func:`~eadex.hands.spec.load_hand_spec`.
    """
    src = spec_path(spec)
    if not src.is_file():
        raise FileNotFoundError(f"hand spec not found: {src}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out} exists and is not a folder")
    vendors: dict[Side, Path] = {"left": Path(urdf_left), "right": Path(urdf_right)}
    texts: dict[Path, str] = {Path(SPEC_FILE): src.read_text(encoding="utf-8")}
    notes: list[str] = []
    for side in SIDES:
        if not vendors[side].is_file():
            raise FileNotFoundError(f"vendor URDF ({side}) not found: {vendors[side]}")
        s = read_hand_spec(src, side)
        rel = s.urdf.relative_to(src.parent)
        if rel.is_absolute() or ".." in rel.parts:
            raise HandSpecError(src, "urdf", f"must name a file inside the hand folder, got {rel}")
        text, side_notes = generated_text(vendors[side], s)
        texts[rel] = text
        notes += side_notes
    with staged_folder(out.resolve()) as tmp:  # beside the real folder: its file system
        for rel, text in texts.items():
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp / rel).write_text(text, encoding="utf-8")
        for side in SIDES:  # the whole folder must load before it is used
            try:
                load_hand_spec(tmp / SPEC_FILE, side)
            except HandSpecError as e:  # name the user's spec, not the scratch copy
                raise HandSpecError(src, e.field, e.problem.replace(str(tmp), str(out))) from None
        swap_in(tmp, out, [*(rel for rel in texts if rel != Path(SPEC_FILE)), Path(SPEC_FILE)])  # the spec last
    files = [out / rel for rel in texts]
    configs = {side: load_hand_spec(out / SPEC_FILE, side) for side in SIDES}
    return ImportResult(out, tuple(files), configs, tuple(notes))
