"""EaDex as a Gymnasium citizen: registered ids, ``check_env``, the native vector env's
``SAME_STEP`` autoreset (final observation and info kept), seeding, reset after an episode."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence
from gymnasium.vector import AutoresetMode

import eadex.gym_env  # noqa: F401  (registers the ids)
from eadex import gym_registration, hands, objects
from eadex.gym_env import EaDexGymEnv, EaDexVectorEnv
from eadex.task import TaskConfig, hold_demo

IDS = gym_registration.env_ids()
#: no start-pose noise and no object displacement: every reset gives the same state
STILL = TaskConfig(
    init_noise=0.0, init_wrist_pos_noise=0.0, init_wrist_rot_noise=0.0, object_xy_range=0.0, object_yaw_range=0.0
)


def _hand(env_id: str) -> str:
    spec = gym.spec(env_id)
    return str(spec.kwargs["hand"])


def _check(env: gym.Env[Any, Any]) -> None:
    """``check_env`` passes and Gymnasium warns about nothing."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught if "WARN:" in str(w.message)] == []


def test_every_builtin_hand_and_object_is_registered() -> None:
    want = {f"EaDex-{h.capitalize()}-{o.capitalize()}-v0" for h in hands.names() for o in objects.names()}
    assert set(IDS) == want and len(IDS) == len(hands.names()) * len(objects.names())
    assert {"EaDex-Allegro-Box-v0", "EaDex-Inspire-Mixer-v0"} <= want
    for i in IDS:
        spec = gym.spec(i)
        assert spec.entry_point == "eadex.gym_env:EaDexGymEnv"
        assert spec.vector_entry_point == "eadex.gym_env:EaDexVectorEnv"
        assert spec.kwargs["backend"] == "mujoco" and spec.max_episode_steps is None


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes(env_id: str) -> None:
    env = gym.make(env_id, demo=hold_demo(_hand(env_id), frames=30))
    assert isinstance(env.unwrapped, EaDexGymEnv)
    _check(env.unwrapped)
    env.close()


def test_check_env_passes_with_the_builtin_demo() -> None:
    env = gym.make("EaDex-Allegro-Box-v0")  # demo=None: the built-in demonstration
    _check(env.unwrapped)
    env.close()


def test_spaces_are_bounded_float32() -> None:
    env = gym.make("EaDex-Xhand-Mixer-v0", demo=hold_demo("xhand", frames=30), config=TaskConfig(obs_clip=5.0))
    inner = env.unwrapped
    assert isinstance(inner, EaDexGymEnv)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (inner.eadex_env.action_dim,), np.float32)
    assert env.observation_space == gym.spaces.Box(-5.0, 5.0, (inner.eadex_env.obs_dim,), np.float32)
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.float32 and obs in env.observation_space and info == {}
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert obs in env.observation_space and isinstance(reward, float)
    assert set(info) == {"reward_terms", "diverged", "pre_reset"}
    assert set(info["reward_terms"]) >= {"task", "imi", "bc", "con", "act"}
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"start_frame": 3})
    env.close()
    with pytest.raises(ValueError, match="render_mode"):
        EaDexGymEnv(hand="xhand", object="mixer", demo=hold_demo("xhand"), render_mode="rgb_array")


def test_single_env_has_no_hidden_autoreset() -> None:
    env = gym.make("EaDex-Allegro-Box-v0", demo=hold_demo("allegro", frames=4), config=STILL)
    obs, _ = env.reset(seed=0)
    assert obs[-1] == 0.0  # phase: the first demo frame
    zero = np.zeros(env.action_space.shape, np.float32)
    for _ in range(2):
        obs, _, terminated, truncated, info = env.step(zero)
        assert not (terminated or truncated) and "final" not in info
    obs, _, terminated, truncated, info = env.step(zero)  # 3 steps = the 4-frame demo's end
    assert truncated and not terminated
    assert obs[-1] == 1.0  # the episode's last observation, not the next episode's first
    assert info["final"]["length"] == 3 and info["final"]["success"] is False
    with pytest.raises(gym.error.ResetNeeded):
        env.unwrapped.step(zero)
    obs, _ = env.reset()
    assert obs[-1] == 0.0
    env.step(zero)
    env.close()


