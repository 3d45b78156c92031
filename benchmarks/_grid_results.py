"""Run specs, baseline specs and their result files of the experiment grid (``benchmarks/grid.py``).

A training run's result JSON (status, measured numbers and budget, or the error and traceback of
a run that raised) lives at ``OUT/results/{key}.json``; a baseline's (the zero-action or open-loop
replay policy of one task, evaluated like the runs) at ``OUT/baselines/{key}.json``. A result is
reused only for an identical spec (fields added later count as their defaults).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

#: the evaluation seed of :func:`eadex.evaluate.evaluate_run` / ``evaluate_baseline`` (their default)
EVAL_SEED = 12345
#: envs that step an evaluation (at most; :func:`eval_envs`), as ``eadex.evaluate.DEFAULT_EVAL_ENVS``
EVAL_ENVS = 10


def eval_envs(episodes: int) -> int:
    """Envs stepping an evaluation of ``episodes`` episodes: the same for every run and baseline
    of a grid, so that they all draw their set-ups from the same seeded generators."""
    return max(1, min(EVAL_ENVS, int(episodes)))


def _task_prefix(suite: str, demo: str) -> str:
    return "" if suite == "lowcost" else f"{suite}-{demo.split(':', 1)[-1]}-"


def _action_suffix(finger_action: str) -> str:
    return "" if finger_action == "residual" else f"-{finger_action}"


def demo_label(demo: str, clip: str | None, playback: str = "real_time") -> str:
    """The demo a task trains on: a clip and a playback other than real time are part of it
    (``arctic:SEQ@START-END:frame_per_step``). One home for it: :func:`_grid_stats.task_of` reads
    results through it too."""
    label = demo if clip is None else f"{demo}@{clip}"
    return label if playback == "real_time" else f"{label}:{playback}"


def _clip_suffix(clip: str | None, playback: str = "real_time") -> str:
    return ("" if clip is None else f"-f{clip}") + ("" if playback == "real_time" else "-perstep")


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one grid run (its result is reused only for an identical spec).

    ``finger_action``: ``"residual"`` (CPU-budget default) or ``"absolute"`` (DexMachina-style,
    ``--paper-protocol``); the wrist is a residual in both. ``eval_seed``: the evaluation's seed.
    ``curriculum``: train under DexMachina's object curriculum (``eadex.train.curriculum_schedule``
    for the budget; evaluation without it) — the ARCTIC suite's setting (paper Table 1), where
    ``fixed`` is "curriculum only" (DexMachina's) and ``anneal`` "curriculum + annealing" (the
    paper's). ``clip``: ``"START-END"``, train and evaluate on frames [START, END) of the ARCTIC
    sequence (its own frames, 30 fps) like DexMachina's ``--clip`` (None: the whole sequence).
    ``playback``: :attr:`eadex.task.TaskConfig.demo_playback` (``"frame_per_step"``: DexMachina's,
    one ARCTIC frame per 60 Hz control step, twice the recorded speed)."""

    FOLDER: ClassVar[str] = "results"

    hand: str
    object: str
    seed: int
    mode: str  # "anneal" | "fixed"
    backend: str = "mujoco"
    iterations: int = 40
    num_envs: int = 16
    eval_episodes: int = 16
    demo: str = "hold"  # "builtin" | "hold" | "arctic:SEQUENCE"
    suite: str = "lowcost"  # "lowcost" | "arctic"
    tau_k: float | None = None  # annealing contact-reward threshold; None = the trainer's default
    tau_k_ratio: float | None = None  # τ_k = this × the task's replay contact reward; None = TAU_K_RATIO
    demo_weight: float | None = None  # initial w_imi = w_bc (fixed: throughout); None = RewardConfig's
    finger_action: str = "residual"
    eval_seed: int = EVAL_SEED
    curriculum: bool = False
    clip: str | None = None
    playback: str = "real_time"

    @property
    def key(self) -> str:
        """File-name key of the run."""
        base = f"{self.hand}-{self.object}-s{self.seed}-{self.mode}"
        tail = _action_suffix(self.finger_action) + "-curr" * self.curriculum + _clip_suffix(self.clip, self.playback)
        tail += "" if self.tau_k_ratio is None else f"-tau{self.tau_k_ratio:g}"
        tail += "" if self.demo_weight is None else f"-wdemo{self.demo_weight:g}"
        return _task_prefix(self.suite, self.demo) + base + tail

    @property
    def task(self) -> tuple[str, str, str, str]:
        """(suite, demo, hand, object): what a baseline and the anneal/fixed pairs share (a clip is
        part of the demo: ``arctic:SEQ@START-END``)."""
        return (self.suite, demo_label(self.demo, self.clip, self.playback), self.hand, self.object)


