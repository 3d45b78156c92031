"""H.264 videos: eadex.video writes MP4 files players decode, render_episode films a rollout on any
backend, ``eadex eval --video`` films the evaluated episodes."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from gl_helpers import gl_env

from eadex.video import (
    FFmpegNotFoundError,
    VideoError,
    add_tensorboard_video,
    ffmpeg_exe,
    probe,
    read_mp4,
    tensorboard_video,
    write_mp4,
)


def _gradient(t: int, h: int, w: int) -> np.ndarray:
    """Smooth, moving colour gradients (lossy H.264 keeps them within a few grey levels)."""
    y, x = np.mgrid[0:h, 0:w]
    frames = [
        np.stack([(x * 255 // max(w - 1, 1) + 9 * k) % 256, y * 255 // max(h - 1, 1), np.full_like(x, 40 + 20 * k)], -1)
        for k in range(t)
    ]
    return np.asarray(frames, dtype=np.uint8)


def _top_boxes(path: Path) -> list[str]:
    """Types of the MP4 file's top-level boxes, in file order."""
    data = path.read_bytes()
    out, i = [], 0
    while i + 8 <= len(data):
        size, kind = struct.unpack(">I4s", data[i : i + 8])
        if size == 1:
            size = struct.unpack(">Q", data[i + 8 : i + 16])[0]
        out.append(kind.decode("latin-1"))
        if size < 8:
            break
        i += size
    return out


def _ffmpeg_stream_line(path: Path) -> str:
    p = subprocess.run([ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True)
    return next(line for line in p.stderr.splitlines() if "Video:" in line)


def _leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.startswith(".")]


def test_write_mp4_is_h264_faststart_and_decodes_back(tmp_path: Path) -> None:
    frames = _gradient(7, 48, 64)
    path = write_mp4(list(frames), tmp_path / "sub" / "clip.mp4", fps=12)
    assert path == tmp_path / "sub" / "clip.mp4" and path.is_file()
    info = probe(path)
    assert (info.codec, info.pix_fmt, info.width, info.height, info.frames) == ("h264", "yuv420p", 64, 48, 7)
    assert info.fps == pytest.approx(12.0)
    line = _ffmpeg_stream_line(path)
    assert "h264" in line and "avc1" in line and "yuv420p" in line, line
    boxes = _top_boxes(path)
    assert boxes[0] == "ftyp" and boxes.index("moov") < boxes.index("mdat"), boxes  # faststart
    import imageio.v3 as iio

    decoded = iio.imread(path, plugin="FFMPEG")  # an independent decoder path (imageio's ffmpeg plugin)
    assert decoded.shape == (7, 48, 64, 3)
    assert np.abs(decoded.astype(int) - frames.astype(int)).mean() < 4.0
    assert np.array_equal(read_mp4(path), decoded)
    assert _leftovers(path.parent) == []
    assert oct(path.stat().st_mode & 0o777) != oct(0o600)  # not the temp file's private mode


def test_odd_sizes_are_padded_to_even(tmp_path: Path) -> None:
    frames = _gradient(3, 17, 33)
    info = probe(write_mp4(frames, tmp_path / "odd.mp4", fps=5))
    assert (info.codec, info.width, info.height, info.frames) == ("h264", 34, 18, 3)
    back = read_mp4(tmp_path / "odd.mp4").astype(int)
    assert np.abs(back[:, :17, :33] - frames).mean() < 6.0
    # the padding repeats the last row / column
    assert np.abs(back[:, 17, :33] - frames[:, 16]).mean() < 8.0
    assert np.abs(back[:, :17, 33] - frames[:, :, 32]).mean() < 8.0


@pytest.mark.parametrize(
    ("frames", "exc", "match"),
    [
        ([], ValueError, "no frames"),
        (np.zeros((2, 8, 8, 3), np.float32), TypeError, "uint8"),
        (np.zeros((2, 8, 8), np.uint8), ValueError, "shape"),
        (np.zeros((2, 8, 8, 4), np.uint8), ValueError, r"\(H, W, 3\)"),
        ([np.zeros((8, 8, 3), np.uint8), np.zeros((8, 10, 3), np.uint8)], ValueError, "frame 1"),
        (np.zeros((0, 8, 8, 3), np.uint8), ValueError, "no frames"),
    ],
)
def test_malformed_frames_are_refused(tmp_path: Path, frames: object, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        write_mp4(frames, tmp_path / "bad.mp4")  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_bad_fps_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="fps"):
        write_mp4(_gradient(2, 8, 8), tmp_path / "x.mp4", fps=0)


