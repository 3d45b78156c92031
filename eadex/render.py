"""Videos of the task from MuJoCo's offscreen renderer: a policy rollout or a demo replay, headless.

Software rendering: when ``MUJOCO_GL`` is unset, importing this module before MuJoCo selects EGL
(Mesa's llvmpipe works without a GPU: Debian ``libegl1 libegl-mesa0 libgl1-mesa-dri``); if MuJoCo
was imported first without ``MUJOCO_GL``, :class:`FrameRenderer` falls back to an EGL, then OSMesa,
context itself. The backend's model has collision geoms only (all in group 0, grey), so a copy
gets distinct colours: platform wood, left hand blue, right hand green, object bottom orange and
lid yellow. Overlays drawn as user geoms (``mjv_initGeom`` / ``mjv_connector``): the demo's
reference keypoints (white spheres: where the retargeted robot hand should be) and, when a
source sequence is known, the human hand skeleton (magenta joints, pink bones).

Every video is H.264 MP4 (:mod:`eadex.video`), which browsers, W&B and players show.

    from eadex.render import render, render_episode
    render("hold:allegro:box", "out.mp4")          # or a run folder, a demo .npz, builtin:HAND:OBJ
    clip = render_episode("allegro", "box", policy=policy, seed=0, path="eval.mp4")  # clip.frames
"""

from __future__ import annotations

import os
import sys

if "mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL"):
    os.environ["MUJOCO_GL"] = "egl"

import math  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, Literal  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

#: MANO keypoint parents (ARCTIC order; tips 16-20 hang off 15, 3, 6, 12, 9)
MANO_PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14, 15, 3, 6, 12, 9)

RGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class SceneColors:
    """Colours (RGBA) of the scene parts and overlays."""

    ground: RGBA = (0.82, 0.82, 0.85, 1.0)
    platform: RGBA = (0.55, 0.38, 0.22, 1.0)
    left_hand: RGBA = (0.15, 0.35, 0.95, 1.0)
    right_hand: RGBA = (0.1, 0.75, 0.3, 1.0)
    object_bottom: RGBA = (0.95, 0.5, 0.05, 1.0)
    object_top: RGBA = (0.98, 0.85, 0.1, 1.0)
    reference: RGBA = (1.0, 1.0, 1.0, 0.9)
    human_joint: RGBA = (0.9, 0.1, 0.8, 1.0)
    human_bone: RGBA = (1.0, 0.5, 0.85, 0.9)


@dataclass
class Camera:
    """A fixed free camera looking at the platform (angles in degrees)."""

    lookat: tuple[float, float, float] = (0.0, 0.0, 0.16)
    distance: float = 1.05
    azimuth: float = 150.0
    elevation: float = -32.0


def colorize(model: mujoco.MjModel, colors: SceneColors | None = None) -> mujoco.MjModel:
    """A copy of a backend model with every geom coloured by what it belongs to, lights and off-screen size set."""
    c = colors or SceneColors()
    m = _copy_model(model)
    for g in range(m.ngeom):
        body = m.body(int(m.geom_bodyid[g])).name
        name = m.geom(g).name
        if name == "ground" or (body == "world" and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE):
            rgba = c.ground
        elif name == "platform":
            rgba = c.platform
        elif body.startswith("left/"):
            rgba = c.left_hand
        elif body.startswith("right/"):
            rgba = c.right_hand
        elif body == "object/top":
            rgba = c.object_top
        elif body.startswith("object/"):
            rgba = c.object_bottom
        else:
            continue
        m.geom_rgba[g] = rgba
        m.geom_matid[g] = -1
    m.vis.headlight.ambient[:] = (0.35, 0.35, 0.35)
    m.vis.headlight.diffuse[:] = (0.6, 0.6, 0.6)
    m.vis.headlight.specular[:] = (0.1, 0.1, 0.1)
    return m


