"""Motion retargeting of real ARCTIC sequences to all three hands, both sides; the ``eadex retarget`` CLI."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from eadex.cli import main
from eadex.demo.arctic import read_processed
from eadex.demo.contacts import HumanContacts
from eadex.demo.quality import build_report
from eadex.demo.retarget import (
    HumanDemo,
    continuous_rpy,
    hand_model,
    human_from_processed,
    human_from_sequence,
    palm_frame,
    retarget_demo,
)
from eadex.demo.retargeted import RetargetedDemo
from eadex.demo.skeleton import SkeletonHand
from eadex.hands import get
from eadex.math3d import axis_angle_to_quat, quat_to_mat, rpy_to_mat

MEDIAN_LIMIT_MM = {"allegro": 15.0, "xhand": 15.0, "inspire": 25.0}


@pytest.fixture(scope="module")
def mixer_human(shared: Path) -> HumanDemo:
    """The real mixer sequence, every second frame (keeps the test fast, the poses are all there)."""
    h = human_from_processed(read_processed(shared / "data/arctic/sequences/mixer_use_01.npy"))
    s = slice(None, None, 2)
    assert h.contacts is not None
    return replace(
        h,
        fps=h.fps / 2,
        keypoints={k: v[s] for k, v in h.keypoints.items()},
        object_pos=h.object_pos[s],
        object_quat=h.object_quat[s],
        object_angle=h.object_angle[s],
        contacts={k: HumanContacts(v.pos[s], v.part[s]) for k, v in h.contacts.items()},
    )


@pytest.mark.parametrize("hand", ["allegro", "inspire", "xhand"])
def test_real_sequence_retargets(hand: str, mixer_human: HumanDemo) -> None:
    demo, results = retarget_demo(mixer_human, hand)
    report = build_report(demo.name, hand, results, demo.fps)
    a = sum(len(get(hand, s).actuated_joints) for s in ("left", "right"))
    assert demo.qpos.shape == (mixer_human.num_frames, a) and demo.sides == ("left", "right")
    for side, q in report.sides.items():
        assert q.joint_limit_violations == 0, side
        assert q.fingertip_error_mm_median < MEDIAN_LIMIT_MM[hand], (side, q)
        assert q.frames == mixer_human.num_frames
        assert q.max_step_rad < 0.6, (side, q.max_step_rad)  # no wrist jumps at gimbal lock (demo turned)
    # robot keypoints of the demo are the FK of its own qpos; contacts refer to collision links
    m = hand_model(hand, "right")
    nl = len(get(hand, "left").keypoint_links)
    with torch.no_grad():
        p, _ = m.kin.fk(torch.as_tensor(demo.qpos[:5, -len(m.cfg.actuated_joints) :]), m.cfg.keypoint_links)
    assert np.allclose(p.numpy(), demo.keypoints[:5, nl:], atol=1e-9)
    assert demo.contact_part is not None and (demo.contact_part >= 0).sum() > 300
    assert all(name.split("/", 1)[0] in ("left", "right") for name in demo.contact_links)
    assert abs(demo.object_pos[0, 2] - 0.1) < 1e-9  # aligned onto the platform


def test_palm_frame_of_skeleton_rest_is_its_rest_frame() -> None:
    sk = SkeletonHand()
    rot = torch.tensor([[0.3, -0.5, 1.1]], dtype=torch.float64)
    z = torch.zeros(1, 45, dtype=torch.float64)
    for left in (False, True):
        kp = sk.keypoints(rot, z, torch.zeros(1, 3, dtype=torch.float64), torch.tensor([left])).numpy()
        r, _ = palm_frame(kp[0], "left" if left else "right")
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-9) and np.linalg.det(r) > 0
        want = quat_to_mat(axis_angle_to_quat(rot.numpy()[0]))
        # x distal (wrist -> middle knuckle), y volar: the skeleton's rest x and y, rotated
        assert np.dot(r[:, 0], want[:, 0]) > 0.99 and np.dot(r[:, 1], want[:, 1]) > 0.95


def test_continuous_rpy_is_exact_and_jump_free() -> None:
    t = np.linspace(0, 1, 400)
    rpy = np.stack([3.0 * np.sin(5 * t), 1.4 * np.sin(3 * t), 4 * t], 1)
    r = rpy_to_mat(rpy)
    out = continuous_rpy(r)
    assert np.allclose(rpy_to_mat(out), r, atol=1e-9)
    assert np.abs(np.diff(out, axis=0)).max() < 0.2 and np.abs(out).max() <= 6.2


def test_cli_retarget_json_and_output(shared: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "wf.npz"
    seq = shared / "data/arctic/sequences/waffleiron_use_01.npy"
    assert main(["retarget", str(seq), "--hand", "xhand", "--side", "right", "-o", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    r = rep["sides"]["right"]
    for key in ("fingertip_error_mm_median", "fingertip_error_mm_p95", "joint_limit_violations", "frames", "fps"):
        assert key in r
    assert r["joint_limit_violations"] == 0 and r["fingertip_error_mm_median"] < 15.0 and r["frames"] > 100
    demo = RetargetedDemo.load(out)
    assert demo.sides == ("right",) and demo.meta["object_frames"] == "arctic:waffleiron"
    assert demo.meta["quality"]["sides"]["right"]["frames"] == r["frames"]


@pytest.mark.parametrize("mode", ["no_grad", "inference_mode"])
def test_solvers_optimise_whatever_the_callers_grad_mode(mode: str) -> None:
    """The gradient-based solvers (finger retargeting, the MANO fitter's Adam) run the same under
    ``no_grad`` / ``inference_mode`` as outside: ``EaDexEnv`` builds a missing built-in demo
    inside its no-grad methods, rsl-rl rolls out under inference mode."""
    from eadex.demo.fit import HandFitter
    from eadex.demo.retarget import RetargetOptions, solve_fingers, wrist_and_targets

    model = hand_model("allegro", "right")
    sk = SkeletonHand()
    rot, pose, trans = (
        torch.zeros(2, 3, dtype=torch.float64),
        0.3 * torch.ones(2, 45, dtype=torch.float64),
        torch.zeros(2, 3, dtype=torch.float64),
    )
    human = sk.keypoints(rot, pose, trans, torch.tensor([False, False])).numpy()
    wrist, targets = wrist_and_targets(model, human)
    opts = RetargetOptions(iters=20)
    fitter = HandFitter(sk, method="adam", cold_iterations=20)
    want = solve_fingers(model, wrist, targets, opts), fitter.fit(human, [False, False]).error_m
    ctx = torch.no_grad() if mode == "no_grad" else torch.inference_mode()
    with ctx:
        got = solve_fingers(model, wrist, targets, opts), fitter.fit(human, [False, False]).error_m
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


def test_raw_sequences_are_evaluated_with_the_skeleton_they_were_fitted_with(tmp_path: Path) -> None:
    """A raw sequence records its fitting model (``model_meta``): a calibrated skeleton's parameters
    give its keypoints back after write_raw / read_raw, not the default skeleton's; parameters of
    an unrecorded model (e.g. an ARCTIC file's MANO) are refused instead of evaluated ~8 cm off."""
    from eadex import objects
    from eadex.demo.arctic import ArcticSequence, ManoTrack, ObjectTrack, read_raw, write_raw
    from eadex.demo.skeleton import default_rest_keypoints, model_meta

    small = SkeletonHand(0.8 * default_rest_keypoints())  # a calibrated (shorter) hand
    t = 4
    rng = np.random.default_rng(0)
    track = ManoTrack(
        rot=rng.normal(size=(t, 3)), pose=0.2 * rng.normal(size=(t, 45)), trans=rng.normal(size=(t, 3)) * 0.1,
        shape=np.zeros(10), fitting_err=np.zeros(t),
    )  # fmt: skip
    obj = ObjectTrack(arti=np.zeros(t), rot=np.zeros((t, 3)), trans=np.tile([0.0, 0.0, 1.0], (t, 1)))
    seq = ArcticSequence(name="box_use_01", right=track, left=track, obj=obj, fps=30.0, meta=model_meta(small))
    write_raw(seq, tmp_path)
    human = human_from_sequence(read_raw(tmp_path, "box_use_01"), objects.get("box"), sigma=0.0)
    want = small.keypoints(torch.as_tensor(track.rot), torch.as_tensor(track.pose), torch.as_tensor(track.trans),
                           torch.zeros(t, dtype=torch.bool)).numpy()  # fmt: skip
    np.testing.assert_allclose(human.keypoints["right"], want, atol=1e-12)
    with pytest.raises(ValueError, match="fitted with hand model None, which a skeleton cannot evaluate"):
        human_from_sequence(replace(seq, meta={"object": "box"}), objects.get("box"), sigma=0.0)


def test_the_wrist_puts_the_knuckle_frame_on_its_target_even_where_its_rotation_lags() -> None:
    """The built-in box capture's right wrist passes near the wrist chain's singularity, where the
    speed-capped angles lag the wanted rotation: the wrist translation is solved for the rotation the
    joints reach, so the robot knuckle frame sits on its target (g + S(m_h − g)) in every frame."""
    from eadex import objects
    from eadex.demo import retarget as R
    from eadex.demo.arctic import read_raw
    from eadex.demo.builtin import DATA_DIR

    human = R.human_from_sequence(read_raw(DATA_DIR, "builtin_box"), objects.get("box"))
    keypoints = human.keypoints["right"] + R.platform_offset(human)
    model = R.hand_model("inspire", "right")
    wrist, _ = R.wrist_and_targets(model, keypoints, human.fps)
    r_h, m_h = R.palm_frame(keypoints, "right")
    m_t = m_h + (1.0 - model.scale) * np.einsum("tij,j->ti", r_h, np.asarray(model.alignment.anchor))
    knuckle = wrist[:, :3] + np.einsum("tij,j->ti", rpy_to_mat(wrist[:, 3:]), model.frame_o)
    wanted = r_h @ rpy_to_mat(np.asarray(model.alignment.rpy)) @ model.frame_r.T
    lag = np.degrees(np.arccos(np.clip((np.einsum("tji,tji->t", rpy_to_mat(wrist[:, 3:]), wanted) - 1) / 2, -1, 1)))
    assert lag.max() > 5.0  # the case this is about: the reached rotation is not the wanted one
    np.testing.assert_allclose(knuckle, m_t, atol=1e-9)


def test_a_sequence_smoothed_already_is_not_smoothed_again() -> None:
    """``eadex smooth`` then ``eadex retarget``: the loader reads ``meta.smoothing`` and smooths
    once in all; the demo records the σ the take was smoothed with."""
    from eadex import objects
    from eadex.demo import retarget as R
    from eadex.demo.arctic import read_raw
    from eadex.demo.builtin import DATA_DIR
    from eadex.demo.smooth import smooth_sequence

    raw = read_raw(DATA_DIR, "builtin_box")
    assert "smoothing" not in dict(raw.meta)
    box = objects.get("box")
    once = R.human_from_sequence(raw, box)  # the loader's own σ = 2
    smoothed = smooth_sequence(raw, 3.0)
    again = R.human_from_sequence(smoothed, box)
    plain = R.human_from_sequence(smoothed, box, sigma=0.0)
    for side in ("left", "right"):
        np.testing.assert_array_equal(again.keypoints[side], plain.keypoints[side])
        assert np.abs(once.keypoints[side] - again.keypoints[side]).max() > 1e-3  # σ 2 ≠ σ 3: not a no-op
    assert (once.meta["smoothing_sigma_frames"], again.meta["smoothing_sigma_frames"]) == (2.0, 3.0)
    with pytest.raises(ValueError, match="meta.smoothing must hold sigma_frames"):
        R.human_from_sequence(replace(raw, meta={**dict(raw.meta), "smoothing": {"sigma": 2}}), box)
