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
    # object assistance at full gains (kp 1000, kv 10, limit 50), hands away: issue 17's bounds
    "assist_pos_m": 0.01,  # object position vs the trajectory's target frame (m)
    "assist_rot_deg": 5.0,  # base orientation and articulation angle vs the target (deg)
    # dragged across the platform the object lags by the friction it must overcome, mu·m·g / kp
    # (10.7 mm for the box at mu = 1); error allowed beyond that (measured max: MuJoCo -0.9 mm,
    # PyBullet +1.4 mm, SAPIEN +3.9 mm — PhysX's patch friction grips harder)
    "assist_slide_extra_m": 0.006,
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
    "mujoco_warp": {
        **BASE,
        # MuJoCo Warp computes in float32: set_state stores the float64 state rounded to float32
        # (and the object's angular velocity rotated to the body frame and back), so get_state
        # returns it within float32 rounding (measured max 5.8e-8 on the contract's states).
        "state_roundtrip_abs": 1e-6,
        # Against native MuJoCo on the same compiled model (float32 vs float64), measured by
        # tests/test_mujoco_warp.py::test_trajectories_match_native_mujoco (Inspire × box, 3 worlds,
        # random PD targets, hands near the box, 30 control steps):
        # hand joints: measured 1.8e-7 rad (float32 rounding through the PD and mimic loops).
        "native_hand_rad": 1e-5,
        # The box starts in zero-distance contact with the platform (native MuJoCo's 15 contacts
        # have dist -1.8 to 0 nm); in float32 MuJoCo Warp finds none at the first step, so the
        # box drops (measured 0.95 mm after one control step, 1e-6 m after 15) and settles back.
        "native_settle_steps": 20,
        "native_object_transient_m": 1.5e-3,
        # after that: object position 1.2e-7 m, orientation 3.6e-6 rad, hinge 7e-11 rad ...
        "native_object_settled_m": 1e-5,
        "native_object_settled_rad": 1e-4,
        # ... and contact forces 6e-5 N on ~10 N (assert relative to 10 N).
        "native_force_rel": 1e-2,
        # Not bounded here: in finger-lid contact the trajectories part at the 1e-3 rad level within
        # a few control steps (xhand × box demo replay: 1.8e-3 rad hand, 1e-2 rad hinge; MuJoCo Warp's
        # box-mesh narrowphase makes one contact where native MuJoCo makes two), while native MuJoCo
        # perturbed by 1e-7 stays within 4e-7. The agreement suite's contact attribution holds.
    },
}
