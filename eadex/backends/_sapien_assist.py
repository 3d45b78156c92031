"""Object assistance on SAPIEN (law in ``_assist``): the object's state read from PhysX in every
substep, and the wrench sent to it.

The object's root link ``bottom`` is free (``fix_root_link=False``). PhysX's root linear velocity
is the COM's; the law wants the bottom origin's. The base wrench goes in through
``add_force_torque`` on the root link (force at the COM, so the couple gets ``(origin − com) × F``
added; PhysX clears it after each step), the hinge torque through ``set_qf`` (which PhysX keeps:
it is rewritten every substep and zeroed when an env's assistance is switched off).
"""

from __future__ import annotations

import numpy as np

from eadex.backends._assist import AssistController
from eadex.backends._sapien_build import SapienEnv
from eadex.math3d import cross, quat_rotate


def object_rows(envs: list[SapienEnv]) -> np.ndarray:
    """(K, 15) float64 per env: bottom origin position 3, wxyz 4, COM linear velocity 3, angular
    velocity 3 (world), hinge angle, hinge rate."""
    vals: list[float] = []
    for env in envs:
        root = env.links["object/bottom"]
        pose = root.entity_pose
        vals += [*pose.p, *pose.q, *root.get_linear_velocity(), *root.get_angular_velocity()]
        vals += [float(env.obj.get_qpos()[0]), float(env.obj.get_qvel()[0])]
    return np.asarray(vals, dtype=np.float64).reshape(len(envs), 15)


def assist_wrench(
    ctrl: AssistController, ids: np.ndarray, rows: np.ndarray, com_local: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(K, 7) wrench of envs ``ids`` (``AssistController.wrench``) and the (K, 3) torque to add at
    their COM (the couple plus the moment of the force applied at the COM instead of the bottom
    origin); ``com_local`` (K, 3): the root link's COM in its frame."""
    pos, quat, v_com, ang = rows[:, 0:3], rows[:, 3:7], rows[:, 7:10], rows[:, 10:13]
    unit = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    r = quat_rotate(unit, com_local)  # COM − origin, world
    lin = v_com - cross(ang, r)  # v_origin = v_com − ω × (com − origin)
    w = ctrl.wrench(ids, pos, quat, lin, ang, rows[:, 13], rows[:, 14])
    return w, w[:, 3:6] + cross(-r, w[:, 0:3])


def send_assist(env: SapienEnv, force: np.ndarray, torque: np.ndarray, hinge: float) -> None:
    """Apply one env's base force (at the COM) and torque and its hinge torque for the next substep."""
    env.links["object/bottom"].add_force_torque(force.astype(np.float32), torque.astype(np.float32))
    env.obj.set_qf(np.array([hinge], dtype=np.float32))
