"""The ``SimBackend`` protocol: what every simulator implements, batched over ``num_envs``.

All arrays are ``numpy.ndarray`` of float64 with leading dimension ``num_envs``; the env's
per-step calls reach them as torch tensors on the backend's device through
:mod:`eadex.backends.device_view` (zero-copy on the host; a device-resident backend implements
its ``TensorBackend`` methods). Units SI, quaternions wxyz, world z-up. Names are scene-qualified:
hand joints and links ``"{side}/{name}"``, object parts ``"object/bottom"``, ``"object/top"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Protocol, runtime_checkable

import numpy as np

from eadex.scene import SceneSpec

#: Divergence thresholds every backend's ``step`` mask uses (:func:`exploded`): a velocity entry
#: above MAX_QVEL (m/s or rad/s) or a position-like entry above MAX_QPOS (m, rad or quaternion
#: component) in absolute value means the simulation blew up. The scene spans about a metre and
#: joints stay within their limits (a few rad), so 100 is far from any valid state.
MAX_QVEL = 1.0e3
MAX_QPOS = 100.0
#: Columns of :attr:`ContactReport.force`: what a body is touched by.
CONTACT_TARGETS: tuple[str, ...] = ("object/bottom", "object/top", "platform", "hand")
#: Columns of :class:`AssistGains`: the object's 7 DoFs (base translation along world x, y, z;
#: base rotation about world x, y, z; the articulation).
ASSIST_DOFS: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz", "angle")


def exploded(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N,) bool: rows of position-like entries ``q`` (N, a) and velocities ``v`` (N, b) that hold a
    non-finite value or exceed :data:`MAX_QPOS` / :data:`MAX_QVEL` (the divergence rule of every
    backend)."""
    with np.errstate(invalid="ignore"):
        # max() propagates NaN and a NaN comparison is False: non-finite rows fail too
        ok = (np.abs(v).max(axis=1, initial=0.0) <= MAX_QVEL) & (np.abs(q).max(axis=1, initial=0.0) <= MAX_QPOS)
    return ~ok


@dataclass
class SimState:
    """Full simulator state of ``num_envs`` environments (a round trip through ``set_state`` is exact).

    Attributes:
        hand_qpos, hand_qvel: (N, J) every hand joint in ``backend.hand_joint_names`` order
            (per hand: actuated then mimic joints; hands left then right). rad or m, and per s.
        object_pos: (N, 3) world position of the object's bottom part.
        object_quat: (N, 4) world orientation, wxyz, unit norm.
        object_linvel: (N, 3) world linear velocity of the bottom part's frame origin (m/s).
        object_angvel: (N, 3) world angular velocity (rad/s).
        object_angle: (N,) articulation (hinge) angle (rad).
        object_angle_vel: (N,) hinge velocity (rad/s).
    """

    hand_qpos: np.ndarray
    hand_qvel: np.ndarray
    object_pos: np.ndarray
    object_quat: np.ndarray
    object_linvel: np.ndarray
    object_angvel: np.ndarray
    object_angle: np.ndarray
    object_angle_vel: np.ndarray

    def copy(self) -> SimState:
        """Deep copy."""
        return SimState(**{f.name: np.array(getattr(self, f.name), copy=True) for f in fields(self)})

    def select(self, env_ids: np.ndarray) -> SimState:
        """The sub-batch ``env_ids``."""
        return SimState(**{f.name: np.array(getattr(self, f.name)[env_ids]) for f in fields(self)})

    @property
    def num_envs(self) -> int:
        """Batch size."""
        return int(self.hand_qpos.shape[0])


@dataclass
class ContactReport:
    """Contacts of ``num_envs`` environments, summed per (body, target).

    Attributes:
        bodies: row names: every hand collision link (``"{side}/{link}"``), then
            ``"object/bottom"``, ``"object/top"``.
        targets: column names, :data:`CONTACT_TARGETS` (``"hand"`` = any link of a hand other
            than the body itself).
        force: (N, B, T, 3) summed normal force acting ON the body FROM the target, world frame (N).
        position: (N, B, T, 3) force-magnitude-weighted mean contact point, world frame (m);
            zeros where there is no contact.
    """

    bodies: tuple[str, ...]
    targets: tuple[str, ...]
    force: np.ndarray
    position: np.ndarray

    def body_index(self, name: str) -> int:
        """Row index of a body; KeyError naming the known bodies."""
        try:
            return self.bodies.index(name)
        except ValueError:
            raise KeyError(f"no contact body {name!r}; known: {self.bodies}") from None

    def target_index(self, name: str) -> int:
        """Column index of a target."""
        try:
            return self.targets.index(name)
        except ValueError:
            raise KeyError(f"no contact target {name!r}; known: {self.targets}") from None


