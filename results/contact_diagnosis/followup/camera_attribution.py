"""Attribution of the capture-demo replay change when the scripted left hand moved off the wall (operator.py, reach of
the hand's capsules): the new operator motion captured by the camera the framing gave with the OLD left-hand
placement (wrist y = side + PALM_RADIUS + gap) vs the new framing, same capture seed; replay (zero action) of each
built demo evaluated as benchmarks/baselines.py does (50 episodes, eval seed 12345, MuJoCo). Usage: hand obj seed"""
import sys
from dataclasses import replace

import numpy as np
from eadex import objects
from eadex.demo import operator as op
from eadex.demo.builtin import PENETRATION_ALLOWED
from eadex.demo.contacts import PALM_RADIUS
from eadex.demo.ground_truth import framing_camera, scripted_truth
from eadex.demo.quality import resolve_penetration
from eadex.demo.retarget import human_from_sequence, retarget_demo
from eadex.demo.skeleton import SkeletonHand
from eadex.demo.virtual_capture import CaptureParams, capture_sequence
from eadex.evaluate import evaluate_baseline
from eadex.train_config import TrainConfig

hand, obj, seed = sys.argv[1], sys.argv[2], int(sys.argv[3])
ocfg = objects.get(obj)
gt = scripted_truth(obj)
r_l = op._frame(np.array([0.0, 0.0, -1.0]), np.array([0.0, -1.0, 0.0]))
low = (r_l @ op._local_keypoints(SkeletonHand(), op.finger_pose(op.STEADY_FLEX), left=True).T).T
shift = op.reach_minus_y(low) - PALM_RADIUS  # new minus old left-wrist y
verts = gt.geometry.world_vertices(gt.sequence.obj)
old_left = gt.keypoints["left"] - np.array([0.0, shift, 0.0])
pts = np.concatenate([gt.keypoints["right"].reshape(-1, 3), old_left.reshape(-1, 3), verts[0]])
cams = {"new framing": gt.camera, "old framing": framing_camera(pts, np.array([-1.0, 0.0, 0.0]))}
for label, cam in cams.items():
    seq, _ = capture_sequence(gt.sequence, cam, seed, truth_keypoints=gt.keypoints, geometry=gt.geometry,
                              params=CaptureParams(smooth_sigma=0.0), name=f"builtin_{obj}")
    demo, _ = retarget_demo(human_from_sequence(seq, ocfg), hand)
    demo, _ = resolve_penetration(demo, ocfg, PENETRATION_ALLOWED)
    path = f"results/contact_diagnosis/out/{hand}_{obj}_{label.split()[0]}_framing.npz"
    demo = replace(demo, meta={**demo.meta})
    demo.save(path)
    r = evaluate_baseline(TrainConfig(hand=hand, object=obj, demo_path=path), "zero", episodes=50)
    lo, hi = r["success_ci95"]
    print(f"{hand} x {obj}, {label} (camera at {np.round(cam.position, 4).tolist()}): replay success "
          f"{100 * r['success_rate']:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}] over 50", flush=True)
