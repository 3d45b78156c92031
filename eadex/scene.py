"""Backend-independent scene description: what a :class:`~eadex.backends.SimBackend` builds.

Conventions: SI units, wxyz quaternions, world z-up, joint order = hand config order. The
platform is an axis-aligned box centred at ``(x, y, size_z / 2)`` on the ground (z = 0); the
object's pose is the pose of its ``bottom`` part. Each hand's wrist joints are expressed in the
world frame (its base is the world origin), so wrist joint values are the palm's world pose.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from eadex.hands.config import HandConfig
from eadex.objects.config import ObjectConfig

if TYPE_CHECKING:
    from eadex.urdf_model import URDFModel

#: a file as :func:`validate_scene` saw it: resolved path, size (bytes), modification time (ns)
FileKey = tuple[str, int, int]

#: URDFs this process builds without parsing them again (:func:`trust_validated`); empty except
#: in a backend worker process, which is given what its parent validated
_TRUSTED: set[FileKey] = set()


@dataclass(frozen=True)
class PlatformSpec:
    """The static platform the object stands on (paper §4.1: 0.2 × 0.2 × 0.1 m).

    ``size`` (m, x y z), ``center_xy`` (m, world). ``friction``: the platform's sliding friction
    coefficient (every other shape has 1.0). MuJoCo's platform contacts use it as is (geom
    priority); Bullet multiplies the pair's, so it is the contact's too. PhysX (SAPIEN) does not
    give it as is: measured with the slide of test_cross_backend (gravity tilted 39°), a platform
    material of 0.05 gives an effective 0.63 and 0.2 gives 0.72, and from 0.4 the object sticks
    like 1.0, so a friction below 1 holds only approximately there. Every built-in task uses the
    default 1.0, where all three agree."""

    size: tuple[float, float, float] = (0.2, 0.2, 0.1)
    center_xy: tuple[float, float] = (0.0, 0.0)
    friction: float = 1.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.friction) and self.friction > 0):
            raise ValueError(f"PlatformSpec.friction: a finite coefficient > 0 expected, got {self.friction!r}")

    @property
    def top_z(self) -> float:
        """Height of the platform's top face (m)."""
        return self.size[2]

    def contains_xy(self, xy: np.ndarray) -> np.ndarray:
        """Boolean mask: which (..., 2) points lie over the platform's top face."""
        half = np.asarray(self.size[:2]) / 2
        d = np.abs(np.asarray(xy)[..., :2] - np.asarray(self.center_xy))
        return np.all(d <= half, axis=-1)


@dataclass(frozen=True)
class SceneSpec:
    """Two hands (left, right), one articulated object, one platform.

    Attributes:
        hands: hand configs, left first then right (one of each side); may be a single hand.
        object: the articulated object.
        platform: the platform.
        object_pos / object_quat: initial pose of the object's bottom part (wxyz).
        object_angle: initial articulation angle (rad).
        hand_qpos: initial joint positions per hand, ``hand.actuated_joints`` order; None -> wrist
            at ``default_wrist_pose(side)`` and fingers at zero (clipped to limits).
        timestep: physics step (s). ``substeps`` physics steps make one control step.
        gravity: m/s².
        gravity_compensation: fraction of the hands' weight cancelled (1.0 = all), equal on
            every backend so a PD target means the same thing everywhere.
        hand_self_collision: collide links of different collision groups of the same hand.
        seed: seed of any randomness inside the backend.
    """

    hands: tuple[HandConfig, ...]
    object: ObjectConfig
    platform: PlatformSpec = field(default_factory=PlatformSpec)
    object_pos: tuple[float, float, float] | None = None
    object_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    object_angle: float = 0.0
    hand_qpos: tuple[tuple[float, ...], ...] | None = None
    timestep: float = 1.0 / 120.0
    substeps: int = 2
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    gravity_compensation: float = 1.0
    hand_self_collision: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        sides = [h.side for h in self.hands]
        if len(set(sides)) != len(sides):
            raise ValueError(f"SceneSpec.hands: one hand per side expected, got sides {sides}")
        if self.substeps < 1 or self.timestep <= 0:
            raise ValueError(f"SceneSpec: timestep must be > 0 and substeps >= 1, got {self.timestep}, {self.substeps}")
        if self.hand_qpos is not None:
            if len(self.hand_qpos) != len(self.hands):
                raise ValueError("SceneSpec.hand_qpos: one tuple per hand expected")
            for h, q in zip(self.hands, self.hand_qpos):
                if len(q) != len(h.actuated_joints):
                    raise ValueError(
                        f"SceneSpec.hand_qpos[{h.side}]: {len(h.actuated_joints)} values expected, got {len(q)}"
                    )

    def initial_hand_qpos(self, i: int, limits: np.ndarray) -> np.ndarray:
        """Initial actuated-joint values of hand ``i``: ``hand_qpos[i]`` if given, else the default
        wrist pose and zero fingers, clipped to ``limits`` (A, 2)."""
        if self.hand_qpos is not None:
            return np.asarray(self.hand_qpos[i], dtype=np.float64)
        q = np.zeros(len(self.hands[i].actuated_joints))
        q[:6] = default_wrist_pose(self.hands[i].side)
        return np.clip(q, limits[:, 0], limits[:, 1])

    @property
    def control_dt(self) -> float:
        """Seconds per control step (``timestep * substeps``)."""
        return self.timestep * self.substeps

    @property
    def initial_object_pos(self) -> tuple[float, float, float]:
        """Object start position: given, or resting centred on the platform."""
        if self.object_pos is not None:
            return self.object_pos
        x, y = self.platform.center_xy
        return (x, y, self.platform.top_z + self.object.rest_height)


