"""``eadex assets``: regenerate the built-in object assets, or import an object from two part meshes."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any


def _build(args: argparse.Namespace) -> int:
    from eadex.objects import builtin
    from eadex.objects.importer import read_meta

    root = Path(args.out) if args.out else None
    for name in args.names or builtin.names():
        t0 = time.perf_counter()
        cfg = builtin.build(name, root=root)
        meta = read_meta(cfg.urdf.parent)
        parts = meta.raw["coacd"]["parts"]
        desc = ", ".join(
            f"{p}: {len(d['pieces'])} pieces, hull/mesh {d['hull_volume'] / d['mesh_volume']:.3f}"
            for p, d in parts.items()
        )
        print(f"{name}: {cfg.urdf} ({desc}; {time.perf_counter() - t0:.1f} s)")
    return 0


def _import(args: argparse.Namespace) -> int:
    from eadex.objects.decompose import CoacdParams
    from eadex.objects.importer import import_object

    params = CoacdParams(
        threshold=args.threshold,
        preprocess_mode=args.preprocess,
        resolution=args.resolution,
        mcts_iterations=args.mcts_iterations,
        seed=args.seed,
    )
    cfg = import_object(
        args.bottom,
        args.top,
        args.name,
        args.axis,
        args.origin,
        args.limits,
        args.masses,
        args.out,
        coacd_params=params,
    )
    print(f"{cfg.name}: {cfg.urdf} (rest height {cfg.rest_height:.4f} m)")
    return 0


def register(sub: Any) -> None:
    """Add ``assets build`` and ``assets import-object``."""
    p = sub.add_parser("assets", help="build or import object assets")
    asub = p.add_subparsers(dest="assets_command", metavar="ACTION")

    b = asub.add_parser("build", help="regenerate the built-in objects (meshes, coacd pieces, URDF)")
    b.add_argument("names", nargs="*", help="objects to build (default: all built-in)")
    b.add_argument("-o", "--out", help="root folder (default: the assets/objects folder)")
    b.set_defaults(func=_build)

    i = asub.add_parser("import-object", help="turn two part meshes + a hinge into an object asset")
    i.add_argument("--bottom", required=True, help="bottom (root) part mesh, bottom frame")
    i.add_argument("--top", required=True, help="top part mesh, bottom frame at angle 0")
    i.add_argument("--name", required=True)
    i.add_argument("--axis", required=True, nargs=3, type=float, metavar=("X", "Y", "Z"))
    i.add_argument("--origin", required=True, nargs=3, type=float, metavar=("X", "Y", "Z"))
    i.add_argument("--limits", required=True, nargs=2, type=float, metavar=("LO", "HI"), help="rad")
    i.add_argument("--masses", required=True, nargs=2, type=float, metavar=("MB", "MT"), help="kg")
    i.add_argument("-o", "--out", required=True, help="output asset folder")
    i.add_argument("--threshold", type=float, default=0.05, help="coacd concavity threshold")
    i.add_argument("--resolution", type=int, default=2000, help="coacd sampling resolution")
    i.add_argument("--mcts-iterations", type=int, default=100)
    i.add_argument("--preprocess", choices=("auto", "on", "off"), default="off")
    i.add_argument("--seed", type=int, default=0)
    i.set_defaults(func=_import)