def hide_hands(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of a (coloured) model with every robot-hand geom transparent: the human-only view."""
    m = _copy_model(model)
    for g in range(m.ngeom):
        body = m.body(int(m.geom_bodyid[g])).name
        if body.startswith(("left/", "right/")):
            m.geom_rgba[g, 3] = 0.0
    return m


def _copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    import copy

    return copy.deepcopy(model)


def _gl_fallback() -> None:
    """Point MuJoCo's renderer at an EGL (else OSMesa) context when it was imported without MUJOCO_GL."""
    from mujoco.rendering.classic import gl_context, renderer

    errors = []
    for name in ("egl", "osmesa"):
        try:
            if name == "egl":
                from mujoco.egl import GLContext
            else:
                from mujoco.osmesa import GLContext  # type: ignore[no-redef]
        except Exception as e:  # missing libEGL / libOSMesa, or PyOpenGL fixed to another platform
            errors.append(f"{name}: {type(e).__name__}: {e}")
            continue
        gl_context.GLContext = GLContext  # type: ignore[attr-defined]
        renderer.GLContext = GLContext  # type: ignore[attr-defined]
        return
    raise RuntimeError("no OpenGL context for offscreen rendering: " + "; ".join(errors))


class FrameRenderer:
    """Offscreen RGB frames of a (coloured) model from a fixed camera, with sphere/capsule overlays."""

    def __init__(
        self, model: mujoco.MjModel, width: int = 640, height: int = 480, camera: Camera | None = None
    ) -> None:
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
        self.model = model
        try:
            self._r = mujoco.Renderer(model, height=height, width=width)
        except Exception as first:
            if os.environ.get("MUJOCO_GL"):
                raise RuntimeError(
                    f"MuJoCo offscreen renderer (MUJOCO_GL={os.environ['MUJOCO_GL']}): {first}"
                ) from first
            _gl_fallback()
            self._r = mujoco.Renderer(model, height=height, width=width)
        cam = camera or Camera()
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.lookat[:] = cam.lookat
        self.cam.distance, self.cam.azimuth, self.cam.elevation = cam.distance, cam.azimuth, cam.elevation
        self.opt = mujoco.MjvOption()
        self.opt.geomgroup[:] = 1

    def render(
        self,
        data: mujoco.MjData,
        spheres: Sequence[tuple[np.ndarray, float, RGBA]] = (),
        capsules: Sequence[tuple[np.ndarray, np.ndarray, float, RGBA]] = (),
    ) -> np.ndarray:
        """(H, W, 3) uint8 RGB of ``data`` plus spheres (pos, radius, rgba) and capsules (p0, p1, radius, rgba)."""
        self._r.update_scene(data, camera=self.cam, scene_option=self.opt)
        scn = self._r.scene
        eye = np.eye(3).reshape(-1)
        for pos, radius, rgba in spheres:
            if scn.ngeom >= scn.maxgeom:
                break
            mujoco.mjv_initGeom(
                scn.geoms[scn.ngeom],
                mujoco.mjtGeom.mjGEOM_SPHERE,
                np.array([radius, 0.0, 0.0]),
                np.asarray(pos, dtype=np.float64),
                eye,
                np.asarray(rgba, dtype=np.float32),
            )
            scn.ngeom += 1
        for p0, p1, radius, rgba in capsules:
            if scn.ngeom >= scn.maxgeom:
                break
            g = scn.geoms[scn.ngeom]
            mujoco.mjv_initGeom(
                g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), eye, np.asarray(rgba, dtype=np.float32)
            )
            mujoco.mjv_connector(
                g,
                mujoco.mjtGeom.mjGEOM_CAPSULE,
                radius,
                np.asarray(p0, dtype=np.float64),
                np.asarray(p1, dtype=np.float64),
            )
            scn.ngeom += 1
        return self._r.render().copy()

    def close(self) -> None:
        """Free the GL context."""
        self._r.close()


