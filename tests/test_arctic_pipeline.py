"""Real ARCTIC data end to end: import the object, retarget the sequence, replay it in the env, ADD-AUC."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from eadex.demo.arctic import read_processed
from eadex.demo.retarget import human_from_processed, retarget_demo
from eadex.env import EaDexEnv
from eadex.evaluate import rollout_episodes
from eadex.metrics import ADD_THRESHOLDS, auc
from eadex.objects.decompose import CoacdParams
from eadex.objects.importer import import_arctic

FAST = CoacdParams(threshold=0.1, resolution=500, mcts_iterations=30)


def test_arctic_mixer_replay_on_imported_object_gives_add_auc(shared: Path, tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("EADEX_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "arctic_mixer"
    import_arctic(shared / "data/arctic/objects/mixer", folder, coacd_params=FAST)
    human = human_from_processed(read_processed(shared / "data/arctic/sequences/mixer_use_01.npy"))
    demo, _ = retarget_demo(human, "inspire")
    assert demo.meta["source"] == "arctic-processed"
    env = EaDexEnv("mujoco", "inspire", str(folder), demo=demo, num_envs=1, mode="replay")
    # the demo was moved onto the platform: the object's lowest point rests on its top face
    assert env.math.on_platform(env.view.state()).all()
    res = rollout_episodes(env, lambda o: np.zeros((1, env.action_dim)), episodes=1, compute_add=True)
    env.close()
    assert 0.0 <= res["add_auc3"] <= res["add_auc"] <= 1.0
    # the replayed object follows the demo for a while; the frames after the episode ends early count as
    # failures (full demo horizon), so the score is well below 1 but far from 0
    assert res["add_auc"] > 0.05


def test_auc_of_perfect_and_bad_tracking() -> None:
    assert auc(np.zeros(10)) == 1.0
    assert auc(np.full(10, 0.2)) == 0.0
    # 4.55 cm: success from the 4.6 cm threshold on; trapezoid: half the 4.5-4.6 step + 54 of 100 steps
    assert auc(np.full(10, 0.0455), ADD_THRESHOLDS) == pytest.approx(54.5 / 100)
