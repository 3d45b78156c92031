"""The one URDF loader of EaDex: parse with yourdfpy, validate, and only then hand a file to a simulator.

:func:`load_urdf` returns a :class:`URDFModel` (the ``yourdfpy.URDF``, parsed without a scene
graph and without loading meshes, plus the root link and every mesh reference resolved) or raises
:class:`URDFError`, whose message names the file and lists every defect found, each with the
element (link / joint) it is in. :func:`inspect_urdf` runs the same checks and returns a
:class:`CheckReport` instead of raising (``eadex assets check`` prints it).

Defects (the file is refused):

* a file that does not read as XML, no ``<robot>``; a link or joint without a name, defined
  twice; a joint without ``type`` (or an unknown one), ``<parent link>`` or ``<child link>``; a
  ``<geometry>`` that is not exactly one of box / cylinder / sphere / mesh, a box / sphere /
  cylinder dimension missing or not > 0; a number that does not parse;
* not exactly one root link; a joint whose parent or child is not a link; a link that is the
  child of two joints or not connected to the root (a kinematic loop);
* a ``<mimic>`` of an unknown, fixed or its own joint, or mimic chains that form a cycle;
* an ``<inertial>`` without a mass > 0; an ``<inertia>`` without all six entries; an inertia with
  a negative principal moment, or a singular one whose moments violate the triangle inequality;
* a zero axis on a movable joint; a revolute / prismatic joint without ``<limit>``, without its
  ``lower`` and ``upper`` or with lower > upper; a negative effort or velocity limit;
* a mesh path that leaves the asset folder (``..``, an absolute path elsewhere; ``file://`` is
  read as a path), a URI such as ``package://`` (each simulator resolves those differently, so
  they are refused), and a missing collision mesh.

Warnings (reported, the file is accepted): a missing *visual* mesh (no backend simulates
visuals; the Ability hand ships without its visual meshes), a positive-definite inertia whose
principal moments violate the triangle inequality (several vendor hands; MuJoCo rebalances
them), a ``<robot>`` without a name.

Relative mesh paths resolve against the URDF's folder (as in every backend); ``asset_root``
(default: that folder) is the folder no mesh may leave.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yourdfpy
from lxml import etree

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
MOVABLE_TYPES = ("revolute", "continuous", "prismatic", "planar", "floating")
GEOMETRY_TAGS = ("box", "cylinder", "sphere", "mesh")
#: the six entries of an ``<inertia>`` (all required: yourdfpy fills a missing one with 1 kg·m²)
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
#: numeric attributes checked before yourdfpy parses: tag -> attribute -> allowed value counts
_NUMERIC: dict[str, dict[str, tuple[int, ...]]] = {
    "origin": {"xyz": (3,), "rpy": (3,)},
    "axis": {"xyz": (3,)},
    "mass": {"value": (1,)},
    "inertia": {k: (1,) for k in _INERTIA},
    "limit": {k: (1,) for k in ("lower", "upper", "effort", "velocity")},
    "mimic": {"multiplier": (1,), "offset": (1,)},
    "dynamics": {"damping": (1,), "friction": (1,)},
    "box": {"size": (3,)},
    "sphere": {"radius": (1,)},
    "cylinder": {"radius": (1,), "length": (1,)},
    "mesh": {"scale": (1, 3)},
    "color": {"rgba": (4,)},
}


@dataclass(frozen=True)
class Defect:
    """One problem: the element it is in (``link 'top'``, ``joint 'hinge'``, ``robot``) and what is wrong."""

    element: str
    problem: str

    def __str__(self) -> str:
        return f"{self.element}: {self.problem}"


def mimic_multiplier(tag: Any) -> float:
    """A parsed URDF ``<mimic>`` tag's multiplier: 1 only where the attribute is absent (0 is a value)."""
    return 1.0 if tag.multiplier is None else float(tag.multiplier)


