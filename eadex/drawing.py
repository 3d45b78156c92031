"""Drawing the task with MuJoCo's offscreen renderer: colours, camera, the frame renderer with its
overlays, and what a video shows (:class:`Source`); :mod:`eadex.render` and :mod:`eadex.recorder`
build videos on it.

Software rendering: when ``MUJOCO_GL`` is unset, importing this module before MuJoCo selects EGL
(Mesa's llvmpipe works without a GPU: Debian ``libegl1 libegl-mesa0 libgl1-mesa-dri``); if MuJoCo
was imported first without ``MUJOCO_GL``, :class:`FrameRenderer` falls back to an EGL, then OSMesa,
context itself. The backend's model has collision geoms only (all in group 0, grey), so a copy
gets distinct colours: platform wood, left hand blue, right hand green, object bottom orange and
lid yellow. Overlays drawn as user geoms (``mjv_initGeom`` / ``mjv_connector``): the demo's
reference keypoints (white spheres: where the retargeted robot hand should be) and, when a
source sequence is known, the human hand skeleton (magenta joints, pink bones).
"""

from __future__ import annotations

import os
import sys

if "mujoco" not in sys.modules and not os.environ.get("MUJOCO_GL"):
    os.environ["MUJOCO_GL"] = "egl"

from collections.abc import Callable, Sequence  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from typing import Any  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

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


def draw_labels(img: np.ndarray, lines: Sequence[str], start: int = 0) -> np.ndarray:
    """``img`` (H, W, 3) uint8 with ``lines`` of white text on dark boxes, top left (unchanged without OpenCV)."""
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
