# Memory of 64 PyBullet envs (forked workers) while stepping with random actions (auto-resets included):
# this process's RSS + the summed PSS of the workers and the template, every 250 control steps.
# Run from the repo root: python results/throughput/forked_workers/memory_over_time.py [STEPS] [--fresh]
# --fresh: the same with fresh (not forked) workers, for the same metric on the old layout (2 workers).
import sys
import time

sys.path.insert(0, "benchmarks")
import _common as C  # noqa: E402
import torch  # noqa: E402

from eadex.env import EaDexEnv  # noqa: E402

fresh = "--fresh" in sys.argv
args = [a for a in sys.argv[1:] if a != "--fresh"]
steps = int(args[0]) if args else 1500
if fresh:  # the old layout: fresh workers, one per core
    from eadex.backends.pybullet_backend import PybulletBackend

    PybulletBackend.FORK_WORKERS = False
demo = C.load_demo("allegro", "box", C.default_demo_kind())
env = EaDexEnv(
    backend="pybullet", hand="allegro", object="box", demo=demo, num_envs=64, seed=0, sim_workers=2 if fresh else None
)
sim = env.sim
pids = sim.process_pids
gen = torch.Generator().manual_seed(0)
env.reset()
t0, ends = time.time(), 0
for k in range(steps + 1):
    if k % 250 == 0:
        print(
            f"step {k:5d}: {ends:4d} episodes ended, this process {C.current_rss_mb():.0f} MB RSS"
            f" + workers and template {C.pss_of_mb(pids):.0f} MB PSS = {C.current_rss_mb() + C.pss_of_mb(pids):.0f} MB"
            f" ({time.time() - t0:.0f} s)",
            flush=True,
        )
    a = torch.rand(64, env.action_dim, generator=gen) * 2 - 1
    _, _, term, trunc, info = env.step(a)
    ends += int((term | trunc).sum())
env.close()
print("workers", len(sim.worker_pids), "template", sim.template_pid is not None)
