"""Figures of the experiment grid (``benchmarks/grid.py``): the Fig. 5-style heatmap, success bars
with Wilson error bars, metric bars (ARCTIC) and training curves.

Every figure's title names its episode and seed counts; values are shown in %. Inputs are the
pooled groups of :mod:`_grid_stats` (``rate``, ``lo``, ``hi``, ``n``, ``runs``) or result JSONs.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import _common as C

from eadex.runlog import METRICS, read_metrics

#: (key in a bar group, legend label, colour) of the success bars
SETTINGS = (
    ("replay", "open-loop demo replay (baseline)", "0.6"),
    ("fixed", "w/o annealing (fixed weights)", "C1"),
    ("anneal", "EaDex (annealing)", "C0"),
)


def plot_heatmap(
    cells: Mapping[tuple[str, str], Mapping[str, Any]],
    hands: Sequence[str],
    objects: Sequence[str],
    path: Path,
    title: str,
) -> Path:
    """Hands × objects heatmap of pooled success rates (%), each cell with its Wilson interval
    and its episode count (runs × episodes)."""
    import numpy as np

    plt = C.pyplot()
    m = np.full((len(hands), len(objects)), np.nan)
    for i, h in enumerate(hands):
        for j, o in enumerate(objects):
            g = cells.get((h, o))
            if g and g.get("n"):
                m[i, j] = 100 * g["rate"]
    fig, ax = plt.subplots(figsize=(2.0 * len(objects) + 2, 1.4 * len(hands) + 1.6))
    im = ax.imshow(np.nan_to_num(m, nan=0.0), vmin=0, vmax=100, cmap="viridis")
    for i, h in enumerate(hands):
        for j, o in enumerate(objects):
            g = cells.get((h, o))
            if not g:
                txt = "no run"
            elif not g.get("n"):
                txt = "failed"
            else:
                seeds = f"{g['runs']} seed{'s' if g['runs'] != 1 else ''}"
                txt = f"{m[i, j]:.1f}%\n[{100 * g['lo']:.0f}, {100 * g['hi']:.0f}]\n{seeds}, n={g['n']}"
            ax.text(j, i, txt, ha="center", va="center", fontsize=8, color="w" if np.nan_to_num(m[i, j]) < 60 else "k")
    ax.set_xticks(range(len(objects)), objects)
    ax.set_yticks(range(len(hands)), hands)
    ax.set_title(textwrap.fill(title, 60), fontsize=9)
    fig.colorbar(im, ax=ax, label="success (%)")
    return C.save_figure(fig, path)


def plot_success_bars(groups: Sequence[tuple[str, Mapping[str, Mapping[str, Any]]]], path: Path, title: str) -> Path:
    """Grouped bars (one group per label: tasks, then the mean) of the :data:`SETTINGS` success
    rates (%), with asymmetric Wilson 95 % error bars."""
    import numpy as np

    plt = C.pyplot()
    fig, ax = plt.subplots(figsize=(max(6.0, 1.1 * len(groups) + 2), 4.2))
    x = np.arange(len(groups))
    width = 0.8 / len(SETTINGS)
    for k, (key, name, color) in enumerate(SETTINGS):
        rate, lo, hi = [], [], []
        for _, g in groups:
            c = g.get(key) or {}
            r = 100 * c.get("rate", math.nan) if c.get("n") else math.nan
            rate.append(r)
            lo.append(r - 100 * c["lo"] if math.isfinite(r) else 0.0)
            hi.append(100 * c["hi"] - r if math.isfinite(r) else 0.0)
        pos = x + (k - (len(SETTINGS) - 1) / 2) * width
        bars = ax.bar(pos, np.nan_to_num(rate), width, yerr=[lo, hi], label=name, color=color, capsize=2)
        ax.bar_label(bars, labels=["–" if not math.isfinite(r) else f"{r:.0f}" for r in rate], fontsize=7)
    ax.set_xticks(x, [label for label, _ in groups], fontsize=8)
    ax.set_ylabel("eval success (%), Wilson 95 % interval")
    ax.set_ylim(0, 110)
    ax.set_title(textwrap.fill(title, 90), fontsize=9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=len(SETTINGS))
    return C.save_figure(fig, path)


def plot_metric_bars(
    groups: Sequence[tuple[str, Mapping[str, tuple[float, float]]]],
    path: Path,
    title: str,
    ylabel: str,
    settings: Sequence[tuple[str, str, str]] = SETTINGS,
) -> Path:
    """Grouped bars of a metric (%) per label: {setting: (mean, std over seeds)} for the
    ``settings`` keys (default :data:`SETTINGS`; ARCTIC ADD-AUC3)."""
    import numpy as np

    plt = C.pyplot()
    fig, ax = plt.subplots(figsize=(max(6.0, 1.4 * len(groups) + 2), 4.4))
    x = np.arange(len(groups))
    width = 0.8 / len(settings)
    for k, (key, name, color) in enumerate(settings):
        vals = [g.get(key, (math.nan, math.nan)) for _, g in groups]
        means = [100 * m for m, _ in vals]
        stds = [100 * s for _, s in vals]
        pos = x + (k - (len(settings) - 1) / 2) * width
        bars = ax.bar(pos, np.nan_to_num(means), width, yerr=np.nan_to_num(stds), label=name, color=color, capsize=2)
        ax.bar_label(bars, labels=["–" if not math.isfinite(m) else f"{m:.0f}" for m in means], fontsize=7)
    ax.set_xticks(x, [label for label, _ in groups], fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_ylim(0, 105)
    ax.set_title(textwrap.fill(title, 90), fontsize=9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=min(3, len(settings)))
    return C.save_figure(fig, path)


def plot_curves(
    results: Sequence[Mapping[str, Any]],
    out: Path,
    tasks: Sequence[tuple[str, str]],
    path: Path,
    title: str,
    baseline: Mapping[tuple[str, str], float] | None = None,
) -> Path | None:
    """Training success (recent 200 training episodes, stochastic policy) and w_imi against env
    steps, one panel per task, one line per run; ``baseline`` (hand, object) -> the replay
    baseline's eval success, drawn as a grey dashed line."""
    if not tasks:
        return None
    plt = C.pyplot()
    cols = min(3, len(tasks))
    rows = math.ceil(len(tasks) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.0 * rows + 0.4), squeeze=False)
    for ax, (h, o) in zip(axes.flat, tasks):
        ax2 = ax.twinx()
        w_top = 0.0
        for r in results:
            s = r["spec"]
            if (s["hand"], s["object"]) != (h, o) or r.get("status") != "ok":
                continue
            run = out / "runs" / r["key"]
            if not (run / METRICS).is_file():
                continue
            hist = read_metrics(run)
            steps = [m.get("env_steps", m["epoch"]) for m in hist]
            color = "C0" if s["mode"] == "anneal" else "C1"
            succ = [math.nan if m.get("success_rate_recent") is None else m["success_rate_recent"] for m in hist]
            ax.plot(steps, succ, color=color, alpha=0.8, label=f"{s['mode']} s{s['seed']}")
            w = [math.nan if m.get("w_imi") is None else float(m["w_imi"]) for m in hist]
            ax2.plot(steps, w, color=color, ls=":", alpha=0.8)
            w_top = max([w_top, *[x for x in w if math.isfinite(x)]])
        b = (baseline or {}).get((h, o))
        if b is not None and math.isfinite(b):
            ax.axhline(b, color="0.5", ls="--", lw=1, label="replay (eval)")
        ax.set_title(f"{h} × {o}", fontsize=9)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("env steps", fontsize=8)
        ax.set_ylabel("train success", fontsize=8)
        ax2.set_ylabel("w_imi (dotted)", fontsize=8)
        ax2.set_ylim(0.0, 1.15 * w_top if w_top > 0 else 1.0)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, loc="upper left")
    for ax in list(axes.flat)[len(tasks) :]:
        ax.axis("off")
    fig.suptitle(textwrap.fill(title, 40 * cols + 20), fontsize=9)
    fig.tight_layout()
    return C.save_figure(fig, path)
