"""v11's analysis (PROTOCOL.md): annealing against fixed weights at 900 iterations on 4 tasks, paired by task x seed;
each arm's pooled success with a Wilson interval next to the replay and zero-action baselines; the mechanism (anneal
events, final w_imi, and whether the contact reward rises with training success); v10 (300 iterations) against v11
on the same runs, descriptive::

    python results/learning_v11/compare.py                        # from the committed CSVs
    python results/learning_v11/compare.py --runs <grid>/runs     # first rebuild mechanism.csv from the run folders

``mechanism.csv`` holds, per run, the mean contact reward and training success over its first and its last 10% of
epochs (from each run's ``metrics.jsonl``, which is not committed: 900 lines per run), the epoch of its first
anneal, and the fraction of its epochs after the critic warm-up at the adaptive learning rate's 1e-5 floor (not in
the protocol: added, descriptive, after seed 1's metrics showed it).
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
from pathlib import Path
from statistics import mean
from typing import Any

HERE = Path(__file__).resolve().parent
V10 = HERE.parent / "learning_v10"
_spec = importlib.util.spec_from_file_location("v10_compare", V10 / "compare.py")
assert _spec is not None and _spec.loader is not None
_v10 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_v10)  # its helpers and v9's runs() and pooled() (as _v10._v9)
_v9 = _v10._v9
Key = tuple[str, str, int]
#: the protocol's 4 tasks
TASKS = {("allegro", "box"), ("xhand", "box"), ("inspire", "mixer"), ("xhand", "mixer")}
MECHANISM = HERE / "mechanism.csv"
FIELDS = (
    "key", "epochs", "tau_k", "con_first", "con_last", "succ_first", "succ_last", "first_anneal_epoch", "w_imi_last",
    "lr_floor_frac",
)  # fmt: skip


def tenth(rows: list[dict[str, Any]], field: str, last: bool) -> float:
    """Mean of ``field`` over the first (or last) 10% of a run's epochs; a missing value counts as 0."""
    n = max(1, len(rows) // 10)
    part = rows[-n:] if last else rows[:n]
    return mean(float(r.get(field) or 0.0) for r in part)


def lr_floor(rows: list[dict[str, Any]]) -> float:
    """The fraction of a run's epochs after the critic warm-up whose learning rate sits at rsl-rl's 1e-5 floor of
    the adaptive schedule (within 10%)."""
    after = [float(r["learning_rate"]) for r in rows if not r.get("critic_warmup")]
    return sum(lr <= 1.1e-5 for lr in after) / max(1, len(after))


def rebuild_mechanism(run_dirs: Path) -> None:
    """``mechanism.csv`` from each run's ``metrics.jsonl`` under ``run_dirs``."""
    out = []
    for d in sorted(p for p in run_dirs.iterdir() if (p / "metrics.jsonl").is_file()):
        rows = [json.loads(ln) for ln in (d / "metrics.jsonl").read_text().splitlines() if ln.strip()]
        anneals = [r["epoch"] for r in rows if r.get("annealed")]
        result = HERE / "results" / f"{d.name}.json"
        train = json.loads(result.read_text())["train"] if result.is_file() else {}
        tau = train["annealing"]["tau_k"] if train.get("annealing", {}).get("enabled") else ""
        out.append({
            "key": d.name,
            "epochs": len(rows),
            "tau_k": tau if tau == "" else f"{tau:.4f}",
            "con_first": f"{tenth(rows, 'reward_con', False):.4f}",
            "con_last": f"{tenth(rows, 'reward_con', True):.4f}",
            "succ_first": f"{tenth(rows, 'success_rate_recent', False):.4f}",
            "succ_last": f"{tenth(rows, 'success_rate_recent', True):.4f}",
            "first_anneal_epoch": anneals[0] if anneals else "",
            "w_imi_last": f"{float(rows[-1]['w_imi']):.4f}",
            "lr_floor_frac": f"{lr_floor(rows):.3f}",
        })  # fmt: skip
    with open(MECHANISM, "w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        w.writerows(out)


def mechanism(an: dict[Key, dict[str, str]], keys: list[Key]) -> None:
    _v10.anneal_events(an, keys)
    if not MECHANISM.is_file():
        print("mechanism.csv: not built (--runs)")
        return
    print("contact reward and training success, first -> last 10% of epochs (annealing runs: tau_k, first anneal):")
    for r in csv.DictReader(open(MECHANISM)):
        print(
            f"  {r['key']:34s} r_con {float(r['con_first']):.3f} -> {float(r['con_last']):.3f}, "
            f"train success {float(r['succ_first']):.2f} -> {float(r['succ_last']):.2f}, "
            f"lr at the 1e-5 floor {100 * float(r['lr_floor_frac']):.0f}% of the epochs after warm-up"
            + (f", tau_k {float(r['tau_k']):.3f}" if r["tau_k"] else "")
            + (f" (first anneal {r['first_anneal_epoch']})" if r["first_anneal_epoch"] else "")
        )


def against_v10(arms: dict[str, dict[Key, dict[str, str]]], keys: list[Key]) -> None:
    """The same task x seed x arm at 300 (v10) and at 900 iterations (v11), success %."""
    print("v10 (300 iterations) -> v11 (900), success % per run:")
    for name, mode in (("annealing", "anneal"), ("fixed 0.25", "fixed")):
        old = _v9.runs(V10, mode)
        cells = [
            f"{k[0]}/{k[1]} s{k[2]} {100 * float(old[k]['success_rate']):.0f}->"
            f"{100 * float(arms[name][k]['success_rate']):.0f}"
            for k in keys
            if k in old
        ]
        print(f"  {name}: " + ", ".join(cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=None, help="the grid's run folders: rebuild mechanism.csv first")
    args = ap.parse_args()
    if args.runs is not None:
        rebuild_mechanism(args.runs)
    arms = {"annealing": _v9.runs(HERE, "anneal"), "fixed 0.25": _v9.runs(HERE, "fixed")}
    keys = _v10.whole_rounds(arms, TASKS)
    seeds = sorted({k[2] for k in keys})
    print("finished runs: " + ", ".join(f"{n} {len(a)}" for n, a in arms.items()) + f"; whole seed rounds: {seeds}")
    if not keys:
        return
    base = _v10.baselines(HERE)
    replay, zero = base.get("replay", {}), base.get("zero", {})
    print(f"replay baseline {_v9.pooled(replay, sorted(replay))}; zero action {_v9.pooled(zero, sorted(zero))}")
    for name, arm in arms.items():
        print(f"{name}: {_v9.pooled(arm, keys)}")
    an, fx = arms["annealing"], arms["fixed 0.25"]
    _v10.diff(an, fx, keys, "primary: annealing - fixed 0.25")
    _v10.per_task((("anneal", an), ("fixed", fx)), keys, replay, zero, "annealing / fixed 0.25")
    mechanism(an, keys)
    against_v10(arms, keys)
    _v10.cpu_minutes(arms, keys)


if __name__ == "__main__":
    main()
