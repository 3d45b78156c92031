"""The scripted operator's left-palm gap (OperatorParams.steady_gap) against the push-out and the replay's contact
reward: allegro x box, the noise-free operator motion (no virtual capture), MuJoCo, open-loop replay (mode="replay")
of 8 envs x 1 episode, seed 0. A prototype study: nothing in the library changes. Run from the repository root."""
import time

import numpy as np, torch
from eadex import objects
from eadex.demo import operator as op
from eadex.demo.builtin import PENETRATION_ALLOWED
from eadex.demo.quality import resolve_penetration
from eadex.demo.retarget import human_from_sequence, retarget_demo
from eadex.env import EaDexEnv
from eadex.rollout import rollout

OBJ = objects.get("box")


def measure(p: op.OperatorParams) -> str:
    """Build the noise-free demo of operator ``p`` as the library does, replay it; one line of results."""
    t0 = time.time()
    human = human_from_sequence(op.scripted_sequence(OBJ, p, name="builtin_box"), OBJ)
    left_contacts = int((human.contacts["left"].part >= 0).sum())
    demo, _ = retarget_demo(human, "allegro")
    demo, shifts = resolve_penetration(demo, OBJ, PENETRATION_ALLOWED)
    push = 1000 * np.median(np.linalg.norm(shifts, axis=-1), axis=0)
    env = EaDexEnv(backend="mujoco", hand="allegro", object="box", demo=demo, num_envs=8, mode="replay", seed=0)
    con = []

    def hook(v):  # the contact reward of the envs whose (first) episode is still counted
        con.extend(v.info["reward_terms"]["con"][torch.as_tensor(v.counting)].tolist())

    res = rollout(env, None, 8, on_step=hook, first_per_env=True)
    env.close()
    return (
        f"human left contact (frame, link) pairs {left_contacts:5d}; median push-out (mm) left {push[0]:.1f} "
        f"right {push[1]:.1f}; replay r_con mean {np.mean(con):.4f}; replay success "
        f"{np.mean([r.success for r in res]):.2f} of 8  ({time.time() - t0:.0f} s)"
    )


if __name__ == "__main__":
    for extra_mm in (0, 4, 8, 12, 16, 24, 32):
        print(f"extra gap {extra_mm:2d} mm: " + measure(op.OperatorParams(steady_gap=0.002 + extra_mm / 1000)), flush=True)
