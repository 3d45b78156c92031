"""Reward terms (paper eqs. 4–5) against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from eadex import math3d
from eadex.rewards import (
    RewardConfig,
    action_penalty,
    bc_reward,
    combine,
    contact_positions_in_part_frame,
    contact_reward,
    imitation_reward,
    task_reward,
)
from eadex.rewards import torch_math as tm

D = torch.float64
RC = RewardConfig()  # the defaults of every term's coefficients
IMI = {
    "kp_coef": RC.imi_kp_coef,
    "wrist_rot_coef": RC.imi_wrist_rot_coef,
    "wrist_pos_coef": RC.imi_wrist_pos_coef,
    "kp_weight": RC.imi_kp_weight,
    "wrist_weight": RC.imi_wrist_weight,
}
S2 = math.sqrt(0.5)
IDENT = [1.0, 0.0, 0.0, 0.0]
ROT_X_90 = [S2, S2, 0.0, 0.0]
ROT_Z_90 = [S2, 0.0, 0.0, S2]
ROT_Z_180 = [0.0, 0.0, 0.0, 1.0]


def t(x: object) -> torch.Tensor:
    return torch.tensor(x, dtype=D)


# ---------------------------------------------------------------- torch_math


def test_quat_helpers_match_numpy_math3d() -> None:
    rng = np.random.default_rng(0)
    a = math3d.quat_normalize(rng.normal(size=(5, 4)))
    b = math3d.quat_normalize(rng.normal(size=(5, 4)))
    v = rng.normal(size=(5, 3))
    np.testing.assert_allclose(tm.quat_mul(t(a), t(b)).numpy(), math3d.quat_mul(a, b), atol=1e-12)
    np.testing.assert_allclose(tm.quat_conj(t(a)).numpy(), math3d.quat_conj(a), atol=1e-12)
    rot = np.einsum("nij,nj->ni", math3d.quat_to_mat(a), v)
    np.testing.assert_allclose(tm.quat_rotate(t(a), t(v)).numpy(), rot, atol=1e-12)
    np.testing.assert_allclose(tm.quat_rotate_inverse(t(a), t(rot)).numpy(), v, atol=1e-12)
    np.testing.assert_allclose(tm.quat_angle(t(a), t(b)).numpy(), math3d.quat_angle(a, b), atol=1e-9)


def test_quat_mul_by_hand_broadcast_and_dtype() -> None:
    i, j, k = t([0, 1, 0, 0]), t([0, 0, 1, 0]), t([0, 0, 0, 1])
    np.testing.assert_array_equal(tm.quat_mul(i, j).numpy(), k.numpy())  # i j = k
    np.testing.assert_array_equal(tm.quat_mul(j, i).numpy(), -k.numpy())  # j i = -k
    np.testing.assert_array_equal(tm.quat_mul(i, i).numpy(), [-1, 0, 0, 0])
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(5, 1, 4)), rng.normal(size=(1, 3, 4))  # not unit: the product is bilinear
    want = math3d.quat_mul(*np.broadcast_arrays(a, b))
    got = tm.quat_mul(t(a), t(b))
    assert got.shape == (5, 3, 4)
    np.testing.assert_allclose(got.numpy(), want, atol=1e-12)
    got32 = tm.quat_mul(t(a).float(), t(b).float())
    assert got32.dtype == torch.float32
    np.testing.assert_allclose(got32.numpy(), want, atol=1e-5)
    np.testing.assert_allclose(tm.quat_mul(t(a[0, 0]), t(b[0])).numpy(), want[0], atol=1e-12)  # (4,) with (3, 4)


def test_quat_rotate_broadcasts_operands_of_different_ndim() -> None:
    rng = np.random.default_rng(2)
    q, v = math3d.quat_normalize(rng.normal(size=(2, 1, 4))), rng.normal(size=(5, 3))
    zero = t(np.zeros(3))
    for qq, vv in ((q, v), (q[0, 0], v), (q[:, 0], v[0]), (q, v[0])):
        want = math3d.quat_rotate(qq, vv)  # numpy broadcasts
        got = tm.quat_rotate(t(qq), t(vv))
        assert got.shape == want.shape
        np.testing.assert_allclose(got.numpy(), want, atol=1e-12)
        back = tm.world_to_frame(tm.frame_to_world(t(vv), zero, t(qq)), zero, t(qq))
        np.testing.assert_allclose(back.numpy(), np.broadcast_to(vv, want.shape), atol=1e-12)


def test_quat_rotate_by_hand_and_broadcast() -> None:
    # 90° about z: x -> y, y -> -x; one quaternion broadcast over 2 vectors
    out = tm.quat_rotate(t([ROT_Z_90]), t([[1.0, 0.0, 0.0], [0.0, 2.0, 3.0]]))
    np.testing.assert_allclose(out.numpy(), [[0.0, 1.0, 0.0], [-2.0, 0.0, 3.0]], atol=1e-12)


def test_quat_angle_known_values_and_sign_invariance() -> None:
    q = t([ROT_X_90, ROT_Z_180, IDENT, [-S2, -S2, 0.0, 0.0]])
    ref = t([IDENT, IDENT, IDENT, IDENT])
    np.testing.assert_allclose(tm.quat_angle(q, ref).numpy(), [math.pi / 2, math.pi, 0.0, math.pi / 2], atol=1e-7)
    # non-unit input is normalised
    assert float(tm.quat_angle(t([2.0, 0, 0, 0]), t(IDENT))) == pytest.approx(0.0, abs=1e-12)


def test_world_to_frame_by_hand_and_round_trip() -> None:
    # frame at (1, 0, 0) rotated 90° about z; world (1, 1, 0) is local (1, 0, 0)
    local = tm.world_to_frame(t([[1.0, 1.0, 0.0]]), t([[1.0, 0.0, 0.0]]), t([ROT_Z_90]))
    np.testing.assert_allclose(local.numpy(), [[1.0, 0.0, 0.0]], atol=1e-12)
    rng = np.random.default_rng(1)
    pos, quat = rng.normal(size=(4, 3)), math3d.quat_normalize(rng.normal(size=(4, 4)))
    pts = rng.normal(size=(4, 6, 3))
    ours = tm.world_to_frame(t(pts), t(pos)[:, None], t(quat)[:, None])
    np.testing.assert_allclose(ours.numpy(), math3d.invert_transform_points(pos, quat, pts), atol=1e-12)
    back = tm.frame_to_world(ours, t(pos)[:, None], t(quat)[:, None])
    np.testing.assert_allclose(back.numpy(), pts, atol=1e-12)


# ---------------------------------------------------------------- task


def test_task_reward_hand_computed() -> None:
    obj_pos = t([[0.1, 0.0, 0.0], [0.0, 0.0, 0.0]])
    obj_quat = t([ROT_X_90, IDENT])
    obj_angle = t([0.5, 0.0])
    ref_pos = t([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    ref_quat = t([IDENT, IDENT])
    ref_angle = t([0.3, 0.0])
    r = task_reward(obj_pos, obj_quat, obj_angle, ref_pos, ref_quat, ref_angle, RC.beta_pos, RC.beta_rot, RC.beta_ang)
    # d_pos = 0.1, d_rot = π/2, d_ang = 0.2²/2 = 0.02 → exp(-10·0.1 - 1·π/2 - 5·0.02)
    expected = math.exp(-1.0 - math.pi / 2 - 0.1)
    np.testing.assert_allclose(r.numpy(), [expected, 1.0], rtol=1e-9)
    r2 = task_reward(obj_pos, obj_quat, obj_angle, ref_pos, ref_quat, ref_angle, beta_pos=0, beta_rot=2, beta_ang=0)
    assert float(r2[0]) == pytest.approx(math.exp(-math.pi), rel=1e-9)


# ---------------------------------------------------------------- imitation


def test_imitation_reward_hand_computed() -> None:
    ref_kp = torch.zeros(1, 3, 3, dtype=D)
    kp = t([[[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.0, 0.1]]])  # distances 0, 0.05, 0.1
    ref_wp = torch.zeros(1, 2, 3, dtype=D)
    wp = t([[[0.0, 0.0, 0.0], [0.0, 0.1, 0.0]]])
    ref_wq = t([[IDENT, IDENT]])
    wq = t([[IDENT, ROT_Z_180]])  # d_rot = π on the second hand
    r = imitation_reward(wp, wq, kp, ref_wp, ref_wq, ref_kp, **IMI)
    kp_term = (1.0 + math.exp(-1.0) + math.exp(-2.0)) / 3
    hand1 = (math.exp(-3 * math.pi) + math.exp(-1.0)) / 2
    wrist_term = (1.0 + hand1) / 2
    assert float(r[0]) == pytest.approx(0.5 * kp_term + 0.5 * wrist_term, rel=1e-9)
    # perfect tracking gives 1; coefficients and mix weights are honoured
    assert float(imitation_reward(ref_wp, ref_wq, ref_kp, ref_wp, ref_wq, ref_kp, **IMI)[0]) == pytest.approx(1.0)
    kp_only = {**IMI, "kp_coef": 10.0, "kp_weight": 1.0, "wrist_weight": 0.0}
    r_kp_only = imitation_reward(wp, wq, kp, ref_wp, ref_wq, ref_kp, **kp_only)
    assert float(r_kp_only[0]) == pytest.approx((1.0 + math.exp(-0.5) + math.exp(-1.0)) / 3, rel=1e-9)


# ---------------------------------------------------------------- bc


def test_bc_reward_hand_computed() -> None:
    targets = t([[0.1, 0.0], [0.0, 0.0]])
    ref = t([[0.0, 0.0], [0.0, 0.0]])
    rng_ = t([2.0, 1.0])
    r = bc_reward(targets, ref, rng_, RC.bc_coef)
    # joint 0: exp(-500·0.5·0.01/2) = exp(-1.25); joint 1: 1
    np.testing.assert_allclose(r.numpy(), [(math.exp(-1.25) + 1.0) / 2, 1.0], rtol=1e-9)
    r2 = bc_reward(targets, ref, t([[1.0, 1.0], [1.0, 1.0]]), coef=100.0)
    assert float(r2[0]) == pytest.approx((math.exp(-0.5) + 1.0) / 2, rel=1e-9)
    with pytest.raises(ValueError, match="joint_range"):
        bc_reward(targets, ref, t([0.0, 1.0]), RC.bc_coef)


# ---------------------------------------------------------------- contact


def test_contact_reward_both_none_one_side() -> None:
    sim = torch.zeros(3, 4, 3, dtype=D)
    ref = torch.zeros(3, 4, 3, dtype=D)
    sim[0, 0] = t([0.05, 0.0, 0.0])  # link 0: both in contact, d = 0.05
    sim_has = t([[1, 1, 0, 0], [0, 0, 0, 0], [1, 1, 1, 1]]).bool()
    ref_has = t([[1, 0, 1, 0], [0, 0, 0, 0], [1, 1, 1, 1]]).bool()
    r = contact_reward(sim, sim_has, ref, ref_has, RC.contact_coef, RC.contact_miss_distance)
    # env 0: links 0 (both, e^-0.5), 1 (sim only, e^-10), 2 (ref only, e^-10); link 3 not counted
    e0 = (math.exp(-0.5) + 2 * math.exp(-10.0)) / 3
    # env 1: no contact on either side → 1.0; env 2: all matched exactly → 1.0
    np.testing.assert_allclose(r.numpy(), [e0, 1.0, 1.0], rtol=1e-9)
    r2 = contact_reward(sim, sim_has, ref, ref_has, coef=2.0, miss_distance=0.5)
    assert float(r2[0]) == pytest.approx((math.exp(-0.1) + 2 * math.exp(-1.0)) / 3, rel=1e-9)


def _report() -> tuple[torch.Tensor, torch.Tensor]:
    """Contacts of 1 env: rows 0, 1 hand links, row 2 an object part; columns bottom, top, platform, hand."""
    force = torch.zeros(1, 3, 4, 3, dtype=D)
    pos = torch.zeros(1, 3, 4, 3, dtype=D)
    force[0, 0, 1] = t([0.0, 0.0, 2.0])  # link 0 touches the top part at world (1, 1, 0)
    pos[0, 0, 1] = t([1.0, 1.0, 0.0])
    force[0, 1, 0] = t([1e-4, 0.0, 0.0])  # link 1: below min_force on the bottom part
    pos[0, 1, 0] = t([0.3, 0.3, 0.3])
    force[0, 1, 2] = t([0.0, 0.0, 5.0])  # link 1 touches the platform (not an object part)
    pos[0, 1, 2] = t([0.0, 0.0, -1.0])
    return force, pos


def test_contact_positions_in_part_frame() -> None:
    force, pos = _report()
    part_pos = t([[[0.0, 0.0, 0.5], [1.0, 0.0, 0.0]]])  # bottom, top
    part_quat = t([[IDENT, ROT_Z_90]])
    # link 0 ref on top, link 1 none
    local, has = contact_positions_in_part_frame(
        force, pos, [0, 1], [0, 1], part_pos, part_quat, t([[1, -1]]).long(), RC.contact_min_force
    )
    assert has.tolist() == [[True, False]]
    # world (1,1,0) − top origin (1,0,0) = (0,1,0), rotated by −90° about z → (1,0,0)
    np.testing.assert_allclose(local.numpy(), [[[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]], atol=1e-12)
    # link 0 ref on bottom: sim touches top, not bottom → no sim contact there; link 1 ref on bottom: below min_force
    local, has = contact_positions_in_part_frame(
        force, pos, [0, 1], [0, 1], part_pos, part_quat, t([[0, 0]]).long(), RC.contact_min_force
    )
    assert has.tolist() == [[False, False]]
    assert float(local.abs().sum()) == 0.0
    # ref none on link 0 but sim touches an object part → one-sided (has True, position unused = 0)
    local, has = contact_positions_in_part_frame(
        force, pos, [0, 1], [0, 1], part_pos, part_quat, t([[-1, 0]]).long(), RC.contact_min_force
    )
    assert has.tolist() == [[True, False]]
    assert float(local.abs().sum()) == 0.0
    # a lower threshold makes link 1's tiny bottom contact count, in the bottom frame
    local, has = contact_positions_in_part_frame(
        force, pos, [0, 1], [0, 1], part_pos, part_quat, t([[1, 0]]).long(), min_force=1e-5
    )
    assert has.tolist() == [[True, True]]
    np.testing.assert_allclose(local[0, 1].numpy(), [0.3, 0.3, -0.2], atol=1e-12)
    with pytest.raises(ValueError, match="ref_part"):
        contact_positions_in_part_frame(
            force, pos, [0, 1], [0, 1], part_pos, part_quat, t([[2, 0]]).long(), RC.contact_min_force
        )
    with pytest.raises(ValueError, match="target_ids"):
        contact_positions_in_part_frame(
            force, pos, [0, 1], [0], part_pos, part_quat, t([[1, 0]]).long(), RC.contact_min_force
        )

    with pytest.raises(ValueError, match="target_ids has 1 parts"):  # a slice of the wrong length too
        contact_positions_in_part_frame(
            force, pos, slice(0, 2), slice(0, 1), part_pos, part_quat, t([[1, 0]]).long(), RC.contact_min_force
        )


def test_as_index_turns_ranges_into_slices_that_select_the_same_elements() -> None:
    table = torch.arange(5 * 7 * 3, dtype=torch.float64).reshape(5, 7, 3)
    for ids in ([2, 3, 4, 5], [0], [1, 3, 4], [4, 3], [0, 1, 1]):
        idx = tm.as_index(torch.tensor(ids))
        assert isinstance(idx, slice) == (ids in ([2, 3, 4, 5], [0])), ids
        assert torch.equal(table[:, idx], table[:, torch.tensor(ids)])
    assert tm.as_index(slice(1, 3)) == slice(1, 3)
    two_d = torch.tensor([[0, 1], [2, 3]])
    assert tm.as_index(two_d) is two_d
    # the contact positions are bit-identical with slices and with the same index lists
    force, pos = _report()
    part_pos = t([[[0.0, 0.0, 0.5], [1.0, 0.0, 0.0]]])
    part_quat = t([[IDENT, ROT_Z_90]])
    ref_part = t([[1, 0]]).long()
    a = contact_positions_in_part_frame(force, pos, [0, 1], [0, 1], part_pos, part_quat, ref_part, 1e-5)
    b = contact_positions_in_part_frame(force, pos, slice(0, 2), slice(0, 2), part_pos, part_quat, ref_part, 1e-5)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])


# ---------------------------------------------------------------- action, combine, config


def test_action_penalty() -> None:
    np.testing.assert_allclose(action_penalty(t([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])).numpy(), [14.0 / 3, 0.0])


def test_combine_is_the_weighted_sum() -> None:
    terms = {
        "task": t([0.5, 1.0]),
        "imi": t([0.4, 0.0]),
        "bc": t([0.8, 0.2]),
        "con": t([0.2, 1.0]),
        "act": t([3.0, 0.0]),
    }
    w = RewardConfig().weights()
    total, parts = combine(terms, w)
    # 1·0.5 + 0.25·0.4 + 0.25·0.8 + 2.5·0.2 − 0.01·3 = 1.27 ; 1 + 0 + 0.05 + 2.5 − 0 = 3.55
    np.testing.assert_allclose(total.numpy(), [1.27, 3.55], rtol=1e-12)
    assert set(parts) == set(terms)
    np.testing.assert_allclose(parts["act"].numpy(), [-0.03, 0.0])
    np.testing.assert_allclose(sum(parts.values()).numpy(), total.numpy(), rtol=1e-12)  # type: ignore[union-attr]
    with pytest.raises(KeyError, match="con"):
        combine(terms, {k: v for k, v in w.items() if k != "con"})
    with pytest.raises(ValueError, match="shape"):
        combine({"task": t([1.0]), "con": t([1.0, 2.0])}, w)


def test_reward_config_defaults_weights_and_validation() -> None:
    c = RewardConfig()
    assert (c.beta_pos, c.beta_rot, c.beta_ang) == (10.0, 1.0, 5.0)
    assert c.weights() == {"task": 1.0, "imi": 0.25, "bc": 0.25, "con": 2.5, "act": 0.01}
    assert c.weights(w_imi=0.1, w_bc=0.05)["imi"] == 0.1
    assert c.weights(w_imi=0.1, w_bc=0.05)["bc"] == 0.05
    with pytest.raises(ValueError, match="w_con"):
        RewardConfig(w_con=-1.0)
    with pytest.raises(ValueError, match="bc_coef"):
        RewardConfig(bc_coef=float("nan"))
    with pytest.raises(AttributeError):
        c.w_task = 2.0  # type: ignore[misc]


def test_rewards_are_batched_float32() -> None:
    n = 7
    g = torch.Generator().manual_seed(0)
    q = torch.randn(n, 4, generator=g)
    r = task_reward(
        torch.randn(n, 3, generator=g),
        q,
        torch.zeros(n),
        torch.zeros(n, 3),
        q,
        torch.zeros(n),
        RC.beta_pos,
        RC.beta_rot,
        RC.beta_ang,
    )
    assert r.shape == (n,) and r.dtype == torch.float32
    assert bool(((r > 0) & (r <= 1)).all())
