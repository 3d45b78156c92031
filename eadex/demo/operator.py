"""Scripted bimanual operator for the built-in demos (paper §3.1: trajectory-guided teleoperation).

A predefined object trajectory — base fixed on the platform, lid from closed to ``open_deg``
with a smooth-step profile after an approach phase — is followed by two skeleton hands:

* the **left** hand steadies the base: palm vertical along the base's +y side, fingers hanging down
  and curled towards it, their tips ``steady_gap`` off it (the nearest point of the hand's contact
  capsules, :func:`~eadex.demo.contacts.capsules`; a few mm, so it does not drag the lid) and
  ``steady_tip_z`` above the platform;
* the **right** hand lifts the lid: palm facing the object's front, tilted 30° up and turned 20°
  about the vertical (so the wrist's X-Y-Z chain stays clear of gimbal lock), fingers hanging
  down with the distal phalanges curled under the lid's free edge (the lowest front point of the
  ``top`` mesh), rigidly attached to the lid frame so the fingertips follow the lid's arc. The
  fingertips lead the lid edge by ``lead_dist`` so that a position-controlled replay pushes the lid open
  instead of trailing it.

Everything is expressed in the object's bottom frame standing on the ground (z = 0 at the
platform top). The result is an :class:`~eadex.demo.arctic.ArcticSequence` (skeleton hand
parameters, object track), i.e. what a capture session would store.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import trimesh

from eadex.demo.arctic import ArcticSequence, ManoTrack, ObjectTrack
from eadex.demo.contacts import PHALANX_RADII, capsules, load_mesh, part_frames
from eadex.demo.skeleton import SkeletonHand
from eadex.math3d import mat_to_quat, quat_to_axis_angle
from eadex.objects.config import ObjectConfig

#: per-object operator settings of the built-in demos (the mixer's head tips over its hinge beyond
#: ~85°, so it opens less)
OPERATOR_OVERRIDES: dict[str, dict[str, float]] = {"mixer": {"open_deg": 70.0}}


@dataclass(frozen=True)
class OperatorParams:
    """Timing (s), lid profile (deg) and grasp geometry (m, deg) of the scripted demonstration."""

    fps: float = 30.0
    approach_s: float = 1.0
    settle_s: float = 0.3
    open_s: float = 3.0
    hold_s: float = 0.5
    open_deg: float = 80.0
    lead_dist: float = 0.004
    approach_dist: float = 0.06
    tilt_deg: float = 30.0
    yaw_deg: float = 20.0
    under_max: float = 0.015
    lip_press: float = -0.004
    steady_gap: float = 0.002
    steady_tip_z: float = 0.035
    lift_y: float = -0.015
    deeper: float = 0.025
    deeper_from_deg: float = 2.0
    deeper_to_deg: float = 12.0


#: Finger flexion (rad) of MCP, PIP, DIP for the lifting hook, the steadying palm and the thumb.
HOOK_FLEX = (0.3, 1.0, 0.9)
STEADY_FLEX = (0.3, 0.45, 0.3)
THUMB_POSE = (0.0, 0.0, 0.3)
_FINGER_JOINTS = {"index": (1, 2, 3), "middle": (4, 5, 6), "pinky": (7, 8, 9), "ring": (10, 11, 12)}


def finger_pose(flex: tuple[float, float, float]) -> np.ndarray:
    """45-D skeleton pose: every finger flexed by ``flex`` (about the radial axis), thumb slightly bent."""
    pose = np.zeros((15, 3))
    for joints in _FINGER_JOINTS.values():
        for j, a in zip(joints, flex):
            pose[j - 1, 2] = a
    for j, a in zip((13, 14, 15), THUMB_POSE):
        pose[j - 1, 2] = a
    return pose.reshape(45)


def lid_profile(p: OperatorParams) -> tuple[np.ndarray, np.ndarray]:
    """Time (T,) and lid angle (T,) rad: closed during approach/settle, smooth-step open, hold."""
    n = int(round((p.approach_s + p.settle_s + p.open_s + p.hold_s) * p.fps)) + 1
    t = np.arange(n) / p.fps
    u = np.clip((t - p.approach_s - p.settle_s) / p.open_s, 0.0, 1.0)
    s = u * u * (3 - 2 * u)
    return t, np.radians(p.open_deg) * s


def _local_keypoints(skel: SkeletonHand, pose: np.ndarray, left: bool) -> np.ndarray:
    """(21, 3) keypoints in the hand's own frame (rot 0, trans 0)."""
    z = torch.zeros(1, 3, dtype=torch.float64)
    kp = skel.keypoints(z, torch.as_tensor(pose)[None], z, torch.tensor([left]))
    return kp[0].numpy()


def lip_target(
    top: trimesh.Trimesh, bottom: trimesh.Trimesh, hinge_origin: np.ndarray, p: OperatorParams
) -> tuple[np.ndarray, float]:
    """Fingertip target under the lid's free edge, in the top frame, and how far under it reaches."""
    v = np.asarray(top.vertices)
    x0 = v[:, 0].min()
    front = v[v[:, 0] < x0 + 0.012]
    z_lip = front[:, 2].min()
    # free space below the lip: no bottom-part surface within 3 cm below it, near the middle of the front
    pts = np.asarray(trimesh.sample.sample_surface_even(bottom, 4000, seed=0)[0]) - hinge_origin
    under = 0.0
    for d in np.arange(0.001, p.under_max + 1e-9, 0.001):
        box = (pts[:, 0] < x0 + d + 0.008) & (np.abs(pts[:, 1]) < 0.04) & (pts[:, 2] > z_lip - 0.03)
        if box.any():
            break
        under = d
    under = max(under, 0.003)
    return np.array([x0 + under, p.lift_y, z_lip - PHALANX_RADII[2] + p.lip_press]), under