# ---------------------------------------------------------------------------- sources
@dataclass
class Source:
    """What to render: an env factory's arguments, the policy (None = open-loop replay) and overlays."""

    hand: str
    object: str
    demo: Any
    config: Any = None
    policy: Callable[[Any], Any] | None = None
    human: dict[str, np.ndarray] | None = None  # side -> (T_h, 21, 3) human keypoints, demo frame rate
    human_fps: float | None = None
    human_object_pos0: np.ndarray | None = None  # the sequence's object position at its frame 0
    label: str = ""
    notes: list[str] = field(default_factory=list)


def load_human_keypoints(path: str | Path) -> tuple[dict[str, np.ndarray], np.ndarray, float]:
    """Human hand keypoints (side -> (T, 21, 3), MANO order, metres) of a processed ARCTIC sequence ``.npy``,
    the sequence's object position at frame 0 (to place the skeleton next to the demo's object) and its fps."""
    from eadex.demo.arctic import read_processed

    seq = read_processed(path)
    joints = {s: np.asarray(seq.joints[s], dtype=np.float64) for s in ("left", "right")}
    try:
        from eadex.demo.retarget import ARCTIC_FPS  # type: ignore[attr-defined]

        fps = float(ARCTIC_FPS)
    except ImportError:
        fps = 30.0
    return joints, np.asarray(seq.obj_trans[0], dtype=np.float64), fps


def builtin_human_keypoints(obj: str) -> tuple[dict[str, np.ndarray], np.ndarray, float]:
    """The human keypoints behind built-in demo ``obj`` (its packaged sequence), like :func:`load_human_keypoints`."""
    from eadex import objects
    from eadex.demo import builtin  # type: ignore[attr-defined]
    from eadex.demo.arctic import read_raw
    from eadex.demo.retarget import human_from_sequence

    human = human_from_sequence(read_raw(builtin.DATA_DIR, builtin.sequence_name(obj)), objects.get(obj))
    kps = {s: np.asarray(v, dtype=np.float64) for s, v in human.keypoints.items()}
    return kps, np.asarray(human.object_pos[0], dtype=np.float64), float(human.fps)


def demo_source(spec: str, obj: str | None = None, human: str | None = None) -> Source:
    """``hold:HAND:OBJECT`` | ``builtin:HAND:OBJECT`` | a RetargetedDemo ``.npz`` -> a replay :class:`Source`."""
    parts = spec.split(":")
    if parts[0] in ("hold", "builtin") and len(parts) == 3:
        kind, hand, o = parts
        if kind == "hold":
            from eadex.task import hold_demo

            demo = hold_demo(hand)
        else:
            from eadex.env import load_default_demo

            demo = load_default_demo(hand, o)
        src = Source(hand=hand, object=obj or o, demo=demo, label=spec)
    else:
        from eadex.demo.retargeted import RetargetedDemo

        path = Path(spec)
        if not path.is_file():
            raise FileNotFoundError(
                f"{spec!r} is not a run folder, a RetargetedDemo .npz, 'hold:HAND:OBJECT' or 'builtin:HAND:OBJECT'"
            )
        demo = RetargetedDemo.load(path)
        b = demo.meta.get("builtin")
        built: dict[str, Any] = b if isinstance(b, dict) else {}
        o = obj or str(demo.meta.get("object") or built.get("object") or demo.meta.get("arctic_object") or "")
        if not o:
            raise ValueError(f"{path}: the demo does not name its object (meta['object']); pass --object")
        src = Source(hand=demo.hand, object=str(o), demo=demo, label=path.name)
    if human:
        if not Path(human).is_file():
            raise FileNotFoundError(f"--human {human}: file not found")
        src.human, src.human_object_pos0, src.human_fps = load_human_keypoints(human)
    elif parts[0] == "builtin":
        try:
            src.human, src.human_object_pos0, src.human_fps = builtin_human_keypoints(src.object)
        except Exception as e:  # the overlay is optional; say why it is missing
            src.notes.append(f"no human skeleton overlay: {type(e).__name__}: {e}")
    elif src.demo.keypoints is None:
        src.notes.append("no human keypoints (pass --human SEQ.npy) and no reference keypoints to overlay")
    return src


