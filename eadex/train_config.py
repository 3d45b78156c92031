"""A training run's configuration: :class:`TrainConfig` (hand, object, backend, budget, seed,
logger) with the task (:class:`~eadex.task.TaskConfig`, its rewards), PPO (:class:`PPOConfig`),
annealing (:class:`~eadex.rewards.annealing.AnnealingConfig`) and object-curriculum
(:class:`~eadex.rewards.curriculum.CurriculumConfig`) parts; the default annealing and curriculum
schedules for a budget; JSON round trip (``config.json`` of a run folder).

Every field can be set from ``eadex train`` (:mod:`eadex.config_args` derives the flags from
these dataclasses and their ``Attributes:`` docs). :mod:`eadex.train` re-exports all of it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from eadex import config_args
from eadex.io import read_json
from eadex.rewards.annealing import ANNEAL_FLOOR, AnnealingConfig
from eadex.rewards.config import RewardConfig
from eadex.rewards.curriculum import CurriculumConfig
from eadex.task import TaskConfig

if TYPE_CHECKING:
    from eadex.checkpoints import Found
    from eadex.env import EaDexEnv, Mode

#: rsl-rl's activation names (``rsl_rl.utils.resolve_nn_activation``)
Activation = Literal[
    "elu", "selu", "relu", "crelu", "lrelu", "tanh", "sigmoid", "softplus", "gelu", "swish", "mish", "identity"
]
#: ``TrainConfig.logger``: rsl-rl's log writers
Logger = Literal["tensorboard", "wandb", "neptune"]


def _check(cls: str, name: str, value: Any, ok: bool, expected: str) -> None:
    if not ok:
        raise ValueError(f"{cls}.{name} must be {expected}, got {value!r}")


@dataclass(frozen=True)
class PPOConfig:
    """PPO and network hyper-parameters (rsl-rl names).

    Attributes:
        num_steps_per_env: control steps per env in one rollout (one PPO iteration, one epoch).
        num_learning_epochs / num_mini_batches: passes over each rollout and mini-batches per pass.
        clip_param: PPO ratio clip. gamma / lam: discount and GAE lambda.
        value_loss_coef / entropy_coef: weights of the value loss and the entropy bonus.
        learning_rate: Adam's (initial) step size. max_grad_norm: gradient clip.
        schedule: ``"adaptive"`` (the default: the rate follows the KL to ``desired_kl``) or
            ``"fixed"``. Measured: rsl-rl's KL is summed over the 44 action dimensions and the
            policy starts narrow (``init_std`` 0.15), so the adaptive rule settles at rsl-rl's 1e-5
            floor within ~20 iterations — and with it allegro × box went from 6% (replay) to 79–96%
            in 300 iterations while inspire × mixer stayed at 0% (``results/learning``); with a
            fixed 3e-4 allegro × box fell to 0–40% and inspire × mixer rose to 0–56%
            (``results/learning_v2``): neither is better on every task at this budget, and the
            adaptive rule (rsl-rl's default) stays the default.
        desired_kl: target KL divergence of the adaptive schedule.
        hidden_dims: hidden layer sizes of actor and critic. activation: their activation.
        init_std: initial std of the Gaussian policy.
        zero_init_actor_output: zero the actor's output layer so training starts from the demo
            replay (residual actions).
        clip_value_loss: PPO's clipped value loss (rsl-rl's ``use_clipped_value_loss``): the
            critic's prediction moves at most ``clip_param`` per iteration. Measured (inspire × box,
            16 envs): returns are ~14 and the critic starts at ~0, so with the clip it takes ~70
            iterations to reach them, and until then the advantages are the returns' dependence on
            the step's place in the rollout, not on the action. Andrychowicz et al. 2021 ("What
            matters in on-policy RL?", ICLR) found the clip does not help at any threshold.
        critic_warmup: fraction of the run's iterations (the first ⌈f·iterations⌉) in which the
            PPO update trains only the critic, at ``learning_rate`` with a fixed schedule, the actor
            (its mean and std) frozen: the rollouts are the demo replay's and the critic learns
            their returns before any advantage moves the actor (the critic-only phase of
            PIRLNav, Ramrakhya et al. CVPR 2023, for RL fine-tuning of a policy that already works).
            The adaptive schedule then starts from ``learning_rate``. 0: off.
    """

    num_steps_per_env: int = 32
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.0
    learning_rate: float = 3e-4
    max_grad_norm: float = 1.0
    schedule: Literal["adaptive", "fixed"] = "adaptive"
    desired_kl: float = 0.01
    hidden_dims: tuple[int, ...] = (256, 256, 128)
    activation: Activation = "elu"
    init_std: float = 0.15
    zero_init_actor_output: bool = True
    clip_value_loss: bool = False
    critic_warmup: float = 0.1

    def __post_init__(self) -> None:
        c = "PPOConfig"
        for n in ("num_steps_per_env", "num_learning_epochs", "num_mini_batches"):
            v = getattr(self, n)
            _check(c, n, v, isinstance(v, int) and not isinstance(v, bool) and v >= 1, "an integer >= 1")
        for n in ("clip_param", "learning_rate", "max_grad_norm", "desired_kl", "init_std"):
            v = getattr(self, n)
            _check(c, n, v, isinstance(v, int | float) and math.isfinite(v) and v > 0, "a finite number > 0")
        for n in ("value_loss_coef", "entropy_coef"):
            v = getattr(self, n)
            _check(c, n, v, isinstance(v, int | float) and math.isfinite(v) and v >= 0, "a finite number >= 0")
        for n in ("gamma", "lam"):
            v = getattr(self, n)
            _check(c, n, v, isinstance(v, int | float) and 0.0 <= v <= 1.0, "a number in [0, 1]")
        _check(c, "schedule", self.schedule, self.schedule in ("adaptive", "fixed"), "'adaptive' or 'fixed'")
        w = self.critic_warmup
        ok = isinstance(w, int | float) and not isinstance(w, bool) and 0.0 <= w < 1.0
        _check(c, "critic_warmup", w, ok, "a fraction in [0, 1)")
        acts = Activation.__args__  # type: ignore[attr-defined]
        _check(c, "activation", self.activation, self.activation in acts, f"one of {', '.join(acts)}")
        dims = self.hidden_dims
        ok = isinstance(dims, tuple) and len(dims) > 0 and all(isinstance(d, int) and d >= 1 for d in dims)
        _check(c, "hidden_dims", dims, ok, "a non-empty tuple of integers >= 1")

    def warmup_iterations(self, iterations: int) -> int:
        """The critic-only iterations of a run of ``iterations`` PPO iterations: ⌈critic_warmup·iterations⌉."""
        return math.ceil(self.critic_warmup * iterations - 1e-9)

    def rsl_rl_cfg(self) -> dict[str, Any]:
        """The train_cfg dict rsl-rl expects (actor / critic / algorithm / obs_groups)."""
        model = {
            "class_name": "rsl_rl.models:MLPModel",
            "hidden_dims": list(self.hidden_dims),
            "activation": self.activation,
            "obs_normalization": True,
        }
        return {
            "num_steps_per_env": self.num_steps_per_env,
            "save_interval": 10**9,
            "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
            "multi_gpu": None,
            "actor": {
                **model,
                "distribution_cfg": {"class_name": "rsl_rl.modules:GaussianDistribution", "init_std": self.init_std},
            },
            "critic": dict(model),
            "algorithm": {
                "class_name": "rsl_rl.algorithms:PPO",
                "num_learning_epochs": self.num_learning_epochs,
                "num_mini_batches": self.num_mini_batches,
                "clip_param": self.clip_param,
                "gamma": self.gamma,
                "lam": self.lam,
                "value_loss_coef": self.value_loss_coef,
                "entropy_coef": self.entropy_coef,
                "learning_rate": self.learning_rate,
                "max_grad_norm": self.max_grad_norm,
                "schedule": self.schedule,
                "desired_kl": self.desired_kl,
                "use_clipped_value_loss": self.clip_value_loss,
            },
        }


#: τ_k of :func:`calibrated_annealing` as a fraction of the demo replay's contact reward
TAU_K_RATIO = 1.0


def calibrated_annealing(
    rewards: RewardConfig, replay: dict[str, float], iterations: int = 100, tau_ratio: float = TAU_K_RATIO
) -> AnnealingConfig:
    """:func:`default_annealing` with the thresholds set from the open-loop demo replay on the
    training backend (:func:`eadex.calibration.measure_replay`): τ_k = ``tau_ratio``
    (:data:`TAU_K_RATIO`, 1.0) × the mean per-step contact reward the simulated hands reach when they
    follow the demo — the demo's contacts they can physically make, not the ones the human made —
    and T_stable = 0.9 × the
    replay's mean episode length: an anneal waits until the policy is back at the replay's contact
    level and survives about as long.

    Why 1.0 (measured): the untrained policy *is* the replay and exploration first loses contacts.
    At the earlier 0.6 the key-reward condition held from the first epoch, so every run annealed at
    every cooldown (``results/learning_v3``: 15–16 anneals in each of 45 runs); at 1.0 the anneals
    depend on the run (0–16, ``results/learning_v4``). Neither beat fixed weights at a CPU budget."""
    if not (isinstance(tau_ratio, int | float) and math.isfinite(tau_ratio) and tau_ratio >= 0):
        raise ValueError(f"calibrated_annealing: tau_ratio must be a finite number >= 0, got {tau_ratio!r}")
    return replace(
        default_annealing(rewards, iterations),
        tau_k=round(tau_ratio * replay["reward_con"], 6),
        t_stable=round(0.9 * replay["episode_length"], 3),
    )


#: the paper-scale schedule (AnnealingConfig's defaults: window 30, wait 100, cooldown 40 epochs),
#: taken as the values for a budget of this many PPO iterations and scaled linearly below/above it
PAPER_SCALE_ITERATIONS = 1000


def annealing_schedule(iterations: int) -> tuple[int, int, int]:
    """(window L, e_wait, cooldown C) in epochs for a run of ``iterations`` PPO iterations: the
    paper-scale values (30, 100, 40) scaled by ``iterations / 1000``, with floors (5, 10, 5) so a
    short CPU run still averages over several epochs and waits past the noisy start. E.g. 60
    iterations → (5, 10, 5), at most 10 anneals; 1000 → (30, 100, 40)."""
    f = max(1, int(iterations)) / PAPER_SCALE_ITERATIONS
    return max(5, round(30 * f)), max(10, round(100 * f)), max(5, round(40 * f))


def default_annealing(rewards: RewardConfig, iterations: int = 100) -> AnnealingConfig:
    """Annealing schedule for a run of ``iterations`` PPO iterations (:func:`annealing_schedule`);
    the thresholds are placeholders that :func:`calibrated_annealing` replaces. The floors are
    :data:`~eadex.rewards.annealing.ANNEAL_FLOOR`, or the initial weight where that is lower (a weight that starts at 0,
    or below the floor, is not annealed)."""
    window, e_wait, cooldown = annealing_schedule(iterations)
    return AnnealingConfig(
        window=window,
        e_wait=e_wait,
        cooldown=cooldown,
        tau_k=0.3,
        t_stable=30.0,
        gamma=0.9,
        **floored_overrides({"w_imi_init": rewards.w_imi, "w_bc_init": rewards.w_bc}),
    )


def floored_overrides(over: dict[str, Any]) -> dict[str, Any]:
    """Annealing overrides (``AnnealingConfig`` field -> value) with the floor of an initial weight
    they set and whose floor they leave out put at ``min(ANNEAL_FLOOR, that weight)``: the one home
    of that rule, for :func:`default_annealing`'s reward weights and for overrides
    (``--annealing.w-bc-init 0`` is then valid)."""
    out = dict(over)
    for w in ("imi", "bc"):
        init = out.get(f"w_{w}_init")
        if isinstance(init, int | float) and not isinstance(init, bool) and f"w_{w}_min" not in out:
            out[f"w_{w}_min"] = min(ANNEAL_FLOOR, float(init))
    return out


#: DexMachina's example training budget (``examples/train_rl.sh``: ``--max_epochs 5000``), the
#: budget its curriculum settings (:meth:`CurriculumConfig.train_rl_example`) were chosen for
DEXMACHINA_EPOCHS = 5000


def curriculum_schedule(iterations: int) -> CurriculumConfig:
    """DexMachina's curriculum (:meth:`CurriculumConfig.train_rl_example`: ``uniform``/``slow``
    decay, upper ratios (0.9, 0.9, 1), thresholds task 0.6 and con/imi/bc 0.01, ``skip_grad``,
    dial-back below 80 steps) for a run of ``iterations`` PPO iterations.

    * Epoch counts are scaled by ``iterations / 5000`` (:data:`DEXMACHINA_EPOCHS`), with floors so
      a short run still averages over several records and waits past the noisy start: wait
      100 → max(10, ·), window 30 records → max(5, ·), cooldown 40 → max(5, ·), dial-back spacing
      500 → max(10, ·), fixed-schedule interval 500 → max(1, ·); the hard stop stays where the
      example puts it, the last 1000 of 5000 epochs (80 % of the budget), so the policy trains
      its last 20 % without assistance (evaluation always runs without it). E.g. 100 iterations →
      wait 10, window 5, cooldown 5, zero gains from epoch 80; 5000 → the example's values.
    * Initial gains are ``get_curriculum_cfg``'s defaults, kp 1000, kv 10, force range 50
      (:data:`eadex.assist.FULL_KP` …, the "full" assistance), not the example's kp 80 / kv 5:
      at kp 80 the ARCTIC mixer sags under its weight in EaDex's simulators (open-loop replay of
      ``mixer_use_01`` with allegro on MuJoCo: task reward 0.40, below the 0.6 threshold, so the
      gains could never start to decay; at kp 1000: 0.92).
    """
    f = max(1, int(iterations)) / DEXMACHINA_EPOCHS
    ex = CurriculumConfig.train_rl_example(max_epochs=DEXMACHINA_EPOCHS)
    return replace(
        ex,
        kp_init=1000.0,
        kv_init=10.0,
        force_range_init=50.0,
        wait_epochs=max(10, round(100 * f)),
        deque_len=max(5, round(30 * f)),
        cooldown=max(5, round(40 * f)),
        dialback_min_epochs=max(10, round(500 * f)),
        interval=max(1, round(500 * f)),
        zero_epoch=round(0.8 * max(1, int(iterations))),
    )


@dataclass(frozen=True)
class TrainConfig:
    """One training run.

    Attributes:
        hand / object / backend: the robot hands, the articulated object and the simulator.
        num_envs: parallel envs. iterations: PPO iterations (epochs). seed: run seed.
        task: the task (actions, randomisation, rewards). ppo: PPO and network hyper-parameters.
        annealing: the demo annealing schedule (None: scaled to ``iterations`` and calibrated on
            the open-loop demo replay when the run starts, then recorded in config.json).
        curriculum: DexMachina's object curriculum (a PD controller drives the object along the
            demo; its gains decay as the rewards pass thresholds; :mod:`eadex.rewards.curriculum`);
            None: off. ``eadex train --curriculum`` uses :func:`curriculum_schedule` for the budget.
            It composes with annealing (``annealing.enabled``): either, both or neither.
        checkpoint_every: PPO iterations between checkpoints (a kill -9 loses at most that many).
        keep_checkpoints: how many of the newest checkpoints are kept.
        demo_path: a RetargetedDemo ``.npz`` (None: the built-in demo).
        time_limit_s: stop training after this many seconds (checkpointed; None: no limit).
        logger: rsl-rl's log writer: ``"tensorboard"``, ``"wandb"`` or ``"neptune"`` (the last
            two need their package).
        logger_project: the W&B / Neptune project.
        video_every: PPO iterations between evaluation clips (0: none): one deterministic episode
            without object assistance, written as H.264 to ``videos/iter_NNNNNN.mp4`` in the run
            folder and logged to the log writer (``EaDex/eval_episode``); also after the last
            iteration. ``eadex train --video`` sets it to a fifth of the iterations.
        update_threads: torch threads for the PPO update (the rollout always runs with 1: the
            env's tensors are small and the simulator has its own threads); 0 = every core of the
            machine. More threads shorten the update (``benchmarks/train_speed.py`` measures it)
            but change the floating-point summation order, so a run is bit-reproducible only at
            the same value.
        compile_step: how the env's per-step tensor math runs (``EaDexEnv(compile_step=)``):
            False (eager); True (``torch.compile``, :mod:`eadex.step_math`: the same numbers,
            several times less env overhead per step, ~20 s of compilation per env shape and
            process); ``"aot"`` (AOTInductor, :mod:`eadex.step_aot`: less overhead still, compiled
            once per graph and kept on disk). Both need a C++ compiler.
        sim_workers: processes the backend's envs are split over (``EaDexEnv(sim_workers=)``);
            0 = :func:`eadex.backends.auto_workers` (PyBullet and SAPIEN: one per core from 16
            envs on; MuJoCo: in-process threads). The numbers are the same for every value.
    """

    hand: str = "allegro"
    object: str = "box"
    backend: str = "mujoco"
    num_envs: int = 16
    iterations: int = 100
    seed: int = 0
    task: TaskConfig = field(default_factory=TaskConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    annealing: AnnealingConfig | None = None
    curriculum: CurriculumConfig | None = None
    checkpoint_every: int = 10
    keep_checkpoints: int = 3
    demo_path: str | None = None
    time_limit_s: float | None = None
    logger: Logger = "tensorboard"
    logger_project: str = "eadex"
    video_every: int = 0
    update_threads: int = 1
    compile_step: Literal[False, True, "aot"] = False
    sim_workers: int = 0

    def __post_init__(self) -> None:
        c = "TrainConfig"
        for n in ("num_envs", "iterations", "checkpoint_every", "keep_checkpoints"):
            v = getattr(self, n)
            _check(c, n, v, isinstance(v, int) and not isinstance(v, bool) and v >= 1, ">= 1")
        _check(c, "seed", self.seed, isinstance(self.seed, int) and not isinstance(self.seed, bool), "an integer")
        for n in ("video_every", "update_threads", "sim_workers"):
            v = getattr(self, n)
            _check(c, n, v, isinstance(v, int) and not isinstance(v, bool) and v >= 0, ">= 0")
        ok = self.compile_step is True or self.compile_step is False or self.compile_step == "aot"
        _check(c, "compile_step", self.compile_step, ok, "True, False or 'aot'")
        t = self.time_limit_s
        _check(c, "time_limit_s", t, t is None or (isinstance(t, int | float) and t > 0), "None or a number > 0")
        names = Logger.__args__  # type: ignore[attr-defined]
        _check(c, "logger", self.logger, self.logger in names, f"one of {', '.join(names)}")

    def resolved_annealing(self) -> AnnealingConfig:
        """The annealing config, defaulting to :func:`default_annealing`."""
        return self.annealing or default_annealing(self.task.rewards, self.iterations)

    def train_task(self) -> TaskConfig:
        """The task the run trains on: ``task``, with the object assistance on (at full gains until
        the curriculum sets its own) when the run has a curriculum."""
        return replace(self.task, object_assist=True) if self.curriculum is not None else self.task

    def eval_task(self) -> TaskConfig:
        """The task runs are evaluated on: ``task`` with the object assistance off and every episode
        from the demo's first frame, whatever the run trained with (the hands alone must move the
        object, over the whole demo: a ``random_start`` episode is shorter and easier)."""
        return replace(self.task, object_assist=False, random_start=False)

    def make_env(
        self,
        num_envs: int | None = None,
        seed: int | None = None,
        mode: Mode = "train",
        task: TaskConfig | None = None,
    ) -> EaDexEnv:
        """This run's :class:`EaDexEnv` (its demo file, or the built-in demo) on :meth:`train_task`;
        arguments override the run's."""
        from eadex.env import EaDexEnv

        demo = None
        if self.demo_path:
            from eadex.demo.retargeted import RetargetedDemo

            demo = RetargetedDemo.load(self.demo_path)
        return EaDexEnv(
            backend=self.backend,
            hand=self.hand,
            object=self.object,
            demo=demo,
            num_envs=self.num_envs if num_envs is None else num_envs,
            seed=self.seed if seed is None else seed,
            config=task or self.train_task(),
            mode=mode,
            compile_step=self.compile_step,
            sim_workers=self.sim_workers or None,
        )


