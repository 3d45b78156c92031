"""Throughput per backend: ``EaDexEnv`` control steps/s at 1, 16, 64 envs next to the bare backend and
the raw engine stepping the same scene, as ratios measured in the same process; peak memory.

Per (backend, num_envs) one fresh child process (so its peak RSS is its own and a crashing
simulator cannot take the benchmark down) builds ``EaDexEnv`` and times, each for at least
``--min-time`` seconds after a warm-up:

* ``env``: ``EaDexEnv.step`` with zero actions (rewards, observations, auto-resets included);
* ``backend``: the backend's own ``step()`` (``spec.substeps`` physics steps, no env layer);
* ``raw``: the engine call on the backend's own objects with the same substeps — MuJoCo:
  ``mj_step`` on copies of the backend's MjData (serial, and chunked over a thread pool like the
  backend); PyBullet: ``stepSimulation`` per client; SAPIEN: ``scene.step()`` per scene;
  MuJoCo Warp: ``mujoco_warp.step`` on the backend's own model and data, all worlds at once (on a
  GPU replayed as a CUDA graph like the backend), followed by a device synchronisation.

The ``device`` column says where each row ran: ``cpu`` for MuJoCo, PyBullet and SAPIEN; for
``mujoco_warp`` the Warp device it picked (``cpu`` here, ``cuda:0 (<GPU name>)`` on a GPU; see
``eadex/backends/mujoco_warp_backend.py``; ``$EADEX_WARP_DEVICE`` overrides). On Warp's CPU device
a step is kernel-launch bound (tens of ms whatever the world count): it runs, but is no
throughput figure; ``benchmarks/warp_gpu.py`` measures 1,024 and 4,096 worlds on a GPU.

PyBullet's raw run is not like-for-like: its PD is Python-side torques, so raw stepping has no
PD and the hands sag into other contacts (raw was slower than the backend at 1 env). The
``engine share`` columns are therefore measured in situ, for PyBullet and SAPIEN: the fraction of
the ``env`` (and ``backend``) timing spent inside the engine's own step call (``stepSimulation``,
``PhysxCpuSystem.step``), clocked by a wrapper installed before the env is built — the same loop,
the same physical state, so it is robust to other load on the machine. MuJoCo steps in a thread
pool and is not clocked.

``workers``: the processes the backend's envs are split over (``eadex.backends.make``'s default,
:func:`eadex.backends.auto_workers`: PyBullet from 16 envs on, one per core;
``eadex/backends/subproc.py``). Then raw = each worker stepping its own clients serially, one
worker after another (the serial engine time of all envs, as for one process), the engine share
is not clocked (the clock sees this process only), and peak RSS is this process's plus the sum
of the workers' peaks.

Memory: ``peak_rss_mb`` sums resident sets, so a page that several processes share is counted in
each of them. PyBullet's workers are forked from one template process that built their clients
(:mod:`eadex.backends._fork_template`; Linux), so most of their pages are shared and that sum
overstates what they hold. ``memory_mb`` counts each page once: this process's peak RSS plus the
proportional set size (PSS: a shared page divided among the processes that map it) of the
workers and the template process, summed after the timing. Where there are no workers the two are
the same.

``--compile-step`` builds the env with ``compile_step=True`` (its per-step tensor math through
``torch.compile``, :mod:`eadex.step_math`; compiled before the timing, ``build_s`` includes it);
``--compile-step aot`` with ``compile_step="aot"`` (AOTInductor, :mod:`eadex.step_aot`: compiled
once per graph and kept on disk, so ``build_s`` includes a compilation only on a cold cache);
the ``step`` column says which. Run them to compare on the same machine.

Steps/s counts env control steps (``num_envs`` × steps / s). Writes ``throughput.csv`` and
``throughput.md`` to ``--out`` (default ``results/throughput``)::

    python benchmarks/throughput.py --quick            # < 3 min on 2 cores
    python benchmarks/throughput.py --envs 1 16 64 256 --min-time 5
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common as C  # noqa: E402
import _raw as R  # noqa: E402

COLUMNS = (
    "backend",
    "device",
    "step",
    "num_envs",
    "workers",
    "env_sps",
    "backend_sps",
    "raw_sps",
    "raw_threaded_sps",
    "env_over_raw",
    "backend_over_raw",
    "env_over_backend",
    "env_engine_share",
    "backend_engine_share",
    "build_s",
    "rss_mb",
    "peak_rss_mb",
    "memory_mb",
    "raw_engine",
    "error",
)

#: the Markdown table's columns (a subset of COLUMNS) and their headings
MD_HEADS = {
    "backend": "backend",
    "device": "device",
    "step": "env step",
    "num_envs": "envs",
    "workers": "workers",
    "env_sps": "env steps/s",
    "backend_sps": "backend steps/s",
    "raw_sps": "raw steps/s",
    "raw_threaded_sps": "raw threaded steps/s",
    "env_over_raw": "env / raw",
    "backend_over_raw": "backend / raw",
    "env_over_backend": "env / backend",
    "env_engine_share": "engine share env",
    "backend_engine_share": "engine share backend",
    "build_s": "build (s)",
    "peak_rss_mb": "peak RSS (MB)",
    "memory_mb": "memory (MB)",
}


class EngineClock:
    """Seconds spent inside the engine's step call while ``on`` (PyBullet ``stepSimulation``,
    SAPIEN ``PhysxCpuSystem.step``; nothing for other backends). Install before the env is built
    (the SAPIEN backend binds ``step`` at construction); :meth:`remove` restores the originals."""

    def __init__(self, backend: str) -> None:
        self.seconds = 0.0
        self.on = False
        self.active = False
        self._restore: list[tuple[Any, str, Any]] = []
        if backend == "pybullet":
            import pybullet

            self._patch(pybullet, "stepSimulation")
        elif backend == "sapien":
            from sapien import physx

            self._patch(physx.PhysxCpuSystem, "step")

    def _patch(self, owner: Any, name: str) -> None:
        real = getattr(owner, name)

        def clocked(*args: Any, **kwargs: Any) -> Any:
            if not self.on:
                return real(*args, **kwargs)
            t0 = time.perf_counter()
            try:
                return real(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - t0

        setattr(owner, name, clocked)
        self._restore.append((owner, name, real))
        self.active = True

    def remove(self) -> None:
        for owner, name, real in self._restore:
            setattr(owner, name, real)
        self._restore = []


def timed(
    fn: Callable[[], None], min_time: float, warmup: int = 3, min_iters: int = 5, clock: EngineClock | None = None
) -> tuple[float, int, float]:
    """Call ``fn`` ``warmup`` times, then until ``min_time`` s passed (>= ``min_iters`` calls);
    (seconds, calls, seconds inside the engine's step by ``clock``)."""
    for _ in range(warmup):
        fn()
    n = 0
    if clock is not None:
        clock.seconds, clock.on = 0.0, True
    t0 = time.perf_counter()
    try:
        while True:
            fn()
            n += 1
            dt = time.perf_counter() - t0
            if n >= min_iters and dt >= min_time:
                return dt, n, clock.seconds if clock is not None else 0.0
    finally:
        if clock is not None:
            clock.on = False


def machine_info() -> dict[str, Any]:
    """``_common.machine_info`` plus the MuJoCo Warp stack and the CUDA devices Warp sees."""
    from importlib import metadata

    info = C.machine_info()
    for mod in ("mujoco-warp", "warp-lang"):
        try:
            info[mod] = metadata.version(mod)
        except metadata.PackageNotFoundError:
            info[mod] = "not installed"
    if info["warp-lang"] != "not installed":
        try:
            import warp as wp

            with C.quiet_stdout():  # Warp prints its init banner to stdout (it would break --json output)
                info["cuda_devices"] = ", ".join(f"{d} ({d.name})" for d in wp.get_cuda_devices()) or "none"
        except Exception as e:  # a broken driver must not stop a CPU benchmark
            info["cuda_devices"] = f"unknown ({type(e).__name__})"
    return info


def device_of(sim: Any) -> str:
    """Where a backend steps: the Warp device of ``mujoco_warp`` (``cpu`` / ``cuda:0``), else ``cpu``."""
    dev = getattr(sim, "wp_device", None)
    if dev is None:
        return "cpu"
    name = str(dev)
    return f"{name} ({dev.name})" if getattr(dev, "is_cuda", False) else name


def measure(
    backend: str,
    num_envs: int,
    hand: str,
    obj: str,
    demo_kind: str,
    min_time: float,
    rounds: int = 3,
    compile_step: str | None = None,
) -> dict[str, Any]:
    """Time env / backend / raw stepping of one configuration in this process (see module docstring)."""
    import numpy as np
    import torch

    from eadex.env import EaDexEnv

    torch.set_num_threads(1)
    demo = C.load_demo(hand, obj, demo_kind)
    rss0 = C.current_rss_mb()
    worker_peak = worker_pss = 0.0
    clock = EngineClock(backend)
    t0 = time.perf_counter()
    kind = C.STEP_KINDS[compile_step or "eager"]
    env = EaDexEnv(backend=backend, hand=hand, object=obj, demo=demo, num_envs=num_envs, seed=0, compile_step=kind)
    row: dict[str, Any] = {"backend": backend, "num_envs": num_envs, "device": device_of(env.sim)}
    row["step"] = compile_step or "eager"
    try:
        env.reset()
        zeros = torch.zeros(num_envs, env.action_dim, device=env.device)
        env.step(zeros)  # a compiled step compiles here
        row["build_s"] = time.perf_counter() - t0
        sim = env.sim
        workers = tuple(getattr(sim, "worker_pids", ()))
        row["workers"] = len(workers) or 1
        raw = R.raw_steppers(sim, env.spec.substeps)
        row["raw_engine"] = raw.pop("_engine", "not reachable")  # type: ignore[arg-type]

        def env_step() -> None:
            env.step(zeros)

        def backend_step() -> None:
            sim.step()

        fns: dict[str, Callable[[], None]] = {"env": env_step, "backend": backend_step, **raw}
        best: dict[str, float] = {}
        for _ in range(rounds):  # interleaved rounds, best of: robust to other load on a shared machine
            for key, fn in fns.items():
                env.reset()
                if key == "backend":
                    sim.set_joint_targets(np.array(env._last_targets))
                # the clock sees this process only: a backend stepping in worker processes is not clocked
                in_situ = clock if clock.active and key in ("env", "backend") and not workers else None
                dt, n, engine_s = timed(fn, min_time / rounds, clock=in_situ)
                if num_envs * n / dt > best.get(key, 0.0):
                    best[key] = num_envs * n / dt
                    if in_situ is not None:
                        row[f"{key}_engine_share"] = engine_s / dt
        for key, v in best.items():
            row[f"{key}_sps"] = v
        row["rss_mb"] = C.current_rss_mb() - rss0
        worker_peak = C.peak_rss_of_mb(workers)
        worker_pss = C.pss_of_mb(getattr(sim, "process_pids", ()))  # the workers and their template
    finally:
        env.close()
        clock.remove()
    row["peak_rss_mb"] = C.peak_rss_mb() + worker_peak  # this process and its backend's workers
    row["memory_mb"] = C.peak_rss_mb() + worker_pss if workers else row["peak_rss_mb"]  # each page once
    raw_sps = row.get("raw_sps")
    if raw_sps:
        row["env_over_raw"] = row["env_sps"] / raw_sps
        row["backend_over_raw"] = row["backend_sps"] / raw_sps
    row["env_over_backend"] = row["env_sps"] / row["backend_sps"]
    return row


def run_child(args: argparse.Namespace, backend: str, n: int) -> dict[str, Any]:
    """Measure one configuration in a fresh child process; a crash or timeout becomes the row's error."""
    job = {"backend": backend, "num_envs": n, "hand": args.hand, "obj": args.object, "demo_kind": args.demo}
    job.update(min_time=args.min_time, rounds=args.rounds, compile_step=args.compile_step)
    return C.run_worker(__file__, job, args.timeout)


def write_report(
    out: Path,
    rows: list[dict[str, Any]],
    args: argparse.Namespace,
    info: dict[str, Any],
    skipped: dict[str, str],
    wall: float,
) -> Path:
    """``throughput.csv`` + ``throughput.md`` in ``out``."""
    C.write_csv(out / "throughput.csv", rows, COLUMNS)
    cols = list(MD_HEADS)
    heads = list(MD_HEADS.values())
    md = [
        "# Throughput: EaDexEnv vs backend vs raw engine\n",
        f"Scene: {args.hand} × {args.object} (both hands), demo `{args.demo}`, zero actions; "
        f"control steps per second summed over envs, best of {args.rounds} interleaved rounds of "
        f"≥ {args.min_time / args.rounds:.2f} s each after warm-up. "
        "Ratios are measured in the same process. raw = serial engine loop on the backend's own "
        "model/data (MuJoCo: copies of its MjData) with the same substeps; raw threaded = the same "
        "chunked over a thread pool as the MuJoCo backend does. engine share = fraction of the env "
        "(backend) timing spent inside the engine's step call, clocked in situ (PyBullet, SAPIEN; "
        "PyBullet's raw run has no PD, so its hands sag into other contacts and raw is not "
        "like-for-like).\n",
        C.info_block(info),
        C.markdown_table(rows, cols, heads),
        "\nRaw engine calls: "
        + "; ".join(sorted({f"{r['backend']}: {r.get('raw_engine')}" for r in rows if r.get("raw_engine")}))
        + ".\n",
    ]
    errs = [r for r in rows if r.get("error")]
    if errs or skipped:
        md.append("\n## Not measured\n")
        md += [f"- {b}: {why}\n" for b, why in skipped.items()]
        md += [f"- {r['backend']} × {r['num_envs']} envs: {r['error']}\n" for r in errs]
    md.append(
        f"\nTotal wall time {wall:.0f} s. Reproduce: `python benchmarks/throughput.py "
        f"{'--quick ' if args.quick else ''}{_step_flag(args.compile_step)}--out {out}`.\n"
    )
    return C.atomic_write_text(out / "throughput.md", "".join(md))


def _step_flag(kind: str | None) -> str:
    """The ``--compile-step`` flag that reproduces a run of step ``kind``."""
    return {None: "", "compiled": "--compile-step ", "aot": "--compile-step aot "}[kind]


def main(argv: list[str] | None = None) -> int:
    """Parse arguments, measure every configuration, write the tables."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--backends", nargs="+", default=None, help="default: every known backend")
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 16, 64])
    ap.add_argument("--hand", default="allegro")
    ap.add_argument("--object", default="box")
    ap.add_argument("--demo", choices=("builtin", "hold"), default=None, help="default: builtin when importable")
    ap.add_argument("--min-time", type=float, default=3.0, help="seconds timed per measurement")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved timing rounds; the best is reported")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per configuration before giving up")
    ap.add_argument("--out", type=Path, default=Path("results/throughput"))
    ap.add_argument("--quick", action="store_true", help="short timings (< 3 min in all)")
    ap.add_argument(
        "--compile-step",
        nargs="?",
        const="compiled",
        default=None,
        choices=("compiled", "aot"),
        help="envs with compile_step=True (bare flag or 'compiled', eadex.step_math) or 'aot' (eadex.step_aot)",
    )
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return C.worker_main(args.worker, measure, ("backend", "num_envs"))
    if args.quick:
        args.min_time = min(args.min_time, 1.0)
        args.rounds = min(args.rounds, 2)
        args.timeout = min(args.timeout, 90.0)
    args.demo = args.demo or C.default_demo_kind()
    start = time.time()
    names, skipped = C.backends_to_run(args.backends)
    rows: list[dict[str, Any]] = []
    for b in names:
        for n in args.envs:
            r = run_child(args, b, n)
            rows.append(r)
            msg = r.get("error") or (
                f"env {r['env_sps']:8.0f}  backend {r['backend_sps']:8.0f}  raw {C.fmt(r.get('raw_sps')):>8}  "
                f"env/raw {C.fmt(r.get('env_over_raw'))}  engine share env {C.fmt(r.get('env_engine_share'))} "
                f"backend {C.fmt(r.get('backend_engine_share'))}  peak {r['peak_rss_mb']:.0f} MB"
                f"  memory {r['memory_mb']:.0f} MB"
            )
            print(f"{b:>11} {n:>4} envs on {r.get('device', '?')}: {msg}", flush=True)
    path = write_report(args.out, rows, args, machine_info(), skipped, time.time() - start)
    print(f"wrote {path} and {args.out / 'throughput.csv'} ({time.time() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
