"""Allegro Hand (Wonik), left and right: 16 actuated joints, 4 per finger (3 fingers + thumb).

Facts (joint origins, axes, limits, link masses, collision boxes) are transcribed from the vendor
URDFs (BSD, dex-urdf layout) into the constants below; the runtime never reads the vendor files.

Frames: the palm link is the vendor ``base_link`` (origin on the knuckle line, fingers along
+z, palm facing +x). ``palm_mount`` rotates it by rpy (0, π/2, 0), so at zero wrist joints the
fingers point along world +x and the palm faces −z, on both sides (right thumb at +y, left at −y).

Fingers: the right hand has the index chain ``joint_0..3`` on +y, middle ``4..7``, ring
``8..11`` on −y, thumb ``12..15`` on +y. The vendor left hand mirrors only the thumb (to −y), so
there the chain next to the thumb, ``8..11``, is the index and ``0..3`` the ring finger.

Fixes to vendor values: most vendor inertia tensors are not physical (their principal moments
violate the triangle inequality, e.g. ``link_1.0``), and ``link_4.0``/``link_8.0`` carry 5 g
with a 10 cm radius of gyration. Every finger link therefore keeps its vendor mass but gets the
inertia of a solid box the size of its collision box (COM at the box centre); fingertips get a
solid sphere (vendor mass, r = 12 mm) in place of the vendor tip mesh. The palm's inertial is
the vendor's. The vendor's virtual ``wrist`` marker (9.5 cm below the knuckles) is kept, as the
keypoint matched to the MANO wrist.
"""

from __future__ import annotations

import math

from eadex.hands import register
from eadex.hands.config import HandConfig, PDGains, Side
from eadex.hands.urdfgen import (
    Box,
    Collision,
    Inertial,
    Joint,
    JointRow,
    Link,
    Origin,
    RobotDesc,
    Vec3,
    box_inertial,
    collision_groups,
    fingertip_link,
    joints_from_rows,
    urdf_path,
    with_wrist,
)

NAME = "allegro"
PALM = "base_link"
GAINS_FINGERS = PDGains(30.0, 2.0, 100.0)
GAINS_WRIST_ROT = PDGains(60.0, 5.0, 100.0)
GAINS_WRIST_TRANS = PDGains(350.0, 20.0, 100.0)
RETARGET_SCALE = 1.6
MOUNT_RPY: Vec3 = (0.0, math.pi / 2, 0.0)
TIP_RADIUS = 0.012
VELOCITY = 3.14

# Palm: vendor mass/inertia and collision boxes (size, centre); the two lower boxes flip y on the left.
_PALM_MASS, _PALM_INERTIA = 0.4154, 1e-4
_PALM_BOXES: tuple[tuple[Vec3, Vec3], ...] = (
    ((0.0414, 0.112, 0.0448), (-0.009, 0.0, -0.023)),
    ((0.0414, 0.0538, 0.0428), (-0.009, -0.0253, -0.0667)),
    ((0.0414, 0.072, 0.013), (-0.0093, -0.00557, -0.08874)),
)
_WRIST_MARKER_Z = -0.095  # vendor palm_joint (−0.065) + wrist_joint (−0.03), both fixed

# One finger chain: per joint (axis, lower, upper, offset of the next joint along z, collision box).
_FINGER: tuple[tuple[Vec3, float, float, float, Vec3], ...] = (
    ((0, 0, 1), -0.47, 0.47, 0.0164, (0.0196, 0.0275, 0.0164)),
    ((0, 1, 0), -0.196, 1.61, 0.054, (0.0196, 0.0275, 0.054)),
    ((0, 1, 0), -0.174, 1.709, 0.0384, (0.0196, 0.0275, 0.0384)),
    ((0, 1, 0), -0.227, 1.618, 0.0387, (0.0196, 0.0269, 0.022)),
)
_BOX_Z = (0.0082, 0.027, 0.0192, 0.0047)  # collision-box centres along z, per finger link
# Finger base joints (first joint index, origin xyz, rpy); identical on both sides.
_FINGER_BASES: tuple[tuple[int, Vec3, Vec3], ...] = (
    (0, (0.0, 0.0435, -0.001542), (-0.08726646255, 0.0, 0.0)),
    (4, (0.0, 0.0, 0.0007), (0.0, 0.0, 0.0)),
    (8, (0.0, -0.0435, -0.001542), (0.08726646255, 0.0, 0.0)),
)
# Vendor masses per link index (0..15) and per fingertip (3, 7, 11, 15).
_MASS = (0.0119, 0.065, 0.0355, 0.02, 0.005, 0.065, 0.0355, 0.0388, 0.005, 0.065, 0.0355, 0.0096,
         0.0176, 0.0119, 0.038, 0.0388)  # fmt: skip
