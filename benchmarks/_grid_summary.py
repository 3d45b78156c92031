"""Summary of the experiment grid (``benchmarks/grid.py``): tables, figures, CSVs and ``summary.md``.

Reads the result JSONs only (``--summary-only`` redraws everything from them). ``summary.md`` holds
the protocol (action space, budget, seeds, evaluation, how runs are paired), then per suite: the
baseline / fixed / annealing success per task with Wilson 95 % intervals (per task the episodes of
all seeds pooled) and mean ± std over seeds, the paired anneal − fixed differences with bootstrap
95 % intervals (per task over seeds, and over all tasks), every run's result and budget, and the
figures. CSVs: ``grid.csv`` (runs), ``grid_baselines.csv``, ``grid_tasks.csv``, ``grid_paired.csv``
(+ ``grid_arctic*.csv``). Rates are fractions in [0, 1], shown as % (differences in points, pp).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import _common as C
import _grid_figures as F
import _grid_stats as S
from _grid_arctic import arctic_section
from _grid_format import (
    budget_line,
    diff_ci,
    flat_row,
    mean_std,
    paired_csv_rows,
    pct_ci,
    plain,
    plural,
    values,
    write_csv_nan,
)
from _grid_results import BaselineSpec, RunSpec, baselines_for, eval_envs, load_results

from eadex.runlog import METRICS, read_metrics

PPO_STEPS = 32  # PPOConfig.num_steps_per_env (default)
ACTIONS = {
    "residual": "residual finger actions (ref + a·0.25·range: a zero action replays the demo; the CPU-budget option)",
    "absolute": "absolute finger actions onto the joint limits (DexMachina-style, `--paper-protocol`)",
}


def relative_improvement(anneal: float, fixed: float) -> float:
    """(anneal − fixed) / fixed, NaN when fixed is 0 or undefined."""
    if not (math.isfinite(anneal) and math.isfinite(fixed)) or fixed == 0:
        return math.nan
    return (anneal - fixed) / fixed


# ---------------------------------------------------------------------------- the protocol
def protocol(specs: list[RunSpec], baselines: list[BaselineSpec], args: argparse.Namespace) -> tuple[str, dict]:
    """(Markdown of the protocol, facts used by the tables: episodes, seeds, …)."""
    b = specs[0]
    eps = sorted({s.eval_episodes for s in specs})
    seeds = sorted({s.seed for s in specs if s.suite == "lowcost"})
    fa = sorted({s.finger_action for s in specs})
    steps = b.iterations * b.num_envs * PPO_STEPS
    facts = {"episodes": "/".join(map(str, eps)), "seeds": len(seeds), "seed_list": seeds}
    pol = sorted({x.policy for x in baselines}) or ["none"]
    lines = [
        "## Protocol\n\n",
        f"- **Backend** `{b.backend}`; **action space**: {'; '.join(ACTIONS.get(a, a) for a in fa)}; "
        "wrist residual around the demo (0.04 m, 0.3 rad per unit).\n",
        f"- **Budget per run**: {b.iterations} PPO iterations × {b.num_envs} envs × {PPO_STEPS} steps = "
        f"**{steps:,} env steps**, the same for annealing and fixed runs; the measured wall and CPU minutes "
        "of every run are in the per-run table.\n",
        f"- **Seeds**: {seeds} per task and setting ({plural(len(seeds), 'seed')}); "
        f"demo `{getattr(args, 'demo', b.demo)}`.\n",
        f"- **Evaluation** (`eadex.evaluate.evaluate_run` for runs, `evaluate_baseline` for the {', '.join(pol)} "
        f"baseline(s), one protocol): **{facts['episodes']} episodes** per run and baseline, eval seed {b.eval_seed}, "
        f"{eval_envs(eps[0])} eval envs, seeded set-up randomisation (object ±2 cm / ±15°, start pose), "
        "deterministic policy; success = on the platform throughout and final lid angle > 45°. "
        "Success rates carry Wilson 95 % intervals. Per task the episodes of all seeds are pooled "
        f"({len(seeds)} × {facts['episodes']}) for the interval; every seed's policy is evaluated under the same "
        "eval seed, so the pooled interval is the episode noise of these policies and the seed-to-seed spread is "
        "the mean ± std (sample std over seeds) column.\n",
        "- **Paired comparison**: annealing and fixed runs with the same task and seed form a pair (same seed, "
        "task, demo, backend, action space, budget and evaluation; checked below). The difference is "
        "anneal − fixed success rate in percentage points (pp): its mean over the pairs with a percentile "
        "bootstrap 95 % interval (`eadex.stats.paired_bootstrap`, 10 000 resamples of the pairs, seed 0), per "
        "task (pairs = seeds) and over all tasks (pairs = task × seed).\n",
    ]
    return "".join(lines), facts


def pairing_line(out: Path, pairs: dict[S.Task, list], problems: list[str], results: list[dict[str, Any]]) -> str:
    """What the pairing check found: pairs kept, the env steps they share, whether their training
    logs agree until the first anneal event (:func:`_grid_stats.first_divergence`), pairs left out."""
    n = sum(len(v) for v in pairs.values())
    steps = sorted({int(a["train"]["env_steps"]) for v in pairs.values() for _, a, _ in v})
    cand = sum(1 for r in results if S.is_ok(r) and r["spec"]["mode"] == "anneal")
    same, unchecked, diverged = 0, 0, []
    for v in pairs.values():
        for _, a, f in v:
            ra, rf = out / "runs" / a["key"], out / "runs" / f["key"]
            if not ((ra / METRICS).is_file() and (rf / METRICS).is_file()):
                unchecked += 1
                continue
            where = S.first_divergence(read_metrics(ra), read_metrics(rf))
            if where is None:
                same += 1
            else:
                diverged.append(f"`{a['key']}` / `{f['key']}`: {where}")
    lines = [
        f"- **Pairing checked**: {n} anneal/fixed pairs ({cand} finished annealing runs) share seed, task, demo "
        f"content (SHA-1), backend, action space, budget and evaluation; env steps per run "
        f"{', '.join(f'{x:,}' for x in steps) or '–'}. Training logs (rewards, losses, episode statistics per "
        f"epoch) agree until the first anneal event in {same} of {n} pairs"
        + (f" ({unchecked} without run folders, not compared)" if unchecked else "")
        + ".\n"
    ]
    lines += [f"- **Pair trains differently before annealing**: {d}\n" for d in diverged]
    lines += [f"- **Pair left out**: {p}\n" for p in problems]
    return "".join(lines)


# ---------------------------------------------------------------------------- tables
def task_rows(
    tasks: list[S.Task],
    groups: dict[tuple[S.Task, str], list[dict[str, Any]]],
    base: dict[tuple[S.Task, str], dict[str, Any]],
    policies: list[str],
    paired: dict[S.Task, dict[str, Any]],
) -> list[dict[str, Any]]:
    """One row per task: baseline(s), fixed and annealing (pooled + mean ± std) and the paired difference."""
    rows = []
    for t in tasks:
        row: dict[str, Any] = {"task": t, "hand": t[2], "object": t[3]}
        for p in policies:
            r = base.get((t, p))
            row[p] = S.rate_ci(r) if r is not None else None
        for m in ("fixed", "anneal"):
            row[m] = S.pooled(groups.get((t, m), []))
        row["paired"] = paired.get(t)
        rows.append(row)
    return rows


def _all_row(rows: list[dict[str, Any]], low: list[dict], base_res: list[dict], policies: list[str], overall: dict):
    """The 'all tasks' row over the tasks with finished runs in both arms, so that the arms' pooled
    rates (and the baselines beside them) are over the same tasks: their episodes pooled, mean ± std
    over their task means; the paired difference over task × seed. Where some tasks have runs of
    one arm only, the object cell says over how many tasks the row is."""
    both = {x["task"] for x in rows if x["fixed"].get("runs") and x["anneal"].get("runs")}
    some = {x["task"] for x in rows if x["fixed"].get("runs") or x["anneal"].get("runs")}
    label = "" if both == some else f"the {len(both)} of {plural(len(some), 'task')} with both arms"
    row: dict[str, Any] = {"hand": "all tasks", "object": label, "paired": overall, "tasks": len(both)}
    for p in policies:
        row[p] = S.pooled([r for r in base_res if r["spec"]["policy"] == p and S.task_of(r) in both])
    for m in ("fixed", "anneal"):
        g = S.pooled([r for r in low if r["spec"]["mode"] == m and S.task_of(r) in both])
        task_means = [x[m]["mean"] for x in rows if x["task"] in both]
        g["mean"], g["std"] = C.nanmean(task_means), S.sample_std(task_means)
        row[m] = g
    return row


def success_table(rows: list[dict[str, Any]], policies: list[str], facts: dict) -> str:
    """Markdown: baseline / fixed / annealing success per task with intervals and the paired difference."""
    n, k = facts["episodes"], facts["seeds"]
    cols = ["hand", "object"] + [f"b_{p}" for p in policies] + ["f", "f_ms", "a", "a_ms", "d", "runs"]
    heads = ["hand", "object"]
    heads += [f"{p} baseline % [95% CI] ({n} ep.)" for p in policies]
    heads += [f"fixed % [95% CI] ({k}×{n} ep.)", f"fixed mean ± std ({plural(k, 'seed')})"]
    heads += [f"annealing % [95% CI] ({k}×{n} ep.)", f"annealing mean ± std ({plural(k, 'seed')})"]
    heads += ["anneal − fixed pp [95% CI] (paired)", "ok runs"]
    cells = []
    for r in rows:
        hand = f"**{r['hand']}**" if r["hand"] == "all tasks" else r["hand"]
        c = {"hand": hand, "object": r["object"], "d": diff_ci(r["paired"])}
        c.update({f"b_{p}": pct_ci(r.get(p)) for p in policies})
        c.update({"f": pct_ci(r["fixed"]), "f_ms": mean_std(r["fixed"])})
        c.update({"a": pct_ci(r["anneal"]), "a_ms": mean_std(r["anneal"])})
        ok = r["fixed"]["runs"] + r["anneal"]["runs"]
        c["runs"] = f"{ok}/{r['fixed']['planned'] + r['anneal']['planned']}"
        cells.append(c)
    return C.markdown_table(cells, cols, heads)


def paired_table(per: dict[S.Task, dict[str, Any]], overall: dict[str, Any], facts: dict) -> str:
    """Markdown: the per-seed success rates and differences of every task, and over all tasks."""
    cells = []
    for t, row in per.items():
        cells.append(
            {
                "hand": t[2],
                "object": t[3],
                "pairs": row["pairs"],
                "seeds": ", ".join(map(str, row["seeds"])) or "–",
                "a": plain(row["anneal"]),
                "f": plain(row["fixed"]),
                "d": values(row["diffs"]),
                "m": diff_ci(row),
            }
        )
    cells.append({"hand": "**all tasks**", "object": "(task × seed)", "pairs": overall["pairs"], "m": diff_ci(overall)})
    return C.markdown_table(
        cells,
        ["hand", "object", "pairs", "seeds", "a", "f", "d", "m"],
        [
            "hand",
            "object",
            "pairs",
            "seeds",
            f"annealing % per seed ({facts['episodes']} ep.)",
            f"fixed % per seed ({facts['episodes']} ep.)",
            "difference pp per seed",
            "mean difference pp [bootstrap 95% CI]",
        ],
    )


def run_rows(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per run: success [Wilson 95 %], episodes and the budget (env steps, wall and CPU minutes)."""
    rows = []
    for r in sorted(results, key=lambda r: (S.task_of(r), r["spec"].get("seed", -1), r["spec"].get("mode", ""))):
        g, bud, tr = S.rate_ci(r), r.get("budget") or {}, r.get("train") or {}
        rows.append(
            {
                "run": f"`{r['key']}`",
                "status": r.get("status"),
                "success": pct_ci({**g, "planned": 1}) if S.is_ok(r) else "failed",
                "episodes": g["n"] or None,
                "env_steps": bud.get("env_steps", tr.get("env_steps")),
                "train_min": bud.get("train_wall_min", (tr.get("train_s") or math.nan) / 60),
                "eval_min": bud.get("eval_wall_min"),
                "cpu_min": bud.get("cpu_min"),
                "events": tr.get("anneal_events"),
                "w_imi": tr.get("w_imi"),
            }
        )
    return rows


