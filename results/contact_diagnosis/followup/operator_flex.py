"""The scripted operator's steadying (left) hand: finger curl (operator.STEADY_FLEX) and a palm placed so that its
nearest keypoint capsule clears the base's +y wall by 2 mm, against the push-out and the replay's contact reward.
Same set-up as operator_gap.py (its ``measure``). A prototype study: STEADY_FLEX is monkeypatched, nothing in the
library changes. Run from the repository root."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from operator_gap import measure  # noqa: E402

from eadex.demo import operator as op  # noqa: E402
from eadex.demo.skeleton import SkeletonHand  # noqa: E402

r_l = op._frame(np.array([0.0, 0.0, -1.0]), np.array([0.0, -1.0, 0.0]))  # the left hand's rotation (operator.py)
for flex in ((0.3, 0.45, 0.3), (0.15, 0.25, 0.15), (0.05, 0.1, 0.05)):
    op.STEADY_FLEX = flex
    low = (r_l @ op._local_keypoints(SkeletonHand(), op.finger_pose(flex), left=True).T).T
    # the palm goal puts the wrist keypoint at y_side + PALM_RADIUS + gap: the gap that keeps every keypoint's
    # PALM_RADIUS (the largest capsule radius) 2 mm off the wall
    gap = 0.002 + max(0.0, float(np.max(-low[:, 1])))
    most = np.argsort(low[:, 1])[:2]
    print(f"flex {flex}: keypoints nearest the wall {most.tolist()} at {np.round(1000 * low[most, 1], 1).tolist()} mm "
          f"from the wrist; gap {1000 * gap:.1f} mm; " + measure(op.OperatorParams(steady_gap=gap)), flush=True)
