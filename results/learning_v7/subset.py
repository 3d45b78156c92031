"""The protocol's subset analysis: annealing − fixed, paired by task × seed, on the 5 tasks whose
replay baseline is 0% (chosen in PROTOCOL.md from results/baselines/ before any run), and the
pooled success of each arm there with a Wilson interval over all their episodes; then v7 − v6 per
arm, paired by task × seed::

    python results/learning_v7/subset.py
"""

from __future__ import annotations

import csv
from pathlib import Path

from eadex.stats import paired_bootstrap, wilson

HERE = Path(__file__).resolve().parent
SUBSET = {
    ("allegro", "mixer"),
    ("allegro", "waffleiron"),
    ("inspire", "mixer"),
    ("xhand", "mixer"),
    ("xhand", "waffleiron"),
}


def arms(folder: Path, subset: set[tuple[str, str]], subset_name: str) -> None:
    """Anneal − fixed (paired bootstrap) and each arm's pooled success (Wilson) of the grid in ``folder``,
    on all tasks and on ``subset`` (hand, object); one line each. Also used by later grids' scripts."""
    rows = [r for r in csv.DictReader(open(folder / "grid.csv")) if r["status"] == "ok" and r["suite"] == "lowcost"]
    runs = {(r["hand"], r["object"], int(r["seed"]), r["mode"]): r for r in rows}
    pairs = sorted({k[:3] for k in runs if (*k[:3], "anneal") in runs and (*k[:3], "fixed") in runs})
    for name, keep in (("all 9 tasks", lambda k: True), (subset_name, lambda k: k[:2] in subset)):
        sel = [k for k in pairs if keep(k)]
        a = [float(runs[(*k, "anneal")]["success_rate"]) for k in sel]
        f = [float(runs[(*k, "fixed")]["success_rate"]) for k in sel]
        d = paired_bootstrap(a, f)
        diff = f"{100 * d['mean_diff']:+.1f} [{100 * d['ci_low']:+.1f}, {100 * d['ci_high']:+.1f}] pp"
        line = f"{name}: {len(sel)} pairs; anneal − fixed {diff}"
        for mode, xs in (("anneal", a), ("fixed", f)):
            eps = sum(int(runs[(*k, mode)]["episodes"]) for k in sel)
            wins = round(sum(x * int(runs[(*k, mode)]["episodes"]) for x, k in zip(xs, sel)))
            lo, hi = wilson(wins, eps)
            line += f"; {mode} {100 * wins / eps:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}] ({eps} episodes)"
        print(line)


def main() -> None:
    arms(HERE, SUBSET, "the 5 tasks with a 0% replay")


def versus_v6() -> None:
    """v7 − v6 per arm, paired by task × seed (seeds 0–2; the demos differ, so compare_grids.py,
    which pairs runs of the same spec, finds no pairs)."""

    def ok(folder: Path) -> dict[tuple[str, str, int, str], float]:
        rows = csv.DictReader(open(folder / "grid.csv"))
        return {
            (r["hand"], r["object"], int(r["seed"]), r["mode"]): float(r["success_rate"])
            for r in rows
            if r["status"] == "ok" and r["suite"] == "lowcost"
        }

    v6, v7 = ok(HERE.parent / "learning_v6"), ok(HERE)
    for mode in ("anneal", "fixed"):
        keys = sorted(k for k in v7 if k[3] == mode and k in v6)
        d = paired_bootstrap([v7[k] for k in keys], [v6[k] for k in keys])
        mean7, mean6 = (100 * sum(v[k] for k in keys) / len(keys) for v in (v7, v6))
        print(
            f"v7 − v6, {mode}: {len(keys)} pairs; v6 {mean6:.1f}% → v7 {mean7:.1f}%; "
            f"{100 * d['mean_diff']:+.1f} [{100 * d['ci_low']:+.1f}, {100 * d['ci_high']:+.1f}] pp"
        )


if __name__ == "__main__":
    main()
    versus_v6()
