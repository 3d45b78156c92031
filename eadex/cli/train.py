"""``eadex train``, ``eadex eval``, ``eadex plot``."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any


def _fmt(v: float) -> str:
    return "  -  " if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:5.2f}"


def _line(label: str, res: dict[str, Any]) -> str:
    lo, hi = res["success_ci95"]
    add = f", ADD-AUC3 {res['add_auc3']:.3f}" if "add_auc3" in res else ""
    return (
        f"{label}: success {res['success_rate'] * 100:5.1f}% [95% CI {lo * 100:.1f}–{hi * 100:.1f}] "
        f"over {res['episodes']} episodes, mean final lid angle {res['final_angle_mean_deg']:.1f}°{add}"
    )


#: flag names of config sections that differ from their field name
RENAME = {"annealing": "anneal"}
#: ``eadex train``'s own default budget (TrainConfig's is 100)
CLI_ITERATIONS = 60


def _existing_or(names: Any, what: str) -> Any:
    """argparse type: a registry name, or the path of an existing folder/file (hand or object folder)."""

    def convert(s: str) -> str:
        known = names()
        if s in known or Path(s).exists():
            return s
        raise argparse.ArgumentTypeError(f"expected one of {', '.join(known)} or {what}, got {s!r}")

    convert.__name__ = what
    return convert


def _field_opts() -> dict[str, Any]:
    """Per-field flag options of ``eadex train``: registry choices, the legacy flag names, and the
    annealing and curriculum defaults as a run resolves them."""
    from eadex import backends, hands, objects
    from eadex.config_args import FieldOpts
    from eadex.train import annealing_schedule, curriculum_schedule, to_jsonable

    window, e_wait, cooldown = annealing_schedule(CLI_ITERATIONS)
    scaled = f"scaled to --iterations (%s for {CLI_ITERATIONS})"
    curr = to_jsonable(curriculum_schedule(CLI_ITERATIONS))
    curr_scaled = ("wait_epochs", "deque_len", "cooldown", "dialback_min_epochs", "interval", "zero_epoch")
    curr_opts = {f"curriculum.{k}": FieldOpts(default=scaled % curr[k]) for k in curr_scaled}
    curr_opts.update(
        {f"curriculum.{k}": FieldOpts(default=f"{v} (--curriculum)") for k, v in curr.items() if k not in curr_scaled}
    )
    return {
        **curr_opts,
        "hand": FieldOpts(
            type=_existing_or(hands.names, "a hand folder"),
            metavar="HAND",
            help=f"robot hands: {', '.join(hands.names())}, or a hand folder",
        ),
        "object": FieldOpts(
            type=_existing_or(objects.names, "an imported object folder"),
            metavar="OBJECT",
            help=f"articulated object: {', '.join(objects.names())}, or an imported object folder",
        ),
        "backend": FieldOpts(choices=backends.names(), help="simulator"),
        "iterations": FieldOpts(default=str(CLI_ITERATIONS)),
        "demo_path": FieldOpts(flags=("--demo", "--demo-path"), metavar="NPZ", default="the built-in demo"),
        "time_limit_s": FieldOpts(flags=("--time-limit", "--time-limit-s"), metavar="SECONDS"),
        "task.finger_action": FieldOpts(choices=("residual", "absolute")),
        "task.nonfinite_actions": FieldOpts(choices=("raise", "zero")),
        "annealing.window": FieldOpts(default=scaled % window),
        "annealing.e_wait": FieldOpts(default=scaled % e_wait),
        "annealing.cooldown": FieldOpts(default=scaled % cooldown),
        "annealing.tau_k": FieldOpts(default="calibrated: 1.0 x the open-loop demo replay's contact reward"),
        "annealing.t_stable": FieldOpts(default="calibrated: 0.9 x the open-loop demo replay's episode length"),
        "annealing.w_imi_init": FieldOpts(default="--task.rewards.w-imi"),
        "annealing.w_bc_init": FieldOpts(default="--task.rewards.w-bc"),
    }


def _add_config_flags(p: argparse.ArgumentParser) -> None:
    """One flag per field of the run's config (:mod:`eadex.config_args`)."""
    from eadex.config_args import add_arguments
    from eadex.train import TrainConfig

    add_arguments(p, TrainConfig, opts=_field_opts(), rename=RENAME)


