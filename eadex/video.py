"""Videos people can play: H.264 MP4 files and TensorBoard clips from RGB frames.

:func:`write_mp4` encodes uint8 RGB frames with the ffmpeg binary that ``imageio-ffmpeg`` bundles
(libx264, else libopenh264): H.264 in an MP4 container, ``yuv420p`` pixels, even dimensions (an odd
width or height is padded by one replicated edge column / row), the ``moov`` index in front
(``-movflags +faststart``, so browsers start playing before the download ends). That is the format
browsers, W&B (``wandb.Video(path)``), VS Code, QuickTime and every phone play. The file appears
atomically: ffmpeg writes a temp file in the target's folder, which is renamed over ``path`` once
it is verified to hold an H.264 stream.

TensorBoard does not play MP4 at all; its "video" is an animated GIF shown in the Images tab.
:func:`tensorboard_video` gives frames in the ``(N, T, C, H, W)`` uint8 layout
``SummaryWriter.add_video`` takes (which needs ``moviepy``); :func:`add_tensorboard_video` writes
the same GIF summary with Pillow, without ``moviepy``.

    from eadex.video import Mp4Writer, write_mp4, probe
    write_mp4(frames, "clip.mp4", fps=30)          # frames: (T, H, W, 3) uint8 or a list of (H, W, 3)
    with Mp4Writer("long.mp4", fps=30) as w:       # a stream: one frame at a time, same file format
        for rgb in stream: w.write(rgb)
    probe("clip.mp4").codec                        # 'h264'
"""

from __future__ import annotations

import functools
import io
import os
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from eadex.io import chmod_usual

#: H.264 encoders tried in this order (the first one the ffmpeg binary has is used)
H264_ENCODERS: tuple[str, ...] = ("libx264", "libopenh264")
#: libx264 constant rate factor (0 lossless … 51 worst; 18-23 is visually near lossless for renders)
DEFAULT_CRF = 20


class VideoError(RuntimeError):
    """A video could not be written or read (ffmpeg failed or produced no H.264 stream)."""


class FFmpegNotFoundError(VideoError):
    """No usable ffmpeg binary (or none with an H.264 encoder)."""


Frames = np.ndarray | Sequence[np.ndarray]


def ffmpeg_exe() -> str:
    """Path of the ffmpeg binary imageio-ffmpeg uses (``IMAGEIO_FFMPEG_EXE``, its bundled one, a
    conda or system one); :class:`FFmpegNotFoundError` saying how to get one otherwise."""
    hint = (
        "H.264 videos need ffmpeg: install imageio-ffmpeg (its wheel bundles ffmpeg; it is an EaDex "
        "dependency), or a system ffmpeg, or point IMAGEIO_FFMPEG_EXE at an ffmpeg binary"
    )
    try:
        import imageio_ffmpeg
    except ImportError as e:
        raise FFmpegNotFoundError(f"{hint} (import imageio_ffmpeg: {e})") from e
    try:
        exe = str(imageio_ffmpeg.get_ffmpeg_exe())
    except RuntimeError as e:
        raise FFmpegNotFoundError(f"{hint} ({e})") from e
    if not (os.path.isfile(exe) and os.access(exe, os.X_OK)):
        raise FFmpegNotFoundError(f"{hint} ({exe!r} is not an executable file)")
    return exe


