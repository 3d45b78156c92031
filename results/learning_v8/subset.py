"""The protocol's subset analysis: annealing − fixed, paired by task × seed, on the 6 tasks whose
replay baseline is at most 2% (chosen in PROTOCOL.md from results/baselines/ before any run), and the
pooled success of each arm there with a Wilson interval over all their episodes; the mechanism check
(anneal events and final w_imi per arm, v7's beside them); then v8 − v7 per arm, paired by task × seed::

    python results/learning_v8/subset.py
"""

from __future__ import annotations

import csv
from pathlib import Path

import importlib.util

from eadex.stats import paired_bootstrap

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("v7_subset", HERE.parent / "learning_v7" / "subset.py")
assert _spec is not None and _spec.loader is not None
_v7 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_v7)
arms = _v7.arms  # v7's analysis of the two arms, on this grid's folder and subset
SUBSET = {
    ("allegro", "box"),
    ("allegro", "mixer"),
    ("allegro", "waffleiron"),
    ("inspire", "mixer"),
    ("xhand", "box"),
    ("xhand", "mixer"),
}


def main() -> None:
    arms(HERE, SUBSET, "the 6 tasks with a replay <= 2%")


def ok_runs(folder: Path) -> dict[tuple[str, str, int, str], dict[str, str]]:
    """The finished low-cost runs of a grid folder by (hand, object, seed, mode)."""
    rows = csv.DictReader(open(folder / "grid.csv"))
    return {
        (r["hand"], r["object"], int(r["seed"]), r["mode"]): r
        for r in rows
        if r["status"] == "ok" and r["suite"] == "lowcost"
    }


def mechanism() -> None:
    """Anneal events per run and the final w_imi, per arm, in v8 and (same task × seed) in v7."""
    v7, v8 = ok_runs(HERE.parent / "learning_v7"), ok_runs(HERE)
    for mode in ("anneal", "fixed"):
        keys = sorted(k for k in v8 if k[3] == mode and k in v7)
        for name, runs in (("v7", v7), ("v8", v8)):
            ev = [int(float(runs[k]["anneal_events"])) for k in keys]
            wi = [float(runs[k]["w_imi_final"]) for k in keys]
            print(
                f"{name} {mode}: {len(keys)} runs; anneal events per run mean {sum(ev) / max(len(ev), 1):.1f} "
                f"(min {min(ev, default=0)}, max {max(ev, default=0)}); final w_imi mean {sum(wi) / max(len(wi), 1):.3f}"
            )


def versus_v7() -> None:
    """v8 − v7 per arm, paired by task × seed (the demos differ, so compare_grids.py, which pairs
    runs of the same spec, finds no pairs)."""
    v7, v8 = ok_runs(HERE.parent / "learning_v7"), ok_runs(HERE)
    for mode in ("anneal", "fixed"):
        keys = sorted(k for k in v8 if k[3] == mode and k in v7)
        a, b = [float(v8[k]["success_rate"]) for k in keys], [float(v7[k]["success_rate"]) for k in keys]
        d = paired_bootstrap(a, b)
        print(
            f"v8 − v7, {mode}: {len(keys)} pairs; v7 {100 * sum(b) / len(b):.1f}% → v8 {100 * sum(a) / len(a):.1f}%; "
            f"{100 * d['mean_diff']:+.1f} [{100 * d['ci_low']:+.1f}, {100 * d['ci_high']:+.1f}] pp"
        )


if __name__ == "__main__":
    main()
    mechanism()
    versus_v7()
