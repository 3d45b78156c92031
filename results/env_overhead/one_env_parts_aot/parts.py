# Wall time of each of EaDexEnv.step's calls at 1 env with compile_step="aot" (allegro x box, zero actions, 500 steps after 50),
# and the raw engine (benchmarks/_raw.py) in the same process. Run: python results/env_overhead/one_env_parts_aot/parts.py {mujoco,sapien,pybullet}
import sys, time, torch, numpy as np, collections
sys.path.insert(0, "benchmarks")
import _common as C
from eadex.env import EaDexEnv
torch.set_num_threads(1)
n = 1; be = sys.argv[1]
demo = C.load_demo("allegro", "box", C.default_demo_kind())
env = EaDexEnv(backend=be, hand="allegro", object="box", demo=demo, num_envs=n, seed=0, compile_step="aot")
env.reset()
acc = collections.defaultdict(float)
def wrap(obj, name, label):
    f = getattr(obj, name)
    def w(*a, **k):
        t = time.perf_counter(); r = f(*a, **k); acc[label] += time.perf_counter() - t; return r
    setattr(obj, name, w)
wrap(env.view, "set_joint_targets", "set_targets"); wrap(env.view, "step", "view.step")
wrap(env.view, "state", "state"); wrap(env.view, "link_poses", "link_poses"); wrap(env.view, "contacts", "contacts")
wrap(env, "_post_step", "post_step"); wrap(env, "_check_actions", "check_actions"); wrap(env, "reference", "reference")
object.__setattr__(env, "action_map", env.action_map); import dataclasses
wrap(env.sim, "step", "sim.step")
z = torch.zeros(n, env.action_dim)
for _ in range(50): env.step(z)
acc.clear(); k = 500
t = time.perf_counter()
for _ in range(k): env.step(z)
tot = (time.perf_counter()-t)/k*1e6
print(be, "total us", round(tot))
for kk, v in acc.items(): print(f"  {kk:14s} {v/k*1e6:7.0f}")
print("  rest", round(tot - sum(v for kk, v in acc.items() if kk != "sim.step")/k*1e6))
sys.path.insert(0, "benchmarks")
import _raw as R
st = R.raw_steppers(env.sim, env.spec.substeps, threaded=False)
f = st.get("raw") or list(st.values())[0]
for _ in range(50): f()
t = time.perf_counter()
for _ in range(k): f()
raw = (time.perf_counter()-t)/k*1e6
print("  raw us", round(raw), "ratio", round(raw / tot, 3), list(st))
