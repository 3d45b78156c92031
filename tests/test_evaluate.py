"""``eadex.evaluate``: a trained run and the baselines are evaluated on the same set-ups."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from eadex.evaluate import evaluate_baseline, evaluate_run
from eadex.task import hold_demo
from eadex.train import PPOConfig, TrainConfig, Trainer


def test_a_policy_that_outputs_zero_scores_exactly_the_zero_action_baseline(tmp_path: Path) -> None:
    """The untrained actor's last layer is zero (residual actions: it replays the demo), and the
    critic-only warm-up leaves it so. Its checkpoint must then score episode for episode what the
    zero-action baseline scores: the same randomised set-ups (placements drawn by the same seeded
    resets, none used up by building the policy) and the same actions."""
    demo = tmp_path / "hold.npz"
    hold_demo("inspire", frames=40).save(demo)
    ppo = PPOConfig(
        num_steps_per_env=8, num_learning_epochs=1, num_mini_batches=1, hidden_dims=(16,), critic_warmup=0.5
    )
    cfg = TrainConfig(
        hand="inspire", object="box", num_envs=2, iterations=2, seed=3, demo_path=str(demo), checkpoint_every=1, ppo=ppo
    )
    cfg = replace(cfg, task=replace(cfg.task, object_xy_range=0.02))  # set-ups that differ between episodes
    run = tmp_path / "run"
    tr = Trainer(cfg, run)
    tr.train_iteration()  # the warm-up: the actor is frozen
    tr.close()
    ckpt = run / "checkpoints" / "ckpt_000001.pt"
    trained = evaluate_run(run, episodes=6, num_envs=3, seed=11, checkpoint=ckpt)
    zero = evaluate_baseline(cfg, "zero", episodes=6, num_envs=3, seed=11)
    assert trained["final_angle_deg"] == zero["final_angle_deg"]
    assert trained["add_auc3_episodes"] == zero["add_auc3_episodes"]
    assert len(set(zero["final_angle_deg"])) > 1  # the episodes differ, so equality is not trivial


def test_evaluation_starts_every_episode_at_the_demo_start_whatever_the_run_trained_with() -> None:
    """A run trained with random start frames (and the curriculum's object assistance) is scored
    on whole episodes from the demo's first frame, with the hands alone: a random-start episode
    is shorter and easier (8 replay episodes of allegro x box: 25 % success, against 0 % from frame 0)."""
    from eadex.rewards.curriculum import CurriculumConfig

    cfg = TrainConfig(task=replace(TrainConfig().task, random_start=True), curriculum=CurriculumConfig())
    assert cfg.train_task().random_start and cfg.train_task().object_assist
    assert not cfg.eval_task().random_start and not cfg.eval_task().object_assist


def test_eval_video_starts_at_the_reset_state_and_leaves_the_episodes_unchanged(
    tmp_path: Path, gl_ok: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``eval --video`` films from the reset state (frame 0, as render_episode), then every 2nd step
    until the episode ends (the auto-reset state is not drawn): 1 + (length - 1) // 2 frames; the
    evaluated episodes are those of the same evaluation without video."""
    import eadex.recorder as rec_mod
    from eadex.video import probe

    demo = tmp_path / "hold.npz"
    hold_demo("inspire", frames=40).save(demo)
    cfg = TrainConfig(hand="inspire", object="box", demo_path=str(demo))
    drawn: list[int] = []  # control step of every frame drawn
    orig = rec_mod.EpisodeRecorder.grab

    def spy(self: Any, step: int = 0, angles: Any = None) -> None:
        n = sum(len(f) for f in self.frames.values())
        orig(self, step, angles)
        drawn.extend([step] * (sum(len(f) for f in self.frames.values()) - n))

    monkeypatch.setattr(rec_mod.EpisodeRecorder, "grab", spy)
    filmed = evaluate_baseline(cfg, "replay", episodes=2, num_envs=2, seed=11, video=tmp_path / "v.mp4")
    plain = evaluate_baseline(cfg, "replay", episodes=2, num_envs=2, seed=11)
    assert filmed["final_angle_deg"] == plain["final_angle_deg"]
    assert filmed["add_auc3_episodes"] == plain["add_auc3_episodes"]
    (v,) = filmed["videos"]
    assert v["steps"] == 39 and drawn == list(range(0, v["steps"], 2))  # from step 0, the reset state
    assert v["frames"] == probe(v["path"]).frames == 1 + (v["steps"] - 1) // 2
