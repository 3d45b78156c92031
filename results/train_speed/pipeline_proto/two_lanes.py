# Would a pipelined rollout pay on this 2-core VM? A prototype, not library code; run from the repo root:
#   python results/train_speed/pipeline_proto/two_lanes.py [ROUNDS] [compiled|eager]
# One 64-env rollout (32 steps of policy act + RslRlVecEnv.step, MuJoCo with its 2-thread pool) against
# the same work as two 32-env "lanes", each a Python thread that runs its own act + step loop with a
# 1-thread MuJoCo backend: while one lane is in mj_step (GIL released) the other runs its Python.
# "token" lanes keep their backend's 2-thread pool, and only one lane runs Python at a time: a lane
# hands the token over while its physics runs (the schedule of a pipelined rollout: one half's
# physics under the other half's policy, reward and observation work).
# "token, 1-thread physics": token lanes whose physics runs on the lane's thread alone (no pool).
# "in turn": the token lanes one after the other without threads (the cost of halving the batch alone).
# Same scene and PPO networks as `eadex train` (allegro x box); rounds alternate the two. Timing only:
# each lane has its own deep copy of actor and critic; no storage, no update.
import copy, sys, tempfile, threading, time
from dataclasses import replace
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))
import _common as C
import numpy as np, torch
from eadex.train import TrainConfig, Trainer, default_annealing
from eadex.vecenv import RslRlVecEnv
from eadex.stats import t_interval

rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 8
comp = (sys.argv[2] if len(sys.argv) > 2 else "compiled") == "compiled"
demo = C.load_demo("allegro", "box", C.default_demo_kind())
tmp = tempfile.mkdtemp(); demo.save(Path(tmp) / "demo.npz")
cfg = TrainConfig(hand="allegro", object="box", backend="mujoco", num_envs=64, iterations=10**4, seed=0)
cfg = replace(cfg, demo_path=str(Path(tmp) / "demo.npz"), annealing=default_annealing(cfg.task.rewards), compile_step=comp)
with C.quiet_stdout():
    tr = Trainer(cfg, Path(tmp) / "run")
torch.set_num_threads(1)
T = tr.train_cfg["num_steps_per_env"]


def one_thread(vec):  # the MuJoCo pool off: the lane's own thread steps its envs
    b = vec.env.sim
    while not hasattr(b, "_pool"):
        b = b.backend if hasattr(b, "backend") else b._inner
    if b._pool is not None:
        b._pool.shutdown(); b._pool = None
    b._nthreads = 1


def make_vec(n, seed, single):
    env = cfg.make_env(num_envs=n, seed=seed)
    env.set_demo_weights(tr.annealer.w_imi, tr.annealer.w_bc)
    vec = RslRlVecEnv(env, env.reset_staggered(), staggered=True)
    if single:
        one_thread(vec)
    return vec


def actor_pair():
    return copy.deepcopy(tr.alg.actor), copy.deepcopy(tr.alg.critic)


def rollout(vec, nets, out=None):
    actor, critic = nets
    with torch.inference_mode():
        obs = vec.get_observations()
        for _ in range(T):
            a = actor(obs, stochastic_output=True)
            critic(obs); actor.get_output_log_prob(a)
            obs, r, d, e = vec.step(a)


full = make_vec(64, 1, single=False)
lanes = [make_vec(32, 2, single=True), make_vec(32, 3, single=True)]
tlanes = [make_vec(32, 4, single=False), make_vec(32, 5, single=False)]
t1lanes = [make_vec(32, 6, single=True), make_vec(32, 7, single=True)]
nets_full, nets_lanes = actor_pair(), [actor_pair(), actor_pair()]
token = threading.Lock()
for v in tlanes + t1lanes:
    sim = v.env.sim
    def stepped(_orig=sim.step):
        token.release()
        try:
            return _orig()
        finally:
            token.acquire()
    sim.step = stepped


def token_rollout(vec, nets):
    token.acquire()
    try:
        rollout(vec, nets)
    finally:
        token.release()


def run_full():
    t = time.perf_counter(); rollout(full, nets_full); return time.perf_counter() - t


def run_lanes(kind="free"):
    fn, ls = {"free": (rollout, lanes), "token": (token_rollout, tlanes), "token1": (token_rollout, t1lanes)}[kind]
    th = [threading.Thread(target=fn, args=(ls[i], nets_lanes[i])) for i in range(2)]
    t = time.perf_counter()
    for x in th: x.start()
    for x in th: x.join()
    return time.perf_counter() - t


def run_token():
    return run_lanes("token")


def run_token1():
    return run_lanes("token1")


def run_in_turn():  # the token lanes' work one after the other, no thread: what halving alone costs
    t = time.perf_counter()
    for i in range(2):
        token_rollout(tlanes[i], nets_lanes[i])
    return time.perf_counter() - t



fs = [run_full, run_lanes, run_token, run_token1, run_in_turn]
for f in fs:  # warm-up (compilation of both env shapes)
    f()
times = {f: [] for f in fs}
for k in range(rounds):
    for f in fs[k % len(fs) :] + fs[: k % len(fs)]:  # rotate the order
        times[f].append(f())
rf = times[run_full]
print(f"step={'compiled' if comp else 'eager'} rounds={rounds}: 64-env rollout {np.mean(rf)*1e3:.0f} ms")
for name, f in (("free lanes", run_lanes), ("token lanes", run_token), ("token lanes, 1-thread physics", run_token1), ("token lanes in turn", run_in_turn)):
    m, lo, hi = t_interval([a / b for a, b in zip(rf, times[f])])
    print(f"  {name}: {np.mean(times[f])*1e3:.0f} ms; speed-up 64-env / lanes {m:.3f} [95 % {lo:.3f}-{hi:.3f}]")
