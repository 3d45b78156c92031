"""The env's per-step tensor math (eadex.step_math): eager, compiled and ahead-of-time compiled
(eadex.step_aot) give the same rollout."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from eadex.env import EaDexEnv
from eadex.step_aot import AotPostStep, export_post_step, prune
from eadex.step_math import CONTACT_PARTS, StepMath


def _rollout(env: EaDexEnv, steps: int) -> tuple[list[np.ndarray], int]:
    """Everything a step returns over ``steps`` random-action steps with changing demo weights, and
    the number of episode ends."""
    obs = env.reset(seed=5)
    g = torch.Generator().manual_seed(0)
    rec, ends = [obs.numpy().copy()], 0
    for t in range(steps):
        if t % 40 == 0:
            env.set_demo_weights(0.25 - t / 1000, 0.25 - t / 2000)
        # the caller's autograd mode changes as in training (rsl-rl's rollout under inference mode,
        # evaluation under no_grad, a Gymnasium user under neither)
        mode = (torch.inference_mode, torch.no_grad, torch.enable_grad)[(t // 25) % 3]
        with mode():
            a = torch.rand(env.num_envs, env.action_dim, generator=g, dtype=torch.float64) * 2 - 1
            o, r, term, trunc, info = env.step(a)
        assert not o.is_inference() and not r.requires_grad
        rec += [x.numpy().copy() for x in (o, r, term, trunc)]
        rec += [v.numpy().copy() for v in (*info["reward_terms"].values(), *info["pre_reset"].values())]
        if info["final"]:
            ends += len(info["final"]["env_ids"])
            rec += [np.asarray(info["final"][k]) for k in ("env_ids", "success", "final_angle", "length", "return")]
            rec.append(info["final"]["obs"].numpy().copy())
    return rec, ends


@pytest.mark.parametrize("kind", [True, "aot"])
def test_compiled_step_matches_eager_and_does_not_recompile_when_weights_change(
    kind: bool | str, tmp_path: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``compile_step=True`` (torch.compile of StepMath.post_step) and ``"aot"`` (AOTInductor,
    eadex.step_aot) give the eager rollout — obs, rewards, every reward term (contacts and
    keypoints included: the built-in demo), terminations, the object state and the episode
    statistics — over steps with auto-resets (60-step episodes: each reset re-places that env's
    demo reference in place, which the ahead-of-time program must read, not bake in) and
    changing demo weights, called under inference mode, no_grad and neither in turn; the
    weights are a tensor input and the env makes ordinary tensors in every mode, so neither
    annealing nor the caller's mode recompiles anything."""
    from eadex.demo import builtin  # type: ignore[attr-defined]
    from eadex.task import TaskConfig

    demo = builtin.load("allegro", "box")
    assert demo.contact_pos is not None and demo.keypoints is not None
    monkeypatch.setenv("EADEX_CACHE", str(tmp_path))  # a cold package cache
    kw = dict(backend="mujoco", hand="allegro", object="box", demo=demo, num_envs=3, seed=2)
    kw["config"] = TaskConfig(max_episode_steps=60)
    eager = EaDexEnv(**kw)  # type: ignore[arg-type]
    fast = EaDexEnv(**kw, compile_step=kind)  # type: ignore[arg-type]
    again = None
    try:
        assert fast.math.uses_contacts and fast.math.use_keypoints
        fast.reset(seed=5)
        fast.step(torch.zeros(3, fast.action_dim, dtype=torch.float64))  # compiles (torch.compile)
        with torch._dynamo.config.patch(error_on_recompile=True):  # a recompilation would raise
            (want, ends), (got, _) = _rollout(eager, 150), _rollout(fast, 150)
        if kind == "aot":
            assert isinstance(fast._post_step, AotPostStep) and fast._post_step.compiled
            again = EaDexEnv(**kw, compile_step="aot")  # type: ignore[arg-type]
            assert isinstance(again._post_step, AotPostStep)
            assert not again._post_step.compiled and again._post_step.path == fast._post_step.path  # from disk
            got_again, _ = _rollout(again, 150)
            assert all(np.array_equal(a, b) for a, b in zip(got, got_again, strict=True))
            again.close()

            def no_touch(*_: object) -> None:  # another user's package in a shared cache
                raise PermissionError("not the owner")

            monkeypatch.setattr("eadex.step_aot.os.utime", no_touch)
            again = EaDexEnv(**kw, compile_step="aot")  # type: ignore[arg-type]
            assert isinstance(again._post_step, AotPostStep) and not again._post_step.compiled
            _refuses_calls_unlike_its_export(fast)
    finally:
        for env in (eager, fast, again):
            if env is not None:
                env.close()
    assert ends >= 6, "the rollout should cross episode ends"
    assert len(want) == len(got)
    for w, g in zip(want, got, strict=True):
        assert w.shape == g.shape and w.dtype == g.dtype
        np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-12)