def run_table(results: list[dict[str, Any]]) -> str:
    """Markdown of :func:`run_rows`."""
    return C.markdown_table(
        run_rows(results),
        ["run", "success", "episodes", "env_steps", "train_min", "eval_min", "cpu_min", "events", "w_imi"],
        [
            "run",
            "success % [95% CI]",
            "eval episodes",
            "env steps",
            "train wall min",
            "eval wall min",
            "CPU min (this attempt)",
            "anneal events",
            "final w_imi",
        ],
    )


# ---------------------------------------------------------------------------- sections
def _headline(overall: dict[str, Any], rows: list[dict[str, Any]], all_row: dict[str, Any]) -> str:
    """The paired result over all tasks in words, whatever its sign, and the pooled rates."""
    a, f = all_row["anneal"], all_row["fixed"]
    over = f"the {plural(all_row['tasks'], 'task')} with both arms" if all_row["object"] else "all tasks"
    out = [
        f"- {over} pooled: annealing **{pct_ci(a)} %**; fixed weights: **{pct_ci(f)} %**; "
        + "; ".join(f"{p} baseline: **{pct_ci(all_row[p])} %**" for p in all_row if p.startswith(("replay", "zero")))
        + "\n"
    ]
    if overall.get("pairs"):
        lo, hi = overall["ci_low"], overall["ci_high"]
        verdict = "no difference resolved (the interval contains 0)"
        if not (math.isfinite(lo) and math.isfinite(hi)):
            verdict = "no interval from a single pair: nothing resolved"
        elif lo > 0 or hi < 0:
            verdict = "annealing better" if lo > 0 else "annealing worse"
        out.append(
            f"- **anneal − fixed, paired over {overall['pairs']} pairs (task × seed): "
            f"{diff_ci(overall)} pp** — {verdict}\n"
        )
    else:
        out.append("- anneal − fixed: no finished pair yet\n")
    rel = relative_improvement(a.get("rate", math.nan), f.get("rate", math.nan))
    if math.isfinite(rel):
        out.append(
            f"- relative improvement of the pooled rates: {100 * rel:+.1f}% (no interval: see the paired difference)\n"
        )
    return "".join(out) + "\n"


