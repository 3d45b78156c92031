"""CoACD convex decomposition of a part mesh, cached by (mesh, parameters, coacd version).

The cache lives under ``eadex.paths.cache_dir() / "coacd" / <hash>/``: one ``piece_NNN.obj`` per
convex piece plus ``params.json`` (written last, so a folder with it is complete).
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from eadex.io import atomic_write_text, staged_folder, swap_in
from eadex.paths import cache_dir

_CACHE_FORMAT = "eadex-coacd-v1"


@dataclass(frozen=True)
class CoacdParams:
    """The ``coacd.run_coacd`` arguments EaDex sets (names as in coacd)."""

    threshold: float = 0.05
    max_convex_hull: int = -1
    preprocess_mode: str = "off"
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_nodes: int = 20
    mcts_iterations: int = 100
    mcts_max_depth: int = 3
    merge: bool = True
    decimate: bool = False
    max_ch_vertex: int = 256
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 < self.threshold <= 1.0:
            raise ValueError(f"CoacdParams.threshold: expected a value in (0, 1], got {self.threshold}")
        if self.preprocess_mode not in ("auto", "on", "off"):
            raise ValueError(
                f"CoacdParams.preprocess_mode: expected 'auto', 'on' or 'off', got {self.preprocess_mode!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the parameters (JSON-ready)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CoacdParams:
        """Inverse of :meth:`to_dict`; unknown keys raise ValueError."""
        known = set(cls.__dataclass_fields__)
        extra = set(d) - known
        if extra:
            raise ValueError(f"CoacdParams: unknown parameter(s) {sorted(extra)}; known: {sorted(known)}")
        return cls(**d)


@dataclass(frozen=True)
class Decomposition:
    """Convex pieces of one mesh and where they came from."""

    pieces: tuple[trimesh.Trimesh, ...]
    key: str
    params: CoacdParams
    coacd_version: str
    seconds: float
    cached: bool
    folder: Path


def coacd_version() -> str:
    """Installed coacd version (part of the cache key)."""
    try:
        return metadata.version("coacd")
    except metadata.PackageNotFoundError:  # pragma: no cover - coacd is a hard dependency
        return "unknown"


def cache_key(mesh: trimesh.Trimesh, params: CoacdParams, version: str | None = None) -> str:
    """SHA-256 hex of the mesh's vertex/face bytes, the parameters and the coacd version."""
    h = hashlib.sha256(_CACHE_FORMAT.encode())
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    h.update(json.dumps(params.to_dict(), sort_keys=True).encode())
    h.update((version or coacd_version()).encode())
    return h.hexdigest()


def _run_coacd(vertices: np.ndarray, faces: np.ndarray, params: CoacdParams) -> list[tuple[np.ndarray, np.ndarray]]:
    """Call coacd itself (the one place it is called, so tests can count calls)."""
    import coacd

    coacd.set_log_level("error")
    result = coacd.run_coacd(coacd.Mesh(vertices, faces), **params.to_dict())
    return [(np.asarray(v), np.asarray(f)) for v, f in result]


def _load_folder(folder: Path) -> list[trimesh.Trimesh]:
    info = json.loads((folder / "params.json").read_text())
    pieces = []
    for i in range(int(info["num_pieces"])):
        path = folder / f"piece_{i:03d}.obj"
        if not path.is_file():
            raise FileNotFoundError(f"coacd cache {folder}: missing {path.name} (delete the folder to rebuild)")
        piece = trimesh.load(path, force="mesh", process=False)
        if not isinstance(piece, trimesh.Trimesh):
            raise ValueError(f"coacd cache {path}: not a triangle mesh (delete the folder to rebuild)")
        pieces.append(piece)
    return pieces


def obj_text(mesh: trimesh.Trimesh) -> str:
    """OBJ text of one mesh: vertices and faces only, no header (stable for committed files)."""
    plain = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)  # no name/metadata lines
    return str(
        trimesh.exchange.obj.export_obj(
            plain, include_normals=False, include_color=False, include_texture=False, header=None
        )
    )


def decompose(mesh: trimesh.Trimesh, params: CoacdParams | None = None, use_cache: bool = True) -> Decomposition:
    """Convex pieces of ``mesh`` by coacd; reuses the cached result for the same key."""
    params = params or CoacdParams()
    version = coacd_version()
    key = cache_key(mesh, params, version)
    root = cache_dir() / "coacd"
    folder = root / key
    if use_cache and (folder / "params.json").is_file():
        info = json.loads((folder / "params.json").read_text())
        pieces = _load_folder(folder)
        return Decomposition(tuple(pieces), key, params, version, float(info.get("seconds", 0.0)), True, folder)
    t0 = time.perf_counter()
    raw = _run_coacd(np.asarray(mesh.vertices), np.asarray(mesh.faces), params)
    seconds = time.perf_counter() - t0
    pieces = [trimesh.Trimesh(v, f, process=True) for v, f in raw if len(f) >= 4]
    if not pieces:
        raise ValueError(f"coacd returned no convex piece for a mesh of {len(mesh.vertices)} vertices")
    with staged_folder(folder) as tmp:
        for i, p in enumerate(pieces):
            atomic_write_text(tmp / f"piece_{i:03d}.obj", obj_text(p))
        info = {"params": params.to_dict(), "coacd_version": version, "num_pieces": len(pieces), "seconds": seconds}
        atomic_write_text(tmp / "params.json", json.dumps(info, indent=2, sort_keys=True) + "\n")
        swap_in(tmp, folder)  # an existing folder (another process won the race, or use_cache=False) is replaced
    # return the pieces as stored (OBJ precision), so a fresh run and a cache hit give the same result
    return Decomposition(tuple(_load_folder(folder)), key, params, version, seconds, False, folder)


def hull_volume(pieces: tuple[trimesh.Trimesh, ...] | list[trimesh.Trimesh]) -> float:
    """Summed volume of the convex hulls of ``pieces`` (m³)."""
    return float(sum(p.convex_hull.volume for p in pieces))