def _example(env: EaDexEnv) -> tuple:
    """The arguments of a post_step call on ``env``'s current state."""
    a = torch.zeros(env.num_envs, env.action_dim, dtype=torch.float64)
    dv = torch.zeros(env.num_envs, dtype=torch.bool)
    kp, contacts = env._reads()
    args = (env._last_targets, env.reference(1), env.frame, env.stats.length, env._weights)
    return (env.view.state(), dv, kp, contacts, a, *args)


def _refuses_calls_unlike_its_export(env: EaDexEnv) -> None:
    """The ahead-of-time step runs only calls shaped like the one it was exported from (its code
    assumes the exported shapes): contacts that vanish, or a state of another batch size, are
    errors naming the mismatch; an unknown ``compile_step`` is an error."""
    step = env._post_step
    state, dv, kp, contacts, a, *args = _example(env)
    assert set(step(state, dv, kp, contacts, a, *args)) >= {"obs", "reward", "terms"}
    with pytest.raises(ValueError, match="keypoints or contacts"):
        step(state, dv, kp, None, a, *args)
    half = type(state)(**{k: v[:1] for k, v in vars(state).items()})
    with pytest.raises(ValueError, match="exported program takes"):
        step(half, dv, kp, contacts, a, *args)
    with pytest.raises(ValueError, match="float32"):  # the weights in another dtype
        step(state, dv, kp, contacts, a, *args[:-1], args[-1].float())
    with pytest.raises(ValueError, match="compile_step"):
        env._make_post_step("jit")


def test_aot_cache_key_follows_the_graph_not_the_process() -> None:
    """The package cache's key (eadex.step_aot) is the exported program: the same task in another
    env gives the same key (a package is reused across processes), while a changed task setting,
    batch size or thread count gives another (a stale package is never loaded)."""
    from eadex.rewards.config import RewardConfig
    from eadex.task import TaskConfig

    def key(threads: int = 1, **kw: object) -> str:
        env = EaDexEnv(backend="mujoco", hand="allegro", object="box", **kw)  # type: ignore[arg-type]
        try:
            torch.set_num_threads(threads)  # the generated code's parallel loops are split for it
            return export_post_step(env.math, _example(env))[1]
        finally:
            torch.set_num_threads(1)
            env.close()

    base = key(num_envs=2)
    assert key(num_envs=2, seed=7) == base
    assert key(num_envs=2, config=TaskConfig(obs_clip=4.0)) != base
    assert key(num_envs=2, config=TaskConfig(rewards=RewardConfig(beta_pos=3.0))) != base
    assert key(num_envs=3) != base
    assert key(num_envs=2, threads=2) != base


def test_step_math_rejects_a_non_positive_joint_range() -> None:
    env = EaDexEnv(backend="mujoco", hand="allegro", object="box", num_envs=1)
    try:
        m = env.math
        bad = m.joint_range.clone()
        bad[0] = 0.0
        with pytest.raises(ValueError, match="joint_range"):
            StepMath(
                m.cfg,
                m.ref,
                m.act_cols,
                m.wrist_t,
                bad,
                m.bottom_points,
                m.origin,
                m.platform_half,
                m.use_keypoints,
                m.contact_rows,
                m.contact_cols,
                m.max_episode_steps,
            )
    finally:
        env.close()


