"""Online fitting rate for two hands on one CPU core; prints frames per second.

Two hands per frame (the real right hand of ``human_joint_right.pkl`` and its mirror image as the
left hand) when ``EADEX_SHARED`` is set, else a synthetic random-walk pose sequence; warm start
from the previous frame. Usage: ``python benchmarks/fit_rate.py [--iterations 3] [--method lm]``.
"""

from __future__ import annotations

import argparse
import pickle
import time
from typing import Any

import numpy as np
import torch

from eadex.demo.constants import mediapipe_to_mano
from eadex.demo.fit import HandFitter, OnlineFitter
from eadex.demo.skeleton import SkeletonHand
from eadex.paths import shared_dir


def _frames() -> tuple[np.ndarray, str]:
    d = shared_dir()
    if d is not None and (d / "data/human/human_joint_right.pkl").is_file():
        kp = mediapipe_to_mano(np.stack(pickle.loads((d / "data/human/human_joint_right.pkl").read_bytes())))
        return kp, "real (human_joint_right.pkl)"
    hand, rng = SkeletonHand(), np.random.default_rng(0)
    pose = np.cumsum(rng.normal(scale=0.02, size=(600, 45)), 0)
    with torch.no_grad():
        kp = hand.keypoints(torch.zeros(600, 3, dtype=torch.float64), torch.tensor(pose),
                            torch.zeros(600, 3, dtype=torch.float64)).numpy()
    return kp, "synthetic"


def main() -> None:
    """Run the benchmark and print the rate."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--method", choices=["lm", "adam"], default="lm")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--mano", default=None, help="folder with MANO_RIGHT.pkl/MANO_LEFT.pkl: fit MANO instead")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    right, source = _frames()
    left = right * np.array([1.0, 1.0, -1.0])  # mirror image = a left hand
    if args.mano:
        from eadex.demo.mano import ManoPair

        hand: Any = ManoPair.from_folder(args.mano)
    else:
        hand = SkeletonHand.calibrated(right)
    online = OnlineFitter(HandFitter(hand, iterations=args.iterations, method=args.method))
    online.step({"right": right[0], "left": left[0]})  # cold start outside the timing
    errs = []
    t0 = time.perf_counter()
    for t in range(1, len(right)):
        out = online.step({"right": right[t], "left": left[t]})
        errs += [r.error_m[0] for r in out.values() if r is not None]
    dt = time.perf_counter() - t0
    fps = (len(right) - 1) / dt
    print(f"model: {type(hand).__name__}, data: {source}, {len(right)} frames, method {args.method}, {args.iterations} iterations/frame, "
          f"{torch.get_num_threads()} thread(s)")
    print(f"mean keypoint residual {1000 * np.mean(errs):.2f} mm")
    print(f"fps (two hands per frame): {fps:.1f}  ({1000 * dt / (len(right) - 1):.2f} ms/frame)")


if __name__ == "__main__":
    main()
