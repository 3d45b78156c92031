"""Registry of the built-in objects (box, mixer, waffleiron) under ``assets/objects/<name>/``."""

from __future__ import annotations

from pathlib import Path

from eadex.objects.config import ObjectConfig
from eadex.objects.decompose import CoacdParams
from eadex.objects.generate import SPECS, parts
from eadex.objects.importer import import_object, load_object
from eadex.paths import assets_dir

#: coacd parameters of the committed built-in collision pieces.
BUILTIN_COACD = CoacdParams(threshold=0.05, preprocess_mode="off", resolution=2000, mcts_iterations=100, seed=0)


def names() -> tuple[str, ...]:
    """Names of the built-in objects, sorted."""
    return tuple(sorted(SPECS))


def _check(name: str) -> None:
    if name not in SPECS:
        raise KeyError(f"unknown object {name!r}; known: {', '.join(names())}")


def asset_folder(name: str, root: Path | None = None) -> Path:
    """Folder of built-in object ``name`` (``root`` defaults to ``assets_dir()/objects``)."""
    _check(name)
    return (root if root is not None else assets_dir() / "objects") / name


def get(name: str) -> ObjectConfig:
    """The :class:`ObjectConfig` of built-in object ``name`` (KeyError lists the known names)."""
    cfg = load_object(asset_folder(name))
    if cfg.name != name:
        raise ValueError(f"{cfg.urdf.parent / 'meta.json'}: name is {cfg.name!r}, expected {name!r}")
    return cfg


def build(name: str, root: Path | None = None, params: CoacdParams | None = None) -> ObjectConfig:
    """Regenerate built-in object ``name`` (meshes, coacd pieces, URDF, meta) into its folder."""
    _check(name)
    spec = SPECS[name]
    bottom, top = parts(name)
    return import_object(
        bottom,
        top,
        name,
        spec.hinge_axis,
        spec.hinge_origin,
        spec.hinge_limits,
        spec.masses,
        asset_folder(name, root),
        params or BUILTIN_COACD,
    )
