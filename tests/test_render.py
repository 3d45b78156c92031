"""``eadex render``: a hold-demo replay rendered headless to H.264 MP4 shows both hands and the object."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gl_helpers import gl_env

cv2 = pytest.importorskip("cv2")


def _colour_fractions(rgb: np.ndarray) -> dict[str, float]:
    """Fraction of strongly coloured pixels per hue class (OpenCV hue 0-180)."""
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2HSV)
    h, s, v = hsv[..., 0].astype(int), hsv[..., 1].astype(int), hsv[..., 2].astype(int)
    lit = v > 60
    classes = {  # render.SceneColors: right hand green, left hand blue, object bottom orange, lid yellow
        "left_hand_blue": (105, 130, 120),
        "right_hand_green": (45, 80, 120),
        "object_orange": (8, 20, 210),  # saturation > 210 separates it from the brown platform
        "object_lid_yellow": (21, 34, 120),
    }
    return {k: float(((h >= lo) & (h <= hi) & (s > smin) & lit).mean()) for k, (lo, hi, smin) in classes.items()}


def test_colorize_assigns_part_colours() -> None:
    from eadex.backends import make
    from eadex.render import SceneColors, colorize
    from eadex.scene import make_scene

    b = make("mujoco", make_scene("allegro", "box"), 1)
    try:
        m = colorize(b.model)  # type: ignore[attr-defined]
    finally:
        b.close()
    c = SceneColors()
    seen = set()
    for g in range(m.ngeom):
        body = m.body(int(m.geom_bodyid[g])).name
        if body.startswith("left/"):
            assert np.allclose(m.geom_rgba[g], c.left_hand)
            seen.add("left")
        elif body == "object/top":
            assert np.allclose(m.geom_rgba[g], c.object_top)
            seen.add("top")
    assert seen == {"left", "top"}


def test_demo_source_errors() -> None:
    from eadex.render import demo_source

    with pytest.raises(FileNotFoundError, match="hold:HAND:OBJECT"):
        demo_source("no/such/demo.npz")


def test_render_hold_replay_to_mp4(tmp_path: Path, gl_ok: None) -> None:
    out = tmp_path / "hold.mp4"
    cmd = [
        sys.executable,
        "-m",
        "eadex",
        "render",
        "hold:allegro:box",
        "-o",
        str(out),
        "--max-frames",
        "5",
        "--every",
        "3",
        "--width",
        "320",
        "--height",
        "240",
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=gl_env())
    assert p.returncode == 0, p.stderr[-2000:]
    from eadex.video import probe, read_mp4

    info = probe(out)  # H.264 (browsers, W&B), not OpenCV's mp4v
    assert (info.codec, info.pix_fmt, info.width, info.height, info.frames) == ("h264", "yuv420p", 320, 240, 5)
    assert info.fps == pytest.approx(20.0)  # 60 Hz control / every 3
    assert f"{out}: 5 frames" in p.stdout
    frames = list(read_mp4(out))
    snap = tmp_path / "hold.png"
    assert snap.is_file()
    frame = frames[len(frames) // 2]
    assert frame.shape == (240, 320, 3)
    assert frame.std() > 10, "frame is (nearly) uniform"
    fr = _colour_fractions(frame)
    for name, frac in fr.items():
        assert frac > 0.003, f"{name} covers only {frac:.4f} of the frame: {fr}"


def test_side_by_side_shows_robot_left_and_hides_it_right(tmp_path: Path, gl_ok: None) -> None:
    out = tmp_path / "sbs.mp4"
    cmd = [sys.executable, "-m", "eadex", "render", "hold:inspire:box", "-o", str(out), "--max-frames", "3",
           "--width", "320", "--height", "240", "--layout", "side-by-side"]  # fmt: skip
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=gl_env())
    assert p.returncode == 0, p.stderr[-2000:]
    frame = cv2.cvtColor(cv2.imread(str(tmp_path / "sbs.png")), cv2.COLOR_BGR2RGB)
    assert frame.shape == (240, 640, 3)
    from eadex.video import probe

    info = probe(out)
    assert (info.codec, info.width, info.height, info.frames) == ("h264", 640, 240, 3)
    left, right = _colour_fractions(frame[:, :320]), _colour_fractions(frame[:, 320:])
    assert left["right_hand_green"] > 0.003 and left["left_hand_blue"] > 0.003, left
    assert right["right_hand_green"] < 1e-4 and right["left_hand_blue"] < 1e-4, right  # robot hidden there
    assert right["object_orange"] > 0.003, right  # ... but the object is shown


def test_rendering_a_run_films_its_first_evaluation_episode(
    tmp_path: Path, gl_ok: None, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``render RUN`` shows what ``eval RUN`` scores: a run trained on PyBullet with random starts and
    the object assistance is filmed on PyBullet, on the evaluation task, with the evaluation seed and
    one reset: the same object placement, length and outcome as evaluate_run's first episode."""
    from dataclasses import replace

    import eadex.env as env_mod
    from eadex.evaluate import evaluate_run
    from eadex.render import render, run_source
    from eadex.task import hold_demo
    from eadex.train import PPOConfig, TrainConfig, Trainer

    demo = tmp_path / "hold.npz"
    hold_demo("inspire", frames=40).save(demo)
    ppo = PPOConfig(num_steps_per_env=8, num_learning_epochs=1, num_mini_batches=1, hidden_dims=(16,))
    cfg = TrainConfig(hand="inspire", object="box", backend="pybullet", num_envs=2, iterations=1, seed=7,
                      demo_path=str(demo), checkpoint_every=1, ppo=ppo,
                      task=replace(TrainConfig().task, random_start=True, object_assist=True))  # fmt: skip
    run = tmp_path / "run"
    tr = Trainer(cfg, run)
    tr.train_iteration()
    tr.close()

    setups: list[tuple[str, list[float]]] = []  # (backend, object pose) after every reset
    orig = env_mod.EaDexEnv.reset

    def spy(self: Any, *a: Any, **kw: Any) -> Any:
        obs = orig(self, *a, **kw)
        st = self.sim.get_state()
        setups.append((self.backend_name, [*st.object_pos[0].tolist(), *st.object_quat[0].tolist()]))
        return obs

    monkeypatch.setattr(env_mod.EaDexEnv, "reset", spy)
    res = render(run_source(run, seed=21), tmp_path / "run.mp4", width=160, height=120, snapshot=None)
    filmed, setups[:] = list(setups), []
    ev = evaluate_run(run, episodes=1, num_envs=1, seed=21)
    assert len(filmed) == 1 and filmed == setups  # one reset, the same set-up on the same backend
    assert res.backend == ev["backend"] == "pybullet"
    assert res.success == (ev["success_rate"] == 1.0)
    assert res.final_angle_deg == pytest.approx(ev["final_angle_deg"][0], abs=1e-9)
    length = int(ev["episode_length_mean"])  # a whole episode from the demo's first frame
    assert length == 39 and res.frames == 1 + (length - 1) // 2  # start frame + every 2nd step
    from eadex.cli import main  # the CLI passes --seed and --backend through

    out = tmp_path / "cli.mp4"
    args = ["render", str(run), "-o", str(out), "--seed", "21", "--backend", "pybullet", "--no-snapshot"]
    assert main([*args, "--width", "160", "--height", "120"]) == 0
    assert f"final lid angle {res.final_angle_deg:.1f}°" in capsys.readouterr().out


