"""How much a grid's results owe to exploration noise: every finished run's policy evaluated with
its mean action (the protocol, already in the grid's results) and sampled from its Gaussian.

PPO trains a stochastic policy; the evaluation protocol (``eadex.evaluate``) scores its mean
action. Where the two differ a lot, the training-time success (``success_rate_recent``) says
little about the reported one. This diagnostic re-evaluates each run of a grid folder
(``benchmarks/grid.py --out DIR``) that still has its run folder (``DIR/runs/<key>``) with
``eadex.evaluate.evaluate_run(..., stochastic=True)`` under the same episodes and evaluation seed
as the grid, and tabulates per task and mode: deterministic (from ``DIR/results``), stochastic,
and the training-time success, each pooled over the seeds with a Wilson 95 % interval. It is a
diagnostic: it changes no reported result and is labelled post hoc where an experiment's
protocol did not plan it::

    python benchmarks/eval_noise.py --grid results/learning_v5 --workers 2

Per-run results are cached as ``DIR/stochastic/<key>.json`` (atomic; finished ones are skipped when
run again); the table goes to ``DIR/stochastic.md`` and ``DIR/stochastic.csv``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common as C  # noqa: E402
import _grid_format as F  # noqa: E402
import _grid_results as R  # noqa: E402
import _grid_stats as S  # noqa: E402

COLUMNS = ("hand", "object", "mode", "runs", "episodes", "deterministic", "stochastic", "train_recent")


def _evaluate(job: tuple[str, str, int, int]) -> tuple[str, dict[str, Any]]:
    """One run's stochastic evaluation (in a worker process)."""
    import torch

    from eadex.evaluate import evaluate_run

    torch.set_num_threads(1)
    run, key, episodes, seed = job
    return key, evaluate_run(run, episodes=episodes, seed=seed, stochastic=True)


def main(argv: list[str] | None = None) -> int:
    """Evaluate every finished run of ``--grid`` stochastically; print and write the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=Path, required=True, help="a benchmarks/grid.py output folder")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    t0 = time.time()
    cache = args.grid / "stochastic"
    cache.mkdir(exist_ok=True)
    runs = {k: r for k, r in R.run_results(args.grid).items() if S.is_ok(r) and (args.grid / "runs" / k).is_dir()}
    jobs = [
        (str(args.grid / "runs" / k), k, int(r["eval"]["episodes"]), int(r["spec"].get("eval_seed", 12345)))
        for k, r in runs.items()
        if not (cache / f"{k}.json").is_file()
    ]
    print(f"{len(runs)} finished runs with a run folder, {len(jobs)} to evaluate -> {cache}", flush=True)
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        for key, res in pool.map(_evaluate, jobs):
            C.write_json(cache / f"{key}.json", res)
            print(f"{key}: stochastic {res['success_rate'] * 100:.0f}%", flush=True)
    rows = []
    for ((_, _, hand, obj), mode), group in sorted(S.by_task_mode(list(runs.values())).items()):
        # the sampled evaluations as results of the same runs, so the grid's pooling applies to both
        noisy = [{**r, "eval": json.loads((cache / f"{r['key']}.json").read_text())} for r in group]
        det, sto = S.pooled(group), S.pooled(noisy)
        recent = [r["train"]["success_rate_recent"] for r in group if r["train"].get("success_rate_recent") is not None]
        rows.append(
            {
                "hand": hand,
                "object": obj,
                "mode": mode,
                "runs": det["runs"],
                "episodes": det["n"],
                "deterministic": F.pct_ci(det),
                "stochastic": F.pct_ci(sto),
                "train_recent": f"{100 * sum(recent) / len(recent):.1f}" if recent else "–",
            }
        )
    C.write_csv(args.grid / "stochastic.csv", rows, COLUMNS)
    headers = ["hand", "object", "mode", "runs", "episodes", "deterministic %", "stochastic %", "train recent %"]
    table = C.markdown_table(rows, list(COLUMNS), headers)
    md = [
        f"# Mean action vs sampled actions: `{args.grid}`\n\n",
        "A diagnostic (it changes no reported result): each finished run's last policy evaluated under the "
        "grid's evaluation (same episodes and evaluation seed) with its mean action (deterministic, the "
        "protocol's number) and with actions sampled from its Gaussian (stochastic, as during training; "
        "torch seeded by the evaluation seed). Success % pooled over the runs' episodes with Wilson 95% "
        "intervals; `train recent` = the mean over runs of the training-time success of the last episodes "
        "(stochastic policy, training set-ups).\n\n",
        C.info_block(C.machine_info()),
        table,
        f"\nWall time {time.time() - t0:.0f} s. Reproduce: `python benchmarks/eval_noise.py --grid {args.grid}`.\n",
    ]
    C.atomic_write_text(args.grid / "stochastic.md", "".join(md))
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
