"""How much a grid's results owe to exploration noise: every finished run's policy evaluated with
its mean action (the protocol, already in the grid's results) and sampled from its Gaussian.

PPO trains a stochastic policy; the evaluation protocol (``eadex.evaluate``) scores its mean
action. Where the two differ a lot, the training-time success (``success_rate_recent``) says
little about the reported one. This diagnostic re-evaluates each run of a grid folder
(``benchmarks/grid.py --out DIR``) that still has its run folder (``DIR/runs/<key>``) with
``eadex.evaluate.evaluate_run(..., stochastic=True)`` under the grid's evaluation (same checkpoint,
episodes, evaluation seed and number of eval envs, so the same set-ups), and tabulates per task
and mode: deterministic (from ``DIR/results``), stochastic, and the training-time success, each
pooled over the seeds with a Wilson 95 % interval. It is a diagnostic: it changes no reported
result and is labelled post hoc where an experiment's protocol did not plan it::

    python benchmarks/eval_noise.py --grid results/learning_v5 --workers 2

Per-run results are cached as ``DIR/stochastic/<key>.json`` (atomic) with what they were computed
from (``source``: the result's spec, episodes, evaluation seed, eval envs and the checkpoint's path,
size and mtime); a cached one is reused only while all of these still match the run's result (a
grid rerun of a key, or a cache file without ``source``, is evaluated again); the table goes to
``DIR/stochastic.md`` and ``DIR/stochastic.csv``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, NamedTuple

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common as C  # noqa: E402
import _grid_format as F  # noqa: E402
import _grid_results as R  # noqa: E402
import _grid_stats as S  # noqa: E402

COLUMNS = ("hand", "object", "mode", "runs", "episodes", "deterministic", "stochastic", "train_recent")


class Job(NamedTuple):
    """One run's stochastic evaluation: its run folder and key, the grid's episodes, evaluation seed
    and eval envs (None: ``eval_envs(episodes)``, as the grid), and the checkpoint (None: the newest
    valid one)."""

    run: str
    key: str
    episodes: int
    seed: int
    num_envs: int | None = None
    checkpoint: str | None = None


def _evaluate(job: tuple[Any, ...]) -> tuple[str, dict[str, Any]]:
    """One run's stochastic evaluation (in a worker process), on the grid's set-ups."""
    import torch

    from eadex.evaluate import evaluate_run

    torch.set_num_threads(1)
    j = Job(*job)
    n_envs = R.eval_envs(j.episodes) if j.num_envs is None else int(j.num_envs)
    res = evaluate_run(
        j.run, episodes=j.episodes, num_envs=n_envs, seed=j.seed, checkpoint=j.checkpoint, stochastic=True
    )
    res["eval_envs"] = n_envs
    return j.key, res


def _checkpoint(run: Path, r: dict[str, Any]) -> Path | None:
    """The checkpoint the grid evaluated (the result's ``eval.checkpoint`` in the run folder), else
    the one ``evaluate_run`` would pick, the newest that verifies (``CheckpointStore.newest_valid``);
    None when there is none."""
    from eadex.checkpoints import CheckpointStore

    name = r["eval"].get("checkpoint")
    if name and (run / "checkpoints" / str(name)).is_file():
        return run / "checkpoints" / str(name)
    return CheckpointStore(run / "checkpoints").newest_valid().path


def source(grid: Path, r: dict[str, Any]) -> dict[str, Any]:
    """What a run's stochastic evaluation is computed from (stored as the cache's ``source``): the
    result's spec, episodes, evaluation seed and eval envs (the recorded ``eval.eval_envs``, else the
    grid's ``eval_envs(episodes)``), and the checkpoint (path in the grid folder, size, mtime)."""
    n = int(r["eval"]["episodes"])
    ckpt = _checkpoint(grid / "runs" / r["key"], r)
    st = ckpt.stat() if ckpt is not None else None
    return C.jsonable(
        {
            "spec": r["spec"],
            "episodes": n,
            "eval_seed": int(r["spec"].get("eval_seed", R.EVAL_SEED)),
            "eval_envs": int(r["eval"].get("eval_envs") or R.eval_envs(n)),
            "checkpoint": None
            if ckpt is None or st is None
            else {"path": ckpt.relative_to(grid).as_posix(), "size": st.st_size, "mtime_ns": st.st_mtime_ns},
        }
    )


def is_fresh(path: Path, src: dict[str, Any]) -> bool:
    """Whether the cached evaluation at ``path`` was computed from ``src`` (a missing, unreadable or
    older file without ``source`` is stale)."""
    try:
        cached = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(cached, dict) and cached.get("source") == src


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
    sources = {k: source(args.grid, r) for k, r in runs.items()}
    jobs = [
        Job(
            str(args.grid / "runs" / k),
            k,
            src["episodes"],
            src["eval_seed"],
            src["eval_envs"],
            None if src["checkpoint"] is None else str(args.grid / src["checkpoint"]["path"]),
        )
        for k, src in sources.items()
        if not is_fresh(cache / f"{k}.json", src)  # none yet, or made from another result/checkpoint
    ]
    print(f"{len(runs)} finished runs with a run folder, {len(jobs)} to evaluate -> {cache}", flush=True)
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool:
        for key, res in pool.map(_evaluate, jobs):
            C.write_json(cache / f"{key}.json", {**res, "source": sources[key]})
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
        "grid's evaluation (same checkpoint, episodes, evaluation seed and eval envs) with its mean action "
        "(deterministic, the protocol's number) and with actions sampled from its Gaussian (stochastic, as "
        "during training; torch seeded by the evaluation seed). Success % pooled over the runs' episodes with "
        "Wilson 95% intervals; `train recent` = the mean over runs of the training-time success of the last episodes "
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
