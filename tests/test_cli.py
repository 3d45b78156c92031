"""The ``eadex`` command: info lists hands, objects and backends; errors are reported, not raised."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from eadex.cli import main


def test_info_json_lists_hands_objects_backends(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["hands"] == ["ability", "allegro", "inspire", "xhand"]
    assert info["objects"] == ["box", "mixer", "waffleiron"]
    assert set(info["backends"]["available"]) == {"mujoco", "pybullet", "sapien", "mujoco_warp"}
    assert info["versions"]["mujoco"] and info["versions"]["torch"]


def test_info_counts_the_aot_step_packages(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``eadex info`` says how many ahead-of-time step packages the cache holds and their size."""
    monkeypatch.setenv("EADEX_CACHE", str(tmp_path))
    (tmp_path / "aot_step").mkdir()
    for k in ("a", "b"):
        (tmp_path / "aot_step" / f"post_step_{k}.pt2").write_bytes(b"\0" * 2**20)
    (tmp_path / "aot_step" / "other.txt").write_text("not a package")
    assert main(["info", "--json"]) == 0
    aot = json.loads(capsys.readouterr().out)["aot_step"]
    assert aot == {"folder": str(tmp_path / "aot_step"), "packages": 2, "mb": 2.0}


def test_info_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert "hands:      ability, allegro, inspire, xhand" in out and "objects:    box, mixer, waffleiron" in out
    assert "not installed" not in out and "lock:" in out


