"""PPO speed: env steps/s of ``eadex train``'s loop next to the raw engine stepping the same scene.

Per (backend, num_envs) one fresh child process builds the :class:`~eadex.train.Trainer` of
``eadex train`` (same PPO and network settings, fixed annealing thresholds so no replay
calibration is timed) and runs ``--iterations`` PPO iterations; the first one is warm-up and not
counted. ``ppo_steps_per_s`` = env steps ÷ wall time of the counted iterations (rollout, policy
inference, reward, update and annealing included). In the same process and on the same
scene objects, the raw engine is timed exactly as ``throughput.py``'s ``raw`` column does
(MuJoCo: serial ``mj_step`` × substeps on copies of the backend's MjData). The raw timing is
interleaved with the PPO iterations: after each counted iteration, for half its wall time, from
copies of the states the run has reached, so both see the same machine load (this 2-core VM's
speed drifts by ±15 % within minutes) and the same contacts (an engine step's cost depends on the
state). PyBullet, SAPIEN and MuJoCo Warp step their own clients / worlds, whose state is saved
before and written back after. ``ratio_ci_low`` / ``ratio_ci_high``: the 95 % Student-t interval
(:func:`eadex.stats.t_interval`) of the per-iteration ratios, each iteration's PPO steps/s over the
raw steps/s timed right after it (this VM's speed drifts, so one ratio alone says little). The
ratio is thus measured in one run::

    python benchmarks/train_speed.py --quick            # 16 and 64 envs on MuJoCo
    python benchmarks/train_speed.py --quick --json     # one JSON object per row
    python benchmarks/train_speed.py --backends mujoco pybullet sapien --iterations 8
    python benchmarks/train_speed.py --quick --backends mujoco_warp --envs 16   # Warp (device column)
    python benchmarks/train_speed.py --quick --update-threads 1 0   # PPO update on 1 thread / every core

``--sim-workers`` (``TrainConfig.sim_workers``, default 0 = ``eadex.backends.auto_workers``) gives
one row per value: the processes the backend's envs are split over (PyBullet and SAPIEN step with
the GIL held; ``eadex/backends/subproc.py``); the ``sim workers`` column says how many a row used.

``--update-threads`` (``TrainConfig.update_threads``, default 1; 0 = every core) gives one row per
value: the rollout always runs on one torch thread, the PPO update on that many. ``--step eager
compiled aot`` gives one row per env step kind (``TrainConfig.compile_step``: the env's per-step
tensor math eager, through ``torch.compile`` (:mod:`eadex.step_math`; it compiles in the warm-up
iteration, which is not counted) or through AOTInductor (:mod:`eadex.step_aot`; compiled when the
trainer builds its envs, or loaded from the disk cache, before any timing)).

For ``mujoco_warp`` the ``device`` column names the Warp device (``cpu`` here, ``cuda:0 (<GPU>)``
on a GPU) and raw = ``mujoco_warp.step`` × substeps on all worlds (see ``throughput.py``).

Writes ``train_speed.csv`` and ``train_speed.md`` under ``--out`` (default ``results/train_speed``).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common as C  # noqa: E402
import _raw as R  # noqa: E402
import throughput as T  # noqa: E402

COLUMNS = (
    "backend",
    "device",
    "num_envs",
    "update_threads",
    "step",
    "workers",
    "ppo_steps_per_s",
    "raw_steps_per_s",
    "ppo_over_raw",
    "ratio_ci_low",
    "ratio_ci_high",
    "iterations",
    "error",
)


def measure(
    backend: str,
    num_envs: int,
    hand: str,
    obj: str,
    demo_kind: str,
    iterations: int,
    update_threads: int = 1,
    step: str = "eager",
    sim_workers: int = 0,
) -> dict[str, Any]:
    """PPO and raw steps/s of one configuration in this process (module docstring)."""
    from eadex.stats import t_interval
    from eadex.train import TrainConfig, Trainer, default_annealing

    demo = C.load_demo(hand, obj, demo_kind)
    with tempfile.TemporaryDirectory() as tmp:
        demo_path = Path(tmp) / "demo.npz"
        demo.save(demo_path)
        cfg = TrainConfig(hand=hand, object=obj, backend=backend, num_envs=num_envs, iterations=iterations, seed=0)
        ann = default_annealing(cfg.task.rewards)
        cfg = replace(
            cfg,
            demo_path=str(demo_path),
            annealing=ann,
            update_threads=update_threads,
            compile_step=C.STEP_KINDS[step],
            sim_workers=sim_workers,
        )
        with C.quiet_stdout():
            tr = Trainer(cfg, Path(tmp) / "run")
        try:
            device = T.device_of(tr.env.sim)
            workers = len(getattr(tr.env.sim, "worker_pids", ())) or 1
            per_iter = tr.train_cfg["num_steps_per_env"] * num_envs
            wall = dt = 0.0
            n = counted = 0
            ratios = []  # per counted iteration: its PPO steps/s ÷ the raw steps/s timed right after it
            with C.quiet_stdout():
                tr.train_iteration()  # warm-up (and compilation), not counted
                for _ in range(max(1, iterations - 1)):
                    it_wall = per_iter / tr.train_iteration()["fps"]  # fps = its env steps / its wall time
                    wall, counted = wall + it_wall, counted + 1
                    # raw right after each iteration, for half its time, from the states the run is in
                    # (MuJoCo: copies of its MjData): both see the same machine load and contacts
                    sim = tr.env.sim
                    saved = sim.get_state() if R.steps_own_objects(sim) else None
                    raw = R.raw_steppers(sim, tr.env.spec.substeps, threaded=False)["raw"]
                    t, k, _ = T.timed(raw, max(0.2, it_wall / 2), warmup=0)
                    if saved is not None:  # raw stepped the backend's own clients / worlds: put them back
                        sim.set_state(saved)
                    dt, n = dt + t, n + k
                    ratios.append((per_iter / it_wall) / (num_envs * k / t))
        finally:
            tr.close()
    steps = per_iter * counted
    ppo = steps / wall
    raw_sps = num_envs * n / dt
    lo, hi = t_interval(ratios)[1:] if len(ratios) > 1 else (None, None)  # one iteration: no interval
    return {
        "backend": backend,
        "device": device,
        "num_envs": num_envs,
        "update_threads": update_threads,
        "step": step,
        "workers": workers,
        "ppo_steps_per_s": ppo,
        "raw_steps_per_s": raw_sps,
        "ppo_over_raw": ppo / raw_sps,
        "ratio_ci_low": lo,
        "ratio_ci_high": hi,
        "iterations": counted,
    }


def run_child(
    args: argparse.Namespace, backend: str, n: int, threads: int = 1, step: str = "eager", sim_workers: int = 0
) -> dict[str, Any]:
    """:func:`measure` in a fresh child process; a crash or timeout becomes the row's error."""
    job = {"backend": backend, "num_envs": n, "hand": args.hand, "obj": args.object, "update_threads": threads}
    job.update(step=step, sim_workers=sim_workers)
    job.update(demo_kind=args.demo or C.default_demo_kind(), iterations=args.iterations)
    return C.run_worker(__file__, job, args.timeout)


