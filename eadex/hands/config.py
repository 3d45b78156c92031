"""Typed robot-hand configuration: the one place every backend, retargeter and reward reads.

Every hand is a folder holding a spec file (``spec.yaml``, :mod:`eadex.hands.spec`) and its two
collision-primitive URDFs; :func:`eadex.hands.spec.load_hand_spec` turns it into a
:class:`HandConfig` per side. Joint names are the URDF's (unprefixed); a scene qualifies them as
``"{side}/{name}"``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

Side = Literal["left", "right"]
SIDES: tuple[Side, Side] = ("left", "right")

#: The six virtual wrist joints every hand URDF starts with: prismatic x, y, z in the world
#: frame of the hand's base, then revolute roll (x), pitch (y), yaw (z) chained in that order,
#: so the palm orientation is R = Rx(roll) @ Ry(pitch) @ Rz(yaw).
WRIST_JOINTS: tuple[str, ...] = ("wrist_x", "wrist_y", "wrist_z", "wrist_roll", "wrist_pitch", "wrist_yaw")


@dataclass(frozen=True)
class PDGains:
    """PD gains of one joint group in physical units.

    ``kp`` in N/m (prismatic) or N·m/rad (revolute), ``kv`` in N·s/m or N·m·s/rad,
    ``force_limit`` in N or N·m.
    """

    kp: float
    kv: float
    force_limit: float


@dataclass(frozen=True)
class Mimic:
    """``q[joint] = multiplier * q[source] + offset``; ``source`` is always an actuated joint."""

    joint: str
    source: str
    multiplier: float
    offset: float = 0.0


@dataclass(frozen=True)
class RetargetAlignment:
    """Wrist alignment of the retargeter (:mod:`eadex.demo.retarget`): the grasp anchor (m) in the
    human knuckle frame that scaling keeps fixed, an extra rotation (rpy, rad) of the robot knuckle
    frame, and whether the lateral scale is the robot/human knuckle-spread ratio (else
    ``retarget_scale``, e.g. for a hand whose knuckles are much wider apart than a human's)."""

    anchor: tuple[float, float, float] = (0.05, 0.03, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lateral_from_spread: bool = True


@dataclass(frozen=True)
class HandConfig:
    """Everything about one robot hand on one side.

    Attributes:
        name: hand family (``"allegro"``, ``"inspire"``, ``"xhand"``, ``"ability"``, or a spec's name).
        side: ``"left"`` or ``"right"``.
        urdf: path of the collision-only URDF (6 wrist joints + fingers).
        finger_joints: actuated finger joints, in action order.
        mimic: passive joints coupled to an actuated one (chains already flattened).
        gains_wrist_trans / gains_wrist_rot / gains_fingers: PD gains by group.
        palm_link: the link the wrist joints end in (the hand's root body).
        fingertip_links: one per finger, ordered thumb, index, middle, ring, pinky (those present).
        keypoint_links: links whose origins are the robot keypoints used by imitation rewards.
        keypoint_mano: MANO 21-joint index matched by each keypoint link (same length).
        collision_groups: link -> group (``"palm"``, ``"thumb"``, ``"index"``, ...); links of one
            group do not collide with each other, nor with the palm group.
        retarget_scale: robot/human length ratio for wrist->fingertip vectors.
        mano_to_palm: fixed transform (xyz m, wxyz) of the robot palm frame expressed in the
            MANO wrist frame: T_world_palm = T_world_manowrist @ mano_to_palm.
        retarget_alignment: the retargeter's wrist alignment (:class:`RetargetAlignment`).
    """

    name: str
    side: Side
    urdf: Path
    finger_joints: tuple[str, ...]
    mimic: tuple[Mimic, ...]
    gains_wrist_trans: PDGains
    gains_wrist_rot: PDGains
    gains_fingers: PDGains
    palm_link: str
    fingertip_links: tuple[str, ...]
    keypoint_links: tuple[str, ...]
    keypoint_mano: tuple[int, ...]
    collision_groups: dict[str, str] = field(hash=False)
    retarget_scale: float = 1.0
    mano_to_palm: tuple[tuple[float, float, float], tuple[float, float, float, float]] = (
        (0.0, 0.0, 0.0),
        (1.0, 0.0, 0.0, 0.0),
    )
    retarget_alignment: RetargetAlignment = RetargetAlignment()

    @property
    def wrist_joints(self) -> tuple[str, ...]:
        """The six virtual wrist joints (see :data:`WRIST_JOINTS`)."""
        return WRIST_JOINTS

    @property
    def actuated_joints(self) -> tuple[str, ...]:
        """Wrist then finger joints: the order of PD targets and of reference commands."""
        return WRIST_JOINTS + self.finger_joints

    @property
    def mimic_joints(self) -> tuple[str, ...]:
        """Names of the passive (mimic) joints, in table order."""
        return tuple(m.joint for m in self.mimic)

    @property
    def all_joints(self) -> tuple[str, ...]:
        """Actuated joints then mimic joints: the order of ``SimState.hand_qpos`` per hand."""
        return self.actuated_joints + self.mimic_joints

    def gains_of(self, joint: str) -> PDGains:
        """PD gains of an actuated joint by its group."""
        if joint in WRIST_JOINTS[:3]:
            return self.gains_wrist_trans
        if joint in WRIST_JOINTS[3:]:
            return self.gains_wrist_rot
        if joint in self.finger_joints:
            return self.gains_fingers
        raise KeyError(f"{self.name}/{self.side}: {joint!r} is not an actuated joint; known: {self.actuated_joints}")

    def qualify(self, name: str) -> str:
        """Scene-unique name of a joint or link: ``"{side}/{name}"``."""
        return f"{self.side}/{name}"