def reach_minus_y(keypoints: np.ndarray) -> float:
    """How far (m) the hand's surface (its contact capsules, :func:`~eadex.demo.contacts.capsules`)
    reaches towards -y from the origin, for (21, 3) keypoints with the wrist at the origin. For the
    steadying hand that is its curled fingertips, ~6 cm; the palm's radius alone would put the
    fingers through the box's 8 mm wall."""
    a, b, rad, _ = capsules(keypoints[None])
    return float(np.max(rad - np.minimum(a[0, :, 1], b[0, :, 1])))


def _frame(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    x = x / np.linalg.norm(x)
    y = y - x * (x @ y)
    y = y / np.linalg.norm(y)
    return np.stack([x, y, np.cross(x, y)], 1)


def scripted_sequence(
    obj: ObjectConfig, params: OperatorParams | None = None, name: str | None = None
) -> ArcticSequence:
    """The noiseless operator demonstration for built-in object ``obj`` (see module docstring)."""
    p = params or OperatorParams()
    skel = SkeletonHand()
    t, angle = lid_profile(p)
    n = len(t)
    bottom, top = load_mesh(obj.part_meshes[0]), load_mesh(obj.part_meshes[1])
    origin = np.asarray(obj.hinge_origin, np.float64)
    approach = np.clip(1.0 - t / p.approach_s, 0.0, 1.0) ** 2  # 1 -> 0 during the approach

    # right hand: hook under the lid edge, rigid in the lid frame at angle + lead
    hook = finger_pose(HOOK_FLEX)
    kp_r = _local_keypoints(skel, hook, left=False)
    tip_c = kp_r[18]  # the middle fingertip reaches furthest under the edge
    a = np.radians(p.tilt_deg)
    r_in_top = _frame(np.array([np.sin(a), 0.0, -np.cos(a)]), np.array([np.cos(a), 0.0, np.sin(a)]))
    # yaw about z keeps the palm normal off the hinge-normal plane: the X-Y-Z wrist never meets gimbal lock
    yaw = np.radians(p.yaw_deg)
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    r_in_top = rz @ r_in_top
    target, _ = lip_target(top, bottom, origin, p)
    t_in_top = target - r_in_top @ tip_c
    # once the edge has lifted, the fingers slide further under the lid (the gap below has opened)
    ramp = np.clip((np.degrees(angle) - p.deeper_from_deg) / max(p.deeper_to_deg - p.deeper_from_deg, 1e-6), 0, 1)
    slide = (p.deeper * ramp * ramp * (3 - 2 * ramp))[:, None] * np.array([1.0, 0.0, 0.0])
    lever = float(np.hypot(target[0], target[2]))
    lead = (p.lead_dist / max(lever, 0.02)) * np.clip((t - p.approach_s) / max(p.settle_s, 1e-6), 0.0, 1.0)
    fr = part_frames(np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1)), angle + lead, obj.hinge_axis, obj.hinge_origin)
    r_rw = fr.rot[:, 1] @ r_in_top
    p_rw = fr.pos[:, 1] + np.einsum("tij,tj->ti", fr.rot[:, 1], t_in_top + slide)
    back = np.array([-1.0, 0.0, 0.6]) / np.linalg.norm([-1.0, 0.0, 0.6])
    p_rw = p_rw + approach[:, None] * p.approach_dist * back

    # left hand: palm and fingers hanging down along the base's +y side, fingertips above the platform
    flat = finger_pose(STEADY_FLEX)
    kp_l = _local_keypoints(skel, flat, left=True)
    bv = np.asarray(bottom.vertices)
    r_l = _frame(np.array([0.0, 0.0, -1.0]), np.array([0.0, -1.0, 0.0]))
    y_side = max(bv[:, 1].max(), np.asarray(top.vertices)[:, 1].max())
    low = (r_l @ kp_l.T).T  # keypoints rotated, wrist at the origin
    goal = np.array(
        [bv[:, 0].mean() - low[4, 0], y_side + reach_minus_y(low) + p.steady_gap, p.steady_tip_z - low[18, 2]]
    )
    p_l = goal
    p_lw = p_l[None] + approach[:, None] * p.approach_dist * np.array([0.0, 1.0, 0.3])

    def track(rots: np.ndarray, trans: np.ndarray, pose: np.ndarray) -> ManoTrack:
        return ManoTrack(
            rot=quat_to_axis_angle(mat_to_quat(rots)),
            pose=np.tile(pose, (n, 1)),
            trans=trans,
            shape=np.zeros(10),
            fitting_err=np.zeros(n),
        )

    obj_track = ObjectTrack(arti=angle, rot=np.zeros((n, 3)), trans=np.zeros((n, 3)))
    meta = {
        "object": obj.name,
        "hand_model": "skeleton",
        "object_frames": f"eadex:{obj.name}",
        "operator": {k: getattr(p, k) for k in p.__dataclass_fields__},
    }
    return ArcticSequence(
        name=name or f"builtin_{obj.name}",
        right=track(r_rw, p_rw, hook),
        left=track(np.tile(r_l, (n, 1, 1)), p_lw, flat),
        obj=obj_track,
        fps=p.fps,
        meta=meta,
    )