def run_source(run_dir: str | Path, seed: int = 12345) -> Source:
    """A policy-rollout :class:`Source` from a run folder (``config.json`` + its newest valid checkpoint)."""
    from eadex.train_config import load_run_config

    run_dir = Path(run_dir)
    cfg = load_run_config(run_dir)
    demo = None
    if cfg.demo_path:
        from eadex.demo.retargeted import RetargetedDemo

        demo = RetargetedDemo.load(cfg.demo_path)
    else:
        from eadex.env import load_default_demo

        demo = load_default_demo(cfg.hand, cfg.object)
    from eadex.evaluate import read_checkpoint

    ckpt, state = read_checkpoint(run_dir)
    src = Source(hand=cfg.hand, object=cfg.object, demo=demo, config=cfg, label=f"policy {run_dir.name}")
    src.policy = lambda env: _policy_for(env, cfg, ckpt, state)
    return src


def _policy_for(env: Any, cfg: Any, ckpt: Path, state: dict[str, Any]) -> Callable[[Any], Any]:
    from eadex.evaluate import load_policy
    from eadex.vecenv import RslRlVecEnv

    vec = RslRlVecEnv(env)
    actor = load_policy(vec, cfg.ppo.rsl_rl_cfg(), state, ckpt)
    return lambda obs: actor(vec._wrap(obs))


