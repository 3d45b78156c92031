"""Success rate vs wall-clock and vs env steps, with and without demonstration annealing.

The issue-7 benchmark: one task (default Allegro + box, built-in demo, MuJoCo), the same seed set
for both settings, a wall-clock budget per run. Runs of the two settings go in parallel processes
(one per core). Every ``--eval-every`` iterations the deterministic policy is evaluated on
``--eval-episodes`` episodes; the stochastic training success is logged every iteration too.

    python benchmarks/train_curve.py --minutes 30 --seeds 0 1     # the full benchmark
    python benchmarks/train_curve.py --quick                       # 2 runs × ~3 min

Writes ``OUT/curve.csv``, ``OUT/curve.png`` and ``OUT/summary.md``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import multiprocessing as mp
import time
from dataclasses import replace
from pathlib import Path
from typing import Any


def evaluate_point(env: Any, act: Any, episodes: int, seed: int) -> dict[str, Any]:
    """One evaluation point: ``env`` re-seeded with ``seed`` first (``EaDexEnv.reset(seed=...)``),
    then ``episodes`` episodes of ``act`` (``eadex.evaluate.rollout_episodes``, whose reset draws the
    set-ups from the re-seeded generator). Every point of both arms thus starts from the same seeded
    state and rolls out on the same set-ups, whatever earlier episodes (early terminations
    auto-reset envs and draw from the generator) consumed."""
    from eadex.evaluate import rollout_episodes

    env.reset(seed=seed)
    return rollout_episodes(env, act, episodes)


def run_one(args: dict[str, Any]) -> list[dict[str, Any]]:
    """Train one (setting, seed) within the time budget; return its curve rows."""
    import torch

    from eadex.train import TrainConfig, Trainer

    torch.set_num_threads(1)
    cfg = TrainConfig(
        hand=args["hand"],
        object=args["object"],
        backend=args["backend"],
        num_envs=args["num_envs"],
        iterations=10**6,
        seed=args["seed"],
        checkpoint_every=10**6,
    )
    cfg = replace(cfg, task=replace(cfg.task, finger_action=args["finger_action"]))
    if not args["anneal"]:
        cfg = replace(cfg, annealing=replace(cfg.resolved_annealing(), enabled=False))
    run_dir = Path(args["out"]) / f"{'anneal' if args['anneal'] else 'fixed'}-s{args['seed']}"
    tr = Trainer(cfg, run_dir)
    # evaluation runs on its own envs so that it never disturbs the training episodes; it is re-seeded
    # at every point (evaluate_point), so both arms of a seed are scored on the same set-ups throughout
    eval_seed = 10_000 + cfg.seed
    eval_env = cfg.make_env(num_envs=min(8, args["eval_episodes"]), seed=eval_seed, task=cfg.eval_task())
    rows: list[dict[str, Any]] = []
    budget = args["minutes"] * 60.0
    start = time.time()
    eval_time = 0.0
    while time.time() - start - eval_time < budget:
        m = tr.train_iteration()  # no checkpoint per iteration (one at the end)
        row = {
            "setting": "anneal" if args["anneal"] else "fixed",
            "seed": args["seed"],
            "epoch": int(m["epoch"]),
            "env_steps": int(m["env_steps"]),
            "wall_time_s": round(m["wall_time"], 2),
            "train_success": None if math.isnan(m["success_rate_recent"]) else m["success_rate_recent"],
            "w_imi": m["w_imi"],
            "w_bc": m["w_bc"],
            "reward_con": m["reward_con"],
            "eval_success": None,
        }
        if (m["epoch"] + 1) % args["eval_every"] == 0:
            t0 = time.time()
            res = evaluate_point(eval_env, tr.policy(), args["eval_episodes"], eval_seed)
            row["eval_success"] = res["success_rate"]
            eval_time += time.time() - t0
        rows.append(row)
        print(json.dumps(row), flush=True)
    tr.save()  # checkpoints/ckpt_NNNNNN.pt (the newest is what ``eadex eval`` loads)
    tr.close()
    eval_env.close()
    return rows


def _plot(rows: list[dict[str, Any]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(12, 4))
    for setting in ("anneal", "fixed"):
        for seed in sorted({r["seed"] for r in rows}):
            rs = [r for r in rows if r["setting"] == setting and r["seed"] == seed and r["eval_success"] is not None]
            if not rs:
                continue
            lab = f"{setting} s{seed}"
            ax[0].plot([r["wall_time_s"] / 60 for r in rs], [r["eval_success"] for r in rs], marker="o", label=lab)
            ax[1].plot([r["env_steps"] for r in rs], [r["eval_success"] for r in rs], marker="o", label=lab)
    ax[0].set_xlabel("training wall-clock (min)")
    ax[1].set_xlabel("env steps")
    for a in ax:
        a.set_ylabel("success rate (deterministic eval)")
        a.set_ylim(-0.05, 1.05)
        a.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def main() -> None:
    """CLI entry."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--hand", default="allegro")
    p.add_argument("--object", default="box")
    p.add_argument("--backend", default="mujoco")
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--minutes", type=float, default=30.0, help="training wall-clock budget per run")
    p.add_argument("--eval-every", type=int, default=10)
    p.add_argument("--eval-episodes", type=int, default=16)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--finger-action", default="residual", choices=["residual", "absolute"])
    p.add_argument("--out", default="results/train_curve")
    p.add_argument("--quick", action="store_true", help="3 minutes per run, eval every 5 iterations")
    a = p.parse_args()
    if a.quick:
        a.minutes, a.eval_every, a.eval_episodes = 3.0, 5, 8
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [
        {
            "hand": a.hand,
            "object": a.object,
            "backend": a.backend,
            "num_envs": a.num_envs,
            "seed": s,
            "anneal": anneal,
            "minutes": a.minutes,
            "eval_every": a.eval_every,
            "eval_episodes": a.eval_episodes,
            "out": str(out),
            "finger_action": a.finger_action,
        }
        for s in a.seeds
        for anneal in (True, False)
    ]
    with mp.get_context("spawn").Pool(a.workers) as pool:
        rows = [r for rs in pool.map(run_one, jobs) for r in rs]
    with open(out / "curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    _plot(rows, out / "curve.png")
    lines = [
        f"# Training curve: {a.hand} × {a.object} on {a.backend}, {a.num_envs} envs, {a.minutes} min per run, "
        f"{a.finger_action} finger actions",
        "",
        "| setting | seed | iterations | env steps | best eval | final eval | final w_imi | final w_bc |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for setting in ("anneal", "fixed"):
        for s in a.seeds:
            rs = [r for r in rows if r["setting"] == setting and r["seed"] == s]
            ev = [r["eval_success"] for r in rs if r["eval_success"] is not None]
            last = rs[-1]
            lines.append(
                f"| {setting} | {s} | {last['epoch'] + 1} | {last['env_steps']} | "
                f"{max(ev) if ev else float('nan'):.2f} | {ev[-1] if ev else float('nan'):.2f} | "
                f"{last['w_imi']:.3f} | {last['w_bc']:.3f} |"
            )
    lines += ["", "![success vs wall-clock and env steps](curve.png)", ""]
    (out / "summary.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
