"""The scripted operator's steadying (left) hand: finger curl (operator.STEADY_FLEX) and a palm placed so that its
nearest keypoint capsule clears the base's +y wall by 2 mm ("fit"), against the push-out and the replay's contact
reward. Same set-up as operator_gap.py (allegro x box, noise-free operator motion, MuJoCo, 8 open-loop replay
episodes, seed 0). A prototype study: STEADY_FLEX is monkeypatched, nothing in the library changes."""
import time
import numpy as np, torch
from eadex import objects
from eadex.demo import operator as op
from eadex.demo.builtin import PENETRATION_ALLOWED
from eadex.demo.contacts import PALM_RADIUS, load_mesh
from eadex.demo.quality import resolve_penetration
from eadex.demo.retarget import human_from_sequence, retarget_demo
from eadex.demo.skeleton import SkeletonHand
from eadex.env import EaDexEnv
from eadex.rollout import rollout

ocfg = objects.get("box")
bottom, top = load_mesh(ocfg.part_meshes[0]), load_mesh(ocfg.part_meshes[1])
y_side = max(np.asarray(bottom.vertices)[:, 1].max(), np.asarray(top.vertices)[:, 1].max())
r_l = op._frame(np.array([0.0, 0.0, -1.0]), np.array([0.0, -1.0, 0.0]))
for flex in ((0.3, 0.45, 0.3), (0.15, 0.25, 0.15), (0.05, 0.1, 0.05)):
    t0 = time.time()
    op.STEADY_FLEX = flex
    low = (r_l @ op._local_keypoints(SkeletonHand(), op.finger_pose(flex), left=True).T).T
    # the palm goal puts the wrist keypoint at y_side + PALM_RADIUS + gap: the gap that keeps every keypoint's
    # PALM_RADIUS (the largest capsule radius) 2 mm off the wall
    gap = 0.002 + max(0.0, float(np.max(-low[:, 1])))
    p = op.OperatorParams(steady_gap=gap)
    human = human_from_sequence(op.scripted_sequence(ocfg, p, name="builtin_box"), ocfg)
    left_contacts = int((human.contacts["left"].part >= 0).sum())
    demo, _ = retarget_demo(human, "allegro")
    demo, shifts = resolve_penetration(demo, ocfg, PENETRATION_ALLOWED)
    push = 1000 * np.median(np.linalg.norm(shifts, axis=-1), axis=0)
    env = EaDexEnv(backend="mujoco", hand="allegro", object="box", demo=demo, num_envs=8, mode="replay", seed=0)
    con = []

    def hook(v):  # the contact reward of the envs whose (first) episode is still counted
        con.extend(v.info["reward_terms"]["con"][torch.as_tensor(v.counting)].tolist())

    res = rollout(env, None, 8, on_step=hook, first_per_env=True)
    print(f"flex {flex}: gap {1000 * gap:.1f} mm; human left contact (frame, link) pairs {left_contacts:5d}; median "
          f"push-out (mm) left {push[0]:.1f} right {push[1]:.1f}; replay r_con mean {np.mean(con):.4f}; replay "
          f"success {np.mean([r.success for r in res]):.2f} of 8  ({time.time() - t0:.0f} s)", flush=True)
    env.close()
