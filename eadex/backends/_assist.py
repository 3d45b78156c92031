"""Object assistance shared by the backends: DexMachina's virtual object controller as a bounded
PD wrench, computed in numpy from the object's state, batched over envs.

DexMachina (``MandiZhao/dexmachina`` @ 8fb84deab7cd2578ee040faeb8e0072d33ecc9f3,
``dexmachina/envs/object.py``: ``set_joint_gains``, ``step``) position-controls all 7 DoFs of an
"actuated" object (Genesis free joint + hinge) with one ``kp``, ``kv`` and force range towards
the demo state of the next frame: per DoF ``u = clip(kp (q* - q) - kv q', ±force_range)``, and
Genesis integrates ``kv`` implicitly (``implicitfast``: ``(M + dt kv) q'' = u + other forces``).
The same law here, in the coordinates of the protocol's state:

* DoFs: the ``bottom`` frame origin's world position (e = target - position), the base
  orientation (e = rotation vector of ``q* ⊗ q⁻¹``, world frame; Genesis differences its free
  joint's Euler angles, equal to first order), the hinge angle. Velocities: the origin's linear
  velocity, the world angular velocity, the hinge rate (a target velocity of zero, as in
  DexMachina).
* Implicit ``kv``: the generalised force applied is ``Q = M (M + dt Kv)⁻¹ u``, the force that
  gives the acceleration ``(M + dt Kv)⁻¹ u`` Genesis would; ``M`` is the object's own 7 × 7 mass
  matrix in these coordinates, from the URDF inertials (what every backend loads) at the current
  orientation and hinge angle. An explicit ``kp e - kv v`` would be unstable: the box's
  rotational inertia (~1e-3 kg m²) against kv = 10 N·m·s/rad at dt = 1/120 s gives
  dt·kv/I ≈ 75 (explicit damping needs < 2). Per scalar DoF the discrete loop is stable iff
  ``dt² kp < 4 M + 2 dt kv`` (kp < 2400 for DexMachina's kv = 10 on a light lid).
* ``Q`` is clipped again to ``±limit`` per DoF, so the applied wrench is bounded by the limits
  in every case. ``Q`` = (force at the ``bottom`` origin, world; couple, world; hinge torque).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from eadex.backends.base import ASSIST_DOFS, AssistGains, check_array, resolve_env_ids
from eadex.math3d import cross, quat_conj, quat_mul, quat_normalize
from eadex.scene import SceneSpec

_NDOF = len(ASSIST_DOFS)


def _skew(v: np.ndarray) -> np.ndarray:
    """(K, 3, 3) cross-product matrices of (K, 3) vectors."""
    z = np.zeros(v.shape[0])
    x, y, w = v[:, 0], v[:, 1], v[:, 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)], -2)


def _quat_mat(q: np.ndarray) -> np.ndarray:
    """(K, 3, 3) rotation matrices of (K, 4) wxyz quaternions, normalised here (NaN in, NaN out)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def rotation_error(target: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """(K, 3) world rotation vector taking ``quat`` to ``target`` (wxyz), shortest way (|·| <= π)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        q = quat_mul(target, quat_conj(quat / np.linalg.norm(quat, axis=1, keepdims=True)))
    q = np.where(q[:, :1] < 0, -q, q)
    s = np.linalg.norm(q[:, 1:], axis=1)
    ang = 2.0 * np.arctan2(s, q[:, 0])
    scale = np.where(s > 1e-12, ang / np.maximum(s, 1e-300), 2.0)
    return q[:, 1:] * scale[:, None]


class ObjectInertia:
    """Rigid-body data of the two-part object from its URDF (masses, COMs and inertias in the part
    frames; the hinge's origin and axis), and its 7 × 7 mass matrix in the assistance coordinates."""

    def __init__(self, spec: SceneSpec) -> None:
        from eadex.urdf_model import load_urdf

        model = load_urdf(spec.object.urdf)
        links, joints = model.links, model.joints
        self.mass = np.zeros(2)
        self.com = np.zeros((2, 3))
        self.inertia = np.zeros((2, 3, 3))
        for k, part in enumerate(("bottom", "top")):
            ine = links[part].inertial
            if ine is None or ine.mass is None:
                raise ValueError(f"{spec.object.urdf}: link {part!r} has no <inertial> mass")
            origin = np.eye(4) if ine.origin is None else np.asarray(ine.origin, dtype=np.float64)
            rot = origin[:3, :3]
            inertia = np.zeros((3, 3)) if ine.inertia is None else np.asarray(ine.inertia, dtype=np.float64)
            self.mass[k] = float(ine.mass)
            self.com[k] = origin[:3, 3]
            self.inertia[k] = rot @ inertia @ rot.T
        j = joints[spec.object.joint]
        origin = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=np.float64)
        self.joint_rot = origin[:3, :3]
        self.joint_pos = origin[:3, 3]
        axis = np.asarray(j.axis, dtype=np.float64)
        self.axis = axis / np.linalg.norm(axis)

    def mass_matrix(self, quat: np.ndarray, angle: np.ndarray) -> np.ndarray:
        """(K, 7, 7) kinetic-energy matrix for velocities (bottom origin's linear velocity, world
        angular velocity, hinge rate) at base orientations ``quat`` (K, 4) and hinge ``angle`` (K,)."""
        k = quat.shape[0]
        rb = _quat_mat(quat)
        rj = rb @ self.joint_rot
        half = 0.5 * np.asarray(angle, dtype=np.float64).reshape(-1, 1)
        hinge = _quat_mat(np.concatenate([np.cos(half), np.sin(half) * self.axis[None]], axis=1))
        rt = rj @ hinge
        eye = np.broadcast_to(np.eye(3), (k, 3, 3))
        out = np.zeros((k, _NDOF, _NDOF))
        p_h = rb @ self.joint_pos
        a_w = rj @ self.axis
        for part, rot in ((0, rb), (1, rt)):
            r = rot @ self.com[part] + (p_h if part == 1 else 0.0)  # COM relative to the origin
            jl = np.zeros((k, 3, _NDOF))
            ja = np.zeros((k, 3, _NDOF))
            jl[:, :, 0:3] = eye
            jl[:, :, 3:6] = -_skew(r)
            ja[:, :, 3:6] = eye
            if part == 1:
                jl[:, :, 6] = cross(a_w, r - p_h)
                ja[:, :, 6] = a_w
            iw = rot @ self.inertia[part] @ np.swapaxes(rot, 1, 2)
            out += self.mass[part] * np.swapaxes(jl, 1, 2) @ jl + np.swapaxes(ja, 1, 2) @ iw @ ja
        return out


def checked_target(
    pos: np.ndarray, quat: np.ndarray, angle: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An assistance target of ``k`` envs as float64 arrays (``SimBackend.set_object_assist_target``):
    base position (k, 3), unit wxyz quaternion (k, 4), angle (k,), all finite; else ValueError."""
    p = check_array("assist target pos", pos, (k, 3), finite=True)
    q = check_array("assist target quat", quat, (k, 4), finite=True)
    a = check_array("assist target angle", angle, (k,), finite=True)
    if k and np.any(np.abs(np.linalg.norm(q, axis=1) - 1.0) > 1e-3):
        raise ValueError("assist target quat: unit quaternions (wxyz) expected")
    return p, q, a


def check_gains(gains: AssistGains, k: int) -> None:
    """TypeError unless ``gains`` is an :class:`AssistGains`, ValueError unless it has ``k`` rows."""
    if not isinstance(gains, AssistGains):
        raise TypeError(f"gains must be an AssistGains, got {type(gains).__name__}")
    if gains.num_envs != k:
        raise ValueError(f"gains: {gains.num_envs} rows for {k} envs")


class AssistController:
    """Targets, gains and the wrench of the object assistance of ``num_envs`` envs (module doc).

    ``active`` (N,) marks the envs with non-zero gains; backends apply :meth:`wrench` to those only.
    """

    def __init__(self, spec: SceneSpec, num_envs: int) -> None:
        n = int(num_envs)
        self.num_envs = n
        self.dt = float(spec.timestep)
        self._spec = spec
        self.gains = AssistGains.zeros(n)
        self.active = np.zeros(n, dtype=bool)
        self.target_pos = np.tile(np.asarray(spec.initial_object_pos, dtype=np.float64), (n, 1))
        self.target_quat = np.tile(quat_normalize(np.asarray(spec.object_quat, dtype=np.float64)), (n, 1))
        self.target_angle = np.full(n, float(spec.object_angle))

    @cached_property
    def inertia(self) -> ObjectInertia:
        """The object's rigid-body data, read from its URDF when assistance first acts: a run
        without assistance parses nothing (a backend worker then needs no URDF parser)."""
        return ObjectInertia(self._spec)

    def set_target(self, pos: np.ndarray, quat: np.ndarray, angle: np.ndarray, env_ids: np.ndarray | None) -> None:
        """Validate and store targets (see ``SimBackend.set_object_assist_target``)."""
        ids = resolve_env_ids(env_ids, self.num_envs)
        p, q, a = checked_target(pos, quat, angle, len(ids))
        self.target_pos[ids] = p
        self.target_quat[ids] = quat_normalize(q)
        self.target_angle[ids] = a

    def set_gains(self, gains: AssistGains, env_ids: np.ndarray | None) -> np.ndarray:
        """Store gains (see ``SimBackend.set_object_assist_gains``); returns the env ids whose
        assistance was switched off by this call (a backend may have to clear a held force)."""
        ids = resolve_env_ids(env_ids, self.num_envs)
        check_gains(gains, len(ids))
        was = self.active[ids].copy()
        self.gains.put(ids, gains)
        self.active[ids] = gains.active()
        return ids[was & ~self.active[ids]]

    def wrench(
        self,
        ids: np.ndarray,
        pos: np.ndarray,
        quat: np.ndarray,
        linvel: np.ndarray,
        angvel: np.ndarray,
        angle: np.ndarray,
        angle_vel: np.ndarray,
    ) -> np.ndarray:
        """(K, 7) generalised force for envs ``ids`` at their current object state (bottom origin
        position (K, 3), wxyz (K, 4), origin linear velocity (K, 3), world angular velocity (K, 3),
        hinge angle and rate (K,)): columns 0-2 a world force at the bottom origin (N), 3-5 a world
        couple (N·m), 6 the hinge torque (N·m). Zero for inactive envs; non-finite states give 0."""
        ids = np.asarray(ids, dtype=np.int64)
        kp, kv, lim = self.gains.kp[ids], self.gains.kv[ids], self.gains.limit[ids]
        e = np.concatenate(
            [
                self.target_pos[ids] - pos,
                rotation_error(self.target_quat[ids], quat),
                (self.target_angle[ids] - angle)[:, None],
            ],
            axis=1,
        )
        v = np.concatenate([linvel, angvel, np.asarray(angle_vel).reshape(-1, 1)], axis=1)
        with np.errstate(invalid="ignore", over="ignore"):
            u = np.clip(kp * e - kv * v, -lim, lim)
            m = self.inertia.mass_matrix(quat, angle)
            a = m + self.dt * kv[:, :, None] * np.eye(_NDOF)[None]
            ok = np.all(np.isfinite(u), axis=1) & np.all(np.isfinite(a), axis=(1, 2))
            q = np.zeros_like(u)
            if ok.any():
                acc = np.linalg.solve(a[ok], u[ok][:, :, None])
                q[ok] = np.clip((m[ok] @ acc)[:, :, 0], -lim[ok], lim[ok])
        q[~self.active[ids]] = 0.0
        return q


class AssistMixin:
    """The protocol's two object-assistance methods for a backend that holds an
    :class:`AssistController` as ``self._assist`` and a ``_check_open()``
    (:class:`~eadex.backends._lifecycle.Lifecycle`); a backend whose engine keeps applied forces
    overrides :meth:`_release_assist` to clear them for envs whose assistance was switched off."""

    _assist: AssistController

    def _check_open(self) -> None:  # pragma: no cover - Lifecycle's, ahead in every backend's MRO
        raise NotImplementedError

    def set_object_assist_target(
        self, pos: np.ndarray, quat: np.ndarray, angle: np.ndarray, env_ids: np.ndarray | None = None
    ) -> None:
        """Object-assistance target (see the protocol): bottom pose (k, 3), wxyz (k, 4), angle (k,)."""
        self._check_open()
        self._assist.set_target(pos, quat, angle, env_ids)

    def set_object_assist_gains(self, gains: AssistGains, env_ids: np.ndarray | None = None) -> None:
        """Object-assistance gains (see the protocol and ``AssistGains``)."""
        self._check_open()
        off = self._assist.set_gains(gains, env_ids)
        if len(off):
            self._release_assist(np.asarray(off, dtype=np.int64))

    def _release_assist(self, env_ids: np.ndarray) -> None:
        """Clear what the engine keeps of the assistance wrench of ``env_ids`` (default: nothing)."""
