"""The wrist chain's angles through its singularity (eadex/wrist_ik.py)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from eadex.demo.retarget import continuous_rpy
from eadex.math3d import rpy_to_mat
from eadex.placement import Placement
from eadex.wrist_ik import (
    MAX_WRIST_SPEED,
    chain_jacobian,
    limit_speed,
    nearest_rpy,
    rotation_error_deg,
    track_rpy,
)


def _through_singularity(n: int = 60) -> np.ndarray:
    """Rotations passing 1° from pitch −90°, turning 0.4° per frame about the one direction the chain
    cannot turn about there (Rx(roll) z): the closed-form roll and yaw swing by ~π."""
    roll, yaw = 0.4, 0.2
    base = rpy_to_mat(np.array([roll, -np.pi / 2 + np.radians(1.0), yaw]))
    axis = rpy_to_mat(np.array([roll, 0.0, 0.0]))[:, 2]
    steps = Rotation.from_rotvec(np.outer(np.radians(np.linspace(-12.0, 12.0, n)), axis)).as_matrix()
    return steps @ base


def test_jacobian_matches_finite_differences() -> None:
    q, eps = np.array([0.3, -0.7, 1.1]), 1e-6
    r = rpy_to_mat(q)
    num = np.stack([Rotation.from_matrix(rpy_to_mat(q + eps * e) @ r.T).as_rotvec() / eps for e in np.eye(3)], 1)
    assert np.allclose(chain_jacobian(q), num, atol=1e-6)


def test_tracking_through_the_singularity_has_no_jump() -> None:
    rot = _through_singularity()
    closed = continuous_rpy(rot)
    fps = 30.0
    tracked = continuous_rpy(rot, fps=fps)
    jump_closed = np.abs(np.diff(closed, axis=0)).max()
    jump_tracked = np.abs(np.diff(tracked, axis=0)).max()
    assert jump_closed > 0.35  # the closed-form angles swing (this path passes 1° from pitch −90°)
    assert jump_tracked <= MAX_WRIST_SPEED / fps + 1e-9
    err = rotation_error_deg(rot, tracked)
    assert err.max() < 3.0 and np.median(err) < 0.01


def test_tracking_is_exact_away_from_the_singularity() -> None:
    rot = Rotation.from_euler("XYZ", np.stack([np.linspace(0, 0.8, 40), np.linspace(-0.3, 0.4, 40), np.zeros(40)], 1))
    r = rot.as_matrix()
    q = track_rpy(r, continuous_rpy(r)[0], fps=30.0)
    assert rotation_error_deg(r, q).max() < 1e-3
    assert np.allclose(q, continuous_rpy(r), atol=1e-5)


def test_placement_turns_a_reference_near_the_singularity_continuously() -> None:
    rot = _through_singularity()
    rpy = continuous_rpy(rot, fps=30.0)[None]  # one env
    pl = Placement(pivot=np.zeros(3), offset=np.zeros((1, 2)), yaw=np.array([np.radians(15.0)]))
    new = pl.wrist_rpy(rpy, fps=30.0)
    assert np.abs(np.diff(new[0], axis=0)).max() <= MAX_WRIST_SPEED / 30.0 + 1e-9
    rz = Rotation.from_euler("z", 15.0, degrees=True).as_matrix()
    target = rz @ rpy_to_mat(rpy[0])
    err = rotation_error_deg(target, new[0])
    assert np.median(err) < 0.01 and (err > 2.0).sum() <= 20  # exact except while the capped joints catch up
    assert np.allclose(nearest_rpy(rpy_to_mat(rpy[0]), rpy[0]), rpy[0], atol=1e-9)


def _limit_speed_every_frame(q: np.ndarray, max_step: float) -> np.ndarray:
    """The capped recurrence run on every frame (what limit_speed must equal bit for bit)."""
    out = q.copy()
    for t in range(1, q.shape[-2]):
        out[..., t, :] = out[..., t - 1, :] + np.clip(q[..., t, :] - out[..., t - 1, :], -max_step, max_step)
    return out


def test_limit_speed_skips_only_frames_where_the_cap_changes_nothing() -> None:
    rng = np.random.default_rng(3)
    lagged = 0
    for trial in range(300):
        shape = [(145, 3), (2, 2, 50, 3), (1, 3), (4, 7, 3)][trial % 4]
        q = np.cumsum(rng.normal(0.0, [0.01, 0.1, 0.6][trial % 3], shape), axis=-2)
        if trial % 5 == 0:  # a jump, as at a singular crossing: the output lags, then catches up
            q[..., shape[-2] // 2 :, :] += rng.uniform(-3.0, 3.0)
        m = [0.05, 0.2][trial % 2]
        expected = _limit_speed_every_frame(q, m)
        np.testing.assert_array_equal(limit_speed(q, m), expected)
        lagged += not np.array_equal(expected, q)
    assert lagged > 50  # the cap acted in many cases, not only the identity
