"""The experiment grid of the paper (Fig. 5, Table 1): hands × objects × seeds × {annealing, fixed
weights}, plus the zero-action / open-loop replay baseline of every task; one Ray task each, resumable.

Each run trains PPO (``Trainer``) on ``--backend`` and evaluates the policy (``evaluate_run``); each
baseline evaluates the ``--baselines`` policies (``evaluate_baseline``, default the demo replay) of
its task (hand × object × demo) under exactly the same evaluation: backend, action space,
``--eval-episodes`` episodes, eval seed and eval envs. Annealing and fixed runs of a task share
seed, demo and env-step budget (checked again in the summary). A run's result — status, measured
numbers, its budget (env steps, wall and CPU minutes), or the error text and traceback of a run
that raised — is written atomically to ``OUT/results/{key}.json`` (baselines:
``OUT/baselines/{key}.json``); its run folder is ``OUT/runs/{key}``. Rerunning the same command
skips everything whose result is ``ok`` for the same spec and continues an interrupted run from its
last checkpoint; failures are retried (``--skip-failed`` keeps them). Then ``OUT/summary.md`` (+ CSVs,
:mod:`_grid_summary`) reports baseline / fixed / annealing per task with Wilson 95 % intervals,
the paired anneal − fixed differences with bootstrap intervals, the budget of every run and the
figures (``heatmap_anneal.png``, ``anneal_vs_fixed.png``, ``curves.png``; with ``--arctic`` the
ARCTIC suite scored by ADD-AUC3, ``arctic_add_auc.png``).

The ARCTIC suite is the paper's Table 1 protocol: the Ability hand (``--arctic-hands``, default
``ability`` when that hand is built in) × ``ketchup_use_01``, ``mixer_use_01``, ``waffleiron_use_01``
(``$EADEX_SHARED/data/arctic``; the real ARCTIC objects imported, the sequences retargeted), every
run trained under DexMachina's object curriculum (virtual object controllers whose gains decay,
``eadex.train.curriculum_schedule`` scaled to the budget; ``--no-arctic-curriculum`` drops it) with
the object free to be carried off the platform's footprint (``TaskConfig.free_carry``) and the
sequence played as DexMachina plays it, one ARCTIC frame per 60 Hz control step
(``TaskConfig.demo_playback="frame_per_step"``, twice the recorded speed; ``--arctic-playback
real_time`` plays it as recorded), evaluated without the object controllers. Its two modes are
"curriculum only" (``fixed``: DexMachina's setting) and "curriculum + annealing" (``anneal``: the
paper's), paired by seed, scored by ADD-AUC3
with bootstrap intervals and shown next to DexMachina's published numbers (a different budget)::

    python benchmarks/grid.py --arctic --arctic-only --quick --workers 2       # Table 1, tiny budget
    python benchmarks/grid.py --arctic --arctic-only --iterations 1000 --num-envs 32 --arctic-seeds 0 1 2

Protocols: the default is the CPU-budget one (residual finger actions: a zero action replays the
demo); ``--paper-protocol`` uses DexMachina's action space (absolute finger actions, residual
wrist) and 5 seeds unless ``--seeds`` says otherwise.

Ray: ``ray.init()`` locally with ``--workers`` CPUs (default), or ``--address`` of a running cluster
(every node needs this checkout at the same path and the same venv; the driver passes PYTHONPATH)::

    python benchmarks/grid.py --quick --workers 2              # 3×3×{anneal,fixed} + baselines, tiny budget
    python benchmarks/grid.py --workers 2 --out results/grid   # 3 seeds × 300 iterations × 32 envs
    python benchmarks/grid.py --paper-protocol --out results/grid_paper --address auto
    python benchmarks/grid.py --summary-only --out results/grid   # redraw tables and figures from the JSONs
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import socket
import sys
import time
import traceback
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common as C  # noqa: E402
import _grid_tasks  # noqa: E402
from _grid_results import (  # noqa: E402
    EVAL_SEED,
    BaselineSpec,
    RunSpec,
    Spec,
    baselines_for,
    eval_envs,
    is_finished,
    read_result,
    result_path,
)
from _grid_summary import relative_improvement, summarize  # noqa: E402
from _grid_tasks import (  # noqa: E402
    ARCTIC_HAND,
    ARCTIC_PLAYBACK,
    ARCTIC_QUICK,
    ARCTIC_SEQUENCES,
    annealing_for,
    arctic_sequence_path,
    default_arctic_hands,
    demo_path_for,
    env_object,
    same_run_config,
    task_config,
)

from eadex import hands, objects  # noqa: E402
from eadex.checkpoints import CheckpointStore  # noqa: E402
from eadex.cores import usable_cores  # noqa: E402
from eadex.task import DEMO_PLAYBACKS  # noqa: E402

__all__ = [
    "ARCTIC_SEQUENCES",
    "BaselineSpec",
    "RunSpec",
    "annealing_for",
    "arctic_sequence_path",
    "demo_path_for",
    "env_object",
    "task_config",
    "main",
    "plan",
    "plan_baselines",
    "relative_improvement",
    "run_baseline",
    "run_one",
    "summarize",
]

MODES = ("anneal", "fixed")
#: baseline policies (:data:`eadex.evaluate.BASELINES`): open-loop demo replay, zero actions
BASELINE_POLICIES = ("replay", "zero")
FINGER_ACTIONS = ("residual", "absolute")
#: seeds per task: the CPU-budget default and ``--paper-protocol``'s
DEFAULT_SEEDS = (0, 1, 2)
PAPER_SEEDS = (0, 1, 2, 3, 4)


# ---------------------------------------------------------------------------- one run (in a Ray worker)
def _new_result(spec: Spec, out: Path) -> dict[str, Any]:
    """The result skeleton of a run or baseline (status "failed" until it finishes)."""
    prev = read_result(result_path(out, spec)) or {}
    return {
        "key": spec.key,
        "spec": asdict(spec),
        "status": "failed",
        "attempts": int(prev.get("attempts", 0)) + 1,
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "started_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
    }


def _finish(result: dict[str, Any], spec: Spec, out: Path, t0: float) -> dict[str, Any]:
    """Stamp the wall time and write the result JSON atomically."""
    result["wall_s"] = time.time() - t0
    result["finished_utc"] = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())
    C.write_json(result_path(out, spec), result)
    return result


def run_one(spec_dict: dict[str, Any], out_str: str) -> dict[str, Any]:
    """Train + evaluate one run; write and return its result JSON (an exception becomes status "failed").

    ``result["budget"]``: iterations, envs, steps per env, env steps, training wall minutes (over
    all attempts, from the checkpointed counter), evaluation wall minutes, and the CPU minutes
    (process time, all threads) and wall minutes of this attempt."""
    spec = RunSpec(**spec_dict)
    out = Path(out_str)
    result = _new_result(spec, out)
    t0, cpu0 = time.time(), time.process_time()
    try:
        from eadex.evaluate import evaluate_run
        from eadex.runlog import read_metrics
        from eadex.train import Trainer, load_run_config, measure_replay

        cfg = task_config(spec, out)
        replay = None
        if spec.mode == "anneal" and spec.tau_k is None and (spec.iterations < 60 or spec.tau_k_ratio is not None):
            replay = measure_replay(cfg)
        # sim_workers=1: a Ray task has one CPU, so a PyBullet/SAPIEN backend steps in this process
        cfg = replace(cfg, annealing=annealing_for(spec, cfg.task.rewards, replay), sim_workers=1)
        run_dir = out / "runs" / spec.key
        resume = False
        if CheckpointStore(run_dir / "checkpoints").files():
            try:
                resume = same_run_config(load_run_config(run_dir), cfg)
            except (OSError, ValueError):
                resume = False
        if not resume and run_dir.exists():
            shutil.rmtree(run_dir)
        with C.quiet_stdout():
            trainer = Trainer(cfg, run_dir, resume=resume)
        result["resumed_at_iteration"] = trainer.iteration if resume else None
        result["demo"] = C.demo_identity(trainer.env.demo)
        try:
            metrics = trainer.train()
        finally:
            trainer.close()
        last = metrics[-1] if metrics else {}
        ann = trainer.cfg.resolved_annealing()
        history = read_metrics(run_dir)
        result["train"] = {
            "env_steps": trainer.env_steps,
            "train_s": trainer.wall_time,
            "success_rate_recent": last.get("success_rate_recent"),
            "w_imi": last.get("w_imi"),
            "w_bc": last.get("w_bc"),
            "w_imi_init": ann.w_imi_init,
            "anneal_events": int(sum(float(m.get("annealed") or 0.0) for m in history)),
            "annealing": {k: getattr(ann, k) for k in ("enabled", "tau_k", "t_stable", "window", "e_wait", "cooldown")},
            "reward_con": last.get("reward_con"),
        }
        if trainer.curriculum is not None:
            first = history[0] if history else {}
            result["train"]["curriculum"] = {
                "kp_first": first.get("curr_kp"),
                "kp_last": last.get("curr_kp"),
                "kp_min_before_hard_stop": min(
                    (m["curr_kp"] for m in history if not m.get("curr_cond_hard_stop")), default=None
                ),
                "decays": trainer.curriculum.num_decays,
                "dialbacks": trainer.curriculum.num_dialbacks,
                "zero_epoch": trainer.cfg.curriculum.zero_epoch if trainer.cfg.curriculum else None,
            }
        t1 = time.time()
        n = spec.eval_episodes
        with C.quiet_stdout():
            ev = evaluate_run(run_dir, episodes=n, num_envs=eval_envs(n), seed=spec.eval_seed)
        ev["eval_s"] = time.time() - t1
        ev["eval_envs"] = eval_envs(n)
        result["eval"] = ev
        result["budget"] = {
            "iterations": spec.iterations,
            "num_envs": spec.num_envs,
            "steps_per_env": trainer.train_cfg["num_steps_per_env"],
            "env_steps": trainer.env_steps,
            "train_wall_min": trainer.wall_time / 60.0,
            "eval_wall_min": ev["eval_s"] / 60.0,
            "cpu_min": (time.process_time() - cpu0) / 60.0,
            "attempt_wall_min": (time.time() - t0) / 60.0,
        }
        result["status"] = "ok"
        result["error"] = None
    except Exception as e:
        result["error"] = f"{type(e).__name__}: {e}"
        result["traceback"] = traceback.format_exc()
    return _finish(result, spec, out, t0)


def run_baseline(spec_dict: dict[str, Any], out_str: str) -> dict[str, Any]:
    """Evaluate one baseline (``evaluate_baseline``) under its task's evaluation; write and
    return its result JSON (an exception becomes status "failed")."""
    spec = BaselineSpec(**spec_dict)
    out = Path(out_str)
    result = _new_result(spec, out)
    t0, cpu0 = time.time(), time.process_time()
    try:
        from eadex.evaluate import evaluate_baseline

        cfg = task_config(spec, out)
        env = cfg.make_env(num_envs=1)
        try:
            result["demo"] = C.demo_identity(env.demo)
        finally:
            env.close()
        n = spec.eval_episodes
        with C.quiet_stdout():
            ev = evaluate_baseline(cfg, spec.policy, episodes=n, num_envs=eval_envs(n), seed=spec.eval_seed)
        ev["eval_s"] = time.time() - t0
        ev["eval_envs"] = eval_envs(n)
        result["eval"] = ev
        result["budget"] = {"cpu_min": (time.process_time() - cpu0) / 60.0, "attempt_wall_min": (time.time() - t0) / 60}
        result["status"] = "ok"
        result["error"] = None
    except Exception as e:
        result["error"] = f"{type(e).__name__}: {e}"
        result["traceback"] = traceback.format_exc()
    return _finish(result, spec, out, t0)


# ---------------------------------------------------------------------------- planning and dispatch
def plan(args: argparse.Namespace) -> list[RunSpec]:
    """Every run of the requested grid (low-cost demos, then ARCTIC when requested and available);
    ``args`` as :func:`resolve_args` leaves them (unset protocol fields: the CPU-budget defaults)."""
    common = dict(
        backend=args.backend,
        iterations=args.iterations,
        num_envs=args.num_envs,
        eval_episodes=args.eval_episodes,
        tau_k=args.tau_k,
        tau_k_ratio=getattr(args, "tau_k_ratio", None),
        demo_weight=getattr(args, "demo_weight", None),
        finger_action=getattr(args, "finger_action", None) or "residual",
        eval_seed=getattr(args, "eval_seed", EVAL_SEED),
    )
    tasks = (
        [tuple(t.split(":", 1)) for t in args.tasks]
        if args.tasks
        else [(h, o) for h in args.hands for o in args.objects]
    )
    specs = [
        RunSpec(hand=h, object=o, seed=s, mode=m, demo=args.demo, **common)  # type: ignore[arg-type]
        for h, o in tasks
        for s in args.seeds or DEFAULT_SEEDS
        for m in args.modes
    ]
    if getattr(args, "arctic_only", False):
        specs = []
    if args.arctic:
        arctic = dict(
            curriculum=not getattr(args, "no_arctic_curriculum", False),
            clip=getattr(args, "arctic_clip", None),
            playback=getattr(args, "arctic_playback", ARCTIC_PLAYBACK),
        )
        for seq in args.arctic_sequences:
            obj = seq.split("_", 1)[0]
            specs += [
                RunSpec(hand=h, object=obj, seed=s, mode=m, demo=f"arctic:{seq}", suite="arctic", **common, **arctic)  # type: ignore[arg-type]
                for h in args.arctic_hands
                for s in args.arctic_seeds or PAPER_SEEDS
                for m in args.modes
            ]
    return specs


def plan_baselines(specs: list[RunSpec], policies: list[str]) -> list[BaselineSpec]:
    """One baseline per policy and task (hand × object × demo) of ``specs``, evaluated like its runs."""
    return baselines_for(specs, policies)


def _failed_result(spec: Spec, out: Path, error: str) -> dict[str, Any]:
    """Result JSON for a run whose worker died (written by the driver)."""
    prev = read_result(result_path(out, spec)) or {}
    res = {
        "key": spec.key,
        "spec": asdict(spec),
        "status": "failed",
        "error": error,
        "attempts": int(prev.get("attempts", 0)) + 1,
        "finished_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
    }
    C.write_json(result_path(out, spec), res)
    return res


def _progress(res: dict[str, Any]) -> str:
    """One line about a finished result: its success rate and Wilson interval, or its error."""
    if res["status"] != "ok":
        return f"FAILED {str(res.get('error', ''))[:120]}"
    ev = res.get("eval") or {}
    if (res.get("spec") or {}).get("suite") == "arctic" and ev.get("add_auc3") is not None:
        return f"ADD-AUC3 {100 * ev['add_auc3']:.1f} % over {ev.get('episodes')} episodes"
    lo, hi = ev.get("success_ci95") or (math.nan, math.nan)
    rate = ev.get("success_rate", math.nan)
    return f"success {rate:.2f} [{lo:.2f}, {hi:.2f}] of {ev.get('episodes')} episodes"


def dispatch(specs: list[Spec], out: Path, workers: int, address: str | None) -> list[dict[str, Any]]:
    """Run ``specs`` (runs and baselines) as Ray tasks (one CPU each); returns their results as they finish."""
    import ray

    own = not ray.is_initialized()
    if own:
        here = str(Path(__file__).resolve().parent)
        pypath = os.pathsep.join(
            [here, str(C.REPO)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])
        )
        kw: dict[str, Any] = {
            "runtime_env": {"env_vars": {"PYTHONPATH": pypath}},
            "include_dashboard": False,
            "log_to_driver": False,
            "configure_logging": False,
        }
        if address:
            ray.init(address=address, **kw)
        else:
            ray.init(num_cpus=workers, **kw)
    try:
        train = ray.remote(num_cpus=1, max_retries=0)(run_one)
        base = ray.remote(num_cpus=1, max_retries=0)(run_baseline)
        pending = {
            (base if isinstance(s, BaselineSpec) else train).remote(asdict(s), str(out.resolve())): s for s in specs
        }
        results = []
        t0 = time.time()
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            ref = done[0]
            spec = pending.pop(ref)
            try:
                res = ray.get(ref)
            except Exception as e:  # the worker died (segfault, OOM kill): record it, go on
                res = _failed_result(spec, out, f"worker died: {type(e).__name__}: {str(e)[:300]}")
            results.append(res)
            print(
                f"[{len(results):3d}/{len(specs)}] {time.time() - t0:6.0f} s  {spec.key:<40} {_progress(res)}",
                flush=True,
            )
        return results
    finally:
        if own:
            ray.shutdown()


# ---------------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    """Arguments of the grid script."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hands", nargs="+", default=list(hands.names()))
    ap.add_argument("--objects", nargs="+", default=list(objects.names()))
    ap.add_argument(
        "--tasks", nargs="+", default=None, metavar="HAND:OBJECT", help="these tasks instead of --hands × --objects"
    )
    ap.add_argument("--seeds", type=int, nargs="+", default=None, help="default 0 1 2 (--paper-protocol: 0 … 4)")
    ap.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES))
    ap.add_argument("--backend", default="mujoco")
    ap.add_argument("--iterations", type=int, default=300, help="PPO iterations per run")
    ap.add_argument("--num-envs", type=int, default=32)
    ap.add_argument("--eval-episodes", type=int, default=50, help="evaluation episodes per run and baseline")
    ap.add_argument("--eval-seed", type=int, default=EVAL_SEED, help="evaluation seed (runs and baselines)")
    ap.add_argument(
        "--baselines",
        nargs="*",
        choices=BASELINE_POLICIES,
        default=None,
        help="baseline policies per task (default: replay; --paper-protocol: replay zero; none: no baseline)",
    )
    ap.add_argument(
        "--finger-action",
        choices=FINGER_ACTIONS,
        default=None,
        help="finger action space (default residual, the CPU-budget option; --paper-protocol: absolute)",
    )
    ap.add_argument(
        "--paper-protocol",
        action="store_true",
        help="DexMachina-style action space (absolute finger actions, residual wrist) and 5 seeds by default",
    )
    ap.add_argument("--tau-k", type=float, default=None, help="annealing threshold τ_k (default: the trainer's)")
    ap.add_argument(
        "--tau-k-ratio",
        type=float,
        default=None,
        help="τ_k = this × each task's demo-replay contact reward (default: TAU_K_RATIO, 1.0; not with --tau-k)",
    )
    ap.add_argument(
        "--demo-weight",
        type=float,
        default=None,
        help="initial imitation and BC reward weights w_imi = w_bc (fixed runs keep them; 0: no demo reward terms; "
        "default: RewardConfig's)",
    )
    ap.add_argument("--demo", choices=("builtin", "hold"), default=None, help="default: builtin when importable")
    ap.add_argument("--arctic", action="store_true", help="also run the ARCTIC suite (paper Table 1, ADD-AUC3)")
    ap.add_argument("--arctic-only", action="store_true", help="with --arctic: only the ARCTIC suite")
    ap.add_argument(
        "--arctic-hands",
        nargs="+",
        default=default_arctic_hands(),
        help=f"default: {ARCTIC_HAND} (Table 1's hand) when built in, else every hand",
    )
    ap.add_argument("--arctic-sequences", nargs="+", default=list(ARCTIC_SEQUENCES))
    ap.add_argument("--arctic-seeds", type=int, nargs="+", default=None, help="default 0 … 4")
    ap.add_argument(
        "--arctic-clip",
        default=None,
        metavar="START-END",
        help="train and evaluate on frames [START, END) of each ARCTIC sequence (30 fps), like DexMachina's --clip "
        f"(default: the whole sequence; --quick: {ARCTIC_QUICK[3]})",
    )
    ap.add_argument(
        "--arctic-playback",
        choices=DEMO_PLAYBACKS,
        default=ARCTIC_PLAYBACK,
        help="TaskConfig.demo_playback of the ARCTIC suite (default frame_per_step: DexMachina's, one ARCTIC frame "
        "per 60 Hz control step, whose numbers Table 1 prints next to ours; real_time: as recorded, half as fast)",
    )
    ap.add_argument(
        "--no-arctic-curriculum",
        action="store_true",
        help="ARCTIC runs without DexMachina's object curriculum (annealing vs fixed weights alone)",
    )
    ap.add_argument("--workers", type=int, default=usable_cores(), help="local Ray CPUs (one run each)")
    ap.add_argument("--address", default=None, help="Ray cluster address (default: start Ray locally)")
    ap.add_argument("--out", type=Path, default=Path("results/grid"))
    ap.add_argument(
        "--max-runs", type=int, default=None, help="launch at most this many pending training runs (+ their baselines)"
    )
    ap.add_argument("--skip-failed", action="store_true", help="do not retry runs that failed before")
    ap.add_argument("--summary-only", action="store_true", help="only redraw the summary from existing results")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="the full 3×3×{anneal,fixed} grid + baselines, 1 seed, tiny budget (about 10–15 min on 2 cores); "
        f"ARCTIC: {ARCTIC_QUICK[0]} iterations × {ARCTIC_QUICK[1]} envs, {ARCTIC_QUICK[2]} eval episodes, "
        f"sequence frames {ARCTIC_QUICK[3]}",
    )
    return ap