def test_observation_does_not_depend_on_the_quaternion_sign() -> None:
    """q and −q are one orientation and engines return either (PyBullet's sign flips where
    MuJoCo's w crosses 0): the observation of a state is the same for both, with w >= 0."""
    from dataclasses import replace

    env = EaDexEnv(backend="mujoco", hand="inspire", object="box", num_envs=2, seed=1)
    try:
        env.reset(seed=3)
        state = env.view.state()
        half_turn = torch.tensor([[0.01, 0.0, 0.0, 1.0], [-0.3, 0.1, 0.0, 0.95]], dtype=torch.float64)
        half_turn = half_turn / half_turn.norm(dim=1, keepdim=True)  # near a half turn, either side
        states = [replace(state, object_quat=q) for q in (half_turn, -half_turn)]
        plus, minus = (env.math.observe(s, env.frame) for s in states)
        assert torch.equal(plus, minus)
        at = 3 * env.action_dim + 3  # after q, 0.1·q̇, reference − q and the object position
        assert torch.allclose(plus[:, at : at + 4], half_turn * half_turn[:, :1].sign())
    finally:
        env.close()


@pytest.mark.parametrize("field", ["object_angle", "object_quat", "hand_qvel", "object_angvel"])
def test_any_non_finite_state_entry_is_bad_and_not_rewarded(field: str) -> None:
    """A NaN anywhere in the state marks that env bad (terminated, reward 0), not only in the hand
    positions and the object position: sanitising would otherwise reward a made-up state."""
    from dataclasses import replace

    env = EaDexEnv(backend="mujoco", hand="allegro", object="box", num_envs=3, seed=0)
    try:
        env.reset(seed=1)
        env.step(torch.zeros(3, env.action_dim))
        state = env.view.state()
        broken = getattr(state, field).clone()
        broken[1] = float("nan")
        a = torch.zeros(3, env.action_dim, dtype=torch.float64)
        ref = env.reference(1)
        contacts = None
        if env.math.uses_contacts:
            contacts = (*env.view.contacts(CONTACT_PARTS), *env.view.link_poses(CONTACT_PARTS))
        kp = env.view.link_poses(env._kp_links)[0] if env.math.use_keypoints else None
        args = (torch.zeros(3, dtype=torch.bool), kp, contacts, a, ref, ref, env.frame, env.stats.length, env._weights)
        out = env.math.post_step(replace(state, **{field: broken}), *args)
        clean = env.math.post_step(state, *args)
        assert out["bad"].tolist() == [False, True, False] and bool(out["terminated"][1])
        assert float(out["reward"][1]) == 0.0 and float(clean["reward"][1]) != 0.0
        assert torch.equal(out["reward"][[0, 2]], clean["reward"][[0, 2]])
    finally:
        env.close()


def test_prune_keeps_the_most_recently_used_packages(tmp_path: Path) -> None:
    """The package cache keeps the ``keep`` most recently written or loaded packages (a load
    touches its file) and deletes the rest; other files in the folder are not touched."""
    import os

    paths = [tmp_path / f"post_step_{i:02d}.pt2" for i in range(5)]
    for i, p in enumerate(paths):
        p.write_bytes(b"x")
        os.utime(p, (1000 + i, 1000 + i))
    os.utime(paths[0], (2000, 2000))  # the oldest, loaded last
    (tmp_path / "notes.txt").write_text("kept")
    gone = prune(tmp_path, keep=3)
    assert sorted(gone) == [paths[1], paths[2]]
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["notes.txt", "post_step_00.pt2", "post_step_03.pt2", "post_step_04.pt2"]
    assert prune(tmp_path, keep=3) == []
