"""Hand spec files: one YAML file declares everything EaDex needs to know about a robot hand.

A hand folder holds ``spec.yaml`` and the two collision-primitive URDFs it names (by default
``{name}_left.urdf`` / ``{name}_right.urdf``, written by ``eadex assets import-hand``).
:func:`load_hand_spec` reads the spec (a safe YAML loader: nothing in it runs code; aliases
``*name`` are refused, so nothing expands), checks every field, then checks it against the URDF of
the side asked for, and returns that side's :class:`~eadex.hands.config.HandConfig`. Every problem
is a :class:`HandSpecError` naming the file, the field (``gains.fingers.kp``,
``left.keypoints[3]``) and what was expected.

Fields (``{side}`` in any name is replaced by ``left`` / ``right``):

* ``format: eadex-hand/1`` and ``name`` (lower-case identifier), optional ``description``.
* ``urdf``: the side's generated URDF, relative to the spec (default ``{name}_{side}.urdf``).
* ``palm_link``: the vendor hand's root link; the six virtual wrist joints end in it.
* ``mount_rpy``: the fixed ``palm_mount`` rotation (URDF rpy, rad) making the fingers point along
  world +x and the palm face −z at zero wrist joints; checked against the URDF when given.
* ``finger_joints`` (actuated, in action order) and ``mimic`` (``{joint, source, multiplier,
  offset}``: ``q[joint] = multiplier · q[source] + offset``, ``source`` actuated): both optional,
  read from the URDF (its movable joints and ``<mimic>`` tags) when left out, checked against it
  when given.
* ``gains``: ``wrist_trans`` / ``wrist_rot`` / ``fingers``, each ``{kp, kv, force_limit}``.
* ``fingertip_links``: ordered thumb, index, middle, ring, pinky (those the hand has).
* ``keypoints``: ``[link, MANO index]`` pairs (MANO 21-joint order, 0 = wrist): the links
  retargeting fits and imitation rewards track. Indices 0, 1, 4 and 10 are required.
* ``collision_groups``: group (``palm``, ``thumb``, ``index``, ``middle``, ``ring``, ``pinky``) ->
  links; every link with collision geometry in exactly one group, the palm link in ``palm``.
* ``retarget``: optional ``scale`` (robot/human length ratio), ``anchor`` (m), ``rpy`` (rad),
  ``lateral_from_spread``, ``mano_to_palm: {xyz, wxyz}``.
* ``import``: how ``eadex assets import-hand`` turns the vendor URDFs into the URDFs above (see
  :class:`ImportOptions`); not read when loading.
* ``left`` / ``right``: per-side values of any of the fields above except ``format``, ``name`` and
  ``description``; a side's value replaces the shared one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from eadex.hands._fields import SPEC_FILE, Fields, HandSpecError, kind, read_document, substitute
from eadex.hands.config import SIDES, WRIST_JOINTS, HandConfig, Mimic, PDGains, RetargetAlignment, Side

FORMAT = "eadex-hand/1"
GROUPS: tuple[str, ...] = ("palm", "thumb", "index", "middle", "ring", "pinky")
#: MANO ids the retargeter's palm frame needs: wrist and the index, middle, ring knuckles.
REQUIRED_MANO: tuple[int, ...] = (0, 1, 4, 10)
_TOP_ONLY = ("format", "name", "description")
_PER_SIDE = (
    "urdf",
    "palm_link",
    "mount_rpy",
    "finger_joints",
    "mimic",
    "gains",
    "fingertip_links",
    "keypoints",
    "collision_groups",
    "retarget",
    "import",
)
_REQUIRED = ("palm_link", "gains", "fingertip_links", "keypoints", "collision_groups")
_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")


@dataclass(frozen=True)
class Primitive:
    """A collision primitive in a link's frame: ``kind`` box (full sizes), cylinder (radius,
    length) or sphere (radius), placed at ``xyz`` (m) / ``rpy`` (URDF fixed-axis, rad)."""

    kind: str
    dims: tuple[float, ...]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ImportOptions:
    """How ``eadex assets import-hand`` converts a vendor URDF (the spec's ``import`` section).

    Attributes:
        rename: vendor link or joint name -> the name it gets (every other spec field uses the new
            names); needed where a vendor name is one of EaDex's wrist names (``base``, ...).
        drop_links: links left out with their subtrees (everything outside ``palm_link``'s subtree
            is always left out: a vendor's own wrist or arm chain, an extra root).
        mesh_collision: a collision mesh becomes its oriented bounding box (``obb``), its
            bounding box in the link frame (``aabb``), or is dropped (``drop``).
        inertia: ``vendor`` (kept; refused when not physical), ``box`` (a solid box over the link's
            collision primitives, vendor mass, centred on them) or ``vendor_or_box`` (the box only
            where the vendor inertia is not physical).
        min_link_mass: lighter links with collision geometry are scaled up to it (kg).
        fingertip_radius: a sphere (m) touching the tip frame from inside is given to every
            fingertip link without collision geometry; None: none.
        joint_limits: joint -> (lower, upper) replacing the vendor's.
        masses: link -> mass (kg) replacing the vendor's.
        collisions: link -> primitives replacing the vendor's collision geometry.
    """

    rename: dict[str, str] = field(default_factory=dict)
    drop_links: tuple[str, ...] = ()
    mesh_collision: str = "obb"
    inertia: str = "vendor_or_box"
    min_link_mass: float = 0.005
    fingertip_radius: float | None = None
    joint_limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    masses: dict[str, float] = field(default_factory=dict)
    collisions: dict[str, tuple[Primitive, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class HandSpec:
    """One side of a parsed, field-checked spec (not yet checked against a URDF)."""

    path: Path
    name: str
    side: Side
    description: str
    urdf: Path
    palm_link: str
    mount_rpy: tuple[float, float, float] | None
    finger_joints: tuple[str, ...] | None
    mimic: tuple[Mimic, ...] | None
    gains_wrist_trans: PDGains
    gains_wrist_rot: PDGains
    gains_fingers: PDGains
    fingertip_links: tuple[str, ...]
    keypoints: tuple[tuple[str, int], ...]
    collision_groups: dict[str, tuple[str, ...]]
    retarget_scale: float
    alignment: RetargetAlignment
    mano_to_palm: tuple[tuple[float, float, float], tuple[float, float, float, float]]
    import_options: ImportOptions


def spec_path(path: str | Path) -> Path:
    """``path`` itself for a spec file, ``path/spec.yaml`` for a hand folder."""
    p = Path(path)
    return p / SPEC_FILE if p.is_dir() else p


def read_hand_spec(path: str | Path, side: Side) -> HandSpec:
    """Parse and field-check the spec at ``path`` (a file, or a folder holding ``spec.yaml``): both
    sides' fields are checked, ``side``'s are returned."""
    path = spec_path(path)
    if side not in SIDES:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    doc = read_document(path)
    other: Side = "left" if side == "right" else "right"
    _side_spec(path, doc, other)
    return _side_spec(path, doc, side)


def _side_spec(path: Path, doc: dict[str, Any], side: Side) -> HandSpec:
    f = Fields(path)
    f.mapping(doc, "", _TOP_ONLY + _PER_SIDE + SIDES, ("format", "name"))
    if doc["format"] != FORMAT:
        raise f.fail("format", f"expected {FORMAT!r}, got {doc['format']!r}")
    name = f.string(doc["name"], "name")
    if not _NAME.match(name):
        raise f.fail("name", f"expected a lower-case identifier ([a-z][a-z0-9_]*), got {name!r}")
    description = f.string(doc["description"], "description") if "description" in doc else ""
    values: dict[str, Any] = {k: doc[k] for k in _PER_SIDE if k in doc}
    where = {k: k for k in values}
    for s in SIDES:
        if s in doc:
            f.mapping(doc[s], s, _PER_SIDE)
    for k, v in (doc.get(side) or {}).items():
        values[k], where[k] = v, f"{side}.{k}"
    values = substitute(values, side)
    for k in _REQUIRED:
        if k not in values:
            raise f.fail(k, f"missing (required, shared or under {side}:)")
    g = f.mapping(values["gains"], where["gains"], ("wrist_trans", "wrist_rot", "fingers"))
    gains = {}
    for k in ("wrist_trans", "wrist_rot", "fingers"):
        if k not in g:
            raise f.fail(f"{where['gains']}.{k}", "missing (required): {kp, kv, force_limit}")
        w = f"{where['gains']}.{k}"
        m = f.mapping(g[k], w, ("kp", "kv", "force_limit"), ("kp", "kv", "force_limit"))
        gains[k] = PDGains(
            f.number(m["kp"], f"{w}.kp", positive=True),
            f.number(m["kv"], f"{w}.kv", nonneg=True),
            f.number(m["force_limit"], f"{w}.force_limit", positive=True),
        )
    urdf = f.string(values.get("urdf", f"{name}_{side}.urdf"), where.get("urdf", "urdf"))
    mount = values.get("mount_rpy")
    retarget = _retarget(f, values.get("retarget", {}), where.get("retarget", "retarget"))
    return HandSpec(
        path=path,
        name=name,
        side=side,
        description=description,
        urdf=(path.parent / urdf),
        palm_link=f.string(values["palm_link"], where["palm_link"]),
        mount_rpy=None if mount is None else f.vector(mount, 3, where["mount_rpy"]),  # type: ignore[arg-type]
        finger_joints=(
            f.strings(values["finger_joints"], where["finger_joints"]) if "finger_joints" in values else None
        ),
        mimic=_mimic(f, values["mimic"], where["mimic"]) if "mimic" in values else None,
        gains_wrist_trans=gains["wrist_trans"],
        gains_wrist_rot=gains["wrist_rot"],
        gains_fingers=gains["fingers"],
        fingertip_links=f.strings(values["fingertip_links"], where["fingertip_links"]),
        keypoints=_keypoints(f, values["keypoints"], where["keypoints"]),
        collision_groups=_groups(f, values["collision_groups"], where["collision_groups"]),
        retarget_scale=retarget[0],
        alignment=retarget[1],
        mano_to_palm=retarget[2],
        import_options=_import(f, values.get("import", {}), where.get("import", "import")),
    )


def _mimic(f: Fields, v: Any, where: str) -> tuple[Mimic, ...]:
    if not isinstance(v, list):
        raise f.fail(where, f"expected a list of {{joint, source, multiplier, offset}}, got {kind(v)}")
    out = []
    for i, row in enumerate(v):
        w = f"{where}[{i}]"
        m = f.mapping(row, w, ("joint", "source", "multiplier", "offset"), ("joint", "source", "multiplier"))
        out.append(
            Mimic(
                f.string(m["joint"], f"{w}.joint"),
                f.string(m["source"], f"{w}.source"),
                f.number(m["multiplier"], f"{w}.multiplier"),
                f.number(m.get("offset", 0.0), f"{w}.offset"),
            )
        )
    joints = [m.joint for m in out]
    dup = sorted({j for j in joints if joints.count(j) > 1})
    if dup:
        raise f.fail(where, f"mimic joints listed twice: {dup}")
    for i, row_ in enumerate(out):
        if row_.source in joints:
            raise f.fail(f"{where}[{i}].source", f"{row_.source!r} is itself a mimic joint (flatten the chain)")
    return tuple(out)


def _keypoints(f: Fields, v: Any, where: str) -> tuple[tuple[str, int], ...]:
    if not isinstance(v, list) or not v:
        raise f.fail(where, f"expected a non-empty list of [link, MANO index] pairs, got {kind(v)}")
    out = []
    for i, pair in enumerate(v):
        w = f"{where}[{i}]"
        if not isinstance(pair, list) or len(pair) != 2:
            raise f.fail(w, f"expected [link, MANO index], got {kind(pair)}")
        link = f.string(pair[0], f"{w}[0]")
        if isinstance(pair[1], bool) or not isinstance(pair[1], int) or not 0 <= pair[1] <= 20:
            raise f.fail(f"{w}[1]", f"expected a MANO keypoint index 0..20, got {kind(pair[1])}")
        out.append((link, int(pair[1])))
    for k, what in ((0, "link"), (1, "MANO index")):
        seen = [p[k] for p in out]
        dup = sorted({x for x in seen if seen.count(x) > 1}, key=str)
        if dup:
            raise f.fail(where, f"each {what} once; listed twice: {dup}")
    missing = [m for m in REQUIRED_MANO if m not in {p[1] for p in out}]
    if missing:
        raise f.fail(where, f"MANO indices {missing} missing (wrist and index/middle/ring knuckles are required)")
    return tuple(out)


def _groups(f: Fields, v: Any, where: str) -> dict[str, tuple[str, ...]]:
    m = f.mapping(v, where, GROUPS, ("palm",))
    out = {g: f.strings(links, f"{where}.{g}") for g, links in m.items()}
    owner: dict[str, str] = {}
    for g, links in out.items():
        for link in links:
            if link in owner:
                raise f.fail(f"{where}.{g}", f"link {link!r} is already in group {owner[link]!r}")
            owner[link] = g
    return out


def _retarget(
    f: Fields, v: Any, where: str
) -> tuple[float, RetargetAlignment, tuple[tuple[float, float, float], tuple[float, float, float, float]]]:
    m = f.mapping(v, where, ("scale", "anchor", "rpy", "lateral_from_spread", "mano_to_palm"))
    d = RetargetAlignment()
    scale = f.number(m["scale"], f"{where}.scale", positive=True) if "scale" in m else 1.0
    alignment = RetargetAlignment(
        anchor=f.vector(m["anchor"], 3, f"{where}.anchor") if "anchor" in m else d.anchor,  # type: ignore[arg-type]
        rpy=f.vector(m["rpy"], 3, f"{where}.rpy") if "rpy" in m else d.rpy,  # type: ignore[arg-type]
        lateral_from_spread=(
            f.boolean(m["lateral_from_spread"], f"{where}.lateral_from_spread")
            if "lateral_from_spread" in m
            else d.lateral_from_spread
        ),
    )
    xyz, wxyz = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
    if "mano_to_palm" in m:
        w = f"{where}.mano_to_palm"
        t = f.mapping(m["mano_to_palm"], w, ("xyz", "wxyz"), ("xyz", "wxyz"))
        xyz, wxyz = f.vector(t["xyz"], 3, f"{w}.xyz"), f.vector(t["wxyz"], 4, f"{w}.wxyz")  # type: ignore[assignment]
        if abs(float(np.linalg.norm(wxyz)) - 1.0) > 1e-6:
            raise f.fail(f"{w}.wxyz", f"expected a unit quaternion, norm {float(np.linalg.norm(wxyz)):.6f}")
    return scale, alignment, (xyz, wxyz)


def _import(f: Fields, v: Any, where: str) -> ImportOptions:
    keys = (
        "rename",
        "drop_links",
        "mesh_collision",
        "inertia",
        "min_link_mass",
        "fingertip_radius",
        "joint_limits",
        "masses",
        "collisions",
    )
    m = f.mapping(v, where, keys)
    d = ImportOptions()
    limits = {}
    for j, lim in f.table(m.get("joint_limits", {}), f"{where}.joint_limits", "joint -> [lower, upper]").items():
        lo, hi = f.vector(lim, 2, f"{where}.joint_limits.{j}")
        if not lo < hi:
            raise f.fail(f"{where}.joint_limits.{j}", f"expected [lower, upper] with lower < upper, got {[lo, hi]}")
        limits[j] = (lo, hi)
    masses_in = f.table(m.get("masses", {}), f"{where}.masses", "link -> mass (kg)")
    masses = {k: f.number(x, f"{where}.masses.{k}", positive=True) for k, x in masses_in.items()}
    cols_in = f.table(m.get("collisions", {}), f"{where}.collisions", "link -> [primitive, ...]")
    collisions = {k: _primitives(f, x, f"{where}.collisions.{k}") for k, x in cols_in.items()}
    radius = m.get("fingertip_radius")
    rename_in = f.table(m.get("rename", {}), f"{where}.rename", "vendor name -> new name")
    rename = {k: f.string(x, f"{where}.rename.{k}") for k, x in rename_in.items()}
    return ImportOptions(
        rename=rename,
        drop_links=f.strings(m["drop_links"], f"{where}.drop_links", nonempty=False) if "drop_links" in m else (),
        mesh_collision=f.choice(m.get("mesh_collision", d.mesh_collision), f"{where}.mesh_collision", MESH_MODES),
        inertia=f.choice(m.get("inertia", d.inertia), f"{where}.inertia", INERTIA_MODES),
        min_link_mass=f.number(m.get("min_link_mass", d.min_link_mass), f"{where}.min_link_mass", positive=True),
        fingertip_radius=None if radius is None else f.number(radius, f"{where}.fingertip_radius", positive=True),
        joint_limits=limits,
        masses=masses,
        collisions=collisions,
    )


MESH_MODES = ("obb", "aabb", "drop")
INERTIA_MODES = ("vendor", "box", "vendor_or_box")
_DIMS = {"box": 3, "cylinder": 2, "sphere": 1}


def _primitives(f: Fields, v: Any, where: str) -> tuple[Primitive, ...]:
    if not isinstance(v, list):
        raise f.fail(where, f"expected a list of primitives ({{box|cylinder|sphere: dims, xyz, rpy}}), got {kind(v)}")
    out = []
    for i, p in enumerate(v):
        w = f"{where}[{i}]"
        m = f.mapping(p, w, (*_DIMS, "xyz", "rpy"))
        kinds = [k for k in _DIMS if k in m]
        if len(kinds) != 1:
            raise f.fail(w, f"expected exactly one of {list(_DIMS)}, got {kinds}")
        k = kinds[0]
        raw = m[k] if isinstance(m[k], list) else [m[k]]
        dims = f.vector(raw, _DIMS[k], f"{w}.{k}")
        if any(x <= 0 for x in dims):
            raise f.fail(f"{w}.{k}", f"dimensions must be > 0, got {list(dims)}")
        xyz = f.vector(m.get("xyz", [0.0, 0.0, 0.0]), 3, f"{w}.xyz")
        rpy = f.vector(m.get("rpy", [0.0, 0.0, 0.0]), 3, f"{w}.rpy")
        out.append(Primitive(k, dims, xyz, rpy))  # type: ignore[arg-type]
    return tuple(out)


# ---------------------------------------------------------------- against the URDF
def load_hand_spec(path: str | Path, side: Side = "right") -> HandConfig:
    """The :class:`HandConfig` of ``side`` declared by the spec at ``path`` (a ``spec.yaml`` or a
    hand folder), checked field by field and against that side's URDF."""
    p = spec_path(path)
    if not p.is_file():
        raise FileNotFoundError(f"hand spec not found: {p}")
    spec = read_hand_spec(p, side)
    stamp = tuple(_stamp(x) for x in (p, spec.urdf))
    cfg = _load_cached(str(p.absolute()), side, stamp)
    return _fresh(cfg)


def _stamp(p: Path) -> tuple[int, int]:
    try:
        st = p.stat()
    except FileNotFoundError:
        return (0, 0)
    return (st.st_mtime_ns, st.st_size)


def _fresh(cfg: HandConfig) -> HandConfig:
    """A copy whose (mutable) collision-group dict the caller may change."""
    from dataclasses import replace

    return replace(cfg, collision_groups=dict(cfg.collision_groups))


@lru_cache(maxsize=64)
def _load_cached(path: str, side: Side, stamp: tuple[tuple[int, int], ...]) -> HandConfig:
    return config_from_spec(read_hand_spec(path, side))


def config_from_spec(spec: HandSpec) -> HandConfig:
    """Check ``spec`` against its URDF and build the :class:`HandConfig`."""
    from eadex.urdf_model import load_urdf, mimic_multiplier

    f = Fields(spec.path)
    field_urdf = "urdf"
    if not spec.urdf.is_file():
        raise f.fail(field_urdf, f"URDF not found: {spec.urdf} (generate it with `eadex assets import-hand`)")
    model = load_urdf(spec.urdf)
    joints, links = model.joints, model.links
    _check_wrist(f, spec, model.root, joints, field_urdf)
    urdf_mimic = tuple(
        Mimic(j.name, j.mimic.joint, mimic_multiplier(j.mimic), float(j.mimic.offset or 0.0))
        for j in model.robot.joints
        if j.mimic is not None
    )
    movable = [j.name for j in model.robot.joints if j.type != "fixed" and j.name not in WRIST_JOINTS]
    urdf_fingers = tuple(j for j in movable if j not in {m.joint for m in urdf_mimic})
    fingers = spec.finger_joints if spec.finger_joints is not None else urdf_fingers
    for i, j in enumerate(fingers):
        if j not in joints:
            raise f.fail(f"finger_joints[{i}]", f"joint {j!r} is not in {spec.urdf.name}; movable joints: {movable}")
        if j in WRIST_JOINTS or joints[j].type not in ("revolute", "prismatic"):
            raise f.fail(f"finger_joints[{i}]", f"joint {j!r} is not a revolute/prismatic finger joint")
    missing = [j for j in urdf_fingers if j not in fingers]
    if missing:
        raise f.fail("finger_joints", f"actuated joints of {spec.urdf.name} not listed: {missing}")
    mimic = spec.mimic if spec.mimic is not None else urdf_mimic
    by_joint = {m.joint: m for m in urdf_mimic}
    for i, m in enumerate(mimic):
        tag = by_joint.get(m.joint)
        if tag is None:
            raise f.fail(f"mimic[{i}]", f"joint {m.joint!r} has no <mimic> in {spec.urdf.name}")
        if tag.source != m.source or not np.allclose([tag.multiplier, tag.offset], [m.multiplier, m.offset]):
            raise f.fail(f"mimic[{i}]", f"{m} disagrees with the URDF's <mimic>: {tag}")
        if m.source not in fingers:
            raise f.fail(f"mimic[{i}].source", f"{m.source!r} is not one of finger_joints")
    unlisted = [j for j in by_joint if j not in {m.joint for m in mimic}]
    if unlisted:
        raise f.fail("mimic", f"mimic joints of {spec.urdf.name} not listed: {unlisted}")
    for key, names in (("fingertip_links", spec.fingertip_links), ("keypoints", [k for k, _ in spec.keypoints])):
        for i, link in enumerate(names):
            if link not in links:
                raise f.fail(f"{key}[{i}]", f"link {link!r} is not in {spec.urdf.name}")
    shaped = {n for n, lk in links.items() if lk.collisions}
    groups: dict[str, str] = {}
    for g, names in spec.collision_groups.items():
        for link in names:
            if link not in shaped:
                why = "has no collision geometry" if link in links else "does not exist"
                raise f.fail(f"collision_groups.{g}", f"link {link!r} {why} in {spec.urdf.name}")
            groups[link] = g
    ungrouped = sorted(shaped - set(groups))
    if ungrouped:
        raise f.fail("collision_groups", f"links with collision geometry in no group: {ungrouped}")
    if spec.palm_link in shaped and groups[spec.palm_link] != "palm":
        raise f.fail("collision_groups.palm", f"the palm link {spec.palm_link!r} belongs in group 'palm'")
    return HandConfig(
        name=spec.name,
        side=spec.side,
        urdf=spec.urdf,
        finger_joints=tuple(fingers),
        mimic=tuple(mimic),
        gains_wrist_trans=spec.gains_wrist_trans,
        gains_wrist_rot=spec.gains_wrist_rot,
        gains_fingers=spec.gains_fingers,
        palm_link=spec.palm_link,
        fingertip_links=spec.fingertip_links,
        keypoint_links=tuple(k for k, _ in spec.keypoints),
        keypoint_mano=tuple(m for _, m in spec.keypoints),
        collision_groups=groups,
        retarget_scale=spec.retarget_scale,
        mano_to_palm=spec.mano_to_palm,
        retarget_alignment=spec.alignment,
    )


def _check_wrist(f: Fields, spec: HandSpec, root: str, joints: dict[str, Any], field_urdf: str) -> None:
    """The URDF starts with EaDex's virtual wrist: root ``base``, the six wrist joints, ``palm_mount``."""
    want = "root 'base', prismatic wrist_x/y/z, revolute wrist_roll/pitch/yaw, fixed palm_mount"
    hint = f"{spec.urdf.name} lacks EaDex's virtual wrist ({want}); generate it with `eadex assets import-hand`"
    if root != "base" or any(j not in joints for j in (*WRIST_JOINTS, "palm_mount")):
        raise f.fail(field_urdf, hint)
    for k, j in enumerate(WRIST_JOINTS):
        if joints[j].type != ("prismatic" if k < 3 else "revolute"):
            raise f.fail(field_urdf, f"{hint}: {j} is {joints[j].type}")
    mount = joints["palm_mount"]
    if mount.child != spec.palm_link:
        raise f.fail("palm_link", f"{spec.palm_link!r}, but palm_mount in {spec.urdf.name} ends in {mount.child!r}")
    if spec.mount_rpy is not None:
        from eadex.math3d import urdf_rpy_to_mat

        r = np.asarray(mount.origin, dtype=np.float64)[:3, :3]
        if not np.allclose(r, urdf_rpy_to_mat(np.asarray(spec.mount_rpy)), atol=1e-6):
            raise f.fail("mount_rpy", f"{list(spec.mount_rpy)} disagrees with palm_mount in {spec.urdf.name}")


__all__ = [
    "FORMAT",
    "SPEC_FILE",
    "HandSpec",
    "HandSpecError",
    "ImportOptions",
    "Primitive",
    "config_from_spec",
    "load_hand_spec",
    "read_document",
    "read_hand_spec",
    "spec_path",
]
