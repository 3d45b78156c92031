"""v10's analysis (PROTOCOL.md): absolute finger actions, three arms (annealing, fixed w = 0.25, fixed w = 0) on
9 tasks x the finished seeds, paired by task x seed; each arm's pooled success with a Wilson interval next to the
replay and zero-action baselines; the anneal events per run; the pilot's reproduction::

    python results/learning_v10/compare.py
"""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

from eadex.stats import paired_bootstrap

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("v9_compare", HERE.parent / "learning_v9" / "compare.py")
assert _spec is not None and _spec.loader is not None
_v9 = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_v9)  # its runs(), pooled() and identical() (the reproduction check), reused
Key = tuple[str, str, int]
HANDS, OBJECTS = ("allegro", "inspire", "xhand"), ("box", "mixer", "waffleiron")


def whole_rounds(arms: dict[str, dict[Key, dict[str, str]]], tasks: set[tuple[str, str]] | None = None) -> list[Key]:
    """The task x seed keys of the seeds on which every arm finished every one of ``tasks`` (default: the 9 tasks of
    this grid, all hands x objects seen); only whole rounds count."""
    tasks = tasks if tasks is not None else {(h, o) for h in HANDS for o in OBJECTS}
    keys: list[Key] = []
    for s in sorted({k[2] for arm in arms.values() for k in arm}):
        want = {(*t, s) for t in tasks}
        if all(want <= set(arm) for arm in arms.values()):
            keys += sorted(want)
    return keys


def diff(a: dict[Key, dict[str, str]], b: dict[Key, dict[str, str]], keys: list[Key], name: str) -> None:
    d = paired_bootstrap([float(a[k]["success_rate"]) for k in keys], [float(b[k]["success_rate"]) for k in keys])
    lo, hi = 100 * d["ci_low"], 100 * d["ci_high"]
    verdict = "resolved" if lo > 0 or hi < 0 else "not resolved"
    print(f"{name}: {100 * d['mean_diff']:+.1f} [{lo:+.1f}, {hi:+.1f}] pp over {len(keys)} pairs ({verdict})")


def baselines(folder: Path = HERE) -> dict[str, dict[tuple[str, str], dict[str, str]]]:
    """The finished baselines' rows of ``folder``'s grid_baselines.csv, by policy ("replay", "zero"), then (hand,
    object)."""
    out: dict[str, dict[tuple[str, str], dict[str, str]]] = {}
    path = folder / "grid_baselines.csv"
    for r in csv.DictReader(open(path)) if path.is_file() else []:
        if r["status"] == "ok":
            out.setdefault(r["policy"], {})[(r["hand"], r["object"])] = r
    return out


def reproduction() -> None:
    """The pilot's two fixed runs (80c23b2) against the same runs of the grid (this protocol's commit)."""
    for f in sorted((HERE / "pilot").glob("*.json")):
        new_path = HERE / "results" / f.name
        if not new_path.is_file():
            print(f"pilot {f.stem}: not re-run yet")
            continue
        old, new = json.loads(f.read_text()), json.loads(new_path.read_text())
        same_eval, same_train = _v9.identical(new, old)
        print(
            f"pilot {f.stem}: evaluation identical {same_eval}, final training metrics identical {same_train} "
            f"(pilot {old['eval']['success_rate']}, grid {new['eval']['success_rate']})"
        )


def per_task(
    named: tuple[tuple[str, dict[Key, dict[str, str]]], ...],
    keys: list[Key],
    replay: dict[tuple[str, str], dict[str, str]],
    zero: dict[tuple[str, str], dict[str, str]],
    label: str,
) -> None:
    """One line per task: each named arm's success % per seed, then the replay's and the zero action's."""
    seeds = sorted({k[2] for k in keys})
    print(f"per task, success % per seed ({label}; replay, zero):")
    for task in sorted({k[:2] for k in keys}):
        cells = [
            name + " " + "/".join(f"{100 * float(arm[(*task, s)]['success_rate']):.0f}" for s in seeds)
            for name, arm in named
        ]
        rates = {
            name: 100 * float(rows[task]["success_rate"]) if task in rows else float("nan")
            for name, rows in (("replay", replay), ("zero", zero))
        }
        print(
            f"  {task[0]} x {task[1]}: "
            + ", ".join(cells)
            + f"; replay {rates['replay']:.0f}, zero {rates['zero']:.0f}"
        )


def anneal_events(an: dict[Key, dict[str, str]], keys: list[Key]) -> None:
    """The anneal events per annealing run and the final w_imi (min, median, max)."""
    events = [int(an[k]["anneal_events"]) for k in keys]
    w_final = [float(an[k]["w_imi_final"]) for k in keys]
    never = sum(e == 0 for e in events)
    print(
        f"mechanism: anneal events per annealing run {sorted(events)}; {never} of {len(events)} never annealed; "
        f"final w_imi min {min(w_final):.3f}, median {sorted(w_final)[len(w_final) // 2]:.3f}, max {max(w_final):.3f}"
    )


def cpu_minutes(arms: dict[str, dict[Key, dict[str, str]]], keys: list[Key]) -> None:
    mins = {n: [float(a[k]["cpu_min"]) for k in keys] for n, a in arms.items()}
    print("CPU minutes per run: " + ", ".join(f"{n} {sum(v) / len(v):.1f}" for n, v in mins.items()))


def main() -> None:
    arms = {
        "annealing": _v9.runs(HERE, "anneal"),
        "fixed 0.25": _v9.runs(HERE, "fixed"),
        "w = 0": _v9.runs(HERE / "w0", "fixed"),
    }
    keys = whole_rounds(arms)
    seeds = sorted({k[2] for k in keys})
    print("finished runs: " + ", ".join(f"{n} {len(a)}" for n, a in arms.items()) + f"; whole seed rounds: {seeds}")
    if not keys:
        return
    base = baselines()
    replay, zero = base.get("replay", {}), base.get("zero", {})
    print(f"replay baseline {_v9.pooled(replay, sorted(replay))}; zero action {_v9.pooled(zero, sorted(zero))}")
    for name, arm in arms.items():
        print(f"{name}: {_v9.pooled(arm, keys)}")
    an, fx, w0 = arms["annealing"], arms["fixed 0.25"], arms["w = 0"]
    diff(an, fx, keys, "primary: annealing - fixed 0.25")
    diff(fx, w0, keys, "secondary: fixed 0.25 - (w = 0)")
    diff(an, w0, keys, "secondary: annealing - (w = 0)")
    per_task((("anneal", an), ("fixed", fx), ("w=0", w0)), keys, replay, zero, "annealing / fixed 0.25 / w = 0")
    anneal_events(an, keys)
    cpu_minutes(arms, keys)
    reproduction()


if __name__ == "__main__":
    main()