def default_wrist_pose(side: str) -> tuple[float, ...]:
    """A neutral wrist (x, y, z, roll, pitch, yaw) behind, beside and above the platform, palm
    down, fingers toward +x: clear of the objects and of the other hand (thumbs face each other)."""
    y = 0.25 if side == "left" else -0.25
    return (-0.2, y, 0.3, 0.0, 0.0, 0.0)


def make_scene(hand: str, obj: str, sides: tuple[str, ...] = ("left", "right"), **overrides: object) -> SceneSpec:
    """A :class:`SceneSpec` for built-in hand ``hand`` (both sides by default) and built-in object ``obj``."""
    from eadex import hands, objects

    hcfgs = tuple(hands.get(hand, s) for s in sides)  # type: ignore[arg-type]
    return SceneSpec(hands=hcfgs, object=objects.get(obj), **overrides)  # type: ignore[arg-type]


def scene_urdfs(spec: SceneSpec) -> list[Path]:
    """Every URDF a backend loads for ``spec``: the hands in order, then the object."""
    return [Path(p) for p in [*(h.urdf for h in spec.hands), spec.object.urdf]]


def file_key(path: str | Path) -> FileKey:
    """``path`` as :data:`FileKey` (it must exist)."""
    st = os.stat(path)
    return str(Path(path).resolve()), st.st_size, st.st_mtime_ns


def _require_urdfs(spec: SceneSpec) -> None:
    """FileNotFoundError naming the hand or object whose URDF is missing."""
    for h in spec.hands:
        if not Path(h.urdf).is_file():
            raise FileNotFoundError(f"{h.name}/{h.side}: hand URDF not found: {h.urdf}")
    if not Path(spec.object.urdf).is_file():
        raise FileNotFoundError(f"object {spec.object.name!r}: URDF not found: {spec.object.urdf}")


def load_scene_urdfs(spec: SceneSpec) -> tuple[URDFModel, ...]:
    """Every URDF of ``spec`` (:func:`scene_urdfs`) parsed and validated by
    :func:`eadex.urdf_model.load_urdf`, each against its own folder (for a backend that builds from
    the parsed models)."""
    _require_urdfs(spec)
    from eadex.urdf_model import load_urdf  # yourdfpy and trimesh: imported only to parse

    return tuple(load_urdf(p) for p in scene_urdfs(spec))


def validate_scene(spec: SceneSpec) -> list[FileKey]:
    """Validate every URDF a backend would load for ``spec`` as :func:`load_scene_urdfs` does and
    return their :data:`FileKey` s. A file whose key this process trusts (:func:`trust_validated`)
    is not parsed again."""
    _require_urdfs(spec)
    keys = []
    for path in scene_urdfs(spec):
        key = file_key(path)
        if key not in _TRUSTED:
            from eadex.urdf_model import load_urdf

            load_urdf(path)
        keys.append(key)
    return keys


def trust_validated(keys: Iterable[FileKey]) -> None:
    """Let this process build from these files without parsing them again: another process of the
    same user validated them as they are (:func:`validate_scene` returned ``keys``). A URDF changed
    since has another key and is parsed again; the mesh files it names are not checked again.
    Only :mod:`eadex.backends.subproc` workers call this, so that they need neither yourdfpy nor
    trimesh (~50 MB resident, ~0.7 s of imports)."""
    _TRUSTED.update(keys)
