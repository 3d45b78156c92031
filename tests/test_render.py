"""``eadex render``: a hold-demo replay rendered headless to H.264 MP4 shows both hands and the object."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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
