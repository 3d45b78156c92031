"""MuJoCo env step time with the backend's C reads against its numpy path, in one process:
two envs of one seed (allegro × box, zero actions, compile_step="aot"), one per path, timed in
alternating blocks so that both see the same machine load. Run from the repository root:

    python results/env_overhead/native_ab/ab.py 1 16 64

Prints per env count each block's µs per control step for both paths, the median of each, and
the mean of the per-block ratio numpy ÷ native with its 95% Student-t interval (eadex.stats)."""

from __future__ import annotations

import sys
import time

import numpy as np
import torch

sys.path.insert(0, "benchmarks")
import _common as C  # noqa: E402

from eadex.env import EaDexEnv  # noqa: E402
from eadex.stats import t_interval  # noqa: E402

BLOCKS = 10


def main(counts: list[int]) -> None:
    torch.set_num_threads(1)
    demo = C.load_demo("allegro", "box", C.default_demo_kind())
    for n in counts:
        envs = {}
        for path in ("native", "numpy"):
            e = EaDexEnv(
                backend="mujoco", hand="allegro", object="box", demo=demo, num_envs=n, seed=0, compile_step="aot"
            )
            assert e.sim.native  # type: ignore[attr-defined]
            if path == "numpy":
                e.sim._native = None  # type: ignore[attr-defined]
            e.reset()
            envs[path] = e
        z = torch.zeros(n, envs["native"].action_dim)
        steps = max(20, 300 // n)
        us: dict[str, list[float]] = {k: [] for k in envs}
        for b in range(BLOCKS):
            order = list(envs) if b % 2 == 0 else list(envs)[::-1]
            for k in order:
                e = envs[k]
                for _ in range(5):
                    e.step(z)
                t = time.perf_counter()
                for _ in range(steps):
                    e.step(z)
                us[k].append((time.perf_counter() - t) / steps * 1e6)
        ratio = [a / b for a, b in zip(us["numpy"], us["native"], strict=True)]
        mean, lo, hi = t_interval(ratio)
        for k, v in us.items():
            print(f"{n:3d} envs {k:6s} median {np.median(v):8.0f} us/step  blocks {[round(x) for x in v]}")
        print(f"{n:3d} envs numpy / native time: {mean:.3f} [{lo:.3f}, {hi:.3f}] ({BLOCKS} blocks)")
        for e in envs.values():
            e.close()


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [1, 16, 64])
