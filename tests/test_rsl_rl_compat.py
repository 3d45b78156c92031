"""The rsl-rl adapter on whichever rsl-rl-lib is installed (the lock's; scripts/check_rsl_rl.sh
runs this file with the other major): one PPO update through the public API."""

from __future__ import annotations

import math

import pytest
import torch

from eadex import rsl_rl_compat
from eadex.train import PPOConfig
from eadex.vecenv import RslRlVecEnv


def test_installed_version_is_supported() -> None:
    assert 5 <= rsl_rl_compat.major() < 7
    rsl_rl_compat.check_supported()


def test_update_returns_float_losses_and_stats() -> None:
    from eadex.env import EaDexEnv
    from eadex.task import hold_demo

    torch.manual_seed(0)
    env = EaDexEnv(backend="mujoco", hand="inspire", object="box", demo=hold_demo("inspire", frames=20), num_envs=2)
    try:
        vec = RslRlVecEnv(env)
        cfg = PPOConfig(num_steps_per_env=4, num_learning_epochs=1, num_mini_batches=1, hidden_dims=(16,))
        alg = rsl_rl_compat.build_ppo(vec.get_observations(), vec, cfg.rsl_rl_cfg())
        before = [p.detach().clone() for p in alg.get_policy().parameters()]
        obs = vec.get_observations()
        with torch.inference_mode():
            for _ in range(4):
                actions = alg.act(obs)
                obs, rew, dones, extras = vec.step(actions)
                alg.process_env_step(obs, rew, dones, extras)
            alg.compute_returns(obs)
        losses, stats = rsl_rl_compat.update(alg)
    finally:
        env.close()
    assert {"surrogate", "value"} <= set(losses)
    assert all(isinstance(v, float) and math.isfinite(v) for v in losses.values())
    assert all(isinstance(v, float) for v in stats.values())
    after = list(alg.get_policy().parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after)), "the update changed no actor weight"
    # the actor loads back from a save() dict
    actor = rsl_rl_compat.load_actor(alg, alg.save())
    assert not actor.training


def test_unsupported_major_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rsl_rl_compat, "version", lambda: "7.0.0")
    with pytest.raises(ImportError, match="supports rsl-rl-lib>=5.0,<7"):
        rsl_rl_compat.check_supported()


