# Paired A/B of MuJoCo's contact reads (needs the backend of 8b8ab1f, reverted after this measurement: README.md):
# in the stepping threads against after the step in the calling thread. From the repo root at 8b8ab1f:
#   python results/env_overhead/contact_views/ab.py [ROUNDS] [NUM_ENVS]
# Two envs of the same scene and seed in one process (allegro x box, compiled step, random actions in
# [-0.3, 0.3]); per round each runs 100 env steps, in alternating order. Reports env steps/s of both
# and the paired gain [95 % Student-t], and checks that both envs reached the same observations.
import sys, time, types
import numpy as np, torch, mujoco
from eadex.backends import mujoco_backend as MB
from eadex.env import EaDexEnv
from eadex.stats import t_interval

rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 20
n = int(sys.argv[2]) if len(sys.argv) > 2 else 64
torch.set_num_threads(1)


def backend_of(env):
    b = env.sim
    while not isinstance(b, MB.MujocoBackend):
        b = b.backend if hasattr(b, "backend") else b._inner
    return b


def old_step_range(self, envs, nstep=None, last=True):  # the step before 8b8ab1f (the library's again since c0898b3)
    m, datas = self.model, self._datas
    k = self.spec.substeps if nstep is None else nstep
    for i in envs:
        d = datas[i]
        mujoco.mj_step(m, d, nstep=k)
        if last:
            mujoco.mj_kinematics(m, d)
            self._out_qp[i], self._out_qv[i] = d.qpos, d.qvel
            self._out_xpos[i], self._out_xquat[i] = d.xpos, d.xquat
            self._out_warn[i] = self._warn_views[i]


def old_contacts(self, targets=None):  # every env's arrays read here, after the step
    self._out_con = [None] * self.num_envs
    return MB.MujocoBackend.contacts(self, targets)


envs = {}
for kind in ("threads", "after"):
    env = EaDexEnv(backend="mujoco", hand="allegro", object="box", num_envs=n, seed=0, compile_step=True)
    if kind == "after":
        b = backend_of(env)
        b._step_range = types.MethodType(old_step_range, b)
        b.contacts = types.MethodType(old_contacts, b)
    env.reset()
    envs[kind] = env
rng = {k: np.random.default_rng(1) for k in envs}
obs = {}


def run(kind, steps=100):
    env = envs[kind]
    acts = [torch.as_tensor(rng[kind].uniform(-0.3, 0.3, (n, env.action_dim))) for _ in range(steps)]
    t = time.perf_counter()
    for a in acts:
        o = env.step(a)[0]
    obs[kind] = o
    return steps * n / (time.perf_counter() - t)


for k in envs:
    run(k, 20)  # warm-up (compilation)
sps = {k: [] for k in envs}
for r in range(rounds):
    for k in (("threads", "after") if r % 2 == 0 else ("after", "threads")):
        sps[k].append(run(k))
    assert torch.equal(obs["threads"], obs["after"]), "the two envs diverged"
gain = [a / b - 1 for a, b in zip(sps["threads"], sps["after"])]
m, lo, hi = t_interval(gain)
print(f"{n} envs, {rounds} rounds of 100 steps: threads {np.mean(sps['threads']):.0f}, after {np.mean(sps['after']):.0f} env steps/s;"
      f" paired gain {m*100:+.1f} % [95 % {lo*100:+.1f}, {hi*100:+.1f}]; same observations in every round")
