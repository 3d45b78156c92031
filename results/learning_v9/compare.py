"""v9's analysis (PROTOCOL.md): the runs without demonstration reward terms (w_imi = w_bc = 0, fixed)
against v8's fixed (0.25) and annealing runs, paired by task × seed, on all 9 tasks and on v8's 6 tasks
with a replay <= 2%; each arm's pooled success with a Wilson interval; then the reproduction check
(two of v8's fixed runs re-run from v9's commit) and the replay baselines::

    python results/learning_v9/compare.py
"""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

from eadex.stats import paired_bootstrap, wilson

HERE = Path(__file__).resolve().parent
V8 = HERE.parent / "learning_v8"
_spec = importlib.util.spec_from_file_location("v8_subset", V8 / "subset.py")
assert _spec is not None and _spec.loader is not None
_v8 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_v8)
SUBSET: set[tuple[str, str]] = _v8.SUBSET  # v8's 6 tasks with a replay <= 2%, chosen in its protocol
Key = tuple[str, str, int]


def runs(folder: Path, mode: str) -> dict[Key, dict[str, str]]:
    """The finished low-cost runs of ``mode`` in a grid folder, by (hand, object, seed)."""
    if not (folder / "grid.csv").is_file():
        return {}
    rows = csv.DictReader(open(folder / "grid.csv"))
    return {
        (r["hand"], r["object"], int(r["seed"])): r
        for r in rows
        if r["status"] == "ok" and r["suite"] == "lowcost" and r["mode"] == mode
    }


def pooled(arm: dict[Key, dict[str, str]], keys: list[Key]) -> str:
    eps = sum(int(arm[k]["episodes"]) for k in keys)
    wins = round(sum(float(arm[k]["success_rate"]) * int(arm[k]["episodes"]) for k in keys))
    lo, hi = wilson(wins, eps)
    return f"{100 * wins / eps:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}] ({eps} episodes)"


def compare(zero: dict[Key, dict[str, str]], other: dict[Key, dict[str, str]], name: str) -> None:
    """(w = 0) − ``other``, paired by task × seed, on all tasks and on the subset; one line each."""
    for label, keep in (
        ("all 9 tasks", lambda k: True),
        ("the 6 tasks with a replay <= 2%", lambda k: k[:2] in SUBSET),
    ):
        keys = sorted(k for k in zero if k in other and keep(k))
        if not keys:
            print(f"{label}: no pairs with {name}")
            continue
        d = paired_bootstrap(
            [float(zero[k]["success_rate"]) for k in keys], [float(other[k]["success_rate"]) for k in keys]
        )
        print(
            f"{label}: {len(keys)} pairs; (w = 0) − {name} {100 * d['mean_diff']:+.1f} "
            f"[{100 * d['ci_low']:+.1f}, {100 * d['ci_high']:+.1f}] pp; w = 0 {pooled(zero, keys)}; "
            f"{name} {pooled(other, keys)}"
        )


def per_task(
    zero: dict[Key, dict[str, str]], fixed: dict[Key, dict[str, str]], anneal: dict[Key, dict[str, str]]
) -> None:
    for task in sorted({k[:2] for k in zero}):
        seeds = sorted(k[2] for k in zero if k[:2] == task)
        cells = []
        for name, arm in (("w=0", zero), ("fixed", fixed), ("anneal", anneal)):
            cells.append(
                name
                + " "
                + "/".join(
                    f"{100 * float(arm[(*task, s)]['success_rate']):.0f}" if (*task, s) in arm else "–" for s in seeds
                )
            )
        print(f"  {task[0]} × {task[1]} (seeds {seeds}): " + ", ".join(cells))


def identical(new: dict, old: dict) -> tuple[bool, bool]:
    """Two result JSONs of the same run spec: (evaluation identical, final training metrics identical)."""
    where = {"run", "eval_s"}  # the run folder and the wall time differ by construction
    same_eval = {k: v for k, v in new["eval"].items() if k not in where} == {
        k: v for k, v in old["eval"].items() if k not in where
    }
    keys = ("env_steps", "success_rate_recent", "w_imi", "w_bc", "reward_con")
    return same_eval, all(new["train"].get(k) == old["train"].get(k) for k in keys)


def reproduction() -> None:
    """Two of v8's fixed runs re-run from v9's commit: evaluation and final training metrics, equal?"""
    for f in sorted(HERE.glob("repro*/results/*.json")):
        new, old = json.loads(f.read_text()), json.loads((V8 / "results" / f.name).read_text())
        same_eval, same_train = identical(new, old)
        print(
            f"reproduction {f.stem}: evaluation identical {same_eval}, final training metrics identical {same_train} "
            f"(v8 {old['eval']['success_rate']}, now {new['eval']['success_rate']})"
        )


def baselines() -> None:
    rows = (
        [r for r in csv.DictReader(open(HERE / "grid_baselines.csv"))]
        if (HERE / "grid_baselines.csv").is_file()
        else []
    )
    old = {(r["hand"], r["object"]): r["success_rate"] for r in csv.DictReader(open(V8 / "grid_baselines.csv"))}
    same = sum(old.get((r["hand"], r["object"])) == r["success_rate"] for r in rows)
    print(f"replay baselines: {same} of {len(rows)} equal v8's")


def main() -> None:
    zero, fixed, anneal = runs(HERE, "fixed"), runs(V8, "fixed"), runs(V8, "anneal")
    print(f"v9 runs (w = 0, fixed): {len(zero)}")
    compare(zero, fixed, "v8 fixed (w = 0.25)")
    compare(zero, anneal, "v8 annealing")
    per_task(zero, fixed, anneal)
    reproduction()
    baselines()


if __name__ == "__main__":
    main()