def test_runner_hooks_run_each_iteration_in_order(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """rsl-rl's own OnPolicyRunner.learn drives the rollout: the vec env's rollout hooks and the
    after-update hook fire once per iteration, in order, numbered from the counter we set; the
    runner's own (unchecksummed) model files are not written, its TensorBoard log is."""
    from rsl_rl.runners import OnPolicyRunner

    from eadex.env import EaDexEnv
    from eadex.task import hold_demo

    torch.manual_seed(0)
    env = EaDexEnv(backend="mujoco", hand="inspire", object="box", demo=hold_demo("inspire", frames=20), num_envs=2)
    events: list[tuple] = []
    try:
        vec = RslRlVecEnv(env, num_steps_per_env=4)
        vec.on_rollout_start = lambda: events.append(("start", vec.step_in_rollout))
        vec.on_rollout_end = lambda r: events.append(("end", r.steps, sorted(r.reward_sums)))
        cfg = PPOConfig(num_steps_per_env=4, num_learning_epochs=1, num_mini_batches=1, hidden_dims=(16,))
        runner = rsl_rl_compat.make_runner(vec, {**cfg.rsl_rl_cfg(), "logger": "tensorboard"}, str(tmp_path))
        assert isinstance(runner, OnPolicyRunner)
        rsl_rl_compat.add_iteration_hook(runner, lambda it, losses, stats: events.append(("update", it, losses)))
        rsl_rl_compat.set_iteration(runner, 3)  # as after a resume from iteration 3
        runner.learn(num_learning_iterations=2)
        rsl_rl_compat.close_writer(runner)
    finally:
        env.close()
    terms = sorted({*env.cfg.rewards.weights(), "total"})
    assert [e[:2] for e in events] == [("start", 0), ("end", 4), ("update", 3), ("start", 0), ("end", 4), ("update", 4)]
    assert events[1][2] == terms
    losses = events[2][2]
    assert {"surrogate", "value"} <= set(losses) and all(isinstance(v, float) for v in losses.values())
    assert not list(tmp_path.glob("*.pt")), "the runner wrote its own model files"
    assert list(tmp_path.glob("events.out.tfevents.*"))
    assert runner.logger.writer is None  # closed


def test_logger_config_and_missing_packages() -> None:
    import importlib.util

    assert rsl_rl_compat.logger_cfg("tensorboard", "p") == "tensorboard"
    with pytest.raises(ValueError, match="logger must be one of tensorboard, wandb, neptune, got 'mlflow'"):
        rsl_rl_compat.logger_cfg("mlflow", "p")
    for kind, package in (("wandb", "wandb"), ("neptune", "neptune")):
        if importlib.util.find_spec(package) is None:
            with pytest.raises(ModuleNotFoundError, match=f"needs the Python package '{package}'.*pip install"):
                rsl_rl_compat.logger_cfg(kind, "p")
        else:
            cfg = rsl_rl_compat.logger_cfg(kind, "p")
            assert isinstance(cfg, dict) and cfg["project_name"] == "p"


def test_random_episode_lengths_are_refused_and_lengths_follow_the_env(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """rsl-rl's learn(init_at_random_ep_len=True) assigns episode_length_buf, which the env would
    not see (episodes stayed in phase): it is refused, naming reset_staggered; reading it gives the
    env's own episode lengths."""
    from eadex.env import EaDexEnv
    from eadex.task import hold_demo

    env = EaDexEnv(backend="mujoco", hand="inspire", object="box", demo=hold_demo("inspire", frames=20), num_envs=2)
    try:
        vec = RslRlVecEnv(env, num_steps_per_env=4)
        for _ in range(3):
            vec.step(torch.zeros(2, env.action_dim))
        assert vec.episode_length_buf.tolist() == env.stats.length.tolist() == [3, 3]
        cfg = PPOConfig(num_steps_per_env=4, num_learning_epochs=1, num_mini_batches=1, hidden_dims=(16,))
        runner = rsl_rl_compat.make_runner(vec, cfg.rsl_rl_cfg(), str(tmp_path))
        with pytest.raises(AttributeError, match="reset_staggered"):
            runner.learn(num_learning_iterations=1, init_at_random_ep_len=True)
        rsl_rl_compat.close_writer(runner)
    finally:
        env.close()


def test_final_observations_for_off_policy_learners(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """rsl-rl's VecEnv contract: ``time_outs`` is bool and, on a step where envs finished,
    ``final_obs`` holds their last observation before the reset (rows of the others: the returned
    ones). rsl-rl's own SAC refuses a done without it; here its OffPolicyRunner trains through
    several episode ends."""
    runners = pytest.importorskip("rsl_rl.runners")
    if not hasattr(runners, "OffPolicyRunner"):
        pytest.skip("this rsl-rl major has no off-policy runner (SAC came with 6.x)")
    from eadex.env import EaDexEnv
    from eadex.task import TaskConfig, hold_demo

    torch.manual_seed(0)
    cfg = TaskConfig(max_episode_steps=3)
    env = EaDexEnv("mujoco", "inspire", "box", demo=hold_demo("inspire", frames=20), num_envs=2, config=cfg)
    try:
        vec = RslRlVecEnv(env)
        vec.env.stats.length[1] = 1  # env 1 finishes one step before env 0
        before = vec.get_observations()["policy"].clone()
        seen = 0
        for _ in range(6):
            obs, _, dones, extras = vec.step(torch.zeros(2, env.action_dim))
            assert extras["time_outs"].dtype == torch.bool
            fin = vec.last_info["final"]
            if not fin:
                assert "final_obs" not in extras
                continue
            seen += 1
            ids = torch.as_tensor(fin["env_ids"])
            assert dones[ids].all() and extras["time_outs"][ids].all()
            final = extras["final_obs"]["policy"]
            assert torch.equal(final[ids], fin["obs"])
            assert not torch.equal(final[ids], obs["policy"][ids])  # the reset changed the observation
            rest = torch.ones(2, dtype=torch.bool)
            rest[ids] = False
            assert torch.equal(final[rest], obs["policy"][rest])
        assert seen >= 3 and not torch.equal(before, obs["policy"])

        sac = {
            "num_steps_per_env": 4,
            "save_interval": 1000,
            "obs_groups": {"actor": ["policy"], "critic": ["policy"]},
            "algorithm": {
                "class_name": "rsl_rl.algorithms.SAC",
                "num_warmup_transitions": 4,
                "batch_size": 8,
                "num_updates": 1,
                "replay_buffer_capacity": 64,
            },
            "actor": {
                "class_name": "rsl_rl.models.MLPModel",
                "hidden_dims": [16],
                "distribution_cfg": {"class_name": "rsl_rl.modules.distribution.SquashedGaussianDistribution"},
            },
            "critic": {"class_name": "rsl_rl.models.QMLPModel", "hidden_dims": [16]},
            "logger": "tensorboard",
        }
        runner = runners.OffPolicyRunner(RslRlVecEnv(env), sac, log_dir=str(tmp_path), device="cpu")
        runner.learn(num_learning_iterations=3)  # 12 steps per env: 4 episode ends each
        assert runner.alg.storage.size == 12 * 2  # every step of both envs was recorded
        rsl_rl_compat.close_writer(runner)
    finally:
        env.close()