def test_reset_after_termination() -> None:
    env = gym.make("EaDex-Inspire-Box-v0", demo=hold_demo("inspire", frames=30))
    inner = env.unwrapped
    assert isinstance(inner, EaDexGymEnv)
    env.reset(seed=0)
    sim = inner.eadex_env.sim
    state = sim.get_state()
    state.object_pos[0, 0] += 1.0  # knock the object off the platform
    sim.set_state(state)
    zero = np.zeros(env.action_space.shape, np.float32)
    obs, _, terminated, truncated, info = env.step(zero)
    assert terminated and not truncated and info["final"]["length"] == 1
    assert obs in env.observation_space
    obs, _ = env.reset()
    assert obs in env.observation_space
    for _ in range(3):
        _, _, terminated, truncated, _ = env.step(zero)
        assert not (terminated or truncated)
    env.close()


def test_seeding() -> None:
    env = EaDexGymEnv(hand="allegro", object="mixer", demo=hold_demo("allegro", frames=30))
    actions = np.random.default_rng(0).uniform(-1, 1, (3, *env.action_space.shape)).astype(np.float32)

    def rollout(seed: int) -> list[np.ndarray]:
        out = [env.reset(seed=seed)[0]]
        out += [env.step(a)[0] for a in actions]
        return out

    a, b, c = rollout(3), rollout(3), rollout(4)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))  # same seed: same observations
    assert not np.array_equal(a[0], c[0])  # another seed: another start pose and object placement
    env.close()

    envs = gym.make_vec("EaDex-Allegro-Mixer-v0", num_envs=4, demo=hold_demo("allegro", frames=30))
    first, _ = envs.reset(seed=3)
    again, _ = envs.reset(seed=3)
    other, _ = envs.reset(seed=4)
    assert np.array_equal(first, again) and not np.array_equal(first, other)
    assert len({row.tobytes() for row in first}) == 4  # the batch's envs start differently
    envs.close()


def test_unseeded_envs_differ_and_seeded_ones_start_from_their_seed() -> None:
    """Gymnasium's convention: an env built without a seed draws its first from entropy, so the
    copies of ``make_vec(vectorization_mode="sync")`` differ; one built with ``seed=s`` starts
    as ``reset(seed=s)`` does; a numpy integer seed is an int."""
    demo = hold_demo("allegro", frames=30)
    sync = gym.make_vec("EaDex-Allegro-Mixer-v0", num_envs=3, vectorization_mode="sync", demo=demo)
    first, _ = sync.reset()
    assert len({row.tobytes() for row in first}) == 3
    sync.close()
    a, b = (EaDexGymEnv(hand="allegro", object="mixer", demo=demo) for _ in range(2))
    assert not np.array_equal(a.reset()[0], b.reset()[0])
    built, fresh = (EaDexGymEnv(hand="allegro", object="mixer", demo=demo, seed=s) for s in (5, 0))
    assert np.array_equal(built.reset()[0], fresh.reset(seed=5)[0])
    for env in (a, b, built, fresh):
        env.close()
    envs = EaDexVectorEnv(num_envs=2, hand="allegro", object="mixer", demo=demo)
    other = EaDexVectorEnv(num_envs=2, hand="allegro", object="mixer", demo=demo)
    assert not np.array_equal(envs.reset()[0], other.reset()[0])
    assert np.array_equal(envs.reset(seed=np.int64(3))[0], other.reset(seed=3)[0])
    envs.close()
    other.close()


