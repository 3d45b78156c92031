"""DexMachina's object curriculum in training (MuJoCo): the Trainer feeds it every epoch, its gains
reach the env's object assistance and decay once the thresholds pass (and stay when they do not),
its conditions and gains are logged in metrics.jsonl, a resumed run restores it exactly, evaluation
runs with the assistance off, and ``eadex train --curriculum`` / ``--curriculum.*`` select it."""

from __future__ import annotations

import argparse
import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from eadex.evaluate import evaluate_baseline, evaluate_run
from eadex.rewards.annealing import AnnealingConfig
from eadex.rewards.curriculum import CurriculumConfig
from eadex.runlog import read_metrics
from eadex.task import hold_demo
from eadex.train import PPOConfig, TrainConfig, Trainer, curriculum_schedule, load_run_config, to_jsonable

#: thresholds every epoch of a hold demo with the object driven along it passes (task ~1)
PASS = {"task": 0.5, "imi": 0.01, "con": 0.0, "bc": 0.01}


def _demo(tmp_path: Path) -> Path:
    """inspire × box, hands held still, the lid opening to 69° in the demo (only assistance opens it)."""
    d = hold_demo("inspire", frames=12)
    d = replace(d, object_angle=np.linspace(0.0, 1.2, d.num_frames))
    path = tmp_path / "ramp.npz"
    d.save(path)
    return path


def _cfg(tmp_path: Path, curriculum: CurriculumConfig | None, **kw: object) -> TrainConfig:
    cfg = TrainConfig(
        hand="inspire",
        object="box",
        num_envs=2,
        iterations=8,
        seed=3,
        demo_path=str(_demo(tmp_path)),
        checkpoint_every=2,
        ppo=PPOConfig(num_steps_per_env=8, num_learning_epochs=1, num_mini_batches=1, hidden_dims=(16,)),
        annealing=AnnealingConfig(enabled=False),
        curriculum=curriculum,
    )
    return replace(cfg, **kw)  # type: ignore[arg-type]


def _fast(**kw: object) -> CurriculumConfig:
    """The scaled schedule with a short wait and windows (2 records), hard stop at epoch 6."""
    base = replace(curriculum_schedule(8), wait_epochs=2, deque_len=2, cooldown=1, zero_epoch=6, rew_thresholds=PASS)
    return replace(base, **kw)  # type: ignore[arg-type]


def test_schedule_is_dexmachinas_example_scaled_to_the_budget() -> None:
    ex = CurriculumConfig.train_rl_example(5000)
    full = curriculum_schedule(5000)
    assert (full.wait_epochs, full.deque_len, full.cooldown, full.zero_epoch) == (100, 30, 40, 4000)
    assert replace(full, kp_init=ex.kp_init, kv_init=ex.kv_init) == ex  # only the initial gains differ
    assert (full.kp_init, full.kv_init, full.force_range_init) == (1000.0, 10.0, 50.0)
    short = curriculum_schedule(100)
    assert (short.wait_epochs, short.deque_len, short.cooldown, short.zero_epoch) == (10, 5, 5, 80)
    assert short.rew_thresholds == ex.rew_thresholds and short.upper_ratios == ex.upper_ratios


def test_gains_decay_in_the_env_and_are_logged(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, _fast())
    assert cfg.train_task().object_assist and not cfg.task.object_assist
    tr = Trainer(cfg, tmp_path / "run")
    assert tr.env.assist is not None
    np.testing.assert_array_equal(tr.env.assist.gains.kp, np.full((2, 7), 1000.0))  # full gains at the start
    seen = []
    for _ in range(cfg.iterations):
        m = tr.train_iteration()
        cur = tr.curriculum
        assert cur is not None
        # what the env (and its backend) applies in the next rollout is what the curriculum returned
        g = cur.current()
        np.testing.assert_array_equal(tr.env.assist.gains.kp, g.kp)
        np.testing.assert_array_equal(tr.env.sim._assist.gains.kp, g.kp)  # type: ignore[attr-defined]
        seen.append((m, tr.env.assist.gains.kp.copy()))
    tr.close()
    rows = read_metrics(tmp_path / "run")
    assert [r["epoch"] for r in rows] == list(range(8))
    kp = [r["curr_kp"] for r in rows]
    assert kp == pytest.approx([float(a.mean()) for _, a in seen])
    for r in rows:  # a change only at an epoch whose every condition held (or the hard stop)
        if r["curr_changed"] and not r["curr_cond_hard_stop"]:
            assert r["curr_cond_stable"] == 1.0 and r["curr_cond_reward_task"] == 1.0
            assert r["curr_cond_episode_length"] == 1.0 and r["curr_cond_wait"] == 1.0
    decays = [r["epoch"] for r in rows if r["curr_changed"] and not r["curr_cond_hard_stop"]]
    assert decays and min(decays) >= 2  # not before the wait
    first = decays[0]
    assert all(k == 1000.0 for k in kp[:first]) and kp[first] < 1000.0
    assert 0.0 < min(kp[:7]) < 1000.0 and kp[-1] == 0.0  # decayed, then zero past zero_epoch 6
    assert rows[-1]["curr_decays"] == len(decays) and rows[-1]["curr_cond_hard_stop"] == 1.0
    assert all(r["curr_mean_task"] >= PASS["task"] for r in rows if r["curr_mean_task"] is not None)
    # an unreachable threshold: the gains never move
    tr = Trainer(
        _cfg(tmp_path, _fast(rew_thresholds={**PASS, "task": 1.5}, zero_epoch=100), iterations=5), tmp_path / "r2"
    )
    tr.train()
    tr.close()
    rows = read_metrics(tmp_path / "r2")
    assert all(r["curr_kp"] == 1000.0 and r["curr_changed"] == 0.0 for r in rows)
    assert rows[-1]["curr_cond_reward_task"] == 0.0 and rows[-1]["curr_cond_episode_length"] == 1.0


