"""The open-loop demo replay that calibrates the annealing thresholds (:func:`eadex.train_config.calibrated_annealing`):
the contact reward and episode length the simulated hands reach when they follow the demo, on the
run's own backend and task."""

from __future__ import annotations

import numpy as np
import torch

from eadex.backends.base import AssistGains
from eadex.env import EaDexEnv
from eadex.rollout import StepView, live_means, rollout, summarize
from eadex.train_config import TrainConfig


def replay_baseline(env: EaDexEnv) -> dict[str, float]:
    """Open-loop demo replay (hands driven along the reference) of one episode per env of ``env``
    (``mode="replay"``): success rate, mean contact reward (over the steps, of the envs in their first
    episode that did not diverge then, as in training), mean episode length (control steps) and
    mean final articulation angle (rad)."""
    if env.mode != "replay":
        raise ValueError("replay_baseline needs an env built with mode='replay'")
    con: list[float] = []

    def log_contact(s: StepView) -> None:
        live = torch.as_tensor(s.counting) & ~s.info["diverged"].cpu()
        con.append(float(live_means({"con": s.info["reward_terms"]["con"].cpu()}, live)[0]["con"]))

    results = rollout(
        env, None, env.num_envs, on_step=log_contact, first_per_env=True, max_steps=env.max_episode_steps + 1
    )
    summary = summarize(results)
    return {
        "success_rate": summary.success_rate,
        "reward_con": float(np.mean(con)),
        "episode_length": summary.length_mean,
        "final_angle": summary.final_angle_mean,
    }


#: open-loop replay episodes (one per env, randomised set-ups) that calibrate the annealing thresholds
CALIBRATION_EPISODES = 4


def measure_replay(cfg: TrainConfig) -> dict[str, float]:
    """:func:`replay_baseline` of :data:`CALIBRATION_EPISODES` envs of run ``cfg`` on its backend (on
    the task it trains on: with a curriculum, the object assisted at the curriculum's initial gains)."""
    env = cfg.make_env(num_envs=CALIBRATION_EPISODES, mode="replay")
    c = cfg.curriculum
    if c is not None:  # the object assistance as training starts: the curriculum's initial gains
        env.set_assist_gains(AssistGains.constant(env.num_envs, c.kp_init, c.kv_init, c.force_range_init))
    try:
        return replay_baseline(env)
    finally:
        env.close()