_TIP_MASS = {3: 0.0168, 7: 0.0096, 11: 0.0168, 15: 0.0168}
# Thumb: joints 12..15 (lower, upper), offsets, boxes (size, centre); joint 12/13 axes mirror per side.
_THUMB_LIMITS = ((0.263, 1.396), (-0.105, 1.163), (-0.189, 1.644), (-0.162, 1.719))
_THUMB_BOXES: tuple[tuple[Vec3, Vec3], ...] = (
    ((0.0358, 0.034, 0.0455), (-0.0179, 0.009, 0.0145)),
    ((0.0196, 0.0275, 0.0177), (0.0, 0.0, 0.00885)),
    ((0.0196, 0.0275, 0.0514), (0.0, 0.0, 0.0257)),
    ((0.0196, 0.0269, 0.04), (0.0, 0.0, 0.01125)),
)
_THUMB_TIP: Vec3 = (0.0, 0.0, 0.0543)


def _thumb_base(side: Side) -> tuple[Vec3, Vec3, Vec3, Vec3]:
    """Joint 12 origin xyz, rpy, axis and joint 13 axis (the only kinematic left/right difference)."""
    s = 1.0 if side == "right" else -1.0
    return (-0.0182, s * 0.019333, -0.045987), (0.0, -1.65806278845, -s * 1.5707963259), (-s, 0.0, 0.0), (0.0, 0.0, s)


def _box_link(idx: int, size: Vec3, centre: Vec3) -> Link:
    return Link(f"link_{idx}.0", box_inertial(_MASS[idx], size, centre), (Collision(Box(size), Origin(centre)),))


def _chain(first: int, base_xyz: Vec3, base_rpy: Vec3, parent: str) -> tuple[list[Link], list[JointRow]]:
    links: list[Link] = []
    rows: list[JointRow] = []
    xyz, rpy = base_xyz, base_rpy
    for k, (axis, lo, hi, length, size) in enumerate(_FINGER):
        i = first + k
        links.append(_box_link(i, size, (0.0, 0.0, _BOX_Z[k])))
        rows.append((f"joint_{i}.0", "revolute", parent, f"link_{i}.0", xyz, rpy, axis, (lo, hi, VELOCITY)))
        parent, xyz, rpy = f"link_{i}.0", (0.0, 0.0, length), (0.0, 0.0, 0.0)
    return links, rows


def _tip(idx: int, xyz: Vec3) -> tuple[Link, JointRow]:
    link = fingertip_link(f"link_{idx}.0_tip", xyz, (0.0, 1.0, 0.0), TIP_RADIUS, _TIP_MASS[idx])
    return link, (f"joint_{idx}.0_tip", "fixed", f"link_{idx}.0", link.name, xyz, (0.0, 0.0, 0.0), (0, 0, 0), None)