def main(argv: list[str] | None = None) -> int:
    """Parse arguments, measure every configuration, print and write the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backends", nargs="+", default=["mujoco"])
    ap.add_argument("--envs", type=int, nargs="+", default=[16, 64])
    ap.add_argument("--hand", default="allegro")
    ap.add_argument("--object", default="box")
    ap.add_argument("--demo", choices=("builtin", "hold"), default=None, help="default: builtin when importable")
    ap.add_argument("--iterations", type=int, default=None, help="PPO iterations per row, the first not counted")
    ap.add_argument("--quick", action="store_true", help="4 iterations per row")
    ap.add_argument(
        "--update-threads", type=int, nargs="+", default=[1], help="PPO-update torch threads per row (0: every core)"
    )
    ap.add_argument(
        "--step", nargs="+", choices=tuple(C.STEP_KINDS), default=["eager"], help="env step kinds, a row each"
    )
    ap.add_argument(
        "--sim-workers",
        type=int,
        nargs="+",
        default=[0],
        help="processes the backend's envs are split over, a row each (0: eadex.backends.auto_workers)",
    )
    ap.add_argument("--timeout", type=float, default=900.0)
    ap.add_argument("--json", action="store_true", help="print one JSON object per row")
    ap.add_argument("--out", type=Path, default=Path("results/train_speed"))
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        job = json.loads(args.worker)
        print(json.dumps(measure(**job)))
        return 0
    explicit_its = args.iterations is not None
    if args.iterations is None:
        args.iterations = 4 if args.quick else 11
    if args.iterations < 2:
        ap.error("--iterations must be >= 2 (the first is warm-up)")
    t0 = time.time()
    rows = []
    for backend in args.backends:
        grid = [
            (n, t, k, w) for n in args.envs for t in args.update_threads for k in args.step for w in args.sim_workers
        ]
        for n, threads, step, workers in grid:
            row = run_child(args, backend, n, threads, step, workers)
            rows.append(row)
            if args.json:
                print(json.dumps(row), flush=True)
            else:
                print(
                    f"{backend:11s} {n:4d} envs on {row.get('device', '?')} in {row.get('workers', '?')} process(es), "
                    f"update threads {threads}, {step}: "
                    f"PPO {C.fmt(row.get('ppo_steps_per_s'), 0):>7s} steps/s, "
                    f"raw {C.fmt(row.get('raw_steps_per_s'), 0):>7s} steps/s, "
                    f"PPO/raw {C.fmt(row.get('ppo_over_raw'), 2)} "
                    f"[{C.fmt(row.get('ratio_ci_low'), 2)}–{C.fmt(row.get('ratio_ci_high'), 2)}]"
                    + (f"  ERROR {row['error']}" if row.get("error") else ""),
                    flush=True,
                )
    args.out.mkdir(parents=True, exist_ok=True)
    C.write_csv(args.out / "train_speed.csv", rows, COLUMNS)
    md = [
        "# PPO speed vs the raw engine\n\n",
        f"Scene {args.hand} × {args.object}, `eadex train`'s PPO settings, {args.iterations} iterations "
        "per row (first not counted); raw = serial engine steps on the same scene in the same process, "
        "timed after each counted iteration. PPO/raw = all counted env steps ÷ their wall time, over the "
        "raw steps/s; the interval is the 95 % Student-t interval of the per-iteration ratios (each "
        "iteration's PPO steps/s over the raw steps/s timed right after it).\n\n",
        C.info_block(T.machine_info()),
        C.markdown_table(
            rows,
            list(COLUMNS[:-1]),
            [
                "backend",
                "device",
                "envs",
                "update threads",
                "env step",
                "sim workers",
                "PPO steps/s",
                "raw steps/s",
                "PPO/raw",
                "per-iteration 95 % low",
                "high",
                "its",
            ],
        ),
        f"\nWall time {time.time() - t0:.0f} s. Reproduce: `python benchmarks/train_speed.py"
        f"{' --quick' if args.quick else ''}"
        f"{f' --iterations {args.iterations}' if explicit_its else ''}"
        f"{'' if args.backends == ['mujoco'] else ' --backends ' + ' '.join(args.backends)}"
        f"{'' if args.envs == [16, 64] else ' --envs ' + ' '.join(map(str, args.envs))}"
        f"{'' if args.sim_workers == [0] else ' --sim-workers ' + ' '.join(map(str, args.sim_workers))}"
        f"{'' if args.out == Path('results/train_speed') else ' --out ' + str(args.out)}"
        f"{'' if args.update_threads == [1] else ' --update-threads ' + ' '.join(map(str, args.update_threads))}"
        f"{'' if args.step == ['eager'] else ' --step ' + ' '.join(args.step)}`.\n",
    ]
    C.atomic_write_text(args.out / "train_speed.md", "".join(md))
    return 0 if not any(r.get("error") for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
