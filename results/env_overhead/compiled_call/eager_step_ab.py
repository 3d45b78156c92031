# Record of the eager A/B in "An index that TorchInductor gathered" (../../../benchmarks/README.md); run from the repo root:
#   python results/env_overhead/compiled_call/eager_step_ab.py 64   (or 16)
import sys, time
sys.path.insert(0, "benchmarks")
import _common as C, numpy as np, torch
from eadex.env import EaDexEnv
from eadex.stats import t_interval
n = int(sys.argv[1])
torch.set_num_threads(1)
demo = C.load_demo("allegro", "box", "builtin")
env = EaDexEnv(backend="mujoco", hand="allegro", object="box", demo=demo, num_envs=n, compile_step=False)
m = env.math
new = (m.act_cols, m.contact_rows, m.contact_cols)
def as_t(x): return torch.arange(x.start, x.stop) if isinstance(x, slice) else x
old = tuple(as_t(x) for x in new)
env.reset(); a = torch.zeros(n, env.action_dim)
for _ in range(30): env.step(a)
res = {"old": [], "new": []}
for r in range(12):
    for name, v in (("old", old), ("new", new)) if r % 2 == 0 else (("new", new), ("old", old)):
        m.act_cols, m.contact_rows, m.contact_cols = v
        t = time.perf_counter()
        for _ in range(100): env.step(a)
        res[name].append((time.perf_counter() - t) / 100 * 1e6)
o, nw = np.array(res["old"]), np.array(res["new"])
print(n, "envs eager: old", round(np.median(o)), "us, new", round(np.median(nw)), "us per step; new/old per round", t_interval(list(nw / o)))
