"""The same grid run by two versions of the code: B − A, paired by task, seed and mode.

Two grid folders (``benchmarks/grid.py --out``) that ran the same specs (task, seed, mode, budget,
evaluation) with different code, e.g. a PPO default changed between them, are compared run by
run: a pair is the two ok results of one key whose specs and demo content are equal
(:func:`_grid_stats.pair_problems` with the mode held equal too). Per mode and task, the paired
mean difference B − A over the seeds, and per mode over all tasks (pairs = task × seed), with
the percentile bootstrap interval of :func:`eadex.stats.paired_bootstrap` — the statistics of the
grid's own anneal − fixed table, so the two tables read alike::

    python benchmarks/compare_grids.py results/learning_v5 results/learning_v6
    python benchmarks/compare_grids.py results/curriculum_mixer/with results/curriculum_mixer_v2/with \
        --metric add_auc3

Writes ``B/compare_<A's folder name>.md`` and ``.csv`` (atomic) and prints the table. Nothing here
runs a simulator.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _grid_format as F  # noqa: E402
import _grid_results as R  # noqa: E402
import _grid_stats as S  # noqa: E402

from eadex.io import atomic_write_text  # noqa: E402

COLUMNS = ("mode", "hand", "object", "pairs", "a", "b", "mean_diff", "ci_low", "ci_high", "seeds")


def load(folder: Path) -> dict[str, dict[str, Any]]:
    """The finished training-run results of a grid folder by key."""
    return {k: r for k, r in R.run_results(folder).items() if S.is_ok(r)}


def pair_runs(
    a: dict[str, dict[str, Any]], b: dict[str, dict[str, Any]]
) -> tuple[dict[tuple[str, S.Task], list[tuple[int, dict, dict]]], list[str]]:
    """({(mode, task): [(seed, result A, result B), …]}, problems) over the keys both folders have."""
    pairs: dict[tuple[str, S.Task], list[tuple[int, dict, dict]]] = {}
    problems: list[str] = []
    for key in sorted(set(a) & set(b)):
        ra, rb = a[key], b[key]
        bad = S.pair_problems(ra, rb)
        if ra["spec"].get("mode") != rb["spec"].get("mode"):
            bad.append("mode")
        if bad:
            problems.append(f"`{key}` left out: differs in {', '.join(bad)}")
            continue
        group = (str(ra["spec"]["mode"]), S.task_of(ra))
        pairs.setdefault(group, []).append((int(ra["spec"]["seed"]), ra, rb))
    return {k: sorted(v, key=lambda t: t[0]) for k, v in sorted(pairs.items())}, problems


def table(pairs: dict[tuple[str, S.Task], list[tuple[int, dict, dict]]], metric: str) -> list[dict[str, Any]]:
    """One row per mode and task, then one "all tasks" row per mode: B − A with its interval
    (:func:`_grid_stats.paired_differences`, B in its "anneal" place and A in its "fixed" one)."""
    rows: list[dict[str, Any]] = []
    for mode in sorted({m for m, _ in pairs}):
        by_task = {t: [(s, rb, ra) for s, ra, rb in items] for (m, t), items in pairs.items() if m == mode}
        per, overall = S.paired_differences(by_task, list(by_task), metric)
        rows += [_row(mode, t[2], t[3], per[t]) for t in by_task]
        rows.append(_row(mode, "all", "all", overall))
    return rows


def _row(mode: str, hand: str, obj: str, r: dict[str, Any]) -> dict[str, Any]:
    """A table row of one :func:`_grid_stats.paired_row` (its "anneal" values are B's, "fixed" A's)."""
    a, b = r["fixed"], r["anneal"]
    return {
        "mode": mode,
        "hand": hand,
        "object": obj,
        "pairs": r["pairs"],
        "a": sum(a) / len(a) if a else math.nan,
        "b": sum(b) / len(b) if b else math.nan,
        "mean_diff": r["mean_diff"],
        "ci_low": r["ci_low"],
        "ci_high": r["ci_high"],
        "seeds": " ".join(str(s) for s in r["seeds"]),
    }


def markdown(rows: list[dict[str, Any]], a: Path, b: Path, metric: str, problems: list[str]) -> str:
    lines = [
        f"# {b} − {a}: {metric}, paired by task × seed × mode",
        "",
        f"Written by `python benchmarks/compare_grids.py {a} {b} --metric {metric}`. A = `{a}`, "
        f"B = `{b}`; values in % (per-run {metric} averaged over the pairs); the interval is the "
        "paired percentile bootstrap 95 % interval of B − A.",
        "",
        "| mode | task | pairs | A | B | B − A [95 % CI] (pp) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        task = "**all tasks**" if r["hand"] == "all" else f"{r['hand']} × {r['object']}"
        lines.append(
            f"| {r['mode']} | {task} | {r['pairs']} | {100 * r['a']:.1f} | {100 * r['b']:.1f} | {F.diff_ci(r)} |"
        )
    if problems:
        lines += ["", "Left out:", *[f"- {p}" for p in problems]]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", type=Path, help="grid folder A (the reference)")
    ap.add_argument("b", type=Path, help="grid folder B (compared with A)")
    ap.add_argument("--metric", default="success_rate", help="an eval field of the results (e.g. add_auc3)")
    args = ap.parse_args(argv)
    pairs, problems = pair_runs(load(args.a), load(args.b))
    if not pairs:
        print(f"no pairs: {args.a} and {args.b} share no ok run of the same spec", file=sys.stderr)
        return 1
    rows = table(pairs, args.metric)
    md = markdown(rows, args.a, args.b, args.metric, problems)
    stem = args.b / f"compare_{args.a.name}"
    atomic_write_text(stem.with_suffix(".md"), md)
    F.write_csv_nan(stem.with_suffix(".csv"), [{k: r[k] for k in COLUMNS} for r in rows])
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
