# Wall time of one PPO iteration by part (Trainer at 64 envs, allegro x box, MuJoCo), from wrapped calls; run from the repo root:
#   python results/train_speed/breakdown_406ba13/iteration_parts.py UPDATE_THREADS eager|compiled [NUM_ENVS]
import sys, time, tempfile
from dataclasses import replace
from pathlib import Path
from pathlib import Path as _P
sys.path.insert(0, str(_P(__file__).resolve().parents[3] / "benchmarks"))  # run from the repo root
import _common as C
import numpy as np, torch
from eadex.train import TrainConfig, Trainer, default_annealing
ut = int(sys.argv[1]); comp = sys.argv[2] == "compiled"; n = int(sys.argv[3]) if len(sys.argv) > 3 else 64
demo = C.load_demo("allegro", "box", C.default_demo_kind())
tmp = tempfile.mkdtemp(); demo.save(Path(tmp) / "demo.npz")
cfg = TrainConfig(hand="allegro", object="box", backend="mujoco", num_envs=n, iterations=10**4, seed=0)
cfg = replace(cfg, demo_path=str(Path(tmp)/"demo.npz"), annealing=default_annealing(cfg.task.rewards), update_threads=ut, compile_step=comp)
with C.quiet_stdout(): tr = Trainer(cfg, Path(tmp)/"run")
acc = {}
def wrap(obj, name, key):
    f = getattr(obj, name)
    def g(*a, **k):
        t = time.perf_counter(); r = f(*a, **k); acc[key] = acc.get(key, 0) + time.perf_counter() - t; return r
    setattr(obj, name, g)
PARTS = (  # (object, method, label): the calls timed
    (tr.env.sim, "step", "physics"), (tr.env.sim, "contacts", "contacts"), (tr.env, "step", "env.step"),
    (tr.vec, "step", "vec.step"), (tr.env, "_reset_envs", "reset"), (tr.env, "_post_step", "post"),
    (tr.env.sim, "link_poses", "links"), (tr.env.sim, "get_state", "state"), (tr.alg, "act", "act"),
    (tr.alg, "process_env_step", "process"), (tr.alg, "update", "update"), (tr.alg, "compute_returns", "returns"),
)
for obj, name, key in PARTS:
    wrap(obj, name, key)
with C.quiet_stdout(): tr.train_iteration(); tr.train_iteration()
acc.clear()
K = 8
t = time.perf_counter()
with C.quiet_stdout():
    for _ in range(K): tr.train_iteration()
tot = time.perf_counter() - t
print(f"ut={ut} {sys.argv[2]} n={n}: iteration {tot/K*1e3:.0f} ms;", " ".join(f"{k} {v/K*1e3:.0f}" for k, v in acc.items()), f"steps/s {K*tr.train_cfg['num_steps_per_env']*n/tot:.0f}")
