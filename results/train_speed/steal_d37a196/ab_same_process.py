# Protocol step 1 (PROTOCOL.md). Run from the repo root: python results/train_speed/steal_d37a196/ab_same_process.py 64 1.5 20
import sys, time, types
from pathlib import Path as _P
sys.path.insert(0, str(_P(__file__).resolve().parents[3] / "benchmarks"))  # run from the repo root
sys.path.insert(0, str(_P(__file__).resolve().parent))
from static_pool import mujoco_backend_of, schedulers
import _common as C
import torch, numpy as np
from eadex.env import EaDexEnv
torch.set_num_threads(1)
n = int(sys.argv[1]); T = float(sys.argv[2]); R = int(sys.argv[3])
demo = C.load_demo("allegro", "box", C.default_demo_kind())
env = EaDexEnv(backend="mujoco", hand="allegro", object="box", demo=demo, num_envs=n, seed=0, compile_step=True)
sim = mujoco_backend_of(env.sim)
stat, dyn = schedulers(sim)
env.reset(); g = torch.Generator().manual_seed(0)
acts = [0.3*torch.randn(n, env.action_dim, generator=g) for _ in range(64)]
for k in range(5): env.step(acts[k])
res = {"static": [], "steal": []}
for r in range(R):
    for name, f in (("static", stat), ("steal", dyn)) if r % 2 == 0 else (("steal", dyn), ("static", stat)):
        sim._run = f
        t = time.perf_counter(); k = 0
        while time.perf_counter() - t < T:
            env.step(acts[k % 64]); k += 1
        res[name].append(n*k/(time.perf_counter()-t))
s, d = np.array(res["static"]), np.array(res["steal"])
diff = d / s - 1
m, sd = diff.mean(), diff.std(ddof=1)
from scipy import stats
h = stats.t.ppf(0.975, len(diff)-1) * sd / np.sqrt(len(diff))
print(f"n={n} static {s.mean():.0f} steal {d.mean():.0f}  paired rel gain {m*100:+.1f}% [{(m-h)*100:+.1f}, {(m+h)*100:+.1f}] over {R} rounds")
