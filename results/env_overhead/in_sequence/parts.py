# Each part of a 1-env EaDexEnv.step (aot) timed alone in its own loop, best of 3 x 2000 calls; run from the repo root:
#   python results/env_overhead/in_sequence/parts.py mujoco|pybullet|sapien
import sys, time
sys.path.insert(0, "benchmarks")
import _common as C
import torch
from eadex.env import EaDexEnv
demo = C.load_demo("allegro", "box", "builtin")
env = EaDexEnv(backend=sys.argv[1], hand="allegro", object="box", demo=demo, compile_step="aot", seed=0)
env.reset()
a = torch.zeros(1, env.action_dim)
for _ in range(50): env.step(a)
def T(name, f, n=2000):
    for _ in range(20): f()
    best=1e9
    for r in range(3):
        t0=time.perf_counter()
        for _ in range(n): f()
        best=min(best,(time.perf_counter()-t0)/n)
    print(f"{name:20s} {1e6*best:8.1f} us")
    return f()
T("env.step", lambda: env.step(a))
aa = T("check", lambda: env._check_actions(a))
ref = T("reference", lambda: env.reference(1))
tg = T("targets", lambda: env.action_map.targets(aa, ref))
T("set_targets", lambda: env.view.set_joint_targets(tg))
d = T("view.step", lambda: env.view.step())
T("next_frame", lambda: env.next_frame(1))
kp, ct = T("reads", lambda: env._reads())
st = T("view.state", lambda: env.view.state())
out = T("post_step", lambda: env._post_step(st, d, kp, ct, aa, tg, ref, env.frame, env.stats.length, env._weights))
T("done.any", lambda: bool((out["terminated"]|out["truncated"]).any()))
