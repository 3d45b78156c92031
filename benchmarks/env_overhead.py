"""Where one env's control step goes: the env layer's own cost next to the backend's, at 1 env.

``throughput.py`` gives env ÷ raw ratios; at 1 env they are far below 1 because the env layer's
fixed cost per control step (observations, the reward terms, success and divergence checks, all
as small tensor operations) is of the order of a millisecond while one engine step of the
bimanual scene is 0.1–1.5 ms. This script measures that fixed cost per backend, in one process:

* ``env_us`` / ``backend_us``: wall µs per ``EaDexEnv.step`` and per bare ``backend.step()``
  (zero actions, interleaved rounds, best of 3), ``overhead_us`` = their difference;
* ``compiled_us`` / ``compiled_overhead_us``: the same for an env built with
  ``compile_step=True`` (:mod:`eadex.step_math` through ``torch.compile``; its compilation,
  ``compile_s``, happens before the timing);
* ``aten_ops``: the torch operator calls per env step (``torch.profiler``, nested calls
  included): a count that does not move with machine load;
* ``needed_us``: the overhead that ``env / raw ≥ 0.5`` at 1 env would allow (raw = the engine
  loop of ``throughput.py``)::

    python benchmarks/env_overhead.py                  # mujoco, pybullet, sapien
    python benchmarks/env_overhead.py --backends mujoco

Writes ``env_overhead.csv`` and ``env_overhead.md`` under ``--out`` (default ``results/env_overhead``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common as C  # noqa: E402
import _raw as R  # noqa: E402
import throughput as T  # noqa: E402

COLUMNS = (
    "backend",
    "env_us",
    "compiled_us",
    "backend_us",
    "raw_us",
    "overhead_us",
    "compiled_overhead_us",
    "aten_ops",
    "needed_us",
    "compile_s",
)


def _best(fn: Any, n: int) -> float:
    """Best of 3 rounds of ``n`` calls (``throughput.timed``), µs per call."""
    return 1e6 * min(dt / k for dt, k, _ in (T.timed(fn, 0.0, warmup=0, min_iters=n) for _ in range(3)))


def measure(backend: str, steps: int = 200) -> dict[str, Any]:
    """One backend's row (module docstring)."""
    import torch
    from torch.profiler import ProfilerActivity, profile

    from eadex.env import EaDexEnv

    demo = C.load_demo("allegro", "box", "builtin")
    env = EaDexEnv(backend=backend, hand="allegro", object="box", demo=demo)
    fast = EaDexEnv(backend=backend, hand="allegro", object="box", demo=demo, compile_step=True)
    try:
        env.reset()
        a = torch.zeros(1, env.action_dim)
        for _ in range(20):
            env.step(a)
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            for _ in range(20):
                env.step(a)
        ops = sum(e.count for e in prof.key_averages() if e.key.startswith("aten::")) / 20
        fast.reset()
        t0 = time.perf_counter()
        fast.step(a)  # compiles
        compile_s = time.perf_counter() - t0
        for _ in range(20):
            fast.step(a)
        env_us = _best(lambda: env.step(a), steps)
        compiled_us = _best(lambda: fast.step(a), steps)
        backend_us = _best(env.sim.step, steps)
        raw = R.raw_steppers(env.sim, env.spec.substeps)["raw"]
        raw_us = _best(raw, steps)
    finally:
        env.close()
        fast.close()
    return {
        "backend": backend,
        "env_us": env_us,
        "compiled_us": compiled_us,
        "backend_us": backend_us,
        "raw_us": raw_us,
        "overhead_us": env_us - backend_us,
        "compiled_overhead_us": compiled_us - backend_us,
        "aten_ops": ops,
        "needed_us": 2 * raw_us - backend_us,
        "compile_s": compile_s,
    }


def main(argv: list[str] | None = None) -> int:
    """Measure every requested backend in its own process; print and write the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backends", nargs="+", default=["mujoco", "pybullet", "sapien"])
    ap.add_argument("--out", type=Path, default=Path("results/env_overhead"))
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return C.worker_main(args.worker, measure, ("backend",))
    t0 = time.time()
    rows = [C.run_worker(__file__, {"backend": b}, timeout=600) for b in args.backends]
    for r in rows:
        print(r, flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    C.write_csv(args.out / "env_overhead.csv", rows, COLUMNS)
    md = [
        "# The env layer's cost per control step at 1 env\n\n",
        "Allegro × box, both hands, built-in demo, zero actions; wall µs per call, best of 3 interleaved "
        "rounds in one process per backend; `compiled`: the env built with `compile_step=True`. "
        "`overhead` = env − backend; `aten ops` = torch operator calls "
        "per env step (nested included); `needed` = the overhead that env ÷ raw ≥ 0.5 would allow "
        "(2·raw − backend).\n\n",
        C.info_block(C.machine_info()),
        C.markdown_table(
            rows,
            list(COLUMNS),
            [
                "backend",
                "env µs",
                "compiled env µs",
                "backend µs",
                "raw µs",
                "overhead µs",
                "compiled overhead µs",
                "aten ops (eager)",
                "needed µs",
                "compile s",
            ],
        ),
        f"\nWall time {time.time() - t0:.0f} s. Reproduce: `python benchmarks/env_overhead.py --backends "
        f"{' '.join(args.backends)}`.\n",
    ]
    C.atomic_write_text(args.out / "env_overhead.md", "".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