def _task_csv(rows: list[dict[str, Any]], policies: list[str]) -> list[dict[str, Any]]:
    flat = []
    for r in rows:
        t = r.get("task") or ("", "", r["hand"], r["object"])
        d: dict[str, Any] = {"suite": t[0], "demo": t[1], "hand": r["hand"], "object": r["object"]}
        for p in policies + ["fixed", "anneal"]:
            g = r.get(p) or {}
            d.update({f"{p}_rate": g.get("rate"), f"{p}_ci_low": g.get("lo"), f"{p}_ci_high": g.get("hi")})
            d.update({f"{p}_episodes": g.get("n"), f"{p}_seed_mean": g.get("mean"), f"{p}_seed_std": g.get("std")})
            d[f"{p}_runs"] = g.get("runs")
        pr = r.get("paired") or {}
        d.update({k: pr.get(k) for k in ("mean_diff", "ci_low", "ci_high", "pairs")})
        flat.append(d)
    return flat


def lowcost_section(
    out: Path,
    low: list[dict[str, Any]],
    base_res: list[dict[str, Any]],
    tasks: list[S.Task],
    policies: list[str],
    args: argparse.Namespace,
    facts: dict,
    notes: list[str],
) -> list[str]:
    """Markdown, figures and CSVs of the low-cost suite (paper Fig. 5)."""
    n, k = facts["episodes"], facts["seeds"]
    groups = S.by_task_mode(low)
    base = {(S.task_of(r), r["spec"]["policy"]): r for r in base_res}
    pairs, _ = S.pair_up(low)
    per, overall = S.paired_differences(pairs, tasks)
    rows = task_rows(tasks, groups, base, policies, per)
    all_row = _all_row(rows, low, base_res, policies, overall)
    hands, objects = list(args.hands), list(args.objects)
    cells = {(r["hand"], r["object"]): r["anneal"] for r in rows if r["anneal"]["planned"]}
    sub = f"{n} eval episodes × {plural(k, 'seed')} per task"
    heat = F.plot_heatmap(
        cells, hands, objects, out / "heatmap_anneal.png", f"success with annealing (%), {sub}, Wilson 95%"
    )
    bar_groups = [(f"{r['hand']}\n{r['object']}", r) for r in rows] + [("all tasks\n(pooled)", all_row)]
    bars = F.plot_success_bars(
        bar_groups, out / "anneal_vs_fixed.png", f"replay baseline vs fixed vs annealing: {sub} (baseline: {n})"
    )
    replay = {(r["hand"], r["object"]): (r.get("replay") or {}).get("rate", math.nan) for r in rows}
    curves = F.plot_curves(
        low,
        out,
        [(t[2], t[3]) for t in tasks],
        out / "curves.png",
        f"training success (recent 200 training episodes, stochastic policy), {plural(k, 'seed')} per setting; "
        f"grey: replay baseline ({n} eval episodes)",
        replay,
    )
    fired = [S.anneal_fired(r) for r in low if S.is_ok(r) and r["spec"]["mode"] == "anneal"]
    if fired and not any(fired):
        notes.append(
            "annealing never fired in these runs (no anneal event: w_imi stayed at its initial value): with the same "
            "seed the annealing and fixed runs are then the same training, so their paired difference is 0 by "
            "construction — raise --iterations or lower --tau-k"
        )
    ceiling = [f"{r['hand']} × {r['object']}" for r in rows if r["fixed"].get("rate") == 1.0 == r["anneal"].get("rate")]
    if ceiling:
        notes.append(
            f"at the ceiling (every evaluated episode succeeds with and without annealing): {', '.join(ceiling)}; "
            "no difference can show there (compare with the replay baseline column)"
        )
    few = sorted({row["pairs"] for row in per.values() if 0 < row["pairs"] < 5})
    if few:
        notes.append(
            f"per-task paired intervals rest on {'/'.join(map(str, few))} pair(s): a percentile bootstrap over so few "
            "pairs is narrower than the real uncertainty (1 pair gives the difference itself); read the all-task row"
        )
    md = [
        "## Low-cost demonstrations (paper Fig. 5)\n\n",
        _headline(overall, rows, all_row),
        f"### Success per task ({n} eval episodes per run and baseline, {plural(k, 'seed')} per setting)\n\n",
        success_table(rows + [all_row], policies, facts),
        "\n'all tasks': the episodes of every task with finished runs in both arms pooled; its mean ± std is "
        "over their task means.\n\n",
        f"### Paired differences, anneal − fixed success rate ({plural(k, 'seed')}, {n} eval episodes per run)\n\n",
        paired_table(per, overall, facts),
        f"\n### Every run: result and budget ({n} eval episodes each)\n\n",
        budget_line([r for r in low if S.is_ok(r)]),
        run_table(low),
        "\n",
        C.md_image(heat, out, f"success heatmap with annealing, {sub}"),
        "\n",
        C.md_image(bars, out, f"replay vs fixed vs annealing, {sub}"),
        "\n",
    ]
    if curves is not None:
        md += [C.md_image(curves, out, f"training curves, {plural(k, 'seed')}"), "\n"]
    write_csv_nan(out / "grid.csv", [flat_row(r) for r in low])
    write_csv_nan(out / "grid_baselines.csv", [flat_row(r) for r in base_res if r["spec"].get("suite") == "lowcost"])
    write_csv_nan(out / "grid_tasks.csv", _task_csv(rows + [all_row], policies))
    write_csv_nan(out / "grid_paired.csv", paired_csv_rows(per, overall))
    return md