def test_failed_encode_leaves_the_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import eadex.video as video

    path = write_mp4(_gradient(2, 16, 16), tmp_path / "keep.mp4", fps=4)
    before = path.read_bytes()
    monkeypatch.setattr(video, "h264_encoder", lambda exe=None: "no_such_encoder")
    with pytest.raises(VideoError):
        write_mp4(_gradient(40, 64, 64), path, fps=4)
    assert path.read_bytes() == before
    assert _leftovers(tmp_path) == []


def test_a_streamed_mp4_equals_the_written_one_and_an_error_keeps_the_old_file(tmp_path: Path) -> None:
    """Mp4Writer, frame by frame, gives the frames write_mp4 gives; an exception inside its block
    leaves the file that was there, and no temp file."""
    from eadex.video import Mp4Writer, read_mp4

    frames = _gradient(6, 15, 16)  # an odd height: padded like write_mp4's
    whole = write_mp4(frames, tmp_path / "whole.mp4", fps=6)
    with Mp4Writer(tmp_path / "stream.mp4", fps=6) as w:
        for f in frames:
            w.write(f)
    assert w.frames == 6
    np.testing.assert_array_equal(read_mp4(tmp_path / "stream.mp4"), read_mp4(whole))
    before = whole.read_bytes()
    with pytest.raises(RuntimeError, match="stopped"), Mp4Writer(whole, fps=6) as w:
        w.write(frames[0])
        raise RuntimeError("stopped")
    assert whole.read_bytes() == before
    with pytest.raises(ValueError, match="all one size"), Mp4Writer(whole, fps=6) as w:
        w.write(frames[0])
        w.write(_gradient(1, 8, 8)[0])
    assert whole.read_bytes() == before and _leftovers(tmp_path) == []


def test_missing_ffmpeg_is_a_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from eadex.render import write_video

    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", str(tmp_path / "no-ffmpeg"))
    with pytest.raises(FFmpegNotFoundError, match="IMAGEIO_FFMPEG_EXE"):
        write_mp4(_gradient(2, 8, 8), tmp_path / "x.mp4")
    assert not (tmp_path / "x.mp4").exists()
    # eadex render falls back to PNG frames rather than losing the rendering
    video, folder = write_video(list(_gradient(3, 8, 8)), tmp_path / "r.mp4", 10.0)
    assert video is None and folder == tmp_path / "r_frames"
    assert sorted(p.name for p in folder.iterdir()) == ["00000.png", "00001.png", "00002.png"]


def test_tensorboard_layout() -> None:
    a, b = _gradient(4, 6, 10), _gradient(2, 6, 10)
    one = tensorboard_video(a)
    assert one.shape == (1, 4, 3, 6, 10) and one.dtype == np.uint8
    assert one[0, 2, 1, 5, 7] == a[2, 5, 7, 1]
    assert np.array_equal(tensorboard_video(list(a)), one)
    two = tensorboard_video([a, b])
    assert two.shape == (2, 4, 3, 6, 10)
    assert np.array_equal(two[1, 1], two[1, 3])  # the short clip is padded with its last frame
    assert np.array_equal(two[1, :2], b.transpose(0, 3, 1, 2))
    with pytest.raises(ValueError, match="different frame sizes"):
        tensorboard_video([a, _gradient(2, 8, 10)])


def test_add_tensorboard_video_writes_a_gif_summary(tmp_path: Path) -> None:
    import io

    from PIL import Image
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from torch.utils.tensorboard import SummaryWriter

    w = SummaryWriter(str(tmp_path))
    add_tensorboard_video(w, "eval/episode", _gradient(5, 12, 20), step=3, fps=10)
    w.close()
    acc = EventAccumulator(str(tmp_path), size_guidance={"images": 0})
    acc.Reload()
    (ev,) = acc.Images("eval/episode")
    assert (ev.step, ev.width, ev.height) == (3, 20, 12)
    gif = Image.open(io.BytesIO(ev.encoded_image_string))
    assert gif.format == "GIF" and gif.n_frames == 5


