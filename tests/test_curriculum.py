"""DexMachina's gain-decay curriculum (``eadex/rewards/curriculum.py``) on hand-made signal sequences."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from eadex.rewards.curriculum import CurriculumConfig, CurriculumSignals, ObjectCurriculum

MAX_LEN = 40
GOOD = {"task": 0.8, "imi": 0.3, "con": 0.3, "bc": 0.3}
#: small windows and waits so a sequence is short; everything else DexMachina's defaults
FAST = CurriculumConfig(wait_epochs=5, deque_len=3, cooldown=4)


def sig(epoch: int, rewards: dict[str, float] = GOOD, length: float = MAX_LEN) -> CurriculumSignals:
    return CurriculumSignals(epoch=epoch, rewards=rewards, episode_length=length)


def run(cur: ObjectCurriculum, epochs: range, **kw: object) -> list[dict[str, float]]:
    """Feed the same signal every epoch; the (upper) gains after each."""
    out = []
    for e in epochs:
        cur.update(sig(e, **kw))  # type: ignore[arg-type]
        out.append(dict(cur.gains))
    return out


def test_defaults_are_dexmachinas() -> None:
    """curriculum.py get_curriculum_cfg (8fb84de, L8-46) and its hard-coded constants."""
    c = CurriculumConfig()
    assert (c.kp_init, c.kv_init, c.force_range_init) == (1000.0, 10.0, 50.0)
    assert (c.wait_epochs, c.deque_len, c.interval, c.schedule, c.fixed_mode) == (2000, 100, 500, "exp", "exp")
    assert c.rew_thresholds == {"task": 0.5, "con": 0.05, "imi": 0.05, "bc": 0.05}
    assert c.upper_ratios == {"kp": 0.5, "kv": 0.9, "fr": 0.95} and c.lower_ratios == {"kp": 0.5, "kv": 0.8, "fr": 0.9}
    assert (c.dialback_ep_len, c.dialback_min_epochs, c.dialback_ratios["kp"]) == (50.0, 500, 0.98)
    assert (c.grad_threshold, c.zero_epoch, c.cooldown, c.length_margin) == (1e-4, 30000, 40, 2.0)
    assert c.decay_terms == ("kp", "kv", "fr")
    assert CurriculumConfig(gain_mode="kpkv").decay_terms == ("kp",)  # the source's elif chain
    ex = CurriculumConfig.train_rl_example(max_epochs=5000)
    assert (ex.kp_init, ex.kv_init, ex.schedule, ex.uniform_mode, ex.wait_epochs, ex.zero_epoch) == (
        80.0,
        5.0,
        "uniform",
        "slow",
        100,
        4000,
    )
    with pytest.raises(ValueError, match="fixed_mode"):
        CurriculumConfig(fixed_mode="lin")


def test_gains_decay_when_every_threshold_passes() -> None:
    cur = ObjectCurriculum(FAST, num_envs=2, max_episode_length=MAX_LEN)
    g = run(cur, range(0, 6))
    assert g[4] == {"kp": 1000.0, "kv": 10.0, "fr": 50.0}  # epoch 4 < wait
    assert g[5] == pytest.approx({"kp": 500.0, "kv": 9.0, "fr": 47.5})  # exp: × upper_ratios
    assert cur.num_decays == 1 and cur.history[0]["epoch"] == 5
    out = cur.current()
    assert out.kp.shape == (2, 7) and np.all(out.kp == 500.0) and np.all(out.force_range == 47.5)
    assert cur.log()["kp"] == 500.0 and np.isnan(cur.log()["mean_task"])  # windows cleared
    # next change only after the cooldown (4 epochs) with a refilled window
    g = run(cur, range(6, 12))
    assert [x["kp"] for x in g] == [500.0, 500.0, 500.0, 250.0, 250.0, 250.0]


def test_gains_stay_when_a_condition_fails() -> None:
    cases = {
        "reward_task": dict(rewards={**GOOD, "task": 0.4}),
        "reward_con": dict(rewards={**GOOD, "con": 0.04}),
        "episode_length": dict(length=MAX_LEN - 3),
    }
    for cond, kw in cases.items():
        cur = ObjectCurriculum(FAST, num_envs=1, max_episode_length=MAX_LEN)
        g = run(cur, range(0, 12), **kw)
        assert all(x["kp"] == 1000.0 for x in g), cond
        assert cur.last_conditions[cond] is False and cur.last_conditions["wait"], cond
        assert cur.log()[f"cond_{cond}"] == 0.0 and cur.num_decays == 0


def test_rising_rewards_block_decay_unless_skip_grad() -> None:
    for skip, want in ((False, 1000.0), (True, 500.0)):
        cur = ObjectCurriculum(replace(FAST, skip_grad=skip), num_envs=1, max_episode_length=MAX_LEN)
        for e in range(8):
            cur.update(sig(e, rewards={**GOOD, "task": 0.6 + 0.01 * e}))
            if cur.num_decays:
                break
        assert cur.gains["kp"] == want and cur.last_conditions["grad_task"] is skip


def test_dial_back_on_short_episodes() -> None:
    """After a decay, stable rewards but short episodes (mean below dialback_ep_len) for long
    enough: the gains go back to those before the decay times dialback_ratios."""
    cfg = replace(FAST, cooldown=6, dialback_min_epochs=5, dialback_ep_len=50.0)
    cur = ObjectCurriculum(cfg, num_envs=1, max_episode_length=MAX_LEN)
    run(cur, range(0, 6))
    assert cur.gains["kp"] == 500.0 and cur.num_decays == 1
    # achieved lengths 39 pass the length test (>= MAX_LEN - 2) and are short (< 50): dial back
    g = run(cur, range(6, 13), length=MAX_LEN - 1)
    assert cur.num_dialbacks == 1 and cur.num_decays == 1
    assert g[-1] == pytest.approx({"kp": 980.0, "kv": 9.8, "fr": 49.0})
    assert cur.history[-1]["kind"] == "dialback"
    # a second dial-back compounds from the same pre-decay gains
    run(cur, range(13, 20), length=MAX_LEN - 1)
    assert cur.gains["kp"] == pytest.approx(1000.0 * 0.98**2)


def test_fixed_schedule_dials_back_from_its_history() -> None:
    """Schedule "fixed" checks only the wait; at the first stable epoch there is no history to dial
    back to (the source would index an empty list): skipped, the gains are stored (as the source
    does every stable epoch), and the next short-episode epoch dials back from them."""
    cfg = replace(FAST, schedule="fixed", dialback_min_epochs=2, interval=1000)
    cur = ObjectCurriculum(cfg, num_envs=1, max_episode_length=MAX_LEN)
    run(cur, range(0, 6), length=10.0)
    assert cur.last_conditions["short_episodes"] and not cur.last_conditions["dialback"]
    assert cur.num_dialbacks == 0 and cur.gains["kp"] == 1000.0
    run(cur, range(6, 7), length=10.0)
    assert cur.num_dialbacks == 1 and cur.gains == pytest.approx({"kp": 980.0, "kv": 9.8, "fr": 49.0})


def test_fixed_schedule_decays_every_interval() -> None:
    cur = ObjectCurriculum(replace(FAST, schedule="fixed", interval=4), num_envs=1, max_episode_length=MAX_LEN)
    g = run(cur, range(0, 13), rewards={k: 0.0 for k in GOOD}, length=1.0)  # rewards not consulted
    assert [x["kp"] for x in g] == [1000.0] * 8 + [500.0] * 4 + [250.0]


def test_uniform_schedule_samples_per_env_between_bounds() -> None:
    cfg = replace(FAST, schedule="uniform", uniform_mode="slow", upper_ratios={"kp": 0.9, "kv": 0.9, "fr": 1.0})
    cur = ObjectCurriculum(cfg, num_envs=16, max_episode_length=MAX_LEN)
    run(cur, range(0, 6))
    up, low = cur.gains, cur.lower
    assert up == pytest.approx({"kp": 900.0, "kv": 9.0, "fr": 50.0})
    assert low == pytest.approx({"kp": 450.0, "kv": 7.2, "fr": 45.0})  # slow: upper × lower_ratios
    g = cur.current()
    assert np.all((g.kp >= 450.0) & (g.kp <= 900.0)) and np.ptp(g.kp[:, 0]) > 50.0  # differs per env
    assert np.all((g.force_range >= 45.0) & (g.force_range <= 50.0))


def test_exp_decay_reaches_zero_and_hard_stop() -> None:
    cfg = replace(FAST, cooldown=1, deque_len=2)
    cur = ObjectCurriculum(cfg, num_envs=1, max_episode_length=MAX_LEN)
    run(cur, range(0, 200))
    assert cur.gains == {"kp": 0.0, "kv": 0.0, "fr": 0.0}  # kp < 0.05 after 15 halvings: all zero
    assert cur.num_decays == 15 and cur.last_conditions["zero_gains"]
    assert np.all(cur.current().kv == 0.0)
    cur2 = ObjectCurriculum(replace(FAST, zero_epoch=3), num_envs=2, max_episode_length=MAX_LEN)
    g = run(cur2, range(0, 5), rewards={**GOOD, "task": 0.0})
    assert g[3]["kp"] == 1000.0 and g[4] == {"kp": 0.0, "kv": 0.0, "fr": 0.0}
    assert np.all(cur2.current().kp == 0.0) and cur2.history[-1]["kind"] == "hard_stop"
    # the hard stop zeroes the decayed gains only (the source's loop over decay_terms, L393–401)
    cur3 = ObjectCurriculum(replace(FAST, zero_epoch=3, gain_mode="kp"), num_envs=2, max_episode_length=MAX_LEN)
    g = run(cur3, range(0, 5), rewards={**GOOD, "task": 0.0})
    assert g[4]["kp"] == 0.0 and g[4]["kv"] == g[3]["kv"] > 0 and g[4]["fr"] == g[3]["fr"] > 0


def test_progress_records_and_length_ema() -> None:
    """Several reset batches per epoch: one record each; lengths through the source's EMA (int)."""
    cur = ObjectCurriculum(replace(FAST, deque_len=4), num_envs=1, max_episode_length=MAX_LEN, reward_keys=("task",))
    cur.update(CurriculumSignals(0, {"task": [0.1, 0.2, 0.3]}, [40, 40, 40]))
    state = cur.state_dict()
    assert state["lengths"] == [20.0, 30.0, 35.0] and state["rewards"]["task"] == [0.1, 0.2, 0.3]
    cur.update(CurriculumSignals(1, {"task": []}, []))  # no episode ended
    assert len(cur.state_dict()["lengths"]) == 3
    with pytest.raises(KeyError, match="con"):
        cur.update(CurriculumSignals(2, {"con": 0.1}, 40))
    with pytest.raises(ValueError, match="one value per"):
        cur.update(CurriculumSignals(3, {"task": [0.1, 0.2]}, 40))
    with pytest.raises(ValueError, match="after"):
        cur.update(CurriculumSignals(1, {}, []))
    assert cur.state_dict()["rewards"]["task"] == [0.1, 0.2, 0.3]  # the refused updates recorded nothing


def test_state_round_trip_continues_identically() -> None:
    cfg = replace(FAST, schedule="uniform", cooldown=2, skip_grad=True)
    rng = np.random.default_rng(0)
    signals = [
        sig(e, {k: v + rng.normal(0, 0.01) for k, v in GOOD.items()}, float(rng.integers(39, 41))) for e in range(40)
    ]
    a = ObjectCurriculum(cfg, num_envs=3, max_episode_length=MAX_LEN)
    for s in signals[:17]:
        a.update(s)
    b = ObjectCurriculum(cfg, num_envs=3, max_episode_length=MAX_LEN)
    b.load_state_dict(json.loads(json.dumps(a.state_dict())))
    assert a.num_decays > 0
    for s in signals[17:]:
        ga, gb = a.update(s), b.update(s)
        np.testing.assert_array_equal(ga.kp, gb.kp)
        np.testing.assert_array_equal(ga.kv, gb.kv)
        assert a.last_conditions == b.last_conditions and a.gains == b.gains
    assert a.state_dict() == b.state_dict()
    with pytest.raises(ValueError, match="config"):
        ObjectCurriculum(FAST, num_envs=3, max_episode_length=MAX_LEN).load_state_dict(a.state_dict())