@dataclass
class AssistGains:
    """Gains of the object assistance (a virtual PD controller on the object), per env and DoF.

    Columns are :data:`ASSIST_DOFS`. Per DoF the generalised force is DexMachina's PD
    ``u = clip(kp e - kv v, ±limit)`` (e: target minus current; v: velocity), with ``kv`` acting
    implicitly (see ``eadex/backends/_assist.py``). Units: translation kp N/m, kv N·s/m, limit N;
    rotation and articulation kp N·m/rad, kv N·m·s/rad, limit N·m. All entries finite and >= 0;
    a row of zeros leaves that env's object untouched.

    Attributes:
        kp, kv, limit: (N, 7).
    """

    kp: np.ndarray
    kv: np.ndarray
    limit: np.ndarray

    def __post_init__(self) -> None:
        shape = np.shape(self.kp)
        for name in ("kp", "kv", "limit"):
            a = np.array(getattr(self, name), dtype=np.float64)
            if a.ndim != 2 or a.shape[1] != len(ASSIST_DOFS) or a.shape != shape:
                raise ValueError(f"AssistGains.{name}: expected shape (N, {len(ASSIST_DOFS)}) like kp, got {a.shape}")
            if not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ValueError(f"AssistGains.{name}: entries must be finite and >= 0")
            setattr(self, name, a)

    @classmethod
    def constant(cls, num_envs: int, kp: float, kv: float, limit: float) -> AssistGains:
        """The same gains on every DoF of every env (DexMachina sets one kp, kv, force range on all 7)."""
        one = np.ones((int(num_envs), len(ASSIST_DOFS)))
        return cls(kp * one, kv * one, limit * one)

    @classmethod
    def zeros(cls, num_envs: int) -> AssistGains:
        """No assistance."""
        return cls.constant(num_envs, 0.0, 0.0, 0.0)

    @property
    def num_envs(self) -> int:
        """Batch size."""
        return int(self.kp.shape[0])

    def scaled(self, scale: float | np.ndarray) -> AssistGains:
        """kp, kv and limit multiplied by ``scale`` (a scalar or (N,) per env, >= 0)."""
        s = np.asarray(scale, dtype=np.float64)
        s = s.reshape(-1, 1) if s.ndim == 1 else s
        return AssistGains(self.kp * s, self.kv * s, self.limit * s)

    def select(self, env_ids: np.ndarray) -> AssistGains:
        """The sub-batch ``env_ids``."""
        return AssistGains(self.kp[env_ids], self.kv[env_ids], self.limit[env_ids])

    def put(self, env_ids: np.ndarray, gains: AssistGains) -> None:
        """Write ``gains`` (one row per entry of ``env_ids``) into rows ``env_ids``, in place."""
        self.kp[env_ids], self.kv[env_ids], self.limit[env_ids] = gains.kp, gains.kv, gains.limit

    def active(self) -> np.ndarray:
        """(N,) bool: whether the env gets any assistance (some DoF with a gain and a limit > 0)."""
        return np.any(((self.kp > 0) | (self.kv > 0)) & (self.limit > 0), axis=1)


@runtime_checkable
class SimBackend(Protocol):
    """A batched physics simulator for one :class:`~eadex.scene.SceneSpec`.

    Construction: ``cls(spec, num_envs)``; build state = the spec's initial state in every env.
    """

    spec: SceneSpec
    num_envs: int
    #: every hand joint (actuated then mimic per hand), qualified, in state order
    hand_joint_names: tuple[str, ...]
    #: the actuated joints, qualified, in ``set_joint_targets`` order (per hand: wrist then fingers)
    actuated_joint_names: tuple[str, ...]
    #: (A, 2) lower/upper limits of the actuated joints
    actuated_limits: np.ndarray
    #: hand collision links, qualified (the ``ContactReport.bodies`` hand rows)
    hand_link_names: tuple[str, ...]

    def get_state(self) -> SimState:
        """Current state of every env (copies)."""
        ...

    def set_state(self, state: SimState, env_ids: np.ndarray | None = None) -> None:
        """Write ``state`` (batch of ``len(env_ids)``, or all envs) and recompute derived quantities.

        The written envs' solver history (warm starts, contact caches) is cleared, so what follows
        depends on the state written and the actions only: a run resumed from a checkpoint steps
        as the run that wrote it (``Trainer.save`` writes its state back for that reason). So
        ``set_state(get_state())`` is not a no-op for a rollout in progress; ``get_state`` after
        ``set_state`` returns the written numbers exactly (:class:`SimState`). A non-finite value,
        or an object quaternion farther than the backend's ``STATE_QUAT_TOL`` from unit norm, is a
        ``ValueError`` naming the field, and nothing is written."""
        ...

    def set_joint_targets(self, targets: np.ndarray, env_ids: np.ndarray | None = None) -> None:
        """PD position targets (N, A) for the actuated joints; mimic joints follow their sources."""
        ...

    def step(self) -> np.ndarray:
        """Advance one control step (``spec.substeps`` physics steps); return (N,) bool: env diverged
        (NaN/inf or exploding state). A diverged env keeps its garbage until ``set_state``."""
        ...

    def link_poses(self, names: tuple[str, ...] | list[str]) -> tuple[np.ndarray, np.ndarray]:
        """World poses of named links (hand links or ``object/bottom|top``): positions (N, K, 3), wxyz (N, K, 4)."""
        ...

    def contacts(self, targets: Sequence[str] | None = None) -> ContactReport:
        """Contact forces (see :class:`ContactReport`) as the engine solved them in the last physics
        substep of :meth:`step` (at that substep's start state, as PyBullet's getContactPoints and
        PhysX report them). After :meth:`set_state` and before the next step, MuJoCo (a forward
        pass) reports those of the state written; PyBullet and SAPIEN have solved no forces there
        and report zeros (the env reads contacts after steps only). ``targets``
        (names from :data:`CONTACT_TARGETS`, None = all): only those columns are filled, the others
        are zero — a backend may skip the contacts no such column needs (the env's reward reads
        the object parts only)."""
        ...

    def set_object_assist_target(
        self, pos: np.ndarray, quat: np.ndarray, angle: np.ndarray, env_ids: np.ndarray | None = None
    ) -> None:
        """Target of the object assistance for ``env_ids`` (all by default): base position (k, 3) m
        and orientation (k, 4) wxyz of the ``bottom`` frame in the world, articulation angle (k,)
        rad. Kept until changed (also across ``set_state``); initially the spec's object pose."""
        ...

    def set_object_assist_gains(self, gains: AssistGains, env_ids: np.ndarray | None = None) -> None:
        """Object-assistance gains (``gains.num_envs == len(env_ids)``; all envs by default),
        initially zero. In every physics substep of :meth:`step`, each env with non-zero gains
        gets the bounded PD wrench of ``eadex/backends/_assist.py`` computed from its current
        object state and target: a force and a couple on the object's base (world frame) and a
        torque on its hinge. Envs with zero gains are exactly as without assistance. Kept across
        ``set_state``."""
        ...

    def seed(self, seed: int) -> None:
        """Reseed the backend's own random generator (used by nothing physical unless documented)."""
        ...

    def close(self) -> None:
        """Release simulator resources; further calls are errors."""
        ...