def description(side: Side) -> RobotDesc:
    """Collision-only robot description of the Allegro hand on ``side`` (wrist included)."""
    s = 1.0 if side == "right" else -1.0
    palm_cols = tuple(
        Collision(Box(size), Origin((c[0], c[1] if k == 0 else s * c[1], c[2])))
        for k, (size, c) in enumerate(_PALM_BOXES)
    )
    i = _PALM_INERTIA
    palm = Link(PALM, Inertial(_PALM_MASS, (i, i, i, 0.0, 0.0, 0.0)), palm_cols)
    marker = Link("wrist", Inertial(0.001, (1e-9, 1e-9, 1e-9, 0.0, 0.0, 0.0)))
    links: list[Link] = [palm, marker]
    rows: list[JointRow] = [
        ("wrist_joint", "fixed", PALM, "wrist", (0.0, 0.0, _WRIST_MARKER_Z), (0, 0, 0), (0, 0, 0), None)
    ]
    for first, xyz, rpy in _FINGER_BASES:
        ls, rs = _chain(first, xyz, rpy, PALM)
        tip, tip_row = _tip(first + 3, (0.0, 0.0, _FINGER[3][3]))
        links += ls + [tip]
        rows += rs + [tip_row]
    t_xyz, t_rpy, t_axis12, t_axis13 = _thumb_base(side)
    offsets: tuple[Vec3, ...] = (t_xyz, (-0.027, 0.005, 0.0399), (0.0, 0.0, 0.0177), (0.0, 0.0, 0.0514))
    axes: tuple[Vec3, ...] = (t_axis12, t_axis13, (0.0, 1.0, 0.0), (0.0, 1.0, 0.0))
    parent = PALM
    for k in range(4):
        i = 12 + k
        size, centre = _THUMB_BOXES[k]
        links.append(_box_link(i, size, centre))
        rpy = t_rpy if k == 0 else (0.0, 0.0, 0.0)
        lo, hi = _THUMB_LIMITS[k]
        rows.append((f"joint_{i}.0", "revolute", parent, f"link_{i}.0", offsets[k], rpy, axes[k], (lo, hi, VELOCITY)))
        parent = f"link_{i}.0"
    tip, tip_row = _tip(15, _THUMB_TIP)
    links.append(tip)
    rows.append(tip_row)
    joints: tuple[Joint, ...] = joints_from_rows(rows, GAINS_FINGERS.force_limit, {})
    return with_wrist(
        f"{NAME}_{side}", links, joints, PALM, MOUNT_RPY, GAINS_WRIST_TRANS.force_limit, GAINS_WRIST_ROT.force_limit
    )


def _fingers(side: Side) -> dict[str, int]:
    """Finger name -> first joint index (index and ring swap sides between the vendor hands)."""
    index, ring = (0, 8) if side == "right" else (8, 0)
    return {"thumb": 12, "index": index, "middle": 4, "ring": ring}


def _group_of(side: Side) -> dict[str, str]:
    groups = {"base_link": "palm"}
    for finger, first in _fingers(side).items():
        for i in range(first, first + 4):
            groups[f"link_{i}.0"] = finger
        groups[f"link_{first + 3}.0_tip"] = finger
    return groups


@register(NAME)
def config(side: Side) -> HandConfig:
    """The Allegro :class:`HandConfig` for ``side``."""
    f = _fingers(side)
    order = ("thumb", "index", "middle", "ring")
    groups = _group_of(side)
    # MANO ids: (base, mcp/cmc, pip/mcp, dip/ip) joints per finger and tips.
    mano = {"thumb": (13, 14, 15), "index": (1, 2, 3), "middle": (4, 5, 6), "ring": (10, 11, 12)}
    tip_id = {"thumb": 16, "index": 17, "middle": 18, "ring": 19}
    kp_links, kp_mano = ["wrist"], [0]
    for finger in order:
        first = f[finger]
        # thumb: link 12 ~ CMC, 14 ~ MCP, 15 ~ IP; fingers: link 1 ~ MCP, 2 ~ PIP, 3 ~ DIP.
        ids = (first, first + 2, first + 3) if finger == "thumb" else (first + 1, first + 2, first + 3)
        kp_links += [f"link_{i}.0" for i in ids] + [f"link_{first + 3}.0_tip"]
        kp_mano += list(mano[finger]) + [tip_id[finger]]
    return HandConfig(
        name=NAME,
        side=side,
        urdf=urdf_path(NAME, side),
        finger_joints=tuple(f"joint_{i}.0" for finger in order for i in range(f[finger], f[finger] + 4)),
        mimic=(),
        gains_wrist_trans=GAINS_WRIST_TRANS,
        gains_wrist_rot=GAINS_WRIST_ROT,
        gains_fingers=GAINS_FINGERS,
        palm_link=PALM,
        fingertip_links=tuple(f"link_{f[finger] + 3}.0_tip" for finger in order),
        keypoint_links=tuple(kp_links),
        keypoint_mano=tuple(kp_mano),
        collision_groups=collision_groups(description(side), groups.__getitem__),
        retarget_scale=RETARGET_SCALE,
    )
