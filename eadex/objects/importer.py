"""Turn a pair of part meshes + a hinge into an EaDex object asset folder.

Input meshes are both given in the ``bottom`` frame at hinge angle 0 (as ARCTIC stores them).
The asset folder holds::

    <name>.urdf            collision-only URDF (links bottom/top, revolute joint hinge)
    bottom.obj, top.obj    closed part meshes, each in its link frame
    collision/<part>_NNN.obj, collision/coacd.json   convex pieces and the coacd parameters
    meta.json              name, limits, masses, hinge axis/origin, rest height, coacd params/hashes

The ``top`` link frame is the bottom frame translated to ``hinge_origin`` (axes aligned at angle
0), so ARCTIC objects (hinge through the origin) keep their frames unchanged.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from eadex.io import atomic_write_text, finite_floats, read_json, staged_folder, swap_in
from eadex.objects.config import PARTS, ObjectConfig
from eadex.objects.decompose import CoacdParams, decompose, hull_volume, obj_text
from eadex.objects.urdf import HingeSpec, LinkSpec, inertial_from_mesh, urdf_mesh_files, write_urdf
from eadex.urdf_model import CheckReport, Defect, URDFError, inspect_urdf, load_urdf, resolve_asset_path

MeshLike = str | Path | trimesh.Trimesh
META_VERSION = 1
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
_PIECE_GLOB = "*_[0-9][0-9][0-9].obj"


@dataclass(frozen=True)
class ObjectMeta:
    """What ``meta.json`` of an asset folder says (the hinge details ObjectConfig does not carry)."""

    name: str
    folder: Path
    urdf: Path
    part_meshes: tuple[Path, Path]
    hinge_axis: tuple[float, float, float]
    hinge_origin: tuple[float, float, float]
    hinge_limits: tuple[float, float]
    masses: tuple[float, float]
    rest_height: float
    raw: dict[str, Any]

    def config(self) -> ObjectConfig:
        """The :class:`ObjectConfig` of this asset."""
        return ObjectConfig(
            name=self.name,
            urdf=self.urdf,
            hinge_limits=self.hinge_limits,
            masses=self.masses,
            part_meshes=self.part_meshes,
            rest_height=self.rest_height,
            joint=str(self.raw.get("joint", "hinge")),
            hinge_axis=self.hinge_axis,
            hinge_origin=self.hinge_origin,
        )

    def top_pose(self, angle: float) -> np.ndarray:
        """4×4 pose of the ``top`` link frame in the ``bottom`` frame at hinge ``angle`` (rad)."""
        t = np.eye(4)
        t[:3, :3] = trimesh.transformations.rotation_matrix(angle, self.hinge_axis)[:3, :3]
        t[:3, 3] = self.hinge_origin
        return t


# ---------------------------------------------------------------- validation
def _vec3(v: Sequence[float] | np.ndarray, field: str) -> np.ndarray:
    return finite_floats(v, 3, field)


def _pair(v: Sequence[float], field: str) -> tuple[float, float]:
    a = finite_floats(v, 2, field)
    return float(a[0]), float(a[1])


def _finite(v: Any, field: str) -> float:
    """A JSON number that is finite, or ValueError naming ``field``."""
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{field}: expected a finite number, got {v!r}")
    return float(v)


def _text(v: Any, field: str) -> str:
    if not isinstance(v, str) or not v:
        raise ValueError(f"{field}: expected a non-empty string, got {v!r}")
    return v


def _file_names(v: Any, field: str) -> list[str]:
    if not isinstance(v, list) or not all(isinstance(p, str) and p for p in v):
        raise ValueError(f"{field}: expected a list of file names, got {v!r}")
    return v


def validate_hinge(
    axis: Sequence[float], origin: Sequence[float], limits: Sequence[float]
) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """Unit axis, origin and (lower, upper) limits, or ValueError naming the bad field."""
    ax = _vec3(axis, "hinge_axis")
    n = float(np.linalg.norm(ax))
    if n < 1e-9:
        raise ValueError(f"hinge_axis: must be non-zero, got {ax.tolist()}")
    org = _vec3(origin, "hinge_origin")
    lo, hi = _pair(limits, "limits")
    if not lo < hi:
        raise ValueError(f"limits: lower must be < upper, got lower={lo}, upper={hi}")
    return ax / n, org, (lo, hi)


def validate_masses(masses: Sequence[float]) -> tuple[float, float]:
    """(bottom, top) masses, each > 0 kg, or ValueError."""
    mb, mt = _pair(masses, "masses")
    for part, m in zip(PARTS, (mb, mt), strict=True):
        if m <= 0:
            raise ValueError(f"masses: {part} mass must be > 0 kg, got {m}")
    return mb, mt


def is_closed(mesh: trimesh.Trimesh) -> bool:
    """True when the surface encloses a volume: watertight, or every edge used equally often in
    both directions (closed but with non-manifold edges, like ARCTIC's mixer bottom)."""
    if mesh.is_watertight:
        return True
    e = np.asarray(mesh.edges)
    if len(e) == 0:
        return False
    key = np.sort(e, axis=1)
    sign = np.where(e[:, 0] < e[:, 1], 1, -1)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    bal = np.zeros(int(inv.max()) + 1, dtype=int)
    np.add.at(bal, inv.ravel(), sign)
    return bool(np.all(bal == 0))


def load_part_mesh(mesh: MeshLike, field: str, require_closed: bool = True) -> trimesh.Trimesh:
    """Load a part mesh (file or Trimesh); with ``require_closed``, check it encloses a positive volume."""
    if isinstance(mesh, trimesh.Trimesh):
        m, src = mesh.copy(), "<Trimesh>"
    else:
        path = Path(mesh)
        if not path.is_file():
            raise FileNotFoundError(f"{field}: mesh file not found: {path}")
        loaded = trimesh.load(path, force="mesh")
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise ValueError(f"{field}: {path} holds no triangle mesh")
        m, src = loaded, str(path)
    if len(m.faces) < 4 or not np.all(np.isfinite(m.vertices)):
        raise ValueError(f"{field}: {src} is not a usable mesh ({len(m.faces)} faces)")
    if require_closed:
        if not is_closed(m):
            open_edges = len(trimesh.grouping.group_rows(m.edges_sorted, require_count=1))
            raise ValueError(
                f"{field}: {src} is not watertight ({open_edges} boundary edges); a closed surface is "
                "needed for inertia and contacts"
            )
        if m.volume < 0:
            m.invert()
        if m.volume <= 0:
            raise ValueError(f"{field}: {src} encloses no volume")
    return m


# ---------------------------------------------------------------- asset writing
def import_object(
    bottom_mesh: MeshLike,
    top_mesh: MeshLike,
    name: str,
    hinge_axis: Sequence[float],
    hinge_origin: Sequence[float],
    limits: Sequence[float],
    masses: Sequence[float],
    out_dir: str | Path,
    coacd_params: CoacdParams | None = None,
) -> ObjectConfig:
    """Build an asset folder in ``out_dir`` from two part meshes (bottom frame, angle 0) + hinge.

    The asset is built and loaded in a scratch folder beside ``out_dir`` first: if any step fails
    (decomposition, inertia, validation), an existing asset in ``out_dir`` is left as it was.
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"name: expected letters, digits, '_', '-', '.', got {name!r}")
    axis, origin, lims = validate_hinge(hinge_axis, hinge_origin, limits)
    mb, mt = validate_masses(masses)
    params = coacd_params or CoacdParams()
    bottom = load_part_mesh(bottom_mesh, "bottom_mesh")
    top_world = load_part_mesh(top_mesh, "top_mesh")
    top = top_world.copy()
    top.apply_translation(-origin)
    rest_height = float(-min(bottom.vertices[:, 2].min(), top_world.vertices[:, 2].min()))

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out} exists and is not a folder")
    with staged_folder(out.resolve()) as tmp:  # beside the real folder: its file system
        files = _write_asset(tmp, name, (bottom, top), (mb, mt), axis, origin, lims, params, rest_height)
        load_object(tmp)  # the whole folder must load before it replaces anything
        swap_in(tmp, out, files)  # meta.json last
        for old in (out / "collision").glob(_PIECE_GLOB):  # pieces the new asset no longer names
            if f"collision/{old.name}" not in files:
                old.unlink()
    return load_object(out)


def _write_asset(
    out: Path,
    name: str,
    meshes: tuple[trimesh.Trimesh, trimesh.Trimesh],
    masses: tuple[float, float],
    axis: np.ndarray,
    origin: np.ndarray,
    lims: tuple[float, float],
    params: CoacdParams,
    rest_height: float,
) -> list[str]:
    """Write every asset file into the (empty) folder ``out``; their paths relative to it, ``meta.json`` last."""
    (out / "collision").mkdir(parents=True, exist_ok=True)
    links: list[LinkSpec] = []
    coacd_info: dict[str, Any] = {}
    written: list[str] = []
    for part, mesh, mass in zip(PARTS, meshes, masses, strict=True):
        atomic_write_text(out / f"{part}.obj", obj_text(mesh))
        written.append(f"{part}.obj")
        inertial = inertial_from_mesh(mesh, mass, f"{name} {part}")
        dec = decompose(mesh, params)
        files = []
        for k, piece in enumerate(dec.pieces):
            rel = f"collision/{part}_{k:03d}.obj"
            atomic_write_text(out / rel, obj_text(piece))
            files.append(rel)
        written += files
        links.append(LinkSpec(part, inertial, tuple(files)))
        coacd_info[part] = {
            "hash": dec.key,
            "pieces": files,
            "mesh_volume": float(mesh.volume),
            "hull_volume": hull_volume(dec.pieces),
        }
    coacd_doc = {"params": params.to_dict(), "coacd_version": dec.coacd_version, "parts": coacd_info}
    atomic_write_text(out / "collision" / "coacd.json", json.dumps(coacd_doc, indent=2, sort_keys=True) + "\n")

    hinge = HingeSpec("hinge", PARTS[0], PARTS[1], _t3(origin), _t3(axis), lims)
    urdf_name = f"{name}.urdf"
    write_urdf(out / urdf_name, name, links, hinge)
    meta = {
        "version": META_VERSION,
        "name": name,
        "urdf": urdf_name,
        "part_meshes": [f"{p}.obj" for p in PARTS],
        "joint": "hinge",
        "hinge_axis": list(_t3(axis)),
        "hinge_origin": list(_t3(origin)),
        "hinge_limits": list(lims),
        "masses": list(masses),
        "rest_height": rest_height,
        "top_frame": "bottom frame translated to hinge_origin, axes aligned at angle 0",
        "inertials": {
            link.name: {"mass": link.inertial.mass, "com": list(link.inertial.com), "inertia": link.inertial.inertia}
            for link in links
        },
        "coacd": coacd_doc,
    }
    atomic_write_text(out / "meta.json", json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return [*written, "collision/coacd.json", urdf_name, "meta.json"]


def _t3(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


# ---------------------------------------------------------------- reading
def _meta_path_defects(folder: Path, raw: dict[str, Any]) -> list[Defect]:
    """Every file path ``meta.json`` names (URDF, part meshes, coacd pieces) that leaves ``folder``."""
    refs: list[tuple[str, Any]] = [("urdf", raw.get("urdf"))]
    metas = raw.get("part_meshes")
    refs += [(f"part_meshes[{k}]", p) for k, p in enumerate(metas if isinstance(metas, list) else [])]
    parts = raw.get("coacd", {}).get("parts", {}) if isinstance(raw.get("coacd"), dict) else {}
    for part, d in parts.items() if isinstance(parts, dict) else ():
        pieces = d.get("pieces", []) if isinstance(d, dict) else []
        refs += [(f"coacd.parts.{part}.pieces[{k}]", p) for k, p in enumerate(pieces)]
    out = []
    for name, ref in refs:
        if ref is not None:
            _, problem = resolve_asset_path(str(ref), folder, folder)
            if problem is not None:
                out.append(Defect(name, problem))
    return out


def read_meta(folder: str | Path, validate_urdf: bool = True) -> ObjectMeta:
    """Parse ``meta.json`` of an asset folder (FileNotFoundError/ValueError name the file and field).

    Every path it names must stay inside the folder (:class:`~eadex.urdf_model.URDFError` lists
    those that leave it); with ``validate_urdf`` the URDF is validated by
    :func:`~eadex.urdf_model.load_urdf` against the folder.
    """
    folder = Path(folder)
    path = folder / "meta.json"
    if not path.is_file():
        raise FileNotFoundError(f"object asset meta not found: {path} (run `eadex assets build`?)")
    raw = read_json(path)
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: a JSON object expected")
    try:
        axis, origin, lims = validate_hinge(raw["hinge_axis"], raw["hinge_origin"], raw["hinge_limits"])
        masses = validate_masses(raw["masses"])
        rest = _finite(raw["rest_height"], "rest_height")
        name = _text(raw["name"], "name")
        urdf = folder / _text(raw["urdf"], "urdf")
        meshes = tuple(folder / p for p in _file_names(raw["part_meshes"], "part_meshes"))
    except KeyError as e:
        raise ValueError(f"{path}: missing field {e.args[0]!r}") from e
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from e
    escaping = _meta_path_defects(folder, raw)
    if escaping:
        raise URDFError(path, escaping)
    if len(meshes) != 2:
        raise ValueError(f"{path}: part_meshes must list 2 files (bottom, top), got {len(meshes)}")
    for p in (urdf, *meshes):
        if not p.is_file():
            raise FileNotFoundError(f"{path}: names {p.name}, which is missing ({p})")
    if validate_urdf:
        load_urdf(urdf, asset_root=folder)
    return ObjectMeta(name, folder, urdf, (meshes[0], meshes[1]), _t3(axis), _t3(origin), lims, masses, rest, raw)


def inspect_object(folder: str | Path) -> list[CheckReport]:
    """Check an object asset folder without raising: the report of ``meta.json``, then of its URDF
    (or, when ``meta.json`` itself is broken, of every ``*.urdf`` in the folder)."""
    folder = Path(folder)
    meta_path = folder / "meta.json"
    report = CheckReport(meta_path, parsed=True)
    try:
        meta = read_meta(folder, validate_urdf=False)
    except URDFError as e:
        report.defects += e.defects
    except (ValueError, FileNotFoundError) as e:
        report.defects.append(Defect("meta.json", str(e).removeprefix(f"{meta_path}: ")))
    else:
        return [report, inspect_urdf(meta.urdf, asset_root=folder)]
    return [report, *(inspect_urdf(u, asset_root=folder) for u in sorted(folder.glob("*.urdf")))]


def load_object(folder: str | Path) -> ObjectConfig:
    """The :class:`ObjectConfig` of an asset folder written by :func:`import_object`."""
    return read_meta(folder).config()


def arctic_hinge(urdf_path: str | Path) -> dict[str, Any]:
    """Hinge axis/origin, limits and (bottom, top) masses read from an ARCTIC two-link URDF
    (validated by :func:`eadex.urdf_model.load_urdf`; its missing visual STL meshes are only warnings).

    Axis and origin (m) are in the ``bottom`` frame, as :func:`import_object` takes them: the joint
    axis rotated by the joint origin's rpy, and the origin's translation; limits in rad."""
    urdf_path = Path(urdf_path)
    if not urdf_path.is_file():
        raise FileNotFoundError(f"ARCTIC URDF not found: {urdf_path}")
    model = load_urdf(urdf_path)
    joints = [j for j in model.robot.joints if j.type == "revolute"]
    if len(joints) != 1:
        raise ValueError(f"{urdf_path}: expected one revolute joint, found {len(joints)}")
    j = joints[0]
    masses = []
    for part in PARTS:
        link = model.links.get(part)
        if link is None or link.inertial is None or link.inertial.mass is None:
            raise ValueError(f"{urdf_path}: link {part!r} has no <inertial><mass>")
        masses.append(float(link.inertial.mass))
    lim = j.limit
    pose = np.asarray(j.origin, dtype=float) if j.origin is not None else np.eye(4)
    axis = pose[:3, :3] @ np.asarray(j.axis, dtype=float)  # the joint frame's axis in the bottom frame
    return {
        "hinge_axis": [float(x) for x in axis],
        "hinge_origin": [float(x) for x in pose[:3, 3]],
        "limits": [float(lim.lower or 0.0), float(lim.upper or 0.0)] if lim is not None else [0.0, 0.0],
        "masses": masses,
    }


def import_arctic(
    folder: str | Path, out_dir: str | Path, name: str | None = None, coacd_params: CoacdParams | None = None
) -> ObjectConfig:
    """Import an ARCTIC object folder (``{bottom,top}_watertight_tiny.obj`` + ``<name>.urdf``), frames kept."""
    folder = Path(folder)
    name = name or folder.name
    h = arctic_hinge(folder / f"{folder.name}.urdf")
    return import_object(
        folder / "bottom_watertight_tiny.obj",
        folder / "top_watertight_tiny.obj",
        name,
        h["hinge_axis"],
        h["hinge_origin"],
        h["limits"],
        h["masses"],
        out_dir,
        coacd_params,
    )


def check_urdf_meshes(urdf_path: str | Path) -> list[Path]:
    """Paths of all meshes a URDF names; FileNotFoundError listing every missing one."""
    entries = urdf_mesh_files(urdf_path)
    missing = [(what, p) for what, p in entries if not p.is_file()]
    if missing:
        lines = "\n".join(f"  {what}: {p}" for what, p in missing)
        raise FileNotFoundError(f"{urdf_path}: {len(missing)} mesh file(s) missing:\n{lines}")
    return [p for _, p in entries]
