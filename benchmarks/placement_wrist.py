"""How far the displaced wrist reference is from the demo turned with the object (``eadex/placement.py``).

At reset each env turns the object by a yaw about world z, and with ``reference_follows_object`` the
demo's wrist orientations turn with it: ``Placement.wrist_rpy`` gives the wrist-joint angles of
``Rz(yaw) R(rpy)`` per frame, with the joint speed capped at ``eadex.wrist_ik.MAX_WRIST_SPEED``. Near
the roll-pitch-yaw chain's singularity (pitch ±90°) the exact angles of a turned frame can move faster
than the cap, and the capped reference then lags the turned rotation. Per built-in hand × object and
for yaws spread over the task's default range, this prints the angle between the reference's rotation
and the turned demo's (deg): its maximum, and the most frames of one wrist more than 2° off::

    python benchmarks/placement_wrist.py                    # every hand × object, 13 yaws in ±15°
    python benchmarks/placement_wrist.py --hands xhand --objects box --yaws 31
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from eadex.env import EaDexEnv
from eadex.math3d import rpy_to_mat
from eadex.placement import Placement
from eadex.task import TaskConfig
from eadex.wrist_ik import rotation_error_deg


def measure(hand: str, obj: str, yaws: np.ndarray) -> dict[str, float]:
    """The row of one hand × object: max error (deg), most frames > 2° off, frames of the demo."""
    env = EaDexEnv(backend="mujoco", hand=hand, object=obj, num_envs=1, seed=0)
    try:
        demo, cols = env.ref.demo, np.asarray(env.ref.wrist_cols)
        rpy = np.asarray(demo.qpos)[:, cols + 3].transpose(1, 0, 2)  # (S, F, 3): each wrist's angles
        n = len(yaws)
        placed = Placement(np.zeros(3), np.zeros((n, 2)), yaws).wrist_rpy(np.repeat(rpy[None], n, 0), demo.fps)
        turn = rpy_to_mat(np.stack([np.zeros(n), np.zeros(n), yaws], -1))  # Rz(yaw)
        want = turn[:, None, None] @ rpy_to_mat(rpy)[None]
        err = np.array([[rotation_error_deg(want[i, s], placed[i, s]) for s in range(rpy.shape[0])] for i in range(n)])
    finally:
        env.close()
    return {"max_deg": float(err.max()), "frames_over_2deg": int((err > 2.0).sum(-1).max()), "frames": rpy.shape[1]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hands", nargs="+", default=["allegro", "inspire", "xhand"])
    ap.add_argument("--objects", nargs="+", default=["box", "mixer", "waffleiron"])
    ap.add_argument("--yaws", type=int, default=13, help="yaws evenly over ±object_yaw_range (default 13)")
    args = ap.parse_args(argv)
    r = TaskConfig().object_yaw_range
    yaws = np.linspace(-r, r, args.yaws)
    span = f"yaws in ±{math.degrees(r):.0f}°"
    print(f"| hand | object | max error (deg) | most frames > 2° off (of the demo's) | {span} |")
    print("|---|---|---|---|---|")
    for hand in args.hands:
        for obj in args.objects:
            m = measure(hand, obj, yaws)
            print(f"| {hand} | {obj} | {m['max_deg']:.1f} | {m['frames_over_2deg']} (of {m['frames']}) | {len(yaws)} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
