"""Adapter from :class:`~eadex.env.EaDexEnv` to rsl-rl's ``VecEnv`` (TensorDict observations).

The adapter is also where EaDex hooks into rsl-rl's ``OnPolicyRunner`` without copying its loop:
it sees every step, and, told the runner's ``num_steps_per_env``, it knows where each rollout
starts and ends. Over a rollout it sums the batch-mean reward terms and collects the episodes
that finished in it — only *whole* ones: an env's first episode after a staggered start
(:meth:`EaDexEnv.reset_staggered`) began mid-demo and is left out — and hands them to
``on_rollout_end`` after the rollout's last step (before the PPO update); ``on_rollout_start``
runs before a rollout's first step. :class:`eadex.train.Trainer` runs the demo annealer and the
object curriculum there.

For the curriculum (DexMachina's ``reset_idx`` signals, ``dexmachina/envs/base_env.py`` L884–900)
it also sums each env's *weighted* task, imi, con and bc rewards over its episode (DexMachina's
``cumulative_*_rew`` hold the weighted terms) and, at every step where whole episodes finish,
records one progress record: per key the mean over those episodes of sum / max episode length,
and their mean length (:attr:`RolloutStats.reset_rewards`, :attr:`RolloutStats.reset_lengths`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from eadex.env import EaDexEnv
from eadex.rollout import live_means

#: reward terms summed per episode for the curriculum (DexMachina's reward keys)
EPISODE_KEYS: tuple[str, ...] = ("task", "imi", "con", "bc")


@dataclass
class RolloutStats:
    """One rollout of ``steps`` control steps of every env.

    Attributes:
        steps: control steps per env in the rollout.
        reward_sums: per reward term (and ``"total"``), the sum over the steps of the batch mean
            over the envs that did not diverge at that step (a diverged env's terms are zeroed:
            they say nothing of the policy, so they do not pull the annealing's contact signal
            down); ``reward_steps``: the steps with at least one such env.
        lengths / successes / final_angles: length (control steps), success (0/1) and final
            articulation angle (rad) of each whole episode that finished in the rollout.
        reset_rewards / reset_lengths: one entry per step at which whole episodes finished: per
            key of :data:`EPISODE_KEYS`, the mean over them of their weighted reward sum divided
            by the max episode length; their mean length (the curriculum's progress records).
    """

    steps: int = 0
    reward_sums: dict[str, float] = field(default_factory=dict)
    reward_steps: int = 0
    lengths: list[float] = field(default_factory=list)
    successes: list[float] = field(default_factory=list)
    final_angles: list[float] = field(default_factory=list)
    reset_rewards: dict[str, list[float]] = field(default_factory=lambda: {k: [] for k in EPISODE_KEYS})
    reset_lengths: list[float] = field(default_factory=list)

    def reward_means(self) -> dict[str, float]:
        """Per term (and ``"total"``), the mean over the rollout's steps of the batch mean (of the
        envs that did not diverge)."""
        return {k: v / max(1, self.reward_steps) for k, v in self.reward_sums.items()}


class RslRlVecEnv(VecEnv):
    """rsl-rl view of an EaDexEnv (rsl-rl's ``VecEnv.step`` contract, field by field):

    * observations: a TensorDict with one group, ``"policy"`` (N, obs_dim) float32, after resets;
    * rewards (N,) float32; dones (N,) long, 1 where terminated | truncated (the env reset them);
    * ``extras["time_outs"]`` (N,) bool: truncated (the demo's or the episode's end, not a failure);
    * ``extras["final_obs"]``, on steps where an env finished: a TensorDict like the observations
      whose rows of the finished envs hold their last observation before the reset (the other rows
      are the returned observations, which rsl-rl ignores there). Off-policy learners bootstrap
      from it; rsl-rl's SAC refuses a step with a done and without it;
    * ``extras["log"]``: per-term batch-mean rewards (``Reward/<term>``, logged by rsl-rl's logger).
    """

    def __init__(
        self,
        env: EaDexEnv,
        obs: torch.Tensor | None = None,
        *,
        num_steps_per_env: int | None = None,
        staggered: bool = False,
        cfg: dict[str, Any] | None = None,
    ) -> None:
        """Wrap ``env``; ``obs`` = its current observations if it was just reset, else it is reset
        here. ``num_steps_per_env``: the runner's rollout length (None: no rollout hooks).
        ``staggered``: the env was just reset with :meth:`EaDexEnv.reset_staggered` (its first
        episodes are not whole). ``cfg``: the run's configuration (rsl-rl hands it to W&B / Neptune)."""
        if num_steps_per_env is not None and num_steps_per_env < 1:
            raise ValueError(f"num_steps_per_env must be >= 1, got {num_steps_per_env}")
        self.env = env
        self.num_envs = env.num_envs
        self.num_actions = env.action_dim
        self.max_episode_length = env.max_episode_steps
        self.device = str(env.device)
        self.cfg = (
            cfg if cfg is not None else {"hand": env.hand, "object": env.object_name, "backend": env.backend_name}
        )
        self.num_steps_per_env = num_steps_per_env
        self._obs = env.reset() if obs is None else obs
        #: info dict of the last step (reward terms, finished episodes)
        self.last_info: dict[str, Any] = {}
        #: per env: still in its first episode after a staggered start (not a whole episode)
        self.staggered = np.full(env.num_envs, bool(staggered))
        #: steps taken in the current rollout (0 at a rollout boundary)
        self.step_in_rollout = 0
        #: the current rollout so far
        self.rollout = RolloutStats()
        #: (N, len(EPISODE_KEYS)): each env's weighted reward sums over its current episode
        self.episode_rewards = torch.zeros((env.num_envs, len(EPISODE_KEYS)), dtype=torch.float64, device=env.device)
        self.on_rollout_start: Callable[[], None] | None = None
        self.on_rollout_end: Callable[[RolloutStats], None] | None = None

    @property
    def episode_length_buf(self) -> torch.Tensor:  # type: ignore[override]
        """(N,) control steps of each env's current episode (a copy of the env's own counters)."""
        return self.env.stats.length.clone()

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        raise AttributeError(
            "RslRlVecEnv.episode_length_buf follows the env's episodes and cannot be set (rsl-rl's "
            "learn(init_at_random_ep_len=True) sets it, which would end episodes in the middle of the demo): "
            "start with EaDexEnv.reset_staggered() instead, which puts each env at a random demo frame, "
            "and wrap it with RslRlVecEnv(env, obs, staggered=True), as eadex.train.Trainer does"
        )

    def sync(self) -> None:
        """Re-read observations after the env's state was restored (episode lengths are the env's)."""
        self._obs = self.env.observe()

    def state_dict(self) -> dict[str, Any]:
        """What a checkpoint needs besides the env's own state: the last observations (what the
        runner acts on next), the staggered-start mask and the episodes' reward sums."""
        if self.step_in_rollout:
            raise RuntimeError(f"state_dict in the middle of a rollout (step {self.step_in_rollout})")
        return {
            "obs": self._obs.clone(),
            "staggered": self.staggered.copy(),
            "episode_rewards": self.episode_rewards.cpu().numpy().copy(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` after the env's :meth:`EaDexEnv.load_state_dict`."""
        self.sync()
        if state.get("obs") is not None:
            obs = torch.as_tensor(state["obs"], dtype=torch.float32, device=self.env.device)
            if obs.shape != self._obs.shape:
                raise ValueError(f"vec env state: obs has shape {tuple(obs.shape)}, expected {tuple(self._obs.shape)}")
            self._obs = obs.clone()
        self.staggered = np.asarray(state["staggered"], dtype=bool).copy()
        sums = state.get("episode_rewards")  # absent in checkpoints written before the curriculum
        if isinstance(sums, torch.Tensor):
            sums = sums.cpu().numpy()
        new = np.zeros(tuple(self.episode_rewards.shape)) if sums is None else np.array(sums, dtype=np.float64)
        if new.shape != (self.num_envs, len(EPISODE_KEYS)):
            raise ValueError(f"vec env state: episode_rewards has shape {new.shape}")
        self.episode_rewards = torch.as_tensor(new, device=self.env.device)
        self.step_in_rollout = 0
        self.rollout = RolloutStats()

    def _wrap(self, obs: torch.Tensor) -> TensorDict:
        return TensorDict({"policy": obs}, batch_size=[self.num_envs])

    def get_observations(self) -> TensorDict:
        """Current observations as a TensorDict with group ``"policy"``."""
        return self._wrap(self._obs)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Step the wrapped env; returns (obs, rewards, dones, extras)."""
        if self.step_in_rollout == 0:
            self.rollout = RolloutStats()
            if self.on_rollout_start is not None:
                self.on_rollout_start()
        obs, rew, term, trunc, info = self.env.step(actions)
        self._obs = obs
        dones = term | trunc
        self.last_info = info
        means = self._record(info, rew)
        log = {f"Reward/{k}": v for k, v in means.items() if k != "total"}
        extras: dict[str, Any] = {"time_outs": trunc.to(torch.bool), "log": log}
        fin = info["final"]
        if fin:
            final = obs.clone()
            final[torch.as_tensor(fin["env_ids"], device=obs.device)] = fin["obs"]
            extras["final_obs"] = self._wrap(final)
        self.step_in_rollout += 1
        if self.num_steps_per_env is not None and self.step_in_rollout == self.num_steps_per_env:
            self.step_in_rollout = 0
            if self.on_rollout_end is not None:
                self.on_rollout_end(self.rollout)
        return self._wrap(obs), rew, dones.to(torch.long), extras

    def _record(self, info: dict[str, Any], rew: torch.Tensor) -> dict[str, torch.Tensor]:
        """Add one step to the rollout's statistics; returns its batch mean of every reward term
        (and ``"total"``) over the envs that did not diverge (0 when none is left)."""
        r = self.rollout
        r.steps += 1
        live = ~info["diverged"]
        # a step where every env diverged averages nothing; every key exists all the same (0 at such a step)
        means, any_live = live_means({**info["reward_terms"], "total": rew}, live)
        r.reward_steps += int(any_live)
        for k, m in means.items():
            r.reward_sums[k] = r.reward_sums.get(k, 0.0) + float(m)
        env, terms = self.env, info["reward_terms"]
        w = env.cfg.rewards.weights(env.w_imi, env.w_bc)
        self.episode_rewards += torch.stack([w[k] * terms[k].to(torch.float64) for k in EPISODE_KEYS], 1)
        fin = info["final"]
        if fin:
            ids = fin["env_ids"]
            whole = ~self.staggered[ids]
            self.staggered[ids] = False
            r.lengths += fin["length"][whole].astype(float).tolist()
            r.successes += fin["success"][whole].astype(float).tolist()
            r.final_angles += fin["final_angle"][whole].astype(float).tolist()
            if whole.any():  # one curriculum progress record (DexMachina's reset_idx)
                done = ids[whole]
                per_step = (self.episode_rewards[torch.as_tensor(done)].mean(dim=0) / self.max_episode_length).tolist()
                for k, v in zip(EPISODE_KEYS, per_step, strict=True):
                    r.reset_rewards[k].append(float(v))
                r.reset_lengths.append(float(fin["length"][whole].mean()))
            self.episode_rewards[torch.as_tensor(ids)] = 0.0
        return means
