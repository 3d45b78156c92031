# benchmarks/README.md (physics inside PPO). Run from the repo root: python results/train_speed/steal_d37a196/physics_in_ppo.py 0   (or 1)
import sys, time, tempfile, os
from dataclasses import replace
from pathlib import Path
from pathlib import Path as _P
sys.path.insert(0, str(_P(__file__).resolve().parents[3] / "benchmarks"))  # run from the repo root
sys.path.insert(0, str(_P(__file__).resolve().parent))
from static_pool import mujoco_backend_of
import _common as C
import numpy as np, torch
from eadex.train import TrainConfig, Trainer, default_annealing
ut = int(sys.argv[1])
demo = C.load_demo("allegro", "box", C.default_demo_kind())
tmp = tempfile.mkdtemp(); demo.save(Path(tmp) / "demo.npz")
cfg = TrainConfig(hand="allegro", object="box", backend="mujoco", num_envs=64, iterations=10**4, seed=0)
cfg = replace(cfg, demo_path=str(Path(tmp)/"demo.npz"), annealing=default_annealing(cfg.task.rewards), update_threads=ut, compile_step=True)
with C.quiet_stdout(): tr = Trainer(cfg, Path(tmp)/"run")
sim = mujoco_backend_of(tr.env.sim)
orig = sim.step
rec = []
def st():
    t = time.perf_counter(); r = orig(); rec.append(time.perf_counter() - t); return r
sim.step = st
with C.quiet_stdout(): tr.train_iteration(); tr.train_iteration()
inppo, tight, first = [], [], []
for it in range(8):
    rec.clear()
    with C.quiet_stdout(): tr.train_iteration()
    first.append(rec[0]); inppo.extend(rec[1:])
    saved = sim.get_state()
    ts = []
    for _ in range(32):
        t = time.perf_counter(); orig(); ts.append(time.perf_counter() - t)
    tight.extend(ts); sim.set_state(saved)
print(f"update_threads={ut}: physics per control step, ms: in PPO median {np.median(inppo)*1e3:.2f} mean {np.mean(inppo)*1e3:.2f}; first step after update mean {np.mean(first)*1e3:.2f}; tight loop median {np.median(tight)*1e3:.2f} mean {np.mean(tight)*1e3:.2f}")