def test_resume_restores_the_curriculum_and_reapplies_its_gains(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, _fast(zero_epoch=100, length_margin=100.0), iterations=6, checkpoint_every=4)
    tr = Trainer(cfg, tmp_path / "a")
    tr.train(4)  # checkpoint at iteration 4
    assert tr.curriculum is not None and tr.curriculum.num_decays > 0
    saved = tr.curriculum.state_dict()
    gains = tr.env.assist.gains.kp.copy()  # type: ignore[union-attr]
    shutil.copytree(tmp_path / "a", tmp_path / "copy")  # the run as a crash after iteration 4 leaves it
    tail = tr.train()  # epochs 4, 5 of the uninterrupted run
    tr.close()
    resumed = Trainer(cfg, tmp_path / "copy", resume=True)
    assert resumed.iteration == 4 and resumed.curriculum is not None
    assert resumed.curriculum.state_dict() == saved
    assert not np.all(gains == 1000.0)
    np.testing.assert_array_equal(resumed.env.assist.gains.kp, gains)  # type: ignore[union-attr]
    again = resumed.train()
    resumed.close()
    keys = [k for k in tail[0] if k.startswith(("curr_", "reward_"))]
    assert [[m[k] for k in keys] for m in again] == [[m[k] for k in keys] for m in tail]
    # a checkpoint of a run without a curriculum does not fit one with it
    plain = _cfg(tmp_path, None, iterations=2, checkpoint_every=2)
    tb = Trainer(plain, tmp_path / "b")
    tb.train()
    tb.close()
    from eadex.checkpoints import CheckpointError

    with pytest.raises(CheckpointError, match="curriculum"):
        Trainer(replace(plain, curriculum=_fast()), tmp_path / "b", resume=True)


def test_evaluation_runs_with_the_object_assistance_off(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, _fast(zero_epoch=100), iterations=1, task=replace(TrainConfig().task, object_assist=True))
    tr = Trainer(cfg, tmp_path / "run")
    tr.train()
    tr.close()
    assert load_run_config(tmp_path / "run").curriculum is not None
    # the training env drives the lid open along the demo; the evaluation env does not
    res = evaluate_run(tmp_path / "run", episodes=2, num_envs=2)
    base = evaluate_baseline(cfg, "replay", episodes=2, num_envs=2)
    assert res["object_assist"] is False and base["object_assist"] is False
    assert max(res["final_angle_deg"]) < 10.0 and max(base["final_angle_deg"]) < 10.0
    assert len(res["add_auc3_episodes"]) == 2
    from eadex.evaluate import rollout_episodes

    env = cfg.make_env(num_envs=2, seed=0, mode="replay")  # the training task: assistance at full gains
    assert env.assist is not None and env.assist.active.all()
    zero = torch.zeros(2, env.action_dim)
    opened = rollout_episodes(env, lambda o: zero, 2)
    env.close()
    assert min(opened["final_angle_deg"]) > 45.0


def _train_args(argv: list[str]) -> argparse.Namespace:
    from eadex.cli import build_parser

    return build_parser().parse_args(["train", *argv])


def test_cli_selects_annealer_and_curriculum(tmp_path: Path) -> None:
    from eadex.cli.train import _resumed_config, train_config_from_args

    cfg, ann = train_config_from_args(_train_args(["--iterations", "100"]))
    assert cfg.curriculum is None and ann is None  # default: annealing only
    cfg, ann = train_config_from_args(_train_args(["--iterations", "100", "--curriculum", "--no-anneal"]))
    assert cfg.curriculum == curriculum_schedule(100) and ann == {"enabled": False}  # curriculum only
    cfg, _ = train_config_from_args(
        _train_args(["--iterations", "200", "--curriculum.wait-epochs", "7", "--curriculum.rew-thresholds", "task=0.7"])
    )  # a --curriculum.* flag implies --curriculum, laid on the schedule for the budget
    assert cfg.curriculum == replace(
        curriculum_schedule(200), wait_epochs=7, rew_thresholds={**curriculum_schedule(200).rew_thresholds, "task": 0.7}
    )
    # --config round trip keeps a saved run's complete section; a partial JSON one is laid on the schedule
    path = tmp_path / "c.json"
    path.write_text(json.dumps(to_jsonable(cfg)))
    assert train_config_from_args(_train_args(["--config", str(path)]))[0].curriculum == cfg.curriculum
    path.write_text(json.dumps({"iterations": 50, "curriculum": {"kp_init": 500.0}}))
    got = train_config_from_args(_train_args(["--config", str(path)]))[0].curriculum
    assert got == replace(curriculum_schedule(50), kp_init=500.0)
    with pytest.raises(SystemExit):
        _train_args(["--curriculum.upper-ratios", "kp"])  # not KEY=VALUE
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(to_jsonable(cfg)))
    with pytest.raises(ValueError, match="--curriculum"):
        _resumed_config(_train_args(["--resume", str(run), "--curriculum"]), run)
