"""Shared helpers of the benchmark scripts: demos, backend lists, tables (CSV/Markdown), figures, memory.

Every writer goes through :mod:`eadex.io` (atomic), so an interrupted benchmark never leaves a
half-written table or figure behind.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from eadex.io import atomic_write_bytes, atomic_write_text

REPO = Path(__file__).resolve().parent.parent


# ---------------------------------------------------------------------------- child processes
#: a benchmark's name of an env step kind -> ``EaDexEnv(compile_step=...)`` (eadex.step_math, eadex.step_aot)
STEP_KINDS: dict[str, Any] = {"eager": False, "compiled": True, "aot": "aot"}


def run_worker(script: str | Path, job: dict[str, Any], timeout: float) -> dict[str, Any]:
    """Run ``script --worker JOB`` in a fresh Python process and return the JSON object it prints
    last; a timeout or crash becomes ``{"backend", "num_envs", "error"}`` (a simulator that crashes
    cannot take the benchmark down, and each child's peak memory is its own)."""
    head = {"backend": job.get("backend"), "num_envs": job.get("num_envs")}
    cmd = [sys.executable, str(Path(script).resolve()), "--worker", json.dumps(job)]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {**head, "error": f"timed out after {timeout:.0f} s"}
    for line in reversed(p.stdout.splitlines()):
        if line.startswith("{"):
            return dict(json.loads(line))
    tail = (p.stderr.strip().splitlines() or ["(no output)"])[-1]
    return {**head, "error": f"child exited {p.returncode}: {tail}"[:300]}


def worker_main(job_json: str, measure: Callable[..., dict[str, Any]], keys: Sequence[str]) -> int:
    """The child side of :func:`run_worker`: ``measure(**job)`` printed as one JSON line; an
    exception becomes ``{key: job[key] for key in keys, "error": ...}`` (exit 0, so the parent reads it)."""
    job = json.loads(job_json)
    try:
        row = measure(**job)
    except Exception as e:
        row = {**{k: job[k] for k in keys}, "error": f"{type(e).__name__}: {e}"[:300]}
    print(json.dumps(jsonable(row)), flush=True)
    return 0


# ---------------------------------------------------------------------------- demos / backends
def builtin_demos_available() -> bool:
    """Whether ``eadex.demo.builtin`` imports and its packaged human sequences are present."""
    try:
        from eadex.demo import builtin  # type: ignore[attr-defined]
        from eadex.demo.arctic import raw_paths

        return all(raw_paths(builtin.DATA_DIR, builtin.sequence_name(o))["mano"].is_file() for o in builtin.OBJECTS)
    except (ImportError, AttributeError, KeyError):
        return False


def default_demo_kind() -> str:
    """``"builtin"`` when the built-in demos import, else ``"hold"``."""
    return "builtin" if builtin_demos_available() else "hold"


def load_demo(hand: str, obj: str, kind: str) -> Any:
    """The demo ``kind`` (``builtin`` | ``hold``) for (hand, object) as a RetargetedDemo."""
    if kind == "builtin":
        from eadex.demo import builtin  # type: ignore[attr-defined]

        return builtin.load(hand, obj)
    if kind == "hold":
        from eadex.task import hold_demo

        return hold_demo(hand)
    raise ValueError(f"unknown demo kind {kind!r}; expected 'builtin' or 'hold'")


def demo_file(hand: str, obj: str, kind: str, folder: Path) -> Path:
    """Save demo ``kind`` for (hand, object) as ``folder/{kind}-{hand}-{obj}.npz`` (rewritten each call, atomically:
    the built-in demos change when their code does)."""
    path = folder / f"{kind}-{hand}-{obj}.npz"
    load_demo(hand, obj, kind).save(path)
    return path


def demo_identity(demo: Any) -> dict[str, Any]:
    """Name, length and a content hash of a demo (the built-in demos are rebuilt when their code changes)."""
    h = hashlib.sha1()
    for a in (demo.qpos, demo.object_pos, demo.object_angle):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return {"name": demo.name, "frames": int(demo.num_frames), "fps": float(demo.fps), "sha1": h.hexdigest()[:12]}


def backends_to_run(requested: Sequence[str] | None) -> tuple[list[str], dict[str, str]]:
    """(backends to run, {backend: reason} for the requested ones that are not importable here)."""
    from eadex import backends

    avail = backends.available()
    names = list(requested) if requested else list(backends.names())
    skipped: dict[str, str] = {}
    run = []
    for n in names:
        if n in avail:
            run.append(n)
            continue
        try:
            backends.backend_class(n)
            skipped[n] = "not available"
        except Exception as e:
            skipped[n] = f"{type(e).__name__}: {e}"
    return run, skipped


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence stdout (rsl-rl prints every network it builds); stderr and exceptions pass through."""
    with open(os.devnull, "w") as null, contextlib.redirect_stdout(null):
        yield


# ---------------------------------------------------------------------------- measuring
def peak_rss_mb() -> float:
    """Peak resident memory of this process so far (MB; Linux reports ru_maxrss in KiB)."""
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1024.0 if sys.platform != "darwin" else r / 2**20


def _summed_mb(pids: tuple[int, ...] | list[int], path: str, field: str) -> float:
    """Sum of ``field`` (a kB figure) in ``/proc/<pid>/<path>`` over live processes ``pids``, MB
    (0 where unreadable)."""
    total = 0.0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/{path}") as f:
                kb = next(int(line.split()[1]) for line in f if line.startswith(field))
        except (OSError, StopIteration, ValueError, IndexError):
            continue
        total += kb / 1024.0
    return total


def peak_rss_of_mb(pids: tuple[int, ...] | list[int]) -> float:
    """Summed peak resident memory (``VmHWM``) of live processes ``pids`` (MB; 0 where unreadable),
    e.g. a backend's worker processes (:attr:`eadex.backends.subproc.SubprocBackend.worker_pids`)."""
    return _summed_mb(pids, "status", "VmHWM:")


def pss_of_mb(pids: tuple[int, ...] | list[int]) -> float:
    """Summed proportional set size of live processes ``pids`` (MB; 0 where unreadable): each page
    they share divided among the processes that map it, so the sum counts every page once."""
    return _summed_mb(pids, "smaps_rollup", "Pss:")


def current_rss_mb() -> float:
    """Current resident memory of this process (MB), from /proc when available, else the peak."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return peak_rss_mb()


def machine_info() -> dict[str, Any]:
    """Host facts printed next to every table (so numbers are read against their machine)."""
    info: dict[str, Any] = {
        "host": platform.node(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "date_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
    }
    try:
        info["load_avg_1min"] = round(os.getloadavg()[0], 2)  # other processes sharing the cores
    except OSError:
        pass
    from importlib import metadata

    for mod in ("mujoco", "pybullet", "sapien", "torch"):
        try:
            info[mod] = metadata.version(mod)
        except metadata.PackageNotFoundError:
            info[mod] = "not installed"
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True, timeout=5
        )
        info["git"] = rev.stdout.strip() or "?"
    except Exception:
        info["git"] = "?"
    return info


# ---------------------------------------------------------------------------- tables
def fmt(v: Any, digits: int = 3) -> str:
    """A table cell: floats with ``digits`` significant decimals, NaN/None as ``–``."""
    if v is None:
        return "–"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(float(v)):
            return "–"
        a = abs(float(v))
        if a >= 1000:
            return f"{float(v):.0f}"
        if a >= 100:
            return f"{float(v):.1f}"
        return f"{float(v):.{digits}f}"
    return str(v)


def markdown_table(
    rows: Sequence[Mapping[str, Any]], columns: Sequence[str], headers: Sequence[str] | None = None
) -> str:
    """A GitHub Markdown table of ``rows`` restricted to ``columns``."""
    heads = list(headers or columns)
    out = ["| " + " | ".join(heads) + " |", "|" + "|".join("---" for _ in heads) + "|"]
    for r in rows:
        out.append("| " + " | ".join(fmt(r.get(c)) for c in columns) + " |")
    return "\n".join(out) + "\n"


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None) -> Path:
    """Write ``rows`` as CSV atomically (columns default to the union of keys, first-seen order)."""
    cols: list[str] = list(columns) if columns else []
    if not columns:
        for r in rows:
            cols += [k for k in r if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return atomic_write_text(path, buf.getvalue())


def write_json(path: Path, obj: Any) -> Path:
    """Write JSON atomically (NaN written as null)."""
    return atomic_write_text(path, json.dumps(jsonable(obj), indent=2) + "\n")


def jsonable(obj: Any) -> Any:
    """numpy scalars/arrays -> Python, NaN/inf -> None, recursively."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def info_block(info: Mapping[str, Any]) -> str:
    """One Markdown line with the machine facts."""
    return "Measured on " + ", ".join(f"{k} `{v}`" for k, v in info.items()) + ".\n"


# ---------------------------------------------------------------------------- figures
def pyplot() -> Any:
    """matplotlib.pyplot with the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: Path, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG atomically and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    pyplot().close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def md_image(path: Path, relative_to: Path, alt: str) -> str:
    """Markdown embedding of a PNG, path relative to the Markdown file's folder."""
    return f"![{alt}]({os.path.relpath(path, relative_to)})\n"


def nanmean(values: Iterable[float]) -> float:
    """Mean ignoring NaN/None; NaN when nothing is left."""
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    return float(np.mean(v)) if v else math.nan


def nanstd(values: Iterable[float]) -> float:
    """Population std ignoring NaN/None; NaN when nothing is left."""
    v = [float(x) for x in values if x is not None and math.isfinite(float(x))]
    return float(np.std(v)) if v else math.nan
