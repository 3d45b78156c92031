"""One message per control step to the worker processes, against one per call: ``EaDexEnv.step``
with ``SubprocBackend.coalesce`` on (the default: PD targets and the reads after a step travel
with the step, ``eadex/backends/subproc.py``) and off, measured in the same process.

Per (backend, num_envs) two envs of the same task and seed are built, the second with
``coalesce = False``. First both take the same noisy actions for ``--check-steps`` steps and
their observations and rewards must be identical (the change must not move a number). Then
``--rounds`` rounds, each timing ``--steps`` zero-action steps of one env and then of the other,
the order swapped every round, after ``--warmup`` untimed steps each. Reported: the mean of the
per-round ratios on ÷ off with its 95 % t-interval (rounds are pairs taken a few seconds apart,
so drift of the machine's speed cancels within a pair), and the best round of each. Only
backends that split their envs over workers at that number of envs are measured (PyBullet and
SAPIEN from 16 envs on; ``eadex.backends.auto_workers``)::

    python benchmarks/worker_messages.py                    # PyBullet, SAPIEN at 16 and 64 envs, ~3 min
    python benchmarks/worker_messages.py --backends pybullet --envs 64 --rounds 12
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common as C  # noqa: E402

COLUMNS = ("backend", "num_envs", "workers", "rounds", "on_over_off", "ci_low", "ci_high", "best_on_ms", "best_off_ms")


def measure(backend: str, num_envs: int, args: argparse.Namespace) -> dict[str, Any] | None:
    """One row: the two envs' step times, or None where the backend keeps its envs in one process."""
    import numpy as np
    import torch

    from eadex.backends.subproc import SubprocBackend
    from eadex.env import EaDexEnv
    from eadex.stats import t_interval

    def make() -> EaDexEnv:
        return EaDexEnv(backend=backend, hand=args.hand, object=args.object, num_envs=num_envs, seed=3)

    envs = {k: make() for k in ("on", "off")}
    try:
        if not all(isinstance(e.sim, SubprocBackend) for e in envs.values()):
            return None
        envs["off"].sim.coalesce = False
        for e in envs.values():
            e.reset()
        dim = envs["on"].action_dim
        g = torch.Generator().manual_seed(0)
        for _ in range(args.check_steps):
            a = torch.rand(num_envs, dim, generator=g) * 0.4 - 0.2
            (o1, r1, *_), (o2, r2, *_) = envs["on"].step(a), envs["off"].step(a)
            if not (torch.equal(o1, o2) and torch.equal(r1, r2)):
                raise RuntimeError(f"{backend} x {num_envs}: coalesce on and off gave other observations or rewards")
        zero = torch.zeros(num_envs, dim)
        times: dict[str, list[float]] = {"on": [], "off": []}
        for r in range(args.rounds):
            for k in ("on", "off") if r % 2 == 0 else ("off", "on"):
                e = envs[k]
                for _ in range(args.warmup):
                    e.step(zero)
                t = time.perf_counter()
                for _ in range(args.steps):
                    e.step(zero)
                times[k].append((time.perf_counter() - t) / args.steps)
        ratios = np.asarray(times["on"]) / np.asarray(times["off"])
        mean, lo, hi = t_interval(ratios.tolist())
        return {
            "backend": backend,
            "num_envs": num_envs,
            "workers": envs["on"].sim.workers,
            "rounds": args.rounds,
            "on_over_off": mean,
            "ci_low": lo,
            "ci_high": hi,
            "best_on_ms": 1e3 * min(times["on"]),
            "best_off_ms": 1e3 * min(times["off"]),
        }
    finally:
        for e in envs.values():
            e.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backends", nargs="+", default=["pybullet", "sapien"])
    ap.add_argument("--envs", nargs="+", type=int, default=[16, 64])
    ap.add_argument("--hand", default="allegro")
    ap.add_argument("--object", default="box")
    ap.add_argument("--rounds", type=int, default=8, help="timed rounds per env (pairs of the two)")
    ap.add_argument("--steps", type=int, default=20, help="control steps timed per round")
    ap.add_argument("--warmup", type=int, default=3, help="untimed steps before each timing")
    ap.add_argument("--check-steps", type=int, default=20, help="noisy steps both envs must agree on")
    ap.add_argument("--out", type=Path, default=Path("results/worker_messages"))
    args = ap.parse_args(argv)
    if args.rounds < 2:
        ap.error("--rounds must be at least 2 (an interval needs two pairs)")
    names, skipped = C.backends_to_run(args.backends)
    for name, why in skipped.items():
        print(f"skipping {name}: {why}")
    start = time.time()
    rows = []
    for name in names:
        for n in args.envs:
            row = measure(name, n, args)
            if row is None:
                print(f"{name:>9} {n:4d} envs: in one process (no workers), not measured")
                continue
            rows.append(row)
            print(
                f"{name:>9} {n:4d} envs, {row['workers']} workers: on / off {row['on_over_off']:.3f} "
                f"[{row['ci_low']:.3f}, {row['ci_high']:.3f}] over {args.rounds} rounds; "
                f"best {row['best_on_ms']:.2f} vs {row['best_off_ms']:.2f} ms per step"
            )
    args.out.mkdir(parents=True, exist_ok=True)
    C.write_csv(args.out / "worker_messages.csv", rows, COLUMNS)
    md = (
        "# One message per control step to the workers (coalesce on) vs one per call (off)\n\n"
        f"Scene: {args.hand} × {args.object} (both hands), built-in demo, zero actions; `EaDexEnv.step` "
        f"in {args.rounds} rounds of {args.steps} steps per env, the order swapped every round; on / off: "
        "mean of the per-round ratios, 95 % t-interval. Both envs agreed exactly over "
        f"{args.check_steps} noisy steps first.\n"
        + C.info_block(C.machine_info())
        + "\n"
        + C.markdown_table(rows, COLUMNS)
        + f"\nReproduce: `python benchmarks/worker_messages.py --backends {' '.join(args.backends)} "
        f"--envs {' '.join(map(str, args.envs))} --rounds {args.rounds} --out {args.out}` "
        f"({time.time() - start:.0f} s).\n"
    )
    C.atomic_write_text(args.out / "worker_messages.md", md)
    print(f"wrote {args.out / 'worker_messages.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
