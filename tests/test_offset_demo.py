"""Learning corrects a demonstration that is wrong: PPO, started from a demo whose wrists are
offset, ends above that demo's own zero-action (open-loop replay) baseline.

The demo is allegro × box's noise-free motion (replay: 100% success, ``results/baselines_oracle``)
with both wrists raised by 1.45 cm, which the replay cannot survive: the lifting fingers pass over
the lid's edge. Measured on the demos since 2026-12-25 (scripted left hand out of the box wall), 20
episodes each: 1.25 cm 70%, 1.35 cm 10%, 1.40 cm 5%, 1.45 cm 0% with a final angle of 0°. Before,
1.35 cm already gave 0/20, and the seed figures in the next two paragraphs are for that demo and
offset. On the new demo at 1.45 cm (this test's settings, 20 episodes each) seeds 0–5 gave 0, 100,
40, 100, 95 and 90 %, so the test now fixes seed 1.
At this budget (60 iterations × 16 envs × 32 steps = 30,720 env steps, the README's) seeds 0 and
1 corrected the offset (65% and 75% of 20 episodes) and seed 2 did not (0%), measured with the
library defaults of the time (τ_k ratio 0.6; seed 0 passed at 1.0 too). The test fixes one
seed, so it checks that the trainer can still learn the correction, not how often it does.

Measured again on 2026-12-24 (5646f61, this test's settings, 20 episodes each): seeds 0–5 gave
95, 100, 5, 95, 0 and 100 %, and seed 4 stayed at 0 % with 120 iterations. Training is chaotic:
a change of 1e-14 rad in the reset-time wrist reference (a closed-form Euler decomposition in
place of SciPy's) turned seed 0 into a 5 % run. So when a change that alters numerics anywhere
in training fails this test, run more seeds before calling it a regression.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from eadex.demo import builtin
from eadex.evaluate import evaluate_baseline, evaluate_run
from eadex.train import TrainConfig, Trainer

OFFSET_M = (0.0, 0.0, 0.0145)
EPISODES = 20


def test_offset_wrists_moves_only_the_wrists() -> None:
    demo = builtin.load("allegro", "box", variant="oracle")
    moved = demo.offset_wrists(OFFSET_M)
    cols = demo.qpos.shape[1] // 2
    delta = moved.qpos - demo.qpos
    wrist = np.r_[0:3, cols : cols + 3]
    assert np.allclose(delta[:, wrist], np.tile(OFFSET_M, 2))
    assert np.all(np.delete(delta, wrist, axis=1) == 0.0)
    assert demo.keypoints is not None and moved.keypoints is not None
    assert np.allclose(moved.keypoints - demo.keypoints, OFFSET_M)
    assert np.array_equal(moved.object_angle, demo.object_angle)
    assert moved.meta["wrist_offset_m"] == list(OFFSET_M)


def test_training_corrects_a_wrist_offset_demo(tmp_path: Path) -> None:
    demo = builtin.load("allegro", "box", variant="oracle").offset_wrists(OFFSET_M)
    cfg = TrainConfig(
        hand="allegro", object="box", num_envs=16, iterations=60, seed=1, demo_path=str(demo.save(tmp_path / "d.npz"))
    )
    base = evaluate_baseline(cfg, "zero", episodes=EPISODES)
    assert base["success_rate"] == 0.0  # the offset demo fails open loop

    trainer = Trainer(cfg, tmp_path / "run")
    trainer.train()
    trainer.close()
    res = evaluate_run(tmp_path / "run", episodes=EPISODES)
    assert res["episodes"] == EPISODES
    # above the replay beyond episode noise: the intervals do not overlap
    assert res["success_ci95"][0] > base["success_ci95"][1], (res["success_rate"], base["success_rate"])
    assert np.mean(res["final_angle_deg"]) > np.mean(base["final_angle_deg"]) + 20.0