# ---------------------------------------------------------------------------- rollouts
def test_render_episode_films_a_policy_rollout(tmp_path: Path, gl_ok: None) -> None:
    from tensordict import TensorDict

    from eadex.joints import JointLayout
    from eadex.render import render_episode, rsl_rl_policy
    from eadex.scene import make_scene

    action_dim = JointLayout.from_spec(make_scene("allegro", "box")).num_actuated
    calls: list[tuple[int, ...]] = []

    def actor(obs: TensorDict) -> torch.Tensor:  # an rsl-rl policy: TensorDict observations
        calls.append(tuple(obs["policy"].shape))
        return torch.zeros(obs["policy"].shape[0], action_dim)

    clip = render_episode(
        "allegro",
        "box",
        policy=rsl_rl_policy(actor),
        seed=1,
        max_steps=6,
        every=2,
        width=100,
        height=75,
        path=tmp_path / "ep.mp4",
    )
    assert len(calls) == 6 and calls[0][0] == 1
    assert clip.path == tmp_path / "ep.mp4" and clip.steps == 6 and clip.success is None
    assert clip.frames.shape == (4, 75, 100, 3) and clip.frames.dtype == np.uint8  # steps 0, 2, 4, 6
    assert clip.frames[0].std() > 10
    assert clip.fps == pytest.approx(30.0)
    info = probe(clip.path)
    assert (info.codec, info.width, info.height, info.frames) == ("h264", 100, 76, 4)
    assert clip.tensorboard().shape == (1, 4, 3, 75, 100)


def test_render_episode_mirrors_other_backends(gl_ok: None) -> None:
    from eadex.render import render_episode

    kw = dict(seed=2, max_steps=2, every=1, width=80, height=60, title="t")
    mj = render_episode("allegro", "box", backend="mujoco", **kw)  # type: ignore[arg-type]
    pb = render_episode("allegro", "box", backend="pybullet", **kw)  # type: ignore[arg-type]
    assert mj.frames.shape == pb.frames.shape == (3, 60, 80, 3)
    # the same seeded start state, drawn by the same MuJoCo scene (another seed's start differs by ~0.3)
    assert np.abs(mj.frames[0].astype(int) - pb.frames[0].astype(int)).mean() < 0.05
    assert pb.frames[0].std() > 10


def test_eval_video_keeps_the_results_and_names_clips(tmp_path: Path, gl_ok: None) -> None:
    from eadex.evaluate import evaluate_baseline
    from eadex.train import TrainConfig

    cfg = TrainConfig(hand="allegro", object="box", backend="mujoco")
    kw = dict(episodes=2, num_envs=2, seed=7)
    plain = evaluate_baseline(cfg, "zero", **kw)  # type: ignore[arg-type]
    filmed = evaluate_baseline(cfg, "zero", video=tmp_path / "clip.mp4", video_episodes=2, **kw)  # type: ignore[arg-type]
    assert filmed["final_angle_deg"] == plain["final_angle_deg"] and filmed["add_auc3"] == plain["add_auc3"]
    vids = filmed["videos"]
    assert [Path(v["path"]).name for v in vids] == ["clip-env0.mp4", "clip-env1.mp4"]
    for v in vids:
        assert v["counted"] and v["success"] is False
        info = probe(v["path"])
        assert (info.codec, info.width, info.height, info.frames) == ("h264", 320, 240, v["frames"])
    assert "videos" not in plain


def test_eval_cli_video_dir(tmp_path: Path, gl_ok: None) -> None:
    out = tmp_path / "videos"
    cmd = [sys.executable, "-m", "eadex", "eval", "--policy", "zero", "--hand", "allegro", "--object", "box",
           "--episodes", "2", "--num-envs", "2", "--video", str(out), "--json"]  # fmt: skip
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=gl_env())
    assert p.returncode == 0, p.stderr[-2000:]
    res = json.loads(p.stdout.strip().splitlines()[-1])
    (v,) = res["videos"]
    path = Path(v["path"])
    assert path.parent == out and path.name == "allegro-box-mujoco-zero-s12345-env0.mp4"
    info = probe(path)
    assert info.codec == "h264" and info.frames == v["frames"] > 10
    frames = read_mp4(path)
    assert frames.shape == (v["frames"], 240, 320, 3) and frames[len(frames) // 2].std() > 10


def test_eval_cli_video_without_ffmpeg_fails_before_evaluating(tmp_path: Path) -> None:
    env = {**gl_env(), "IMAGEIO_FFMPEG_EXE": str(tmp_path / "none")}
    cmd = [sys.executable, "-m", "eadex", "eval", "--policy", "zero", "--video", str(tmp_path)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode == 1 and "ffmpeg" in p.stderr and "Traceback" not in p.stderr, p.stderr[-2000:]
    assert "success" not in p.stdout