PROTOCOL_MEMBERS: tuple[str, ...] = (
    "spec",
    "num_envs",
    "hand_joint_names",
    "actuated_joint_names",
    "actuated_limits",
    "hand_link_names",
    "get_state",
    "set_state",
    "set_joint_targets",
    "step",
    "link_poses",
    "contacts",
    "set_object_assist_target",
    "set_object_assist_gains",
    "seed",
    "close",
)


def target_columns(targets: Sequence[str] | None) -> frozenset[int]:
    """Column indices of ``targets`` (names from :data:`CONTACT_TARGETS`; None = every column);
    KeyError naming the known targets for an unknown one."""
    if targets is None:
        return frozenset(range(len(CONTACT_TARGETS)))
    unknown = [t for t in targets if t not in CONTACT_TARGETS]
    if unknown:
        raise KeyError(f"unknown contact targets {unknown}; known: {CONTACT_TARGETS}")
    return frozenset(CONTACT_TARGETS.index(t) for t in targets)


def resolve_env_ids(env_ids: np.ndarray | None, num_envs: int) -> np.ndarray:
    """Integer env indices from None (all), a bool mask (num_envs,) or indices (any order, each env
    at most once: a repeated env would leave which row it got to the backend); clear errors otherwise."""
    if env_ids is None:
        return np.arange(num_envs)
    ids = np.asarray(env_ids).reshape(-1)
    if ids.dtype == bool:
        if ids.shape != (num_envs,):
            raise ValueError(f"env_ids mask: expected shape ({num_envs},), got {ids.shape}")
        return np.nonzero(ids)[0]
    if ids.size == 0:
        return ids.astype(np.int64)
    if not np.issubdtype(ids.dtype, np.integer):
        raise TypeError(f"env_ids must be integer indices or a bool mask, got dtype {ids.dtype}")
    if ids.min() < 0 or ids.max() >= num_envs:
        raise IndexError(f"env_ids out of range [0, {num_envs}): {ids}")
    if len(ids) > 1 and len(np.unique(ids)) != len(ids):
        raise ValueError(f"env_ids name an env more than once: {ids.tolist()}")
    return ids


def check_array(name: str, arr: np.ndarray, shape: tuple[int, ...], finite: bool = False) -> np.ndarray:
    """``arr`` as float64 with exactly ``shape`` (and finite if asked), else ValueError naming ``name``."""
    a = np.asarray(arr, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    if finite and not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: non-finite values")
    return a


def checked_state(state: SimState, k: int, j: int, finite: bool = False, quat_tol: float | None = None) -> SimState:
    """``state`` validated for ``k`` envs and ``j`` hand joints (float64 arrays; errors name the field);
    with ``quat_tol``, object quaternions must have unit norm within it."""
    shapes = {
        "hand_qpos": (k, j),
        "hand_qvel": (k, j),
        "object_pos": (k, 3),
        "object_quat": (k, 4),
        "object_linvel": (k, 3),
        "object_angvel": (k, 3),
        "object_angle": (k,),
        "object_angle_vel": (k,),
    }
    out = SimState(**{n: check_array(f"state.{n}", getattr(state, n), s, finite) for n, s in shapes.items()})
    if quat_tol is not None and k and np.any(np.abs(np.linalg.norm(out.object_quat, axis=-1) - 1.0) > quat_tol):
        raise ValueError("state.object_quat: unit quaternions (wxyz) expected")
    return out
