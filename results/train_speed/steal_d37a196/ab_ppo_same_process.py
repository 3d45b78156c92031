# RESULT.md section 3. Run from the repo root: python results/train_speed/steal_d37a196/ab_ppo_same_process.py 20
import sys, time, types, tempfile
from dataclasses import replace
from pathlib import Path
from pathlib import Path as _P
sys.path.insert(0, str(_P(__file__).resolve().parents[3] / "benchmarks"))  # run from the repo root
sys.path.insert(0, str(_P(__file__).resolve().parent))
from static_pool import mujoco_backend_of, schedulers
import _common as C
import numpy as np
from eadex.train import TrainConfig, Trainer, default_annealing
n = 64; R = int(sys.argv[1])
demo = C.load_demo("allegro", "box", C.default_demo_kind())
tmp = tempfile.mkdtemp(); demo.save(Path(tmp) / "demo.npz")
cfg = TrainConfig(hand="allegro", object="box", backend="mujoco", num_envs=n, iterations=10**4, seed=0)
cfg = replace(cfg, demo_path=str(Path(tmp)/"demo.npz"), annealing=default_annealing(cfg.task.rewards), update_threads=0, compile_step=True)
with C.quiet_stdout():
    tr = Trainer(cfg, Path(tmp)/"run")
sim = mujoco_backend_of(tr.env.sim)
stat, dyn = schedulers(sim)
with C.quiet_stdout():
    tr.train_iteration(); tr.train_iteration()
res = {"static": [], "steal": []}
for r in range(R):
    for name, f in (("static", stat), ("steal", dyn)) if r % 2 == 0 else (("steal", dyn), ("static", stat)):
        sim._run = f
        with C.quiet_stdout():
            t = time.perf_counter(); tr.train_iteration(); res[name].append(time.perf_counter() - t)
s, d = np.array(res["static"]), np.array(res["steal"])
diff = s / d - 1  # rate gain
from scipy import stats
m, sd = diff.mean(), diff.std(ddof=1); h = stats.t.ppf(0.975, len(diff)-1) * sd / np.sqrt(len(diff))
print(f"PPO iteration s: static {s.mean():.3f} steal {d.mean():.3f}; PPO steps/s paired gain {m*100:+.1f}% [{(m-h)*100:+.1f}, {(m+h)*100:+.1f}], {R} pairs")