def _label(img: np.ndarray, lines: Sequence[str], start: int = 0) -> np.ndarray:
    try:
        import cv2
    except ImportError:
        return img
    out = np.ascontiguousarray(img)
    scale = 0.5 if out.shape[1] >= 320 else 0.35  # small frames (training clips): smaller text
    for i, text in enumerate(lines):
        (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        y = int(round((20 + 18 * (i + start)) * scale / 0.5))
        cv2.rectangle(out, (4, y - th - 4), (12 + tw, y + 5), (30, 30, 30), -1)
        cv2.putText(out, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return out


# ---------------------------------------------------------------------------- a clip for training / evaluation
@dataclass
class EpisodeClip:
    """What :func:`render_episode` recorded: ``path`` (the H.264 MP4, None when no path was given),
    ``frames`` (T, H, W, 3) uint8, their ``fps``, the episode's ``success`` (None when the clip
    stopped before the episode ended), final articulation angle (deg) and control ``steps``."""

    path: Path | None
    frames: np.ndarray
    fps: float
    success: bool | None
    final_angle_deg: float
    steps: int

    def tensorboard(self) -> np.ndarray:
        """The frames as (1, T, C, H, W) uint8 for ``SummaryWriter.add_video``."""
        from eadex.video import tensorboard_video

        return tensorboard_video(self.frames)


def rsl_rl_policy(actor: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """An rsl-rl actor / inference policy (TensorDict observations, group ``"policy"``) as the
    ``obs -> actions`` callable :func:`render_episode` takes."""
    from tensordict import TensorDict

    return lambda obs: actor(TensorDict({"policy": obs}, batch_size=[obs.shape[0]]))


def render_episode(
    hand: str = "allegro",
    object: str = "box",
    *,
    backend: str = "mujoco",
    demo: Any = None,
    task: Any = None,
    policy: Callable[[Any], Any] | None = None,
    mode: Literal["train", "replay"] | None = None,
    seed: int = 0,
    max_steps: int | None = None,
    path: str | Path | None = None,
    width: int = 320,
    height: int = 240,
    every: int = 2,
    camera: Camera | None = None,
    colors: SceneColors | None = None,
    title: str | None = None,
    env: Any = None,
) -> EpisodeClip:
    """Roll out one episode and record it: the function a trainer calls for a periodic evaluation clip.

    ``hand``/``object``/``backend``/``demo`` (a RetargetedDemo, a ``.npz`` path, or None for the
    built-in demo)/``task`` (TaskConfig) build a one-env :class:`~eadex.env.EaDexEnv` seeded with
    ``seed`` (closed afterwards); or pass an existing ``env`` (reset with ``seed``, its own mode;
    env 0 is recorded; the caller keeps and closes it). ``policy``: ``obs (N, obs_dim) torch -> actions
    (N, action_dim)``, run under ``torch.inference_mode`` (wrap an rsl-rl actor with
    :func:`rsl_rl_policy`); None replays the demo open loop (``mode`` defaults to ``"train"`` with
    a policy, ``"replay"`` without). The episode runs until it ends or for ``max_steps`` control
    steps; one frame every ``every`` steps at ``width`` x ``height`` (any backend: see
    :class:`eadex.recorder.EpisodeRecorder`). With ``path`` the frames are written there as H.264 MP4.

        clip = render_episode("allegro", "box", policy=rsl_rl_policy(runner.get_inference_policy()),
                              seed=0, max_steps=200, path=run_dir / "videos" / "iter_00100.mp4")
        add_tensorboard_video(writer, "eval/episode", clip.frames, step=100, fps=clip.fps)  # eadex.video
    """
    from eadex.recorder import EpisodeRecorder
    from eadex.rollout import rollout

    own = env is None
    if env is None:
        from eadex.env import EaDexEnv

        if isinstance(demo, (str, Path)):
            from eadex.demo.retargeted import RetargetedDemo

            demo = RetargetedDemo.load(demo)
        m = mode or ("train" if policy is not None else "replay")
        env = EaDexEnv(
            backend=backend,
            hand=hand,
            object=object,
            demo=demo,
            num_envs=1,
            seed=seed,
            config=task,
            mode=m,
            torch_threads=None,  # leave the caller's torch thread count alone
        )
    rec: EpisodeRecorder | None = None
    try:
        name = title if title is not None else f"{env.hand} x {env.object_name} on {env.backend_name}"
        rec = EpisodeRecorder(env, (0,), width=width, height=height, every=every, max_steps=max_steps,
                              camera=camera, colors=colors, title=name, stop_when_done=True)  # fmt: skip
        env.reset(seed=None if own else seed)
        rec.grab(0)
        # every env's first episode ends within max_episode_steps; the recorder stops at env 0's end
        rollout(env, policy, env.num_envs, on_step=rec, max_steps=env.max_episode_steps + 1, first_per_env=True,
                reset=False)  # fmt: skip
    finally:
        if rec is not None:
            rec.close()
        if own:
            env.close()
    frames = rec.clip(0)
    video = write_video_h264(frames, Path(path), rec.fps) if path is not None else None
    return EpisodeClip(video, frames, rec.fps, rec.success[0], math.degrees(rec.angle[0]), rec.steps[0])


# ---------------------------------------------------------------------------- files
def write_video_h264(frames: Sequence[np.ndarray] | np.ndarray, path: Path, fps: float) -> Path:
    """H.264 MP4 (yuv420p, faststart), atomically: :func:`eadex.video.write_mp4`."""
    from eadex.video import write_mp4

    return write_mp4(frames, path, fps)


def write_video(frames: Sequence[np.ndarray], path: Path, fps: float) -> tuple[Path | None, Path | None]:
    """H.264 MP4 written atomically (:func:`eadex.video.write_mp4`); only when no ffmpeg with an
    H.264 encoder exists, PNG frames in ``{stem}_frames/`` instead.

    Returns (video path or None, frames folder or None)."""
    from eadex.video import FFmpegNotFoundError

    path = Path(path)
    try:
        return write_video_h264(frames, path, fps), None
    except FFmpegNotFoundError:
        pass
    folder = path.with_name(path.stem + "_frames")
    for i, fr in enumerate(frames):
        save_png(fr, folder / f"{i:05d}.png")
    return None, folder


def save_png(img: np.ndarray, path: Path) -> Path:
    """An RGB uint8 image as PNG, atomically (OpenCV, else matplotlib)."""
    from eadex.io import atomic_write_bytes

    try:
        import cv2

        ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        if not ok:
            raise RuntimeError(f"PNG encoding failed for {path}")
        return atomic_write_bytes(path, buf.tobytes())
    except ImportError:
        import io

        import matplotlib.image

        bio = io.BytesIO()
        matplotlib.image.imsave(bio, img, format="png")
        return atomic_write_bytes(path, bio.getvalue())


@dataclass
class RenderResult:
    """What :func:`render` wrote and saw."""

    video: Path | None
    frames_dir: Path | None
    snapshot: Path | None
    frames: int
    fps: float
    final_angle_deg: float
    success: bool | None
    notes: list[str]


def render(
    source: str | Path | Source,
    out: str | Path,
    *,
    obj: str | None = None,
    human: str | None = None,
    width: int = 640,
    height: int = 480,
    every: int = 2,
    max_frames: int | None = None,
    camera: Camera | None = None,
    snapshot: str | Path | None = "auto",
    colors: SceneColors | None = None,
    layout: Literal["auto", "overlay", "side-by-side"] = "auto",
) -> RenderResult:
    """Render one episode of ``source`` (run folder, demo ``.npz``, ``hold:H:O``, ``builtin:H:O``) to
    ``out`` (H.264 MP4).

    One frame every ``every`` control steps (video at control rate / every fps), at most ``max_frames``.
    ``snapshot="auto"`` also writes the middle frame as ``{out stem}.png`` (None: no snapshot).
    ``layout``: ``"side-by-side"`` puts the retargeted robot hands (left panel) next to the human
    skeleton / reference keypoints with the robot hidden (right panel); ``"overlay"`` draws both in
    one view; ``"auto"`` = side by side for a demo with a human skeleton, overlay otherwise."""
    from eadex.env import EaDexEnv
    from eadex.recorder import EpisodeRecorder
    from eadex.rollout import rollout

    if isinstance(source, Source):
        src = source
    elif Path(source).is_dir():
        src = run_source(source)
    else:
        src = demo_source(str(source), obj=obj, human=human)
    mode: Literal["train", "replay"] = "train" if src.policy is not None else "replay"
    env = EaDexEnv(
        backend="mujoco",
        hand=src.hand,
        object=src.object,
        demo=src.demo,
        num_envs=1,
        seed=0,
        config=src.config.task if src.config is not None else None,
        mode=mode,
    )
    rec: EpisodeRecorder | None = None
    try:
        side = layout == "side-by-side" or (layout == "auto" and bool(src.human) and src.policy is None)
        rec = EpisodeRecorder(env, (0,), width=width, height=height, every=every, max_frames=max_frames,
                              camera=camera, colors=colors, source=src, side_by_side=side, title=src.label,
                              stop_when_done=True)  # fmt: skip
        act = src.policy(env) if src.policy is not None else None
        env.reset()
        rec.grab(0)
        rollout(env, act, 1, on_step=rec, max_steps=env.max_episode_steps, reset=False)
    finally:
        env.close()
        if rec is not None:
            rec.close()
    frames = rec.frames[0]
    video, folder = write_video(frames, Path(out), rec.fps)
    snap = None
    if snapshot is not None:
        snap = Path(out).with_suffix(".png") if snapshot == "auto" else Path(snapshot)
        save_png(frames[len(frames) // 2], snap)
    notes = list(src.notes)
    if video is None:
        notes.append(f"no ffmpeg with an H.264 encoder (see eadex.video.ffmpeg_exe); wrote PNG frames to {folder}")
    return RenderResult(video, folder, snap, len(frames), rec.fps, math.degrees(rec.angle[0]), rec.success[0], notes)


__all__ = [
    "Camera",
    "EpisodeClip",
    "FrameRenderer",
    "RenderResult",
    "SceneColors",
    "colorize",
    "demo_source",
    "render",
    "render_episode",
    "rsl_rl_policy",
    "run_source",
    "write_video",
]