def to_jsonable(obj: Any) -> Any:
    """Dataclasses/tuples/paths -> JSON types."""
    if is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, dict):
        return {k: to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


def config_from_json(d: dict[str, Any], where: str = "config") -> TrainConfig:
    """Inverse of ``to_jsonable(TrainConfig)`` (a subset of the keys is fine: the rest keep their
    defaults); unknown keys and wrong values are errors naming ``where`` and the field
    (:func:`config_args.build`)."""
    cfg: TrainConfig = config_args.build(TrainConfig, d, where)
    return cfg


def hparams(cfg: TrainConfig) -> dict[str, bool | int | float | str]:
    """The run config flattened to TensorBoard hparams (``{"ppo.learning_rate": 3e-4, ...}``)."""
    out: dict[str, bool | int | float | str] = {}
    for k, v in config_args.flatten(to_jsonable(cfg)).items():
        out[k] = v if isinstance(v, bool | int | float | str) else json.dumps(v)
    return out


def load_run_config(run_dir: str | Path) -> TrainConfig:
    """The TrainConfig stored in a run folder."""
    p = Path(run_dir) / "config.json"
    if not p.is_file():
        raise FileNotFoundError(f"{p} not found: {run_dir} is not an EaDex run folder")
    return config_from_json(read_config_json(p), f"{p}: config")


#: run-level fields a resumed run may change (the rest would make it a different run)
RESUMABLE = (
    "iterations",
    "time_limit_s",
    "checkpoint_every",
    "keep_checkpoints",
    "logger",
    "logger_project",
    "video_every",
    "compile_step",
    "sim_workers",
)


def resume_mismatch(saved: Any, cfg: TrainConfig) -> list[str]:
    """The config fields (dotted, e.g. ``ppo.learning_rate``) beyond :data:`RESUMABLE` in which
    ``cfg`` differs from ``saved``, the config a checkpoint was written with (its ``"config"``).
    A field that only one side has (a checkpoint of an older version) is not compared, except a
    section on one side that is a single value (None) on the other."""
    if not isinstance(saved, dict):
        return []
    a, b = config_args.flatten(saved), config_args.flatten(to_jsonable(cfg))

    def value_above(key: str, flat: dict[str, Any]) -> bool:
        parts = key.split(".")
        return any(".".join(parts[:i]) in flat for i in range(1, len(parts)))

    out = set()
    for k in a.keys() | b.keys():
        if k.split(".")[0] in RESUMABLE:
            continue
        if k in a and k in b:
            if a[k] != b[k]:
                out.add(k)
        elif value_above(k, b if k in a else a):
            out.add(k.split(".")[0])
    return sorted(out)


def resumed_run_config(run_dir: str | Path, found: Found | None = None) -> TrainConfig:
    """The config a plain resume of ``run_dir`` continues: its ``config.json`` (written when the
    run started), with ``iterations`` the larger of its own and that of the newest valid
    checkpoint (a resume that extended the budget recorded it in its checkpoints only). ``found``:
    that checkpoint, already loaded (``CheckpointStore.newest_valid()``; read here when None), which
    a caller then hands to ``Trainer(resume=found)`` so the run resumes from the checkpoint whose
    config it took, read once."""
    from eadex.checkpoints import CheckpointStore

    cfg = load_run_config(run_dir)
    if found is None:
        found = CheckpointStore(Path(run_dir) / "checkpoints").newest_valid()
    saved = (found.state or {}).get("config")
    extended = saved.get("iterations") if isinstance(saved, dict) else None
    if isinstance(extended, int) and not isinstance(extended, bool) and extended > cfg.iterations:
        cfg = replace(cfg, iterations=extended)
    return cfg


def read_config_json(path: Path) -> dict[str, Any]:
    """The JSON object of config fields in ``path`` (unchecked against the fields); a ValueError
    naming the file when it is not valid JSON or not an object."""
    data = read_json(path)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object of config fields, got {type(data).__name__}")
    return data


__all__ = [
    "DEXMACHINA_EPOCHS",
    "PAPER_SCALE_ITERATIONS",
    "RESUMABLE",
    "Activation",
    "Logger",
    "PPOConfig",
    "TrainConfig",
    "annealing_schedule",
    "calibrated_annealing",
    "config_from_json",
    "curriculum_schedule",
    "default_annealing",
    "hparams",
    "load_run_config",
    "read_config_json",
    "resume_mismatch",
    "resumed_run_config",
    "to_jsonable",
]