def resolve_args(args: argparse.Namespace) -> argparse.Namespace:
    """Fill the protocol-dependent defaults (seeds, finger action, baselines) and ``--quick``."""
    ratio = getattr(args, "tau_k_ratio", None)
    if ratio is not None and getattr(args, "tau_k", None) is not None:
        raise SystemExit("grid: --tau-k and --tau-k-ratio both set τ_k: give one")
    if ratio is not None and not (math.isfinite(ratio) and ratio >= 0):
        raise SystemExit(f"grid: --tau-k-ratio must be a finite number >= 0, got {ratio}")
    w = getattr(args, "demo_weight", None)
    if w is not None and not (math.isfinite(w) and w >= 0):
        raise SystemExit(f"grid: --demo-weight must be a finite number >= 0, got {w}")
    for t in args.tasks or []:
        h, _, o = t.partition(":")
        if h not in hands.names() or o not in objects.names():
            raise SystemExit(
                f"grid: --tasks {t!r}: expected HAND:OBJECT, HAND in {list(hands.names())}, "
                f"OBJECT in {list(objects.names())}"
            )
    if getattr(args, "arctic_clip", None):
        try:
            _grid_tasks.parse_clip(args.arctic_clip)
        except ValueError as e:
            raise SystemExit(f"grid: --arctic-clip: {e}") from None
    paper = bool(args.paper_protocol)
    if args.finger_action is None:
        args.finger_action = "absolute" if paper else "residual"
    if args.baselines is None:
        args.baselines = list(BASELINE_POLICIES) if args.finger_action == "absolute" else ["replay"]
    if args.quick and getattr(args, "arctic_only", False):
        args.iterations, args.num_envs, args.eval_episodes, clip = ARCTIC_QUICK
        args.arctic_clip = args.arctic_clip or clip
        args.seeds = args.seeds or [0]
        args.arctic_seeds = args.arctic_seeds or [0]
    elif args.quick:
        args.iterations, args.num_envs, args.eval_episodes = 60, 16, 16
        args.seeds = args.seeds or [0]
        args.arctic_seeds = args.arctic_seeds or [0]
        args.arctic_hands = args.arctic_hands[:1]
        args.arctic_clip = args.arctic_clip or ARCTIC_QUICK[3]
    args.seeds = list(args.seeds or (PAPER_SEEDS if paper else DEFAULT_SEEDS))
    args.arctic_seeds = list(args.arctic_seeds or PAPER_SEEDS)
    args.demo = args.demo or C.default_demo_kind()
    return args


