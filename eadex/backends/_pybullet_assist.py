"""Object assistance on PyBullet (law in ``_assist``): the wrench from the cached object rows and
how it is sent to a client.

The object's base is free (``loadURDF(useFixedBase=False)``); PyBullet's base state is that of
the base link's COM frame, converted here to the ``bottom`` origin the law works with. Per
physics step: ``applyExternalForce`` at the bottom origin and ``applyExternalTorque``, both in
``WORLD_FRAME``, and ``TORQUE_CONTROL`` on the hinge (its velocity motor is disabled with
``force=0``). PyBullet clears all three after each ``stepSimulation``, so nothing is held over.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from eadex.backends._assist import AssistController
from eadex.backends._pybullet_build import Frames
from eadex.math3d import cross


def assist_wrench(
    ctrl: AssistController, ids: np.ndarray, rows: np.ndarray, base: Frames
) -> tuple[np.ndarray, np.ndarray]:
    """(K, 7) wrench (``AssistController.wrench``) and (K, 3) bottom origins of envs ``ids`` from
    their object rows (K, 15): COM position 3, wxyz 4, COM linear velocity 3, angular velocity 3,
    hinge angle, hinge rate."""
    cp, cq, cl, ca = rows[:, 0:3], rows[:, 3:7], rows[:, 7:10], rows[:, 10:13]
    pos, quat = base.link_from_com(cp[:, None], cq[:, None])
    pos, quat = pos[:, 0], quat[:, 0]
    lin = cl + cross(ca, pos - cp)  # v_origin = v_com + ω × (origin − com)
    return ctrl.wrench(ids, pos, quat, lin, ca, rows[:, 13], rows[:, 14]), pos


def send_assist(c: int, obj: int, hinge: int, wrench: list[float], origin: list[float]) -> None:
    """Apply one env's wrench (7,) in client ``c`` for its next ``stepSimulation``."""
    p.applyExternalForce(obj, -1, wrench[0:3], origin, p.WORLD_FRAME, physicsClientId=c)
    p.applyExternalTorque(obj, -1, wrench[3:6], p.WORLD_FRAME, physicsClientId=c)
    p.setJointMotorControl2(obj, hinge, p.TORQUE_CONTROL, force=wrench[6], physicsClientId=c)
