# Record of the measurement in ../../../benchmarks/README.md ("Inside the compiled call"). Run from the repo root:
#   python results/env_overhead/compiled_call/profile_compiled_post_step.py 1
import sys, time
from pathlib import Path as _P
sys.path.insert(0, str(_P(__file__).resolve().parent))
import numpy as np, torch, mujoco
from _capture import captured_post_step
n = int(sys.argv[1])
env, args = captured_post_step(n)
f = env.math.post_step
fA = torch.compile(f, dynamic=False)
fB = torch.compile(f, dynamic=False, options={"cpp_wrapper": True})
t = time.perf_counter(); fA(*args); print("compile A", round(time.perf_counter()-t, 1))
t = time.perf_counter(); fB(*args); print("compile B", round(time.perf_counter()-t, 1))
oa, ob = fA(*args), fB(*args)
for k in oa:
    if isinstance(oa[k], torch.Tensor): assert torch.equal(oa[k], ob[k]), k
sim = env.sim
while not hasattr(sim, "_datas"): sim = getattr(sim, "_sim", None) or getattr(sim, "sim", None) or sim._backend
m, d = sim.model, sim._datas[0]
res = {"A": [], "B": [], "Ahot": [], "Bhot": []}
for r in range(30):
    for name, fn in (("A", fA), ("B", fB)):
        ts = []
        for _ in range(50):
            mujoco.mj_step(m, d, nstep=3)  # cold caches, as in the step
            t = time.perf_counter(); fn(*args); ts.append(time.perf_counter() - t)
        res[name].append(np.median(ts))
        t = time.perf_counter()
        for _ in range(50): fn(*args)
        res[name + "hot"].append((time.perf_counter() - t) / 50)
for k, v in res.items(): print(k, f"{np.median(v)*1e6:.0f} us")
dd = (np.array(res["A"]) - np.array(res["B"])) * 1e6
print(f"cold A-B per round: mean {dd.mean():.0f} us, min {dd.min():.0f} max {dd.max():.0f}")
import cProfile, pstats
pr = cProfile.Profile(); pr.enable()
for _ in range(2000): fA(*args)
pr.disable(); pstats.Stats(pr).sort_stats("tottime").print_stats(14)