def main(argv: list[str] | None = None) -> int:
    """Plan, skip finished runs and baselines, dispatch the rest through Ray, summarise."""
    args = resolve_args(build_parser().parse_args(argv))
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    if args.demo == "hold":
        notes.append(
            "demo `hold` (built-in demos not importable): the lid never opens in the reference, so "
            "success stays near 0; these numbers test the machinery, not the method"
        )
    if args.arctic:
        fn, why = _grid_tasks.arctic_builder()
        if fn is None:
            notes.append(f"ARCTIC suite skipped: {why}")
            args.arctic = False
        else:
            try:
                for seq in args.arctic_sequences:
                    arctic_sequence_path(seq)
            except FileNotFoundError as e:
                notes.append(f"ARCTIC suite skipped: {e}")
                args.arctic = False
    specs = plan(args)
    baselines = plan_baselines(specs, args.baselines)
    todo = [s for s in specs if not is_finished(out, s, args.skip_failed)]
    if args.max_runs is not None:
        todo = todo[: args.max_runs]
    base_todo = [b for b in baselines if not is_finished(out, b, args.skip_failed)]
    n_all, n_todo = len(specs) + len(baselines), len(todo) + len(base_todo)
    print(f"{len(specs)} runs + {len(baselines)} baselines planned, {n_todo} of {n_all} to run -> {out}", flush=True)
    jobs: list[Spec] = [*base_todo, *todo]
    if jobs and not args.summary_only:
        for spec in jobs:  # import the ARCTIC objects and retarget their sequences once, before the workers need them
            env_object(spec, out)
            if spec.suite == "arctic":
                demo_path_for(spec, out)
        try:
            import ray  # noqa: F401
        except ImportError:
            print("grid: ray is not installed: pip install 'ray>=2.9' (the 'sweep' extra)", file=sys.stderr)
            return 2
        dispatch(jobs, out, args.workers, args.address)
    path = summarize(out, specs, notes, args, baselines)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
