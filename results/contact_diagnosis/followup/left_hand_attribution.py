"""Attribution, second part: the new allegro x box capture demo (builtin.load) with its left hand's reference moved
``dy`` m along +y, away from the base's wall (wrist x/y/z columns and the left keypoints, as resolve_penetration
moves a hand), replayed (zero action) as benchmarks/baselines.py evaluates (50 episodes, eval seed 12345, MuJoCo).
If the left hand pushing the box is what fails the replay, moving it away restores the success."""
from dataclasses import replace

import numpy as np
from eadex import objects
from eadex.demo import builtin
from eadex.demo.quality import DemoGeometry
from eadex.evaluate import evaluate_baseline
from eadex.train_config import TrainConfig

demo = builtin.load("allegro", "box")
geo = DemoGeometry(demo, objects.get("box"))
s = demo.sides.index("left")
n_kp = [len(c.keypoint_links) for c in geo.cfgs]
for dy in (0.0, 0.02, 0.04):
    q, kp = demo.qpos.copy(), demo.keypoints.copy()
    q[:, geo.wrist_cols[s]] += np.array([0.0, dy, 0.0])
    k0 = sum(n_kp[:s])
    kp[:, k0 : k0 + n_kp[s]] += np.array([0.0, dy, 0.0])
    path = f"results/contact_diagnosis/out/allegro_box_left_plus_{int(1000 * dy)}mm.npz"
    replace(demo, qpos=q, keypoints=kp).save(path)
    r = evaluate_baseline(TrainConfig(hand="allegro", object="box", demo_path=path), "zero", episodes=50)
    lo, hi = r["success_ci95"]
    print(f"left hand +{1000 * dy:.0f} mm in y: replay success {100 * r['success_rate']:.1f}% [{100 * lo:.1f}, "
          f"{100 * hi:.1f}] over 50, mean final angle {r.get('final_angle_mean_deg', float('nan')):.1f} deg", flush=True)
