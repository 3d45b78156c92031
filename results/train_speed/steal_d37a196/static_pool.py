"""The MuJoCo step pool's scheduler before d37a196 (one static chunk per thread, the calling thread
takes the first), for binding to a live backend beside the work-stealing ``_run``."""

import types
from concurrent.futures import wait

import numpy as np


def mujoco_backend_of(sim):
    """The MujocoBackend behind an env's ``sim`` (through device views and wrappers)."""
    while not hasattr(sim, "_run"):
        sim = getattr(sim, "_sim", None) or getattr(sim, "sim", None) or sim._backend
    return sim


def schedulers(sim):
    """(static, stealing) bound ``_run`` methods of MujocoBackend ``sim``."""
    bounds = np.linspace(0, sim.num_envs, sim._nthreads + 1).astype(int)
    chunks_all = [range(bounds[i], bounds[i + 1]) for i in range(sim._nthreads)]

    def run_static(self, fn, ids=None):
        if ids is None:
            chunks = list(chunks_all)
        else:
            chunks = [c.tolist() for c in np.array_split(np.asarray(ids), self._nthreads) if len(c)]
        if self._pool is None or len(chunks) < 2:
            for c in chunks:
                fn(c)
        else:
            rest = [self._pool.submit(fn, c) for c in chunks[1:]]
            try:
                fn(chunks[0])
            finally:
                wait(rest)
            for f in rest:
                f.result()

    return types.MethodType(run_static, sim), sim._run
