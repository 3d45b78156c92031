"""Per-backend tolerances of the backend contract suite. Every deviation from the MuJoCo value
is written down here with its reason; each backend's owner edits only its own entry."""

from __future__ import annotations

BASE: dict[str, float] = {
    "pd_reach_rad": 0.01,  # PD target reached within this (rad)
    "mimic_rad": 0.01,  # mimic joint tracks source within this (rad)
    "freefall_extra_m": 1e-3,  # free fall: error allowed beyond the integrator's own g*dt*t/2
    "rest_force_rel": 0.05,  # resting object's platform normal force vs m*g
    "limit_margin_rad": 0.02,  # how far past a joint limit a pushed joint may go
}

TOLERANCES: dict[str, dict[str, float]] = {
    "mujoco": dict(BASE),
    "pybullet": dict(BASE),
    "sapien": dict(BASE),
}
