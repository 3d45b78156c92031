"""Rewards (paper eqs. 4–5) and contact-reward-based demonstration annealing (eqs. 6–8).

Pure batched torch functions: they see tensors with leading batch dim N, never a backend or env.
"""

from eadex.rewards.annealing import AnnealingConfig, DemoAnnealer
from eadex.rewards.config import RewardConfig
from eadex.rewards.terms import (
    PENALTY_TERMS,
    TERM_NAMES,
    action_penalty,
    bc_reward,
    combine,
    contact_positions_in_part_frame,
    contact_reward,
    imitation_reward,
    task_reward,
)

__all__ = [
    "PENALTY_TERMS",
    "TERM_NAMES",
    "AnnealingConfig",
    "DemoAnnealer",
    "RewardConfig",
    "action_penalty",
    "bc_reward",
    "combine",
    "contact_positions_in_part_frame",
    "contact_reward",
    "imitation_reward",
    "task_reward",
]