class _TrainParser(argparse.ArgumentParser):
    """``eadex train``'s parser: its config flags need the config dataclasses (which import torch),
    so they are added when ``train`` is parsed or its help shown, not whenever ``eadex`` starts."""

    _populated = False

    def _populate(self) -> None:
        if not self._populated:
            self._populated = True
            _add_config_flags(self)

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:  # type: ignore[override]
        self._populate()
        return super().parse_known_args(args, namespace)

    def format_help(self) -> str:
        self._populate()
        return super().format_help()

    def format_usage(self) -> str:
        self._populate()
        return super().format_usage()


def read_config_file(path: str | Path) -> dict[str, Any]:
    """The JSON object of ``--config`` (a run folder means its ``config.json``): all of a run's
    config, or any subset of its fields. Checked against the config's fields and types here."""
    from eadex.config_args import build
    from eadex.train import TrainConfig
    from eadex.train_config import read_config_json

    p = Path(path)
    if p.is_dir():
        p = p / "config.json"
    if not p.is_file():
        raise FileNotFoundError(f"--config {path}: no such file")
    try:
        data = read_config_json(p)
    except ValueError as e:
        raise ValueError(f"--config {e}") from None
    checked, ann = _split_annealing(dict(data))
    build(TrainConfig, _resolve_curriculum(checked, False), f"{p}: config")
    if ann:
        _check_annealing(ann, f"{p}: config.annealing")
    return data