def test_make_vec_is_the_native_vector_env() -> None:
    envs = gym.make_vec("EaDex-Inspire-Mixer-v0", num_envs=8, demo=hold_demo("inspire", frames=30))
    assert isinstance(envs, EaDexVectorEnv) and envs.num_envs == 8
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    d, a = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    assert envs.observation_space.shape == (8, d) and envs.action_space.shape == (8, a)
    obs, info = envs.reset(seed=0)
    assert obs.dtype == np.float32 and obs in envs.observation_space and info == {}
    envs.action_space.seed(0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert obs.shape == (8, d) and obs in envs.observation_space
        assert reward.shape == (8,) and reward.dtype == np.float32 and np.isfinite(reward).all()
        assert terminated.dtype == bool and truncated.dtype == bool and not (terminated | truncated).any()
        assert info["reward_terms"]["task"].shape == (8,) and info["_reward_terms"].all()
    envs.close()


def test_vector_keeps_final_obs_and_info_of_finished_envs() -> None:
    # random starts in the first half of a 12-frame demo: episodes of different lengths
    cfg = TaskConfig(random_start=True)
    envs = gym.make_vec("EaDex-Xhand-Box-v0", num_envs=6, demo=hold_demo("xhand", frames=12), config=cfg, seed=1)
    envs.reset(seed=1)
    zero = np.zeros(envs.action_space.shape, np.float32)
    finished, partial = np.zeros(6, dtype=int), False
    for _ in range(24):
        obs, _, terminated, truncated, info = envs.step(zero)
        done = terminated | truncated
        if not done.any():
            assert "final_obs" not in info and "final_info" not in info
            continue
        finished += done
        partial |= not done.all()
        assert np.array_equal(info["_final_obs"], done) and np.array_equal(info["_final_info"], done)
        assert np.array_equal(info["_reward_terms"], ~done)  # a finished env's top-level info is its reset's
        for i in range(6):
            if not done[i]:
                assert info["final_obs"][i] is None
                continue
            final = info["final_obs"][i]
            assert final.dtype == np.float32 and final in envs.single_observation_space
            assert final[-1] == 1.0 and obs[i, -1] < 0.5  # the demo's end, then the new episode's start
            stats = info["final_info"]["final"]
            assert stats["_length"][i] and stats["length"][i] == 11 - stats["start_frame"][i]
            assert info["final_info"]["pre_reset"]["frame"][i] == 11
    assert (finished >= 2).all() and partial  # every env ended twice, not all at the same steps
    envs.close()


def test_vector_env_matches_gymnasium_sync_same_step() -> None:
    """The native batch gives what Gymnasium's own SAME_STEP SyncVectorEnv over EaDexGymEnvs gives
    (a reset-free config, so that one batched generator and three separate ones agree)."""
    kw: dict[str, Any] = {"demo": hold_demo("allegro", frames=4), "config": STILL}
    native = gym.make_vec("EaDex-Allegro-Box-v0", num_envs=3, **kw)
    sync = gym.make_vec(
        "EaDex-Allegro-Box-v0",
        num_envs=3,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
        **kw,
    )
    on, _ = native.reset(seed=0)
    os_, _ = sync.reset(seed=0)
    assert data_equivalence(on, os_)
    actions = np.random.default_rng(0).uniform(-0.5, 0.5, (7, 3, native.single_action_space.shape[0]))
    ends = 0
    for a in actions.astype(np.float32):
        n, s = native.step(a), sync.step(a)
        assert data_equivalence(n[0], s[0])  # observations
        assert np.allclose(n[1], s[1], rtol=1e-6, atol=1e-6)  # rewards (float32 vs Gymnasium's float64)
        assert np.array_equal(n[2], s[2]) and np.array_equal(n[3], s[3])
        assert data_equivalence(n[4], s[4]), (sorted(n[4]), sorted(s[4]))  # infos: keys, masks, final_*
        ends += int("final_obs" in n[4])
    assert ends == 2  # two episode ends (steps 3 and 6) were compared
    native.close()
    sync.close()