def format_defects(path: Path | str, defects: Sequence[Defect]) -> str:
    """``path: defect`` for one defect, else ``path: N defects:`` and one indented line per defect."""
    if len(defects) == 1:
        return f"{path}: {defects[0]}"
    return f"{path}: {len(defects)} defects:\n" + "\n".join(f"  - {d}" for d in defects)


class URDFError(ValueError):
    """An invalid URDF or object asset: ``path`` and every :class:`Defect` found in it."""

    def __init__(self, path: Path | str, defects: Sequence[Defect]) -> None:
        self.path = Path(path)
        self.defects: tuple[Defect, ...] = tuple(defects)
        super().__init__(format_defects(self.path, self.defects))

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickle by the ``__init__`` arguments (the default passes the message alone, which fails to unpickle)."""
        return type(self), (self.path, self.defects), self.__dict__


@dataclass(frozen=True)
class MeshRef:
    """A ``<mesh filename>`` of a link: as written, and resolved (None where refused, e.g. a URI)."""

    link: str
    kind: str  # "visual" or "collision"
    index: int
    name: str | None
    filename: str
    path: Path | None

    @property
    def element(self) -> str:
        """``link 'bottom' collision 'bottom_003'`` (or ``... collision #3`` when unnamed)."""
        tag = repr(self.name) if self.name else f"#{self.index}"
        return f"link {self.link!r} {self.kind} {tag}"


@dataclass(frozen=True)
class URDFModel:
    """A validated URDF: the yourdfpy model (no scene graph, no meshes loaded) and what was resolved."""

    path: Path
    asset_root: Path
    urdf: yourdfpy.URDF
    root: str
    meshes: tuple[MeshRef, ...]
    warnings: tuple[Defect, ...]

    @property
    def robot(self) -> Any:
        """The ``yourdfpy.Robot`` (links and joints in document order)."""
        return self.urdf.robot

    @property
    def links(self) -> dict[str, Any]:
        """Link name -> ``yourdfpy.Link``."""
        return dict(self.urdf.link_map)

    @property
    def joints(self) -> dict[str, Any]:
        """Joint name -> ``yourdfpy.Joint``."""
        return dict(self.urdf.joint_map)

    def child_joints(self) -> dict[str, list[Any]]:
        """Parent link -> its joints, in document order."""
        out: dict[str, list[Any]] = {}
        for j in self.robot.joints:
            out.setdefault(j.parent, []).append(j)
        return out

    def dfs_links(self) -> list[str]:
        """Link names depth-first from the root, children in joint document order (MuJoCo's body order)."""
        children = self.child_joints()
        out: list[str] = []
        stack = [self.root]
        while stack:
            name = stack.pop()
            out.append(name)
            stack += [j.child for j in children.get(name, [])][::-1]
        return out


@dataclass
class CheckReport:
    """What :func:`inspect_urdf` (or an asset-folder check) found in one file."""

    path: Path
    defects: list[Defect] = field(default_factory=list)
    warnings: list[Defect] = field(default_factory=list)
    meshes: list[MeshRef] = field(default_factory=list)
    model: URDFModel | None = None
    parsed: bool = False  # yourdfpy parsed the file (structure sound), defects or not

    @property
    def ok(self) -> bool:
        """True when there is no defect (warnings allowed)."""
        return not self.defects

    def raise_for_defects(self) -> None:
        """Raise :class:`URDFError` when there is a defect."""
        if self.defects:
            raise URDFError(self.path, self.defects)


# ---------------------------------------------------------------- paths
def is_inside(path: Path, root: Path) -> bool:
    """True when ``path`` lies in folder ``root``, lexically (``..`` collapsed) or after resolving links."""
    a, r = Path(os.path.normpath(path.absolute())), Path(os.path.normpath(root.absolute()))
    return a.is_relative_to(r) or path.resolve().is_relative_to(root.resolve())


def resolve_asset_path(ref: str, base: Path, root: Path) -> tuple[Path | None, str | None]:
    """Resolve file reference ``ref`` against folder ``base``: (normalised absolute path, problem or None).

    ``file://`` is stripped; any other URI (``package://``...) is refused (path None); a path that
    leaves ``root`` comes back with a problem saying so.
    """
    if ref.startswith("file://"):
        ref = ref[len("file://") :]
    elif "://" in ref:
        scheme = ref.split("://", 1)[0]
        return None, (
            f"{ref!r}: {scheme}:// URIs are not supported (each simulator resolves them differently); "
            "give a path relative to the URDF"
        )
    if not ref.strip():
        return None, "empty file name"
    p = Path(os.path.normpath(base.absolute() / ref))
    if not is_inside(p, root):
        how = "an absolute path" if Path(ref).is_absolute() else "a relative path"
        return p, f"{ref!r} is {how} outside the asset folder {root} (resolves to {p})"
    return p, None


# ---------------------------------------------------------------- structure (before yourdfpy parses)
def _owner(el: Any) -> str:
    """Description of the link/joint (or robot) enclosing XML element ``el``."""
    while el is not None:
        if el.tag in ("link", "joint") and el.getparent() is not None and el.getparent().tag == "robot":
            return f"{el.tag} {el.get('name', '?')!r}"
        el = el.getparent()
    return "robot"


def _numeric_defects(el: Any) -> Iterable[Defect]:
    for sub in el.iter():
        spec = _NUMERIC.get(sub.tag) if isinstance(sub.tag, str) else None
        for attr, counts in (spec or {}).items():
            raw = sub.get(attr)
            if raw is None:
                continue
            try:
                vals = [float(x) for x in (raw.replace(",", " ") if attr == "scale" else raw).split()]
            except ValueError:
                yield Defect(_owner(sub), f"<{sub.tag} {attr}={raw!r}>: not a number")
                continue
            if len(vals) not in counts:
                want = " or ".join(str(c) for c in counts)
                yield Defect(_owner(sub), f"<{sub.tag} {attr}={raw!r}>: {want} numbers expected")
            elif any(math.isnan(v) or (math.isinf(v) and sub.tag != "limit") for v in vals):
                yield Defect(_owner(sub), f"<{sub.tag} {attr}={raw!r}>: not finite")


def _geometry_defects(link: Any, what: str) -> Iterable[Defect]:
    for k, item in enumerate(link.findall(what)):
        where = f"link {link.get('name', '?')!r}"
        tag = f"{what} {item.get('name')!r}" if item.get("name") else f"{what} #{k}"
        geo = item.find("geometry")
        kids = [c for c in geo if isinstance(c.tag, str)] if geo is not None else []
        if geo is None or not kids:
            yield Defect(where, f"{tag} has no <geometry> shape")
        elif len(kids) > 1:
            yield Defect(where, f"{tag}: <geometry> holds {len(kids)} shapes, one expected")
        elif kids[0].tag not in GEOMETRY_TAGS:
            yield Defect(where, f"{tag}: unsupported geometry <{kids[0].tag}> (URDF has {GEOMETRY_TAGS})")
        elif kids[0].tag == "mesh" and not kids[0].get("filename"):
            yield Defect(where, f"{tag}: <mesh> has no filename")
        elif kids[0].tag in _SIZES:
            yield from _size_defects(kids[0], where, tag)


#: the dimensions a primitive needs (m), each > 0: its numeric attributes
_SIZES = {tag: tuple(_NUMERIC[tag]) for tag in ("box", "sphere", "cylinder")}


def _size_defects(shape: Any, where: str, tag: str) -> Iterable[Defect]:
    """A primitive's dimensions: present and > 0 (whether they are numbers is :func:`_numeric_defects`')."""
    for attr in _SIZES[shape.tag]:
        raw = shape.get(attr)
        if raw is None:
            yield Defect(where, f"{tag}: <{shape.tag}> has no {attr!r}")
            continue
        try:
            vals = [float(x) for x in raw.split()]
        except ValueError:
            continue
        if any(not v > 0 for v in vals):
            yield Defect(where, f"{tag}: <{shape.tag} {attr}={raw!r}>: every dimension must be > 0 m")


def _structure_defects(robot: Any) -> list[Defect]:
    """Problems that would make yourdfpy's parser fail or guess."""
    out: list[Defect] = []
    for kind in ("link", "joint"):
        seen: dict[str, int] = {}
        for k, el in enumerate(robot.findall(kind)):
            name = el.get("name")
            if not name:
                out.append(Defect(f"{kind} #{k}", "no 'name' attribute"))
                continue
            seen[name] = seen.get(name, 0) + 1
            if kind == "link":
                out += _geometry_defects(el, "visual")
                out += _geometry_defects(el, "collision")
                for ine in el.findall("inertial/inertia"):  # yourdfpy would fill a missing one with 1 kg·m²
                    missing = [a for a in _INERTIA if ine.get(a) is None]
                    if missing:
                        out.append(Defect(f"link {name!r}", f"<inertia> has no {', '.join(missing)} (all six needed)"))
                continue
            jtype = el.get("type")
            if jtype not in JOINT_TYPES:
                out.append(Defect(f"joint {name!r}", f"type {jtype!r} is not one of {JOINT_TYPES}"))
            for end in ("parent", "child"):
                e = el.find(end)
                if e is None or not e.get("link"):
                    out.append(Defect(f"joint {name!r}", f"no <{end} link=...>"))
            mim = el.find("mimic")
            if mim is not None and not mim.get("joint"):
                out.append(Defect(f"joint {name!r}", "<mimic> has no 'joint' attribute"))
        out += [Defect(f"{kind} {n!r}", f"defined {c} times") for n, c in seen.items() if c > 1]
    for el in [*robot.findall("link"), *robot.findall("joint"), *robot.findall("material")]:
        out += _numeric_defects(el)
    return out


# ---------------------------------------------------------------- semantics (on the yourdfpy model)
def _tree_defects(robot: Any) -> tuple[list[Defect], str | None]:
    """Root, parent/child references, links with two parents, unconnected links."""
    out: list[Defect] = []
    links = [lk.name for lk in robot.links]
    known = set(links)
    if not links:
        return [Defect("robot", "has no <link>")], None
    parents_of: dict[str, list[str]] = {}
    for j in robot.joints:
        for end, name in (("parent", j.parent), ("child", j.child)):
            if name not in known:
                out.append(Defect(f"joint {j.name!r}", f"{end} link {name!r} is not a link of this URDF"))
        if j.parent == j.child:
            out.append(Defect(f"joint {j.name!r}", f"joins link {j.child!r} to itself"))
        parents_of.setdefault(j.child, []).append(j.name)
    for child, js in parents_of.items():
        if len(js) > 1 and child in known:
            out.append(Defect(f"link {child!r}", f"is the child of {len(js)} joints {js}; a link has one parent"))
    roots = [lk for lk in links if lk not in parents_of]
    if len(roots) != 1:
        found = f"{len(roots)}: {roots}" if roots else "none (every link is a child: a kinematic loop)"
        out.append(Defect("robot", f"expected exactly one root link, found {found}"))
        return out, None
    children: dict[str, list[str]] = {}
    for j in robot.joints:
        children.setdefault(j.parent, []).append(j.child)
    seen, stack = {roots[0]}, [roots[0]]
    while stack:
        for c in children.get(stack.pop(), []):
            if c not in seen:
                seen.add(c)
                stack.append(c)
    out += [
        Defect(f"link {lk!r}", f"not connected to the root {roots[0]!r} (kinematic loop)")
        for lk in links
        if lk not in seen
    ]
    return out, roots[0]


def _mimic_defects(robot: Any) -> list[Defect]:
    """Mimics of unknown / fixed / own joints, and cycles of mimic references."""
    out: list[Defect] = []
    by_name = {j.name: j for j in robot.joints}
    source = {j.name: j.mimic.joint for j in robot.joints if j.mimic is not None}
    for name, src in source.items():
        if src == name:
            out.append(Defect(f"joint {name!r}", "mimics itself"))
        elif src not in by_name:
            out.append(Defect(f"joint {name!r}", f"mimics unknown joint {src!r}"))
        elif by_name[src].type == "fixed":
            out.append(Defect(f"joint {name!r}", f"mimics fixed joint {src!r}"))
    reported: set[frozenset[str]] = set()
    for start in source:
        chain = [start]
        while chain[-1] in source and source[chain[-1]] != chain[-1]:
            nxt = source[chain[-1]]
            if nxt in chain:
                cycle = chain[chain.index(nxt) :]
                if frozenset(cycle) not in reported:
                    reported.add(frozenset(cycle))
                    loop = " -> ".join([*cycle, nxt])
                    out.append(Defect(f"joint {nxt!r}", f"mimic cycle {loop}"))
                break
            chain.append(nxt)
    return out


def inertia_problem(inertia: np.ndarray) -> tuple[str | None, str | None]:
    """(defect, warning) of a 3×3 inertia tensor: negative or non-finite moments, or the triangle
    inequality violated (a defect when the tensor is singular, a warning when positive definite)."""
    i = np.asarray(inertia, dtype=float)
    if i.shape != (3, 3) or not np.all(np.isfinite(i)):
        return f"inertia must be a finite 3x3 matrix, got {i.tolist()}", None
    ev = np.linalg.eigvalsh((i + i.T) / 2)
    scale = float(np.abs(ev).max())
    moments = [float(f"{v:.6g}") for v in ev]
    if ev.min() < -1e-12 * scale:
        return f"inertia has a negative principal moment (moments {moments})", None
    a, b, c = sorted(ev)
    if a + b >= c * (1 - 1e-9):
        return None, None
    if ev.min() <= 1e-12 * scale:
        return f"inertia is singular and its principal moments {moments} violate the triangle inequality", None
    return None, f"principal moments {moments} violate the triangle inequality (not a rigid body)"


def _link_defects(robot: Any) -> tuple[list[Defect], list[Defect]]:
    defects: list[Defect] = []
    warnings: list[Defect] = []
    for lk in robot.links:
        ine = lk.inertial
        if ine is None:
            continue
        where = f"link {lk.name!r}"
        if ine.mass is None:
            defects.append(Defect(where, "<inertial> has no <mass>"))
        elif not ine.mass > 0:
            defects.append(Defect(where, f"mass must be > 0 kg, got {ine.mass:g}"))
        if ine.inertia is not None:
            bad, warn = inertia_problem(ine.inertia)
            defects += [Defect(where, bad)] if bad else []
            warnings += [Defect(where, warn)] if warn else []
    return defects, warnings


def _joint_defects(robot: Any) -> list[Defect]:
    out: list[Defect] = []
    for j in robot.joints:
        where = f"joint {j.name!r}"
        if j.type in MOVABLE_TYPES and j.type != "floating" and float(np.linalg.norm(j.axis)) < 1e-12:
            out.append(Defect(where, "axis is zero"))
        lim = j.limit
        if j.type in ("revolute", "prismatic") and lim is None:
            out.append(Defect(where, f"a {j.type} joint needs <limit>"))
        if lim is None:
            continue
        if j.type in ("revolute", "prismatic") and (lim.lower is None or lim.upper is None):
            out.append(Defect(where, f"a {j.type} joint's <limit> needs 'lower' and 'upper'"))
        elif j.type in ("revolute", "prismatic"):
            if lim.lower > lim.upper:
                out.append(Defect(where, f"lower limit {lim.lower:g} > upper limit {lim.upper:g}"))
        for attr in ("effort", "velocity"):
            v = getattr(lim, attr)
            if v is not None and v < 0:
                out.append(Defect(where, f"{attr} limit must be >= 0, got {v:g}"))
    return out


def _mesh_refs(robot: Any, base: Path, root: Path) -> tuple[list[MeshRef], list[Defect], list[Defect]]:
    refs: list[MeshRef] = []
    defects: list[Defect] = []
    warnings: list[Defect] = []
    for lk in robot.links:
        for kind, items in (("visual", lk.visuals), ("collision", lk.collisions)):
            for k, item in enumerate(items):
                mesh = item.geometry.mesh if item.geometry is not None else None
                if mesh is None:
                    continue
                path, problem = resolve_asset_path(str(mesh.filename), base, root)
                ref = MeshRef(lk.name, kind, k, item.name, str(mesh.filename), path)
                refs.append(ref)
                if problem is not None:
                    defects.append(Defect(ref.element, f"mesh {problem}"))
                elif path is not None and not path.is_file():
                    msg = f"mesh file {mesh.filename!r} not found ({path})"
                    if kind == "visual":
                        warnings.append(Defect(ref.element, msg + "; visuals are not simulated"))
                    else:
                        defects.append(Defect(ref.element, msg))
    return refs, defects, warnings


# ---------------------------------------------------------------- entry points
def _parse_xml(path: Path, report: CheckReport) -> Any:
    """The ``<robot>`` element (comments stripped), or None with the defect recorded."""
    parser = etree.XMLParser(remove_blank_text=True, resolve_entities=False, no_network=True)
    try:  # from the bytes: libxml2's own file reading reports bad encodings as an OSError
        root = etree.parse(io.BytesIO(path.read_bytes()), parser, base_url=str(path)).getroot()
    except etree.XMLSyntaxError as e:
        report.defects.append(Defect("file", f"not valid XML ({e})"))
        return None
    except OSError as e:
        report.defects.append(Defect("file", f"could not be read ({e})"))
        return None
    if root.tag != "robot":
        report.defects.append(Defect("file", f"root element is <{root.tag}>, not <robot>: not a URDF"))
        return None
    etree.strip_tags(root, etree.Comment, etree.ProcessingInstruction)
    if not root.get("name"):
        report.warnings.append(Defect("robot", f"no 'name' attribute (using {path.stem!r})"))
        root.set("name", path.stem)
    return root


def inspect_urdf(path: str | Path, asset_root: str | Path | None = None) -> CheckReport:
    """Every defect and warning of the URDF at ``path`` (see module docstring); raises only
    FileNotFoundError when there is no such file. ``report.model`` is set when there is no defect."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"URDF not found: {path}")
    root_dir = Path(asset_root) if asset_root is not None else path.parent
    report = CheckReport(path)
    if not root_dir.is_dir():
        report.defects.append(Defect("asset folder", f"{root_dir} is not a folder"))
        return report
    xml = _parse_xml(path, report)
    if xml is None:
        return report
    report.defects += _structure_defects(xml)
    if report.defects:
        return report
    try:
        urdf = yourdfpy.URDF.load(
            io.BytesIO(etree.tostring(xml)),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
            filename_handler=yourdfpy.filename_handler_null,
        )
    except Exception as e:  # anything the structure pass did not foresee
        report.defects.append(Defect("file", f"yourdfpy could not parse it: {type(e).__name__}: {e}"))
        return report
    report.parsed = True
    robot = urdf.robot
    tree, root_link = _tree_defects(robot)
    link_defects, link_warnings = _link_defects(robot)
    meshes, mesh_defects, mesh_warnings = _mesh_refs(robot, path.parent, root_dir)
    report.defects += tree + _mimic_defects(robot) + link_defects + _joint_defects(robot) + mesh_defects
    report.warnings += link_warnings + mesh_warnings
    report.meshes = meshes
    if not report.defects and root_link is not None:
        report.model = URDFModel(path, root_dir, urdf, root_link, tuple(meshes), tuple(report.warnings))
    return report


def load_urdf(path: str | Path, asset_root: str | Path | None = None) -> URDFModel:
    """The validated :class:`URDFModel` of ``path``; :class:`URDFError` lists every defect,
    FileNotFoundError when the file is missing. ``asset_root``: the folder meshes must stay in
    (default: the URDF's folder)."""
    report = inspect_urdf(path, asset_root)
    report.raise_for_defects()
    assert report.model is not None
    return report.model