def _split_annealing(data: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """(config without a *partial* annealing section, that section): a partial section holds
    overrides laid on the schedule the run resolves; a complete one (a saved run's) stays."""
    from dataclasses import fields

    from eadex.rewards.annealing import AnnealingConfig

    ann = data.get("annealing")
    if isinstance(ann, dict) and set(ann) != {f.name for f in fields(AnnealingConfig)}:
        data = {k: v for k, v in data.items() if k != "annealing"}
        return data, ann
    return data, None


def _resolve_curriculum(data: dict[str, Any], enable: bool) -> dict[str, Any]:
    """``data`` with its curriculum section resolved: a partial one (``--curriculum.*`` flags, a
    JSON subset) or ``enable`` (``--curriculum``) is laid on :func:`curriculum_schedule` for the
    run's iterations; a complete one (a saved run's) or none stays."""
    from dataclasses import fields

    from eadex.config_args import merge
    from eadex.rewards.curriculum import CurriculumConfig
    from eadex.train import curriculum_schedule, to_jsonable

    cur = data.get("curriculum")
    complete = isinstance(cur, dict) and set(cur) == {f.name for f in fields(CurriculumConfig)}
    if complete or not (enable or isinstance(cur, dict)):
        return data
    base = to_jsonable(curriculum_schedule(int(data.get("iterations", CLI_ITERATIONS))))
    return {**data, "curriculum": merge(base, cur if isinstance(cur, dict) else {})}


def _check_annealing(over: dict[str, Any], where: str) -> None:
    from eadex.config_args import build
    from eadex.rewards.annealing import AnnealingConfig
    from eadex.rewards.config import RewardConfig
    from eadex.train import default_annealing, to_jsonable
    from eadex.train_config import floored_overrides

    base = to_jsonable(default_annealing(RewardConfig(), CLI_ITERATIONS))
    build(AnnealingConfig, {**base, **floored_overrides(over)}, where)


def train_config_from_args(args: argparse.Namespace) -> tuple[Any, dict[str, Any] | None]:
    """A new run's (TrainConfig, annealing overrides) from ``eadex train``'s arguments: the
    defaults, then ``--config FILE``, then every config flag given."""
    from eadex.config_args import build, merge, overrides
    from eadex.train import TrainConfig

    data: dict[str, Any] = {"iterations": CLI_ITERATIONS}
    if args.config:
        data = merge(data, read_config_file(args.config))
    data = merge(data, overrides(args))
    data, ann = _split_annealing(_resolve_curriculum(data, args.curriculum))
    if args.no_anneal:
        ann = {**(ann or {}), "enabled": False}
    if args.video and not data.get("video_every"):
        data["video_every"] = max(1, int(data.get("iterations", CLI_ITERATIONS)) // 5)
    if ann:
        _check_annealing(ann, "config.annealing")
    return build(TrainConfig, data, "config"), ann


def _resumed_config(args: argparse.Namespace, run_dir: Path) -> tuple[Any, Any]:
    """The config ``--resume run_dir`` continues (with the allowed overrides) and the checkpoint it
    resumes from, read once (:class:`eadex.checkpoints.Found`)."""
    from eadex.checkpoints import CheckpointStore
    from eadex.config_args import build, flag_name, flatten, overrides
    from eadex.train import TrainConfig, to_jsonable
    from eadex.train_config import RESUMABLE, resumed_run_config

    over = flatten(overrides(args))
    bad = [flag_name(k, RENAME) for k in over if k not in RESUMABLE]
    bad += ["--config"] * bool(args.config) + ["--no-anneal"] * bool(args.no_anneal)
    bad += ["--curriculum"] * bool(args.curriculum) + ["--video"] * bool(args.video)
    bad += ["--run-dir"] * bool(args.run_dir) + ["--overwrite"] * bool(args.overwrite)  # the run is RUN, in place
    if bad:
        raise ValueError(
            f"--resume continues {run_dir} with its own config: {', '.join(bad)} would change it "
            f"(start a new run from it instead: --config {run_dir / 'config.json'} {' '.join(bad)} ...)"
        )
    found = CheckpointStore(run_dir / "checkpoints").newest_valid()
    cfg = resumed_run_config(run_dir, found)  # with the budget a resume extended, unless --iterations says
    return build(TrainConfig, {**to_jsonable(cfg), **over}, "config"), found


def _train(args: argparse.Namespace) -> int:
    from eadex.evaluate import evaluate_baseline, evaluate_run
    from eadex.io import atomic_write_text
    from eadex.train import CALIBRATION_EPISODES, Trainer

    try:
        if args.resume:
            run_dir = Path(args.resume)
            cfg, found = _resumed_config(args, run_dir)
            trainer = Trainer(cfg, run_dir, resume=found)
            print(trainer.resume_note)
        else:
            cfg, ann = train_config_from_args(args)
            run_dir = Path(
                args.run_dir
                or f"runs/{Path(cfg.hand).name}-{Path(cfg.object).name}-{cfg.backend}-s{cfg.seed}-"
                f"{time.strftime('%Y%m%d-%H%M%S')}"
            )
            trainer = Trainer(cfg, run_dir, overwrite=args.overwrite, annealing_overrides=ann)
    except ModuleNotFoundError as e:  # e.g. --logger wandb without wandb
        print(f"eadex train: error: {e}", file=sys.stderr)
        return 1
    cfg = trainer.cfg
    print(f"run: {run_dir}  ({cfg.hand} × {cfg.object} on {cfg.backend}, {cfg.num_envs} envs, seed {cfg.seed})")
    print(f"logger: {cfg.logger} (in {run_dir}); config: {run_dir / 'config.json'}")
    env = trainer.env
    print(f"obs_dim {env.obs_dim}  action_dim {env.action_dim}  episode {env.max_episode_steps} steps")

    def progress(m: dict[str, Any]) -> None:
        print(
            f"[{int(m['epoch']) + 1:4d}/{cfg.iterations}] steps {int(m['env_steps']):8d}  {m['fps']:6.0f} st/s  "
            f"r {m['reward_total']:6.3f}  task {m['reward_task']:.3f} con {m['reward_con']:.3f}  "
            f"angle {_fmt(math.degrees(m['final_angle']) if not math.isnan(m['final_angle']) else math.nan)}°  "
            f"succ {_fmt(m['success_rate'])}  w_imi {m['w_imi']:.3f} w_bc {m['w_bc']:.3f}"
            + (f"  object kp {m['curr_kp']:.1f}" if "curr_kp" in m else ""),
            flush=True,
        )

    if cfg.curriculum is not None:
        c = cfg.curriculum
        print(
            f"object curriculum: kp {c.kp_init:g} kv {c.kv_init:g} force range {c.force_range_init:g}, {c.schedule} "
            f"decay after epoch {c.wait_epochs} (window {c.deque_len}, cooldown {c.cooldown}), zero after epoch "
            f"{c.zero_epoch}; evaluation without it"
        )

    if trainer.replay is not None:
        rp, sched = trainer.replay, trainer.cfg.resolved_annealing()
        print(
            f"annealing calibrated on {CALIBRATION_EPISODES} open-loop replay episodes: "
            f"contact reward {rp['reward_con']:.3f}, "
            f"episode {rp['episode_length']:.0f} steps -> tau_k {sched.tau_k:.4f}, T_stable {sched.t_stable:.0f}"
        )
    trainer.train(progress=None if args.quiet else progress)
    trainer.close()
    n = args.eval_episodes
    base = evaluate_baseline(trainer.cfg, "replay", episodes=n)
    zero = evaluate_baseline(trainer.cfg, "zero", episodes=n)
    res = evaluate_run(run_dir, episodes=n)
    atomic_write_text(run_dir / "eval.json", json.dumps({"trained": res, "replay": base, "zero": zero}, indent=2))
    print(_line("demo replay (open loop)", base))
    print(_line("zero action            ", zero))
    print(_line("trained policy         ", res))
    print(f"run folder: {run_dir}")
    return 0


def _eval(args: argparse.Namespace) -> int:
    from eadex.evaluate import evaluate_baseline, evaluate_run
    from eadex.train import TrainConfig

    kw: dict[str, Any] = {"episodes": args.episodes, "num_envs": args.num_envs, "seed": args.seed}
    if args.video is not None:
        from eadex.video import FFmpegNotFoundError, h264_encoder

        try:
            h264_encoder()  # before the evaluation, not after it
        except FFmpegNotFoundError as e:
            print(f"eadex eval: error: --video: {e}", file=sys.stderr)
            return 1
        kw.update(video=args.video, video_episodes=args.video_episodes)
    if args.policy:
        if args.run:
            raise ValueError("give either a run folder or --policy, not both")
        if args.stochastic:
            raise ValueError("--stochastic samples a trained run's actor; the baseline policies have none")
        cfg = TrainConfig(hand=args.hand, object=args.object, backend=args.backend or "mujoco", demo_path=args.demo)
        res = evaluate_baseline(cfg, args.policy, **kw)
    elif args.run:
        res = evaluate_run(args.run, backend=args.backend, stochastic=args.stochastic, **kw)
    else:
        raise ValueError("nothing to evaluate: give a run folder, or --policy zero|replay with --hand/--object")
    if args.json:
        print(json.dumps(res))
    else:
        label = f"{res['hand']} × {res['object']} on {res['backend']}, {res['policy']}"
        print(_line(label, res))
        for v in res.get("videos", ()):
            print(f"video: {v['path']} ({v['frames']} frames at {v['fps']:.0f} fps, env {v['env']})")
    return 0


def plot_run(run_dir: Path, out: Path | None = None) -> Path:
    """PNG of reward terms, success and annealing weights (and the curriculum's object-controller
    gain) over epochs (from metrics.jsonl)."""
    import matplotlib

    from eadex.runlog import read_metrics

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = run_dir / "metrics.jsonl"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: no metrics to plot")
    rows = read_metrics(run_dir)
    if not rows:
        raise ValueError(f"{path} is empty")
    ep = [r["epoch"] for r in rows]

    def col(k: str) -> list[float]:
        return [math.nan if r.get(k) is None else r[k] for r in rows]

    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    for k in ("task", "imi", "bc", "con", "total"):
        ax[0].plot(ep, col(f"reward_{k}"), label=k)
    ax[0].set_title("reward terms (per step)")
    ax[0].legend()
    ax[1].plot(ep, col("success_rate"), ".", label="success (epoch)")
    ax[1].plot(ep, col("success_rate_recent"), label="success (recent 200 episodes)")
    ax[1].set_ylim(-0.05, 1.05)
    ax[1].set_title("success")
    ax[1].legend()
    ax[2].plot(ep, col("w_imi"), label="w_imi")
    ax[2].plot(ep, col("w_bc"), label="w_bc")
    ax[2].set_title("demonstration weights (annealing)")
    ax[2].legend()
    if "curr_kp" in rows[0]:  # the object curriculum's mean controller gain
        kp = ax[2].twinx()
        kp.plot(ep, col("curr_kp"), color="k", ls="--", label="object kp (curriculum)")
        kp.set_ylabel("object controller kp (N/m)")
        kp.legend(loc="lower left")
        ax[2].set_title("demonstration weights (annealing) and object-controller gain (curriculum)")
    for a in ax:
        a.set_xlabel("epoch")
    fig.tight_layout()
    out = out or run_dir / "training.png"
    if out.is_dir():
        out = out / "training.png"
    elif out.suffix.lower().lstrip(".") not in fig.canvas.get_supported_filetypes():
        out = out.with_name(out.name + ".png")  # matplotlib adds it silently: name the file written
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def _at_least_one(text: str) -> int:
    """An argparse type: an integer >= 1 (refused before anything runs)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {n}")
    return n


def _plot(args: argparse.Namespace) -> int:
    out = plot_run(Path(args.run), Path(args.output) if args.output else None)
    print(out)
    return 0


def register(sub: Any) -> None:
    """Add ``train``, ``eval`` and ``plot``."""
    p = sub.add_parser(
        "train",
        help="train a policy with PPO (rsl-rl's OnPolicyRunner) + demonstration annealing",
        usage="eadex train [-h] [--config FILE | --resume RUN] [--run-dir DIR] [--FIELD VALUE ...]",
        description="Train a policy. Every field of the run's config is a flag (--ppo.*, --task.*, "
        "--task.rewards.*, --anneal.*, --curriculum.*); --config FILE starts from a saved config.json (or a JSON "
        "subset), flags override it. Booleans take true/false, optional fields none, tuples several values, "
        "dicts KEY=VALUE pairs. Annealing (on unless --no-anneal) and the object curriculum (--curriculum) "
        "compose: either, both or neither.",
    )
    p.__class__ = _TrainParser  # config flags on first use (see _TrainParser)
    g = p.add_argument_group("run folder and evaluation")
    g.add_argument(
        "--run-dir", default=None, help="the run folder (default: runs/<hand>-<object>-<backend>-s<seed>-<time>)"
    )
    g.add_argument(
        "--config", default=None, metavar="FILE", help="start from this config.json (or a run folder, or a JSON subset)"
    )
    g.add_argument(
        "--no-anneal", action="store_true", help="fixed demonstration weights (ablation; = --anneal.enabled false)"
    )
    g.add_argument(
        "--curriculum",
        action="store_true",
        help="DexMachina's object curriculum (virtual object controllers whose gains decay as the rewards pass "
        "thresholds), its schedule scaled to --iterations; --curriculum.* flags change it (and imply it)",
    )
    g.add_argument(
        "--video",
        action="store_true",
        help="H.264 evaluation clips every fifth of the iterations (and at the end) into RUN/videos and "
        "TensorBoard (same as --video-every N)",
    )
    g.add_argument("--resume", default=None, metavar="RUN", help="continue a run from its last checkpoint")
    g.add_argument("--overwrite", action="store_true", help="replace an existing run in --run-dir")
    g.add_argument(
        "--eval-episodes",
        type=_at_least_one,
        default=50,
        help="evaluation episodes (replay and trained) (default: 50)",
    )
    g.add_argument("--quiet", action="store_true", help="no per-iteration progress line")
    p.set_defaults(func=_train)

    e = sub.add_parser(
        "eval",
        help="success rate with its 95%% interval (and ADD-AUC) of a trained run or a baseline policy",
        description="eadex eval RUN | eadex eval --policy zero|replay --hand H --object O",
    )
    e.add_argument("run", nargs="?", default=None, help="run folder (omit with --policy)")
    e.add_argument("--policy", choices=("zero", "replay"), default=None, help="evaluate a baseline instead of a run")
    e.add_argument("--hand", default="allegro", help="with --policy")
    e.add_argument("--object", default="box", help="with --policy")
    e.add_argument("--demo", default=None, help="with --policy: a RetargetedDemo .npz (default: the built-in demo)")
    e.add_argument("--backend", default=None, help="backend (default: the run's, or mujoco)")
    e.add_argument("--episodes", type=int, default=50, help="distinct evaluation episodes (default 50)")
    e.add_argument("--num-envs", type=int, default=10)
    e.add_argument("--seed", type=int, default=12345, help="evaluation seed (draws the episodes' set-ups)")
    e.add_argument("--json", action="store_true")
    e.add_argument(
        "--stochastic",
        action="store_true",
        help="sample actions from the actor's Gaussian as in training (a diagnostic; default: its mean action)",
    )
    e.add_argument(
        "--video",
        default=None,
        metavar="PATH_OR_DIR",
        help="also film the first evaluated episode(s) as H.264 MP4: a .mp4 path, or a folder (MuJoCo-rendered "
        "on every backend)",
    )
    e.add_argument("--video-episodes", type=int, default=1, help="with --video: how many episodes to film (default 1)")
    e.set_defaults(func=_eval)

    pl = sub.add_parser("plot", help="PNG of reward terms, success and annealing weights")
    pl.add_argument("run")
    pl.add_argument("-o", "--output", default=None)
    pl.set_defaults(func=_plot)
