"""Gaussian temporal smoothing (paper eq. 3), on vectors and on the rotation manifold."""

from __future__ import annotations

import numpy as np
from test_demo_arctic import make_sequence

from eadex.demo.smooth import gaussian_kernel, smooth_array, smooth_axis_angle, smooth_sequence
from eadex.math3d import axis_angle_to_quat, quat_angle


def test_kernel_and_eq3_by_hand() -> None:
    g = gaussian_kernel(1.0, 2)
    assert g.shape == (5,) and abs(g.sum() - 1) < 1e-12 and g[2] == g.max()
    x = np.array([0.0, 1.0, 5.0, 2.0])
    y = smooth_array(x, 1.0, 2)
    # explicit eq. 3 with clipped indices
    ref = [sum(g[k + 2] * x[min(max(t + k, 0), 3)] for k in range(-2, 3)) for t in range(4)]
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-12)


def test_constant_unchanged_and_noise_reduced() -> None:
    c = np.tile(np.array([0.3, -1.0, 2.0]), (50, 1))
    np.testing.assert_allclose(smooth_array(c, 2.0), c, atol=1e-12)
    rng = np.random.default_rng(0)
    noise = rng.normal(size=(2000, 3))
    assert smooth_array(noise, 2.0).var() < 0.3 * noise.var()
    aa = np.tile(np.array([0.0, 2.0, 0.5]), (30, 1))
    np.testing.assert_allclose(smooth_axis_angle(aa, 2.0), aa, atol=1e-9)


def test_rotation_crossing_pi_boundary() -> None:
    # rotation about z sweeping 170° -> 190°: the rotation vector flips from +z·2.97 to -z·2.97
    ang = np.deg2rad(np.linspace(170, 190, 41))
    wrapped = np.where(ang > np.pi, ang - 2 * np.pi, ang)
    aa = np.stack([np.zeros_like(ang), np.zeros_like(ang), wrapped], axis=1)
    assert np.abs(np.diff(aa[:, 2])).max() > 5.0  # the discontinuity is really there
    out = smooth_axis_angle(aa, 2.0)
    err = quat_angle(axis_angle_to_quat(out), axis_angle_to_quat(aa))
    assert np.rad2deg(err).max() < 0.6  # smoothing a constant-speed sweep barely moves it
    naive = smooth_array(aa, 2.0)  # raw axis-angle averaging breaks at the flip
    assert np.rad2deg(quat_angle(axis_angle_to_quat(naive), axis_angle_to_quat(aa))).max() > 90


def test_noisy_rotation_smoothing_reduces_error() -> None:
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1, 200)
    true = np.stack([np.sin(2 * t), 0.5 * t, 3.0 * np.ones_like(t)], axis=1)  # near the π boundary
    noisy = true + rng.normal(scale=0.05, size=true.shape)
    e0 = quat_angle(axis_angle_to_quat(noisy), axis_angle_to_quat(true)).mean()
    e1 = quat_angle(axis_angle_to_quat(smooth_axis_angle(noisy, 3.0)), axis_angle_to_quat(true)).mean()
    assert e1 < 0.5 * e0


def test_smooth_sequence() -> None:
    seq = make_sequence(t=40)
    out = smooth_sequence(seq, sigma=1.5)
    assert out.num_frames == 40 and out.right.pose.shape == (40, 45)
    np.testing.assert_array_equal(out.right.shape, seq.right.shape)
    assert np.diff(out.obj.trans, axis=0).var() < np.diff(seq.obj.trans, axis=0).var()
    assert out.meta["smoothing"]["sigma_frames"] == 1.5
