"""Frame sources: PNG folder (mm and scaled depth), RealSense recording played back, no-camera error."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from eadex.demo.frames import (
    BagSource,
    FolderSource,
    Frame,
    Intrinsics,
    RealSenseSource,
    open_source,
    write_folder,
    write_recording,
)

K = Intrinsics(fx=380.0, fy=381.0, cx=160.5, cy=119.5, width=320, height=240)


def _frames(n: int = 4) -> list[Frame]:
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        color = rng.integers(0, 256, size=(240, 320, 3), dtype=np.uint8)
        depth = (0.4 + 0.001 * rng.integers(0, 600, size=(240, 320))).astype(np.float32)  # whole mm
        depth[rng.random((240, 320)) < 0.2] = 0.0  # holes are normal
        out.append(Frame(color, depth, K, i / 30))
    return out


def test_folder_round_trip(tmp_path: Path) -> None:
    frames = _frames()
    assert write_folder(frames, tmp_path) == 4
    back = list(FolderSource(tmp_path))
    assert len(back) == 4
    for a, b in zip(frames, back, strict=True):
        np.testing.assert_array_equal(a.color, b.color)
        np.testing.assert_allclose(b.depth, a.depth, atol=1e-6)
        assert b.intrinsics == K and b.timestamp == pytest.approx(a.timestamp)
        assert (b.depth == 0).mean() > 0.1


def test_folder_depth_scale_and_errors(tmp_path: Path) -> None:
    write_folder(_frames(1), tmp_path, depth_scale=0.0001)  # 0.1 mm units
    meta = json.loads((tmp_path / "intrinsics.json").read_text())
    assert meta["depth_scale"] == 0.0001
    raw = cv2.imread(str(tmp_path / "depth" / "000000.png"), cv2.IMREAD_UNCHANGED)
    f = next(iter(FolderSource(tmp_path)))
    np.testing.assert_allclose(f.depth, raw * 0.0001, rtol=1e-6)
    cv2.imwrite(str(tmp_path / "depth" / "000000.png"), np.zeros((10, 10), np.uint16))
    with pytest.raises(ValueError, match=r"000000\.png: expected a uint16 depth PNG of shape \(240, 320\)"):
        next(iter(FolderSource(tmp_path)))
    (tmp_path / "depth" / "000000.png").unlink()
    assert not next(iter(FolderSource(tmp_path))).depth.any()  # no depth file: all missing
    del meta["fx"]
    (tmp_path / "intrinsics.json").write_text(json.dumps(meta))
    with pytest.raises(KeyError, match=r"intrinsics\.json: missing keys \['fx'\]"):
        FolderSource(tmp_path)
    with pytest.raises(ValueError, match="unknown frame source"):
        open_source("webcam")


def test_realsense_recording_playback(tmp_path: Path) -> None:
    pytest.importorskip("pyrealsense2")
    frames = _frames(5)
    path = tmp_path / "take.db3"  # librealsense 2.59 records rosbag2
    assert write_recording(frames, path) == 5
    back = list(open_source(f"bag:{path}"))
    assert len(back) == 5
    for a, b in zip(frames, back, strict=True):
        np.testing.assert_array_equal(a.color, b.color)
        valid = (a.depth > 0) & (b.depth > 0)
        assert valid.mean() > 0.6
        np.testing.assert_allclose(b.depth[valid], a.depth[valid], atol=1.5e-3)  # aligned depth, mm units
        assert b.intrinsics.fx == pytest.approx(K.fx) and b.intrinsics.cx == pytest.approx(K.cx)
    assert [round(b.timestamp, 3) for b in back] == [round(a.timestamp, 3) for a in frames]
    with pytest.raises(FileNotFoundError, match="recording not found"):
        BagSource(tmp_path / "missing.bag")


def test_live_realsense_without_camera() -> None:
    rs = pytest.importorskip("pyrealsense2")
    if len(rs.context().query_devices()) > 0:
        pytest.skip("a RealSense camera is connected")
    with pytest.raises(RuntimeError, match="no RealSense camera found"):
        next(iter(RealSenseSource(max_frames=1)))
