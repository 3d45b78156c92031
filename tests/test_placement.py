"""Randomised set-ups: the planar displacement maths, and the env's object and reference under it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from eadex.env import EaDexEnv
from eadex.math3d import quat_angle, rpy_to_mat
from eadex.placement import Placement
from eadex.task import TaskConfig, hold_demo


def test_points_quats_and_wrist_angles_turn_together() -> None:
    pl = Placement(np.array([0.1, 0.0, 0.2]), np.array([[0.01, -0.02], [0.0, 0.0]]), np.array([math.pi / 2, 0.0]))
    p = np.array([[[0.2, 0.0, 0.3]], [[0.2, 0.0, 0.3]]])  # (N=2, 1, 3)
    out = pl.points(p)
    assert np.allclose(out[0, 0], [0.1 + 0.01, 0.1 - 0.02, 0.3])  # (0.1, 0) about the pivot by +90°, then shifted
    assert np.allclose(out[1], p[1])  # identity
    q = np.tile([1.0, 0.0, 0.0, 0.0], (2, 1))
    assert np.allclose(pl.quats(q)[0], [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    rpy = np.array([[0.3, -0.2, 3.0], [0.1, 0.2, 0.3]])
    new = pl.wrist_rpy(rpy)
    rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert np.allclose(rpy_to_mat(new[0]), rz @ rpy_to_mat(rpy[0]))
    assert np.allclose(new[1], rpy[1])
    assert np.all(np.abs(new - rpy) <= math.pi + 1e-9)  # the branch nearest the input (continuity)


def test_sample_ranges_and_seeding() -> None:
    a = Placement.sample(np.random.default_rng(0), 500, np.zeros(3), 0.02, math.radians(15))
    b = Placement.sample(np.random.default_rng(0), 500, np.zeros(3), 0.02, math.radians(15))
    assert np.array_equal(a.offset, b.offset) and np.array_equal(a.yaw, b.yaw)
    assert np.abs(a.offset).max() <= 0.02 and np.abs(a.offset).max() > 0.015
    assert np.abs(a.yaw).max() <= math.radians(15) and np.abs(a.yaw).max() > math.radians(12)


@pytest.mark.parametrize("follows", [True, False])
def test_env_displaces_the_object_and_optionally_the_reference(follows: bool) -> None:
    cfg = TaskConfig(
        reference_follows_object=follows, init_noise=0.0, init_wrist_pos_noise=0.0, init_wrist_rot_noise=0.0
    )
    env = EaDexEnv("mujoco", "allegro", "box", demo=hold_demo("allegro"), num_envs=4, seed=5, config=cfg)
    try:
        env.reset()
        st = env.sim.get_state()
        pl = env.placement
        assert np.abs(pl.offset).max() > 0.0 and np.abs(pl.yaw).max() > 0.0
        d = env.demo
        # the object stands where the placement put it, upright, turned by the drawn yaw
        assert np.allclose(st.object_pos, pl.points(np.tile(d.object_pos[0], (4, 1))), atol=1e-9)
        assert np.allclose(quat_angle(st.object_quat, np.tile(d.object_quat[0], (4, 1))), np.abs(pl.yaw), atol=1e-9)
        ref = env.reference(0)
        moved = not np.allclose(ref, np.tile(d.qpos[0], (4, 1)))
        assert moved == follows
        tpos, _, _ = env.object_reference(env.frame)
        assert np.allclose(tpos, st.object_pos, atol=1e-9)  # the object target moves with the object
        pre = env.step(np.zeros((4, env.action_dim)))[4]["pre_reset"]
        assert pre["ref_object_pos"].shape == (4, 3)
    finally:
        env.close()


def test_no_randomisation_when_ranges_are_zero() -> None:
    cfg = TaskConfig(object_xy_range=0.0, object_yaw_range=0.0)
    env = EaDexEnv("mujoco", "allegro", "box", demo=hold_demo("allegro"), num_envs=2, seed=1, config=cfg)
    try:
        env.reset()
        assert not env.placement.offset.any() and not env.placement.yaw.any()
        assert np.allclose(env.sim.get_state().object_pos, env.demo.object_pos[0])
    finally:
        env.close()


def test_placement_wrist_benchmark_measures_the_lag_it_reports() -> None:
    """benchmarks/placement_wrist.py: no lag at yaw 0 (the reference is the demo), and on the
    built-in allegro × box demo a 15° turn lags the turned wrist rotation (the README's known limit)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "placement_wrist.py"
    spec = importlib.util.spec_from_file_location("placement_wrist", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.measure("allegro", "box", np.zeros(1))["max_deg"] < 1e-6
    turned = bench.measure("allegro", "box", np.radians([-15.0]))
    assert turned["max_deg"] > 5.0 and 0 < turned["frames_over_2deg"] < turned["frames"]
