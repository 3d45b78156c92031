# benchmarks/README.md, PyBullet memory: can one client time-share envs through saveState/restoreState?
# Run from the repo root: python results/pybullet_memory/save_restore.py
import sys, time
from pathlib import Path as _P
sys.path.insert(0, str(_P(__file__).resolve().parents[2] / "benchmarks"))  # run from the repo root
import _common as C
import numpy as np, pybullet as p
from eadex.env import EaDexEnv
import torch
demo = C.load_demo("allegro", "box", C.default_demo_kind())
env = EaDexEnv(backend="pybullet", hand="allegro", object="box", demo=demo, num_envs=1, seed=0)
env.reset()
for _ in range(20): env.step(torch.zeros(1, env.action_dim))  # hands in contact with the box
sim = env.sim
while not hasattr(sim, "_clients"): sim = getattr(sim, "_sim", None) or getattr(sim, "sim", None) or sim._backend
c = sim._clients[0]
import resource
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter(); ids = [p.saveState(physicsClientId=c) for _ in range(50)]; ts = (time.perf_counter()-t)/50
rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
for s in ids: p.restoreState(stateId=s, physicsClientId=c)
tr = (time.perf_counter()-t)/50
t = time.perf_counter()
for _ in range(50): p.stepSimulation(physicsClientId=c)
tst = (time.perf_counter()-t)/50
print(f"saveState {ts*1e6:.0f} us, restoreState {tr*1e6:.0f} us, stepSimulation {tst*1e6:.0f} us, maxrss growth for 50 states {(rss1-rss0)/1024:.1f} MB")
# determinism: restore s0, step 30 with zero torque control -> traj A; restore s0, step 30 -> traj B
def traj():
    p.restoreState(stateId=ids[0], physicsClientId=c)
    out = []
    for _ in range(30):
        p.stepSimulation(physicsClientId=c)
        out.append(p.getBasePositionAndOrientation(sim._bodies["object"], physicsClientId=c))
    return np.array([a + b for a, b in out])
A = traj()
# disturb: step from a different state in between
for _ in range(17): p.stepSimulation(physicsClientId=c)
B = traj()
print("restore->30 steps, twice, max |diff|:", np.abs(A - B).max())