def test_info_versions_cover_every_dependency_and_the_lock(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    versions = info["versions"]
    # every declared dependency (extras included) is installed and has a real version
    for dist in ("pybullet", "rsl-rl-lib", "coacd", "sapien", "mediapipe", "ray", "tensordict", "yourdfpy"):
        assert versions[dist] and versions[dist] != "?", dist
    assert info["lock"]["status"] == "matches", info["lock"]["differences"]
    assert info["lock"]["pins"] > 50


def test_lock_status_reports_a_difference(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from eadex.cli import info

    lock = tmp_path / "requirements.lock"
    lock.write_text("# comment\nnumpy==0.0.1\n")
    monkeypatch.setattr(info, "find_lock", lambda: lock)
    st = info.lock_status()
    assert st["status"] == "differs" and st["differences"]["numpy"][1] == "0.0.1"
    lock.write_text("numpy>=1\n")
    with pytest.raises(ValueError, match="requirements.lock:1: expected 'name==version'"):
        info.lock_status()


def test_bad_run_folder_is_a_clear_error(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:  # type: ignore[no-untyped-def]
    assert main(["eval", str(tmp_path)]) == 1
    assert "not an EaDex run folder" in capsys.readouterr().err


def test_eval_baseline_json_has_interval_and_per_episode_angles(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from eadex.task import hold_demo

    demo = tmp_path / "hold.npz"
    hold_demo("inspire", frames=20).save(demo)
    args = ["eval", "--policy", "zero", "--hand", "inspire", "--object", "box", "--demo", str(demo)]
    assert main([*args, "--episodes", "6", "--num-envs", "3", "--seed", "4", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["episodes"] == 6 and len(res["final_angle_deg"]) == 6 and res["policy"] == "zero"
    lo, hi = res["success_ci95"]
    assert 0.0 <= lo <= res["success_rate"] <= hi <= 1.0
    # with residual finger actions the zero-action policy is the open-loop replay: same episodes
    args[2] = "replay"
    assert main([*args, "--episodes", "6", "--num-envs", "3", "--seed", "4", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["final_angle_deg"] == pytest.approx(res["final_angle_deg"], abs=1e-9)
    assert main(["eval"]) == 1 and "nothing to evaluate" in capsys.readouterr().err


# --------------------------------------------------------------------------- eadex train
def _train_args(tmp_path: Path, run: str, *extra: str) -> list[str]:
    from eadex.task import hold_demo

    demo = tmp_path / "hold.npz"
    if not demo.exists():
        hold_demo("inspire", frames=30).save(demo)
    small = ["--ppo.num-steps-per-env", "8", "--ppo.num-learning-epochs", "1", "--ppo.num-mini-batches", "1"]
    args = ["train", "--hand", "inspire", "--demo", str(demo), "--num-envs", "2", "--eval-episodes", "2", "--quiet"]
    return [*args, "--run-dir", str(tmp_path / run), *small, *extra]


def test_train_help_shows_every_section_with_defaults_and_registry_choices(capsys: pytest.CaptureFixture[str]) -> None:
    from eadex import backends, hands, objects

    with pytest.raises(SystemExit) as e:
        main(["train", "--help"])
    assert e.value.code == 0
    out = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    assert "--backend {" + ",".join(backends.names()) + "}" in out
    assert f"robot hands: {', '.join(hands.names())}, or a hand folder (default: allegro)" in out
    assert f"articulated object: {', '.join(objects.names())}, or an imported object folder" in out
    assert "--ppo.learning-rate FLOAT Adam's (initial) step size. (default: 0.0003)" in out
    assert "--ppo.schedule {adaptive,fixed}" in out and "--ppo.hidden-dims INT [INT ...]" in out
    assert "--task.rewards.w-con FLOAT term weights" in out and "(default: 2.5)" in out
    assert "--task.finger-action {residual,absolute}" in out and "--task.max-episode-steps INT" in out
    assert "--anneal.window INT L, sliding-window length in epochs (≥ 1). (default: scaled to --iterations" in out
    assert (
        "--logger {tensorboard,wandb,neptune}" in out
        and "--iterations INT PPO iterations (epochs). (default: 60)" in out
    )
    assert "--demo NPZ, --demo-path NPZ" in out and "--time-limit SECONDS, --time-limit-s SECONDS" in out


def test_train_flags_config_file_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from eadex.train import load_run_config, to_jsonable

    flags = ["--iterations", "2", "--ppo.learning-rate", "1e-4", "--task.rewards.w-con", "2.0", "--anneal.window", "5"]
    assert main(_train_args(tmp_path, "a", *flags)) == 0
    out = capsys.readouterr().out
    assert "annealing calibrated on 4 open-loop replay episodes" in out and "logger: tensorboard" in out
    # the trained policy is reported next to both baselines, on the same episodes, and kept in eval.json
    lines = {ln.split(":")[0].strip(): ln for ln in out.splitlines() if " over 2 episodes" in ln}
    assert set(lines) == {"demo replay (open loop)", "zero action", "trained policy"}
    ev = json.loads((tmp_path / "a" / "eval.json").read_text())
    assert {k: ev[k]["episodes"] for k in ev} == {"trained": 2, "replay": 2, "zero": 2}
    assert ev["zero"]["policy"] == "zero" and ev["replay"]["policy"] == "replay"
    a = load_run_config(tmp_path / "a")
    assert (a.iterations, a.ppo.learning_rate, a.task.rewards.w_con) == (2, 1e-4, 2.0)
    assert a.annealing is not None and a.annealing.window == 5 and a.annealing.tau_k > 0  # override + calibration
    assert len((tmp_path / "a" / "metrics.jsonl").read_text().splitlines()) == 2
    assert list((tmp_path / "a").glob("events.out.tfevents.*"))  # rsl-rl's TensorBoard writer

    # --config of a run (its folder or its config.json) gives the same config; flags override it
    assert main(["train", "--config", str(tmp_path / "a"), "--run-dir", str(tmp_path / "b"), "--quiet"]
                + ["--eval-episodes", "2", "--iterations", "1", "--seed", "5"]) == 0  # fmt: skip
    b = load_run_config(tmp_path / "b")
    assert "annealing calibrated" not in capsys.readouterr().out  # the saved schedule is used as is
    assert to_jsonable(b) == {**to_jsonable(a), "iterations": 1, "seed": 5}

    # a JSON subset; a partial annealing section overrides the resolved schedule
    subset = tmp_path / "subset.json"
    subset.write_text(
        json.dumps({"ppo": {"learning_rate": 5e-4}, "annealing": {"window": 7, "tau_k": 0.1, "t_stable": 2}})
    )
    assert main(_train_args(tmp_path, "c", "--config", str(subset), "--iterations", "1", "--ppo.gamma", "0.9")) == 0
    c = load_run_config(tmp_path / "c")
    assert (c.ppo.learning_rate, c.ppo.gamma, c.ppo.num_steps_per_env) == (5e-4, 0.9, 8)
    assert c.annealing is not None and (c.annealing.window, c.annealing.tau_k, c.annealing.t_stable) == (7, 0.1, 2.0)
    assert (c.annealing.e_wait, c.annealing.cooldown) == (10, 5)  # the schedule scaled to 1 iteration (floors)


def test_train_errors_are_clear(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import importlib.util

    if importlib.util.find_spec("wandb") is None:
        assert main(_train_args(tmp_path, "w", "--logger", "wandb")) == 1
        assert "logger 'wandb' needs the Python package 'wandb'" in capsys.readouterr().err
        assert not (tmp_path / "w").exists()
    with pytest.raises(SystemExit) as e:
        main(_train_args(tmp_path, "x", "--ppo.learning-rate", "fast"))
    assert e.value.code == 2
    assert "argument --ppo.learning-rate: expected a number, got 'fast'" in capsys.readouterr().err
    assert main(_train_args(tmp_path, "x", "--ppo.learning-rate", "-1")) == 1
    assert "PPOConfig.learning_rate must be a finite number > 0, got -1.0" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"ppo": {"learnin_rate": 1e-3}}))
    assert main(_train_args(tmp_path, "x", "--config", str(bad))) == 1
    assert "bad.json: config.ppo: unknown keys ['learnin_rate']" in capsys.readouterr().err
    bad.write_text("{")
    assert main(_train_args(tmp_path, "x", "--config", str(bad))) == 1
    assert "not valid JSON" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    assert main(["train", "--resume", str(tmp_path / "x"), "--ppo.learning-rate", "1e-3", "--anneal.window", "3"]) == 1
    err = capsys.readouterr().err
    assert "--resume continues" in err and "--ppo.learning-rate, --anneal.window would change it" in err


def test_flags_that_would_be_ignored_are_refused_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--resume with --run-dir / --overwrite (the run is continued in place), --eval-episodes 0
    (only used after training), --frame past the keypoints, --object with a run folder: each a
    one-line error before any work, never a silent no-op or a traceback."""
    assert main(["train", "--resume", str(tmp_path / "r"), "--run-dir", str(tmp_path / "other")]) == 1
    assert "--run-dir would change it" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path / "r"), "--overwrite"]) == 1
    assert "--overwrite would change it" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(_train_args(tmp_path, "z", "--eval-episodes", "0"))
    assert e.value.code == 2 and "expected an integer >= 1, got 0" in capsys.readouterr().err
    assert not (tmp_path / "z").exists()
    kp = tmp_path / "kp.npy"
    np.save(kp, np.zeros((3, 2, 21, 3)))
    assert main(["view", str(kp), "--out", str(tmp_path / "v.png"), "--frame", "10"]) == 1
    assert "--frame 10: the keypoints have frames 0 .. 2" in capsys.readouterr().err
    run = tmp_path / "run"
    run.mkdir()
    assert main(["render", str(run), "-o", str(tmp_path / "r.mp4"), "--object", "mixer"]) == 1
    assert "is a run folder: --object and --human apply to a demo source only" in capsys.readouterr().err


def _raw_take(folder: Path, meta: dict[str, object], name: str = "take_01") -> Path:
    """A 4-frame raw take on the box (skeleton-hand parameters, hands beside the box)."""
    from eadex.demo.arctic import ArcticSequence, ManoTrack, ObjectTrack, write_raw
    from eadex.demo.skeleton import SkeletonHand, model_meta

    t = 4
    hand = {
        s: ManoTrack(
            rot=np.tile([0.0, 1.5, 0.0], (t, 1)),
            pose=np.zeros((t, 45)),
            trans=np.tile([-0.15, y, 0.12], (t, 1)),
            shape=np.zeros(10),
            fitting_err=np.zeros(t),
        )
        for s, y in (("right", -0.08), ("left", 0.08))
    }
    obj = ObjectTrack(arti=np.linspace(0, 0.3, t), rot=np.zeros((t, 3)), trans=np.zeros((t, 3)))
    seq = ArcticSequence(name, hand["right"], hand["left"], obj, meta={**model_meta(SkeletonHand()), **meta})
    write_raw(seq, folder)
    return folder / name


def test_retarget_refuses_a_camera_frame_take(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An older `eadex capture` take (hands and object in the camera frame: x right, y down, z
    forward) is refused by name, not retargeted as if the camera frame were the z-up world."""
    from eadex import objects
    from eadex.demo.arctic import read_raw
    from eadex.demo.retarget import human_from_sequence

    old = _raw_take(tmp_path / "old", {"world_frame": "camera (x right, y down, z forward)", "object": "box"})
    args = ["retarget", str(old), "--hand", "inspire", "--no-penetration", "--json"]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert str(tmp_path / "old" / "misc.json") in err and "meta.world_frame is 'camera (x right" in err
    with pytest.raises(ValueError, match=r"sequence 'take_01'.*meta\.world_frame is 'camera"):
        human_from_sequence(read_raw(old.parent, old.name), objects.get("box"), sigma=0.0)
    # the same take in the z-up world is accepted
    new = _raw_take(tmp_path / "new", {"world_frame": "world (z-up)", "object": "box"})
    assert human_from_sequence(read_raw(new.parent, new.name), objects.get("box"), sigma=0.0).keypoints


def test_capture_needs_a_valid_camera_pose(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["capture", "--source", f"folder:{tmp_path}", "--out", str(tmp_path / "out"), "--offline"]
    assert main(base) == 1
    assert "camera's world <- camera pose is required: --camera-pose" in capsys.readouterr().err
    assert main([*base, "--camera-pose", "0", "0", "1", "0.5", "0", "0", "0"]) == 1
    assert "--camera-pose: quat_wxyz [0.5, 0.0, 0.0, 0.0] is not a unit quaternion" in capsys.readouterr().err
    (tmp_path / "cam.json").write_text(json.dumps({"position_m": [0, 0, 1], "quat_wxyz": [1, 0, 0]}))
    assert main([*base, "--camera-pose-file", str(tmp_path / "cam.json")]) == 1
    assert "cam.json: quat_wxyz: expected 4 finite numbers" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_view_that_fails_half_way_keeps_the_old_output(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``eadex view KP.npy --out v.mp4``: H.264 written atomically, so a drawing error at frame 3 of a
    second view leaves the first file as it was (it used to be truncated in place)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from eadex.video import probe

    kp = tmp_path / "kp.npy"
    np.save(kp, np.random.default_rng(0).normal(size=(6, 2, 21, 3)) * 0.05)
    out = tmp_path / "v.mp4"
    assert main(["view", str(kp), "--out", str(out)]) == 0
    assert probe(out).codec == "h264" and probe(out).frames == 6
    before, orig, calls = out.read_bytes(), FigureCanvasAgg.draw, [0]

    def draw(self: FigureCanvasAgg, *a: object, **k: object) -> None:
        calls[0] += 1
        if calls[0] == 3:
            raise OSError("drawing failed at frame 3")
        orig(self, *a, **k)

    monkeypatch.setattr(FigureCanvasAgg, "draw", draw)
    with pytest.raises(OSError, match="frame 3"):
        main(["view", str(kp), "--out", str(out)])
    assert out.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["kp.npy", "v.mp4"]