@functools.lru_cache(maxsize=8)
def _encoders(exe: str) -> frozenset[str]:
    try:
        out = subprocess.run([exe, "-hide_banner", "-encoders"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as e:
        raise FFmpegNotFoundError(f"ffmpeg {exe!r} does not run: {type(e).__name__}: {e}") from e
    names = set()
    for line in out.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith("V"):
            names.add(parts[1])
    return frozenset(names)


def h264_encoder(exe: str | None = None) -> str:
    """The first of :data:`H264_ENCODERS` that ffmpeg ``exe`` (default :func:`ffmpeg_exe`) has."""
    exe = exe or ffmpeg_exe()
    have = _encoders(exe)
    for name in H264_ENCODERS:
        if name in have:
            return name
    raise FFmpegNotFoundError(
        f"ffmpeg {exe!r} has no H.264 encoder (looked for {', '.join(H264_ENCODERS)}); use imageio-ffmpeg's "
        "bundled ffmpeg (unset IMAGEIO_FFMPEG_EXE) or an ffmpeg built with libx264"
    )


def as_frames(frames: Frames) -> np.ndarray:
    """``frames`` as one contiguous (T, H, W, 3) uint8 array; ValueError / TypeError saying what is wrong."""
    if isinstance(frames, np.ndarray):
        arr = frames
        if arr.ndim != 4:
            raise ValueError(f"frames: expected a (T, H, W, 3) array, got shape {arr.shape}")
    else:
        try:
            items = list(frames)
        except TypeError:
            raise TypeError(f"frames: expected an array or a sequence of images, got {type(frames).__name__}") from None
        if not items:
            raise ValueError("frames: no frames to write")
        first = np.asarray(items[0])
        for i, f in enumerate(items):
            a = np.asarray(f)
            if a.shape != first.shape or a.dtype != first.dtype:
                raise ValueError(
                    f"frames: frame {i} is {a.dtype} {a.shape}, frame 0 {first.dtype} {first.shape}: "
                    "all frames need the same size"
                )
        arr = np.stack([np.asarray(f) for f in items])
    if arr.shape[0] == 0:
        raise ValueError("frames: no frames to write")
    if arr.ndim != 4 or arr.shape[-1] != 3:
        raise ValueError(f"frames: expected RGB images (H, W, 3), got frames of shape {arr.shape[1:]}")
    if arr.dtype != np.uint8:
        raise TypeError(
            f"frames: expected uint8 RGB (0-255), got {arr.dtype}; "
            "convert e.g. with (x * 255).clip(0, 255).astype(np.uint8)"
        )
    if arr.shape[1] < 1 or arr.shape[2] < 1:
        raise ValueError(f"frames: empty images of shape {arr.shape[1:]}")
    return np.ascontiguousarray(arr)


def even_frames(frames: np.ndarray) -> np.ndarray:
    """(T, H, W, 3) padded to even H and W by replicating the last row / column (yuv420p needs even sizes)."""
    t, h, w, _ = frames.shape
    ph, pw = h % 2, w % 2
    if not (ph or pw):
        return frames
    return np.ascontiguousarray(np.pad(frames, ((0, 0), (0, ph), (0, pw), (0, 0)), mode="edge"))


def write_mp4(frames: Frames, path: str | os.PathLike[str], fps: float = 30.0, crf: int = DEFAULT_CRF) -> Path:
    """Encode ``frames`` ((T, H, W, 3) uint8 RGB, or a list of (H, W, 3)) at ``fps`` frames per second
    into an H.264 MP4 (yuv420p, faststart) at ``path``, atomically; returns ``path``.

    Odd widths / heights are padded by one edge-replicated column / row. ``crf`` sets the quality
    (libx264; lower is better). Raises ValueError/TypeError for malformed frames or fps,
    :class:`FFmpegNotFoundError` without ffmpeg, :class:`VideoError` when ffmpeg fails."""
    arr = as_frames(frames)
    with Mp4Writer(path, fps, crf) as writer:
        for f in arr:
            writer.write(f)
    return Path(path)


class Mp4Writer:
    """:func:`write_mp4` one frame at a time, for streams too long to hold in memory: frames go to
    ffmpeg as they come, into a temp file in the target's folder; :meth:`close` verifies it and
    renames it over ``path``. Used as a context manager, an exception inside the block discards
    the temp file and leaves ``path`` as it was (so does :meth:`close` with ``keep=False``).

        with Mp4Writer("clip.mp4", fps=30) as w:
            for rgb in frames:  # (H, W, 3) uint8, all of one size
                w.write(rgb)
    """

    def __init__(self, path: str | os.PathLike[str], fps: float = 30.0, crf: int = DEFAULT_CRF) -> None:
        fps = float(fps)
        if not np.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be a positive number, got {fps}")
        self.path, self.fps, self.crf, self.frames = Path(path), fps, int(crf), 0
        self._exe = ffmpeg_exe()
        self._codec = h264_encoder(self._exe)
        self._shape: tuple[int, ...] | None = None
        self._writer: Any = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, self._tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".mp4", dir=self.path.parent)
        os.close(fd)

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, kind: Any, value: Any, tb: Any) -> None:
        self.close(keep=kind is None)

    def write(self, frame: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 RGB frame (the first fixes the size; odd sizes are padded)."""
        arr = even_frames(as_frames(np.asarray(frame)[None]))[0]
        if self._shape is None:
            self._shape = arr.shape
            self._writer = self._open(arr.shape[1], arr.shape[0])
        elif arr.shape != self._shape:
            raise ValueError(f"frames: frame {self.frames} is {arr.shape}, frame 0 {self._shape}: all one size")
        try:
            self._writer.send(arr)
        except OSError as e:
            raise VideoError(f"writing {self.path} with ffmpeg ({self._exe}, {self._codec}) failed: {e}") from e
        self.frames += 1

    def _open(self, w: int, h: int) -> Any:
        import imageio_ffmpeg

        out_params = ["-movflags", "+faststart"]
        if self._codec == "libx264":
            out_params += ["-crf", str(self.crf), "-preset", "medium", "-profile:v", "high"]
        else:
            out_params += ["-b:v", "4M"]
        writer = imageio_ffmpeg.write_frames(
            self._tmp,
            (w, h),
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            fps=Fraction(self.fps).limit_denominator(1001),
            quality=None,
            codec=self._codec,
            macro_block_size=1,  # even sizes are enough for yuv420p; never rescale
            ffmpeg_log_level="error",
            output_params=out_params,
        )
        writer.send(None)
        return writer

    def close(self, keep: bool = True) -> None:
        """Finish the file and rename it over ``path`` (``keep``), or discard it; idempotent."""
        tmp, self._tmp = self._tmp, ""
        if not tmp:
            return
        try:
            if self._writer is not None:
                self._writer.close()
            if not keep:
                return
            if self._shape is None:
                raise ValueError("frames: no frames to write")
            if os.path.getsize(tmp) == 0:
                raise VideoError(f"ffmpeg ({self._exe}, {self._codec}) wrote no data for {self.path}")
            h, w = self._shape[:2]
            info = probe(tmp, count=False)
            if info.codec != "h264" or (info.width, info.height) != (w, h):
                raise VideoError(f"ffmpeg wrote {info} for {self.path}, expected h264 {w}x{h}")
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            chmod_usual(tmp, 0o666)
            os.replace(tmp, self.path)
        except OSError as e:
            raise VideoError(f"writing {self.path} with ffmpeg ({self._exe}, {self._codec}) failed: {e}") from e
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)


@dataclass(frozen=True)
class VideoInfo:
    """What ffmpeg reports of a video file's first video stream.

    Attributes:
        codec: e.g. ``"h264"``. pix_fmt: e.g. ``"yuv420p"``. width, height: pixels.
        fps: frames per second. frames: decoded frame count (-1 when not counted).
        duration: seconds.
    """

    codec: str
    pix_fmt: str
    width: int
    height: int
    fps: float
    frames: int
    duration: float


def probe(path: str | os.PathLike[str], count: bool = True) -> VideoInfo:
    """Codec, pixel format, size, fps (and with ``count`` the decoded frame count) of a video file."""
    import imageio_ffmpeg

    path = str(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: no such video file")
    ffmpeg_exe()
    try:
        gen = imageio_ffmpeg.read_frames(path)
        meta: dict[str, Any] = next(gen)
        gen.close()
        frames = int(imageio_ffmpeg.count_frames_and_secs(path)[0]) if count else -1
    except (OSError, RuntimeError, StopIteration) as e:
        raise VideoError(f"{path}: ffmpeg cannot read it as a video: {e}") from e
    w, h = (int(v) for v in meta["size"])
    return VideoInfo(
        codec=str(meta.get("codec", "")).split()[0] if meta.get("codec") else "",
        pix_fmt=str(meta.get("pix_fmt", "")).split("(")[0],
        width=w,
        height=h,
        fps=float(meta.get("fps") or 0.0),
        frames=frames,
        duration=float(meta.get("duration") or 0.0),
    )


def read_mp4(path: str | os.PathLike[str]) -> np.ndarray:
    """All frames of a video file as (T, H, W, 3) uint8 RGB (decoded by ffmpeg)."""
    import imageio_ffmpeg

    path = str(path)
    info = probe(path, count=False)
    gen = imageio_ffmpeg.read_frames(path, pix_fmt="rgb24")
    next(gen)
    try:
        frames = [np.frombuffer(b, dtype=np.uint8).reshape(info.height, info.width, 3) for b in gen]
    finally:
        gen.close()
    if not frames:
        raise VideoError(f"{path}: no frames decoded")
    return np.stack(frames)


def tensorboard_video(clips: Frames | Sequence[Frames]) -> np.ndarray:
    """Frames in the (N, T, C, H, W) uint8 layout of TensorBoard's ``SummaryWriter.add_video`` (and
    ``wandb.Video``'s (T, C, H, W) after ``[0]``).

    ``clips``: one clip ((T, H, W, 3) array or list of (H, W, 3) frames) -> N = 1, or a list of
    clips of one size -> N = len(clips); shorter clips are padded with their last frame."""
    if isinstance(clips, np.ndarray) and clips.ndim == 5:
        many = [as_frames(c) for c in clips]
    elif isinstance(clips, np.ndarray) or (len(clips) > 0 and np.asarray(clips[0]).ndim == 3):
        many = [as_frames(clips)]  # type: ignore[arg-type]
    else:
        many = [as_frames(c) for c in clips]  # type: ignore[arg-type]
    if not many:
        raise ValueError("tensorboard_video: no clips")
    sizes = {c.shape[1:] for c in many}
    if len(sizes) > 1:
        raise ValueError(f"tensorboard_video: clips of different frame sizes {sorted(sizes)}")
    t = max(len(c) for c in many)
    padded = [np.concatenate([c, np.repeat(c[-1:], t - len(c), axis=0)]) if len(c) < t else c for c in many]
    return np.ascontiguousarray(np.stack(padded).transpose(0, 1, 4, 2, 3))


def gif_bytes(frames: Frames, fps: float = 15.0) -> bytes:
    """An animated GIF (looping) of the frames, encoded by Pillow."""
    from PIL import Image

    arr = as_frames(frames)
    images = [Image.fromarray(f) for f in arr]
    buf = io.BytesIO()
    duration = max(20, int(round(1000.0 / max(float(fps), 1e-3))))
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0)
    return buf.getvalue()


def add_tensorboard_video(writer: Any, tag: str, frames: Frames, step: int | None = None, fps: float = 15.0) -> None:
    """Log ``frames`` to a ``torch.utils.tensorboard.SummaryWriter`` as TensorBoard's video summary
    (an animated GIF image, what ``add_video`` writes), without needing ``moviepy``."""
    from tensorboard.compat.proto.summary_pb2 import Summary

    arr = as_frames(frames)
    _, h, w, c = arr.shape
    image = Summary.Image(height=h, width=w, colorspace=c, encoded_image_string=gif_bytes(arr, fps))
    summary = Summary(value=[Summary.Value(tag=tag, image=image)])
    file_writer = writer._get_file_writer() if hasattr(writer, "_get_file_writer") else writer.file_writer
    file_writer.add_summary(summary, step)


__all__ = [
    "DEFAULT_CRF",
    "FFmpegNotFoundError",
    "H264_ENCODERS",
    "Mp4Writer",
    "VideoError",
    "VideoInfo",
    "add_tensorboard_video",
    "as_frames",
    "even_frames",
    "ffmpeg_exe",
    "gif_bytes",
    "h264_encoder",
    "probe",
    "read_mp4",
    "tensorboard_video",
    "write_mp4",
]
