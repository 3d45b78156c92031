"""The scripted operator's left-palm gap (OperatorParams.steady_gap) against the push-out and the replay's contact
reward: allegro x box, the noise-free operator motion (no virtual capture), MuJoCo, open-loop replay (mode="replay")
of 8 envs x 1 episode, seed 0. A prototype study: nothing in the library changes. Run from the repository root."""
import sys, time
import numpy as np, torch
from eadex import objects
from eadex.demo.builtin import PENETRATION_ALLOWED
from eadex.demo.operator import OperatorParams, scripted_sequence
from eadex.demo.quality import resolve_penetration
from eadex.demo.retarget import human_from_sequence, retarget_demo
from eadex.env import EaDexEnv
from eadex.rollout import rollout

ocfg = objects.get("box")
for extra_mm in (0, 4, 8, 12, 16, 24, 32):
    t0 = time.time()
    p = OperatorParams(steady_gap=0.002 + extra_mm / 1000)
    human = human_from_sequence(scripted_sequence(ocfg, p, name="builtin_box"), ocfg)
    left_contacts = int((human.contacts["left"].part >= 0).sum())
    demo, _ = retarget_demo(human, "allegro")
    demo, shifts = resolve_penetration(demo, ocfg, PENETRATION_ALLOWED)
    push = 1000 * np.median(np.linalg.norm(shifts, axis=-1), axis=0)
    env = EaDexEnv(backend="mujoco", hand="allegro", object="box", demo=demo, num_envs=8, mode="replay", seed=0)
    con = []

    def hook(v):  # the contact reward of the envs whose (first) episode is still counted
        c = v.info["reward_terms"]["con"][torch.as_tensor(v.counting)]
        con.extend(c.tolist())

    res = rollout(env, None, 8, on_step=hook, first_per_env=True)
    print(f"extra gap {extra_mm:2d} mm: human left contact (frame, link) pairs {left_contacts:5d}; median push-out (mm) "
          f"left {push[0]:.1f} right {push[1]:.1f}; replay r_con mean {np.mean(con):.4f}; "
          f"replay success {np.mean([r.success for r in res]):.2f} of 8  ({time.time() - t0:.0f} s)", flush=True)
    env.close()
