"""``eadex render``: an H.264 MP4 of a policy rollout (run folder) or a demo replay, rendered headless by MuJoCo."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

# select a headless GL platform before anything imports mujoco (EGL via Mesa works without a GPU)
if "mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL"):
    os.environ["MUJOCO_GL"] = "egl"


def _render(args: argparse.Namespace) -> int:
    from eadex.render import Camera, render

    cam = Camera(distance=args.distance, azimuth=args.azimuth, elevation=args.elevation)
    res = render(
        args.source,
        args.output,
        obj=args.object,
        human=args.human,
        width=args.width,
        height=args.height,
        every=args.every,
        max_frames=args.max_frames,
        camera=cam,
        snapshot=None if args.no_snapshot else "auto",
        layout=args.layout,
        seed=args.seed,
        backend=args.backend,
    )
    where = res.video if res.video is not None else res.frames_dir
    print(
        f"{where}: {res.frames} frames at {res.fps:.0f} fps, final lid angle {res.final_angle_deg:.1f}°"
        + ("" if res.success is None else f", success {res.success}")
        + (f"; snapshot {res.snapshot}" if res.snapshot else "")
    )
    for n in res.notes:
        print(f"note: {n}")
    return 0


def register(sub: Any) -> None:
    """Add ``render``."""
    from eadex import backends

    p = sub.add_parser(
        "render",
        help="H.264 MP4 of a policy rollout (RUN folder) or a demo replay (DEMO.npz, builtin:H:O, hold:H:O)",
    )
    p.add_argument(
        "source",
        metavar="RUN|DEMO",
        help="run folder with checkpoints, a RetargetedDemo .npz, builtin:HAND:OBJECT or hold:HAND:OBJECT",
    )
    p.add_argument("-o", "--output", default="out.mp4", help="H.264 MP4 video path (default out.mp4)")
    p.add_argument("--object", default=None, help="object of a demo .npz that does not name it")
    p.add_argument(
        "--human",
        default=None,
        metavar="SEQ.npy",
        help="processed ARCTIC sequence whose human hand skeleton is drawn over the scene",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="set-up seed (default: a run's evaluation seed 12345, i.e. its first evaluation episode; 0 for a demo)",
    )
    p.add_argument(
        "--backend",
        choices=backends.names(),
        default=None,
        help="simulator that steps the episode (default: a run's own backend; MuJoCo for a demo); drawn by MuJoCo",
    )
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--every", type=int, default=2, help="one frame every N control steps (default 2: 30 fps)")
    p.add_argument("--max-frames", type=int, default=None)
    p.add_argument("--distance", type=float, default=1.05, help="camera distance to the platform (m)")
    p.add_argument("--azimuth", type=float, default=150.0, help="camera azimuth (deg)")
    p.add_argument("--elevation", type=float, default=-32.0, help="camera elevation (deg)")
    p.add_argument("--no-snapshot", action="store_true", help="do not write the middle frame as OUTPUT.png")
    p.add_argument(
        "--layout",
        choices=["auto", "overlay", "side-by-side"],
        default="auto",
        help="robot hands and human skeleton side by side (auto: for demos with a human) or overlaid",
    )
    p.set_defaults(func=_render)