@dataclass(frozen=True)
class BaselineSpec:
    """One baseline of a task: ``policy`` ``"replay"`` (open-loop demo replay) or ``"zero"``
    (zero actions), evaluated exactly as the task's trained runs (backend, action space,
    episodes, eval seed, eval envs)."""

    FOLDER: ClassVar[str] = "baselines"

    hand: str
    object: str
    policy: str  # "replay" | "zero"
    backend: str = "mujoco"
    eval_episodes: int = 16
    demo: str = "hold"
    suite: str = "lowcost"
    finger_action: str = "residual"
    eval_seed: int = EVAL_SEED
    clip: str | None = None
    playback: str = "real_time"

    @property
    def key(self) -> str:
        """File-name key of the baseline."""
        base = f"baseline-{self.policy}-{self.hand}-{self.object}"
        tail = _action_suffix(self.finger_action) + _clip_suffix(self.clip, self.playback)
        return _task_prefix(self.suite, self.demo) + base + tail

    @property
    def task(self) -> tuple[str, str, str, str]:
        """(suite, demo, hand, object) of the task this baseline belongs to."""
        return (self.suite, demo_label(self.demo, self.clip, self.playback), self.hand, self.object)

    @classmethod
    def for_run(cls, spec: RunSpec, policy: str) -> BaselineSpec:
        """The ``policy`` baseline under the same evaluation as run ``spec``."""
        return cls(
            hand=spec.hand,
            object=spec.object,
            policy=policy,
            backend=spec.backend,
            eval_episodes=spec.eval_episodes,
            demo=spec.demo,
            suite=spec.suite,
            finger_action=spec.finger_action,
            eval_seed=spec.eval_seed,
            clip=spec.clip,
            playback=spec.playback,
        )


Spec = RunSpec | BaselineSpec


def baselines_for(specs: list[RunSpec], policies: list[str]) -> list[BaselineSpec]:
    """One baseline per policy and task (hand × object × demo) of ``specs``, evaluated like its runs."""
    seen: dict[str, BaselineSpec] = {}
    for s in specs:
        for p in policies:
            b = BaselineSpec.for_run(s, p)
            seen.setdefault(b.key, b)
    return list(seen.values())


def result_path(out: Path, spec: Spec) -> Path:
    """Where the result JSON of ``spec`` lives."""
    return out / spec.FOLDER / f"{spec.key}.json"


def read_result(path: Path) -> dict[str, Any] | None:
    """A result JSON, or None when missing or unreadable."""
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError):
        return None


def same_spec(result: dict[str, Any], spec: Spec) -> bool:
    """Whether a result JSON was produced by ``spec`` (fields added later count as their defaults)."""
    try:
        return type(spec)(**result.get("spec", {})) == spec
    except TypeError:
        return False


def is_finished(out: Path, spec: Spec, skip_failed: bool = False) -> bool:
    """True when ``spec`` already has an ``ok`` (or, with ``skip_failed``, any) result for the same spec."""
    r = read_result(result_path(out, spec))
    if r is None or not same_spec(r, spec):
        return False
    return r.get("status") == "ok" or (skip_failed and r.get("status") == "failed")


def run_results(out: Path) -> dict[str, dict[str, Any]]:
    """Every training-run result in ``OUT/results`` by key, whatever specs planned them, finished
    or not (a file that is not JSON is an error naming it)."""
    folder = out / RunSpec.FOLDER
    if not folder.is_dir():
        raise FileNotFoundError(f"{out}: no {RunSpec.FOLDER}/ folder (not a benchmarks/grid.py --out folder)")
    runs: dict[str, dict[str, Any]] = {}
    for p in sorted(folder.glob("*.json")):
        try:
            r = json.loads(p.read_text())
        except ValueError as e:
            raise ValueError(f"{p}: not a result JSON ({e})") from e
        runs[str(r["key"])] = r
    return runs


def load_results(out: Path, specs: list[Spec]) -> tuple[list[dict[str, Any]], list[str]]:
    """(the results of ``specs`` that exist for the same spec, the keys of those that do not)."""
    found, missing = [], []
    for s in specs:
        r = read_result(result_path(out, s))
        if r is None or not same_spec(r, s):
            missing.append(s.key)
        else:
            found.append(r)
    return found, missing