def summarize(
    out: Path,
    specs: list[RunSpec],
    notes: list[str],
    args: argparse.Namespace,
    baselines: list[BaselineSpec] | None = None,
) -> Path:
    """Tables, figures, CSVs and ``summary.md`` from the result JSONs of ``specs`` and
    ``baselines`` (default: ``args.baselines`` or the replay baseline of every task); missing
    results are listed."""
    if baselines is None:
        baselines = baselines_for(specs, list(getattr(args, "baselines", None) or ["replay"]))
    policies = sorted({b.policy for b in baselines}, key=lambda p: (p != "replay", p))
    results, missing = load_results(out, list(specs))
    base_res, base_missing = load_results(out, list(baselines))
    notes = list(notes)
    md = ["# Experiment grid: demonstration annealing vs fixed weights\n\n"]
    if not specs:
        return C.atomic_write_text(out / "summary.md", "".join(md + ["No run planned.\n"]))
    text, facts = protocol(specs, baselines, args)
    if not any(s.suite == "lowcost" for s in specs):  # ARCTIC only: its section states its own protocol
        text = "## Protocol\n\n"
    pairs, problems = S.pair_up(results)
    md += [text, pairing_line(out, pairs, problems, results), "\n", C.info_block(C.machine_info()), "\n"]
    if facts["seeds"] and facts["seeds"] < 5 and getattr(args, "paper_protocol", False):
        notes.append(f"--paper-protocol with {facts['seeds']} seeds: the paper protocol asks for at least 5")
    low = [r for r in results if r["spec"].get("suite", "lowcost") == "lowcost"]
    arc = [r for r in results if r["spec"].get("suite") == "arctic"]
    tasks = list(dict.fromkeys(s.task for s in specs if s.suite == "lowcost"))
    if low:
        low_base = [r for r in base_res if r["spec"].get("suite", "lowcost") == "lowcost"]
        md += lowcost_section(out, low, low_base, tasks, policies, args, facts, notes)
    if getattr(args, "arctic", False):
        arc_facts = {**facts, "episodes": facts["episodes"]}

        md += arctic_section(out, arc, [r for r in base_res if r["spec"].get("suite") == "arctic"], args, arc_facts)
    failed = [r for r in results + base_res if r.get("status") != "ok"]
    if failed or missing or base_missing or notes:
        md.append("## Problems and notes\n\n")
        md += [f"- {n}\n" for n in notes]
        md += [f"- run `{r['key']}` failed: {str(r.get('error'))[:300]}\n" for r in failed]
        md += [f"- run `{k}` has no result yet (rerun the command to continue)\n" for k in missing + base_missing]
    wall = sum(float(r.get("wall_s") or 0.0) for r in results + base_res)
    md.append(
        f"\n{plural(len(results), 'run result')} and {plural(len(base_res), 'baseline result')} "
        f"({len(failed)} failed), "
        f"{wall / 60:.1f} min of run time in all. Per-run results: `results/*.json`, baselines: "
        "`baselines/*.json`, run folders: `runs/`.\n"
    )
    return C.atomic_write_text(out / "summary.md", "".join(md))
