"""Per-backend tolerances of the backend contract suite. Every deviation from the MuJoCo value
is written down here with its reason; each backend's owner edits only its own entry."""

from __future__ import annotations

BASE: dict[str, float] = {
    "pd_reach_rad": 0.01,  # PD target reached within this (rad)
    "mimic_rad": 0.01,  # mimic joint tracks source within this (rad)
    "freefall_extra_m": 1e-3,  # free fall: error allowed beyond the integrator's own g*dt*t/2
    "rest_force_rel": 0.05,  # resting object's platform normal force vs m*g
    "limit_margin_rad": 0.02,  # how far past a joint limit a pushed joint may go (settled)
    "limit_overshoot_rad": 0.1,  # transient overshoot past a limit while driving into it
    "state_roundtrip_abs": 0.0,  # set_state -> get_state round trip: exact
}

TOLERANCES: dict[str, dict[str, float]] = {
    "mujoco": dict(BASE),
    "pybullet": dict(BASE),
    "sapien": {
        **BASE,
        # Mimic joints are driven by their own PD (finger gains) towards mult * source target +
        # offset (PhysX fixed tendons measured unstable: a hand exploded to 1.5e3 rad/s within
        # 200 steps). While a source moves, the lighter mimic link leads it by up to 0.0106 rad
        # in the first control step after a 0.17 rad target jump (Inspire ring finger); settled
        # residual < 1e-3 rad (tests/test_sapien_backend.py::test_mimic_joint_follows_source).
        "mimic_rad": 0.015,
    },
}
