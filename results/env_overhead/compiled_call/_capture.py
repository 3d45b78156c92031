# Shared by the scripts beside it: one MuJoCo env (allegro x box) and the arguments of one call of
# its StepMath.post_step, captured from a real env step.
import sys
from pathlib import Path as _P

sys.path.insert(0, str(_P(__file__).resolve().parents[3] / "benchmarks"))  # run from the repo root
import _common as C  # noqa: E402
import torch  # noqa: E402

from eadex.env import EaDexEnv  # noqa: E402


def captured_post_step(n: int):
    """(env, the arguments of its post_step call in one zero-action step)."""
    torch.set_num_threads(1)
    demo = C.load_demo("allegro", "box", C.default_demo_kind())
    env = EaDexEnv(backend="mujoco", hand="allegro", object="box", demo=demo, num_envs=n, seed=0, compile_step=False)
    env.reset()
    captured = {}
    orig = env._post_step

    def cap(*a):
        captured["a"] = a
        return orig(*a)

    env._post_step = cap
    env.step(torch.zeros(n, env.action_dim))
    return env, captured["a"]
