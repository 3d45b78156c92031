"""The one rollout loop: step a batched :class:`~eadex.env.EaDexEnv` until enough episodes finished.

:func:`rollout` resets the env, steps it with ``act(obs) -> actions`` (or zero actions, which in
``mode="replay"`` replay the demo open-loop) and collects the statistics of every episode that
finishes (``info["final"]`` of :meth:`EaDexEnv.step`, which auto-resets finished envs) as
:class:`EpisodeResult`, optionally with the episode's object trajectory (``info["pre_reset"]``,
for ADD-AUC). ``first_per_env=True`` counts exactly one episode per env (the first one each env
finishes). A per-step hook sees every step (frame capture, reward logging) and may stop early.
:func:`summarize` aggregates results; :func:`replay_final_angle` is the open-loop lid angle of a
demo, which the demo tools report.

    results = rollout(env, policy, episodes=16, trajectories=True)
    summary = summarize(results)          # success rate, mean final angle (rad), length (steps) ...
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

if TYPE_CHECKING:
    from eadex.demo.retargeted import RetargetedDemo
    from eadex.env import EaDexEnv

#: a policy: observations (N, obs_dim) -> actions (N, action_dim) in [-1, 1]
Policy = Callable[[torch.Tensor], Any]


class RolloutBudgetError(RuntimeError):
    """The step budget ran out before the requested number of episodes finished."""


@dataclass(frozen=True)
class ObjectTrajectory:
    """The object during one episode, one row per control step, after the step and before any
    auto-reset (``info["pre_reset"]``): world frame, SI units.

    Attributes:
        pos: (L, 3) position of the object's bottom part (m).
        quat: (L, 4) its orientation, wxyz.
        angle: (L,) articulation angle (rad).
        frame: (L,) demo frame the env was at after the step.
        ref_pos, ref_quat, ref_angle: the demo's object target at those frames, displaced with
            the env's object placement (``info["pre_reset"]["ref_object_*"]``; None when the env
            does not report it).
    """

    pos: np.ndarray
    quat: np.ndarray
    angle: np.ndarray
    frame: np.ndarray
    ref_pos: np.ndarray | None = None
    ref_quat: np.ndarray | None = None
    ref_angle: np.ndarray | None = None


@dataclass(frozen=True)
class EpisodeResult:
    """One finished episode (``info["final"]`` of :meth:`EaDexEnv.step`).

    Attributes:
        env_id: the env (0 … num_envs − 1) that ran it.
        success: the paper's success (on the platform throughout, final angle > the task's
            ``success_angle``, ended by the time limit, not by a termination).
        final_angle: articulation angle at the last step (rad).
        length: control steps the episode lasted.
        start_frame: demo frame it started at (> 0 for staggered or random starts).
        episode_return: sum of its rewards.
        diverged: it ended because the simulation diverged (non-finite state).
        trajectory: the object's trajectory, when :func:`rollout` was asked for trajectories.
    """

    env_id: int
    success: bool
    final_angle: float
    length: int
    start_frame: int
    episode_return: float
    diverged: bool
    trajectory: ObjectTrajectory | None = None


@dataclass(frozen=True)
class StepView:
    """What the per-step hook of :func:`rollout` sees after each control step.

    Attributes:
        index: control steps since the reset, 1-based.
        obs: observations after the step (auto-reset envs already show their new episode).
        reward: (N,) rewards of the step.
        info: the step's ``info`` dict (``reward_terms``, ``final``, ``pre_reset``, ``diverged``).
        counting: (N,) bool, envs whose current episode (the one this step belonged to) is counted
            (all True unless ``first_per_env``; then False for envs that already finished one).
        finished: the counted episodes that finished at this step.
    """

    index: int
    obs: torch.Tensor
    reward: torch.Tensor
    info: dict[str, Any]
    counting: np.ndarray
    finished: tuple[EpisodeResult, ...]


#: the per-step hook; returning True stops the rollout after this step
StepHook = Callable[[StepView], bool | None]


@dataclass(frozen=True)
class RolloutSummary:
    """Aggregate of :class:`EpisodeResult` s.

    Attributes:
        episodes: number of episodes. success_rate: fraction of successes (0 … 1).
        final_angle_mean: mean final articulation angle (rad). length_mean: mean length (control steps).
        return_mean: mean episode return. diverged: number of diverged episodes.
    """

    episodes: int
    success_rate: float
    final_angle_mean: float
    length_mean: float
    return_mean: float
    diverged: int


def live_means(terms: Mapping[str, torch.Tensor], live: torch.Tensor) -> tuple[dict[str, torch.Tensor], bool]:
    """Each of ``terms`` ((N,) per name) averaged over the envs where ``live`` (N,) bool holds, 0 (a
    scalar of the term's dtype) where none does, and whether any does (one check for all terms):
    how a step's reward terms are averaged for the annealing's signals, in training
    (:class:`eadex.vecenv.RslRlVecEnv`) and in the replay that calibrates them
    (:mod:`eadex.calibration`), leaving out envs that diverged."""
    if bool(live.any()):
        return {k: v[live].mean() for k, v in terms.items()}, True
    return {k: torch.zeros((), dtype=v.dtype, device=v.device) for k, v in terms.items()}, False


def default_budget(env: EaDexEnv, episodes: int) -> int:
    """Control steps that always suffice for ``episodes`` episodes from a reset (every episode
    lasts at most ``max_episode_steps``), with two episodes of slack per env."""
    return (episodes // env.num_envs + 2) * (env.max_episode_steps + 1)


class _Recorder:
    """Per-env object trajectories from ``info["pre_reset"]`` (numpy, one row per step)."""

    def __init__(self, n: int) -> None:
        self.rows: list[dict[str, np.ndarray]] = []
        self.start = np.zeros(n, dtype=np.int64)

    def push(self, pre: dict[str, torch.Tensor]) -> None:
        self.rows.append({k: v.detach().cpu().numpy() for k, v in pre.items()})

    def take(self, i: int) -> ObjectTrajectory:
        """Env ``i``'s rows since its last episode ended; its next episode starts after this step."""
        rows = self.rows[self.start[i] :]
        self.start[i] = len(self.rows)

        def col(k: str) -> np.ndarray | None:
            return np.stack([r[k][i] for r in rows]) if k in rows[0] else None

        pos, quat, angle, frame = (col(k) for k in ("object_pos", "object_quat", "object_angle", "frame"))
        assert pos is not None and quat is not None and angle is not None and frame is not None
        return ObjectTrajectory(
            pos, quat, angle, frame, col("ref_object_pos"), col("ref_object_quat"), col("ref_object_angle")
        )


def rollout(
    env: EaDexEnv,
    act: Policy | None,
    episodes: int,
    *,
    on_step: StepHook | None = None,
    max_steps: int | None = None,
    first_per_env: bool = False,
    trajectories: bool = False,
    reset: bool = True,
) -> list[EpisodeResult]:
    """Reset ``env`` and step it until ``episodes`` episodes finished; their results, in the order
    they finished (envs in id order within a step).

    Each env contributes a fixed number of its first episodes, set before the rollout:
    ``episodes // num_envs``, one more for the first ``episodes % num_envs`` envs. Taking whichever
    episodes finish first instead would over-count short ones; an episode that fails (object off
    the platform, divergence) ends early while a success lasts the whole horizon, so the success
    rate would be biased low.

    Args:
        env: the env (its episodes auto-reset).
        act: ``act(obs) -> actions`` (run under ``torch.inference_mode``), or None for zero
            actions (in ``mode="replay"`` the actions are ignored anyway).
        episodes: how many episodes to collect (>= 1).
        on_step: called with a :class:`StepView` after every step; returning True stops the
            rollout there (then fewer than ``episodes`` results may come back, without error).
        max_steps: the step budget (default :func:`default_budget`).
        first_per_env: ``episodes`` <= ``num_envs`` and the results sorted by env id (envs
            0 .. episodes - 1 contribute their first episode each, as the quota above gives).
        trajectories: attach each episode's :class:`ObjectTrajectory`.
        reset: reset ``env`` first; False continues from its current state (episodes under way
            count from where they are, e.g. after the caller reset it and captured the first frame).

    Raises:
        RolloutBudgetError: the budget ran out before ``episodes`` episodes finished.
    """
    n = env.num_envs
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    if first_per_env and episodes > n:
        raise ValueError(f"first_per_env: {episodes} episodes requested from {n} envs (one each)")
    budget = default_budget(env, episodes) if max_steps is None else int(max_steps)
    obs = env.reset() if reset else env.observe()
    zeros = torch.zeros((n, env.action_dim), device=env.device)
    quota = np.full(n, episodes // n) + (np.arange(n) < episodes % n)  # episodes each env contributes
    taken = np.zeros(n, dtype=np.int64)
    counting = quota > 0
    rec = _Recorder(n) if trajectories else None
    results: list[EpisodeResult] = []
    for k in range(1, budget + 1):
        if act is None:
            actions: Any = zeros
        else:
            with torch.inference_mode():
                actions = act(obs)
        obs, reward, _, _, info = env.step(actions)
        if rec is not None:
            rec.push(info["pre_reset"])
        was_counting = counting.copy()
        new: list[EpisodeResult] = []
        fin = info["final"]
        for j, i in enumerate(fin["env_ids"] if fin else ()):
            i = int(i)
            traj = rec.take(i) if rec is not None else None
            if not counting[i]:
                continue
            new.append(
                EpisodeResult(
                    env_id=i,
                    success=bool(fin["success"][j]),
                    final_angle=float(fin["final_angle"][j]),
                    length=int(fin["length"][j]),
                    start_frame=int(fin["start_frame"][j]),
                    episode_return=float(fin["return"][j]),
                    diverged=bool(fin["diverged"][j]),
                    trajectory=traj,
                )
            )
            taken[i] += 1
            counting[i] = taken[i] < quota[i]
        results += new
        stop = on_step(StepView(k, obs, reward, info, was_counting, tuple(new))) if on_step is not None else None
        if len(results) >= episodes or stop:
            break
    else:
        raise RolloutBudgetError(
            f"rollout: only {len(results)} of {episodes} episodes finished within {budget} control steps "
            f"({n} envs, max_episode_steps {env.max_episode_steps}); raise max_steps"
        )
    return sorted(results, key=lambda r: r.env_id) if first_per_env else results


def summarize(results: list[EpisodeResult]) -> RolloutSummary:
    """Means over ``results`` (ValueError when there are none)."""
    if not results:
        raise ValueError("summarize: no episodes")
    return RolloutSummary(
        episodes=len(results),
        success_rate=float(np.mean([r.success for r in results])),
        final_angle_mean=float(np.mean([r.final_angle for r in results])),
        length_mean=float(np.mean([r.length for r in results])),
        return_mean=float(np.mean([r.episode_return for r in results])),
        diverged=int(sum(r.diverged for r in results)),
    )


def replay_final_angle(demo: RetargetedDemo, obj: str, backend: str = "mujoco") -> tuple[float, float]:
    """(final, max) articulation angle (rad) of one open-loop replay of ``demo`` on ``obj``
    (``mode="replay"``: the hands follow the reference, the object is free)."""
    from eadex.env import EaDexEnv

    env = EaDexEnv(backend=backend, hand=demo.hand, object=obj, demo=demo, mode="replay")
    peak = 0.0

    def track(s: StepView) -> None:
        nonlocal peak
        peak = max(peak, float(s.info["pre_reset"]["object_angle"][0]))

    try:
        (res,) = rollout(env, None, 1, on_step=track, max_steps=env.max_episode_steps)
    finally:
        env.close()
    return res.final_angle, max(peak, res.final_angle)


__all__ = [
    "EpisodeResult",
    "ObjectTrajectory",
    "Policy",
    "RolloutBudgetError",
    "RolloutSummary",
    "StepView",
    "default_budget",
    "replay_final_angle",
    "rollout",
    "summarize",
]