def test_png_fallback_leaves_exactly_the_latest_frames(
    tmp_path: Path, gl_ok: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without an H.264 ffmpeg, a second, shorter render replaces the PNG folder of the first (no
    stale frames), and a write that fails keeps the folder as it was."""
    import eadex.render as R
    import eadex.video
    from eadex.video import FFmpegNotFoundError

    def no_ffmpeg(*a: Any, **kw: Any) -> Any:
        raise FFmpegNotFoundError("no ffmpeg (test)")

    monkeypatch.setattr(eadex.video, "write_mp4", no_ffmpeg)
    out = tmp_path / "clip.mp4"
    r1 = R.render("hold:inspire:box", out, width=160, height=120, max_frames=6, snapshot=None)
    r2 = R.render("hold:inspire:box", out, width=160, height=120, max_frames=3, snapshot=None)
    assert (r1.frames, r2.frames, r2.video) == (6, 3, None)
    assert r2.frames_dir == tmp_path / "clip_frames"
    names = ["00000.png", "00001.png", "00002.png"]
    assert sorted(p.name for p in r2.frames_dir.iterdir()) == names
    before = {n: (r2.frames_dir / n).read_bytes() for n in names}

    calls = [0]
    orig = R.save_png

    def failing(img: np.ndarray, path: Path) -> Path:
        calls[0] += 1
        if calls[0] == 2:
            raise OSError("disk full (test)")
        return orig(img, path)

    monkeypatch.setattr(R, "save_png", failing)
    with pytest.raises(OSError, match="disk full"):
        R.write_video([np.zeros((8, 8, 3), np.uint8)] * 5, out, 30.0)
    assert {p.name: p.read_bytes() for p in r2.frames_dir.iterdir()} == before  # the old folder, untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip_frames"]  # no temporary folder left
