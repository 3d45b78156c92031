"""ROBOTERA XHAND1, left and right: 12 actuated joints — thumb 3 (bend, rota1, rota2), index 3
(abduction ``bend``, joint1, joint2), middle, ring and pinky 2 each. No mimic joints.

Facts (joint origins, axes, limits, masses, inertias) are transcribed from the vendor URDFs into
the tables below; the runtime never reads them. The vendor sides differ in small details (e.g.
the left middle tip is 0.4 mm longer), hence one table per side. Names are the vendor's
(``{side}_hand_*``). The vendor joint damping/friction tags are dropped (gains live in
:class:`~eadex.hands.config.HandConfig`), as is the massless marker ``{side}_hand_ee_link``.

Frames: the palm link is the vendor ``{side}_hand_link`` (origin at the wrist flange, fingers
along −z, palm facing +y on the right and −y on the left). ``palm_mount`` rotates it by rpy
(−π/2, 0, π/2) on the right and (π/2, 0, −π/2) on the left, so at zero wrist joints the fingers
point along world +x and the palm faces −z on both sides (right thumb at +y, left at −y).

Collision geometry: one box per link covering its vendor STL (measured once with trimesh while
authoring: axis-aligned, or oriented when that is much tighter), plus a sphere (r = 8 mm)
touching each fingertip frame from inside.

Fixes to vendor values: the vendor tip links weigh 3.5e-8 kg (CAD markers); they become 5 g
solid spheres of the collision radius.
"""

from __future__ import annotations

import math

from eadex.hands import register
from eadex.hands.config import HandConfig, PDGains, Side
from eadex.hands.urdfgen import (
    JointRow,
    LinkRow,
    RobotDesc,
    Vec3,
    collision_groups,
    fingertip_link,
    joints_from_rows,
    link_from_row,
    urdf_path,
    with_wrist,
)

NAME = "xhand"
GAINS_FINGERS = PDGains(20.0, 1.5, 100.0)
GAINS_WRIST_ROT = PDGains(60.0, 3.0, 100.0)
GAINS_WRIST_TRANS = PDGains(350.0, 15.0, 100.0)
RETARGET_SCALE = 1.4
MOUNT_RPY: dict[Side, Vec3] = {"right": (-math.pi / 2, 0.0, math.pi / 2), "left": (math.pi / 2, 0.0, -math.pi / 2)}
TIP_RADIUS = 0.008
#: Finger -> vendor name stem, actuated joint suffixes, fingertip link suffix.
FINGERS: tuple[tuple[str, str, tuple[str, ...], str], ...] = (
    ("thumb", "thumb", ("thumb_bend_joint", "thumb_rota_joint1", "thumb_rota_joint2"), "thumb_rota_tip"),
    ("index", "index", ("index_bend_joint", "index_joint1", "index_joint2"), "index_rota_tip"),
    ("middle", "mid", ("mid_joint1", "mid_joint2"), "mid_tip"),
    ("ring", "ring", ("ring_joint1", "ring_joint2"), "ring_tip"),
    ("pinky", "pinky", ("pinky_joint1", "pinky_joint2"), "pinky_tip"),
)
# Keypoint link suffixes and their MANO ids, per finger (bend ~ CMC for the thumb; link1 ~ MCP).
_KEYPOINTS: dict[str, tuple[tuple[str, int], ...]] = {
    "thumb": (("thumb_bend_link", 13), ("thumb_rota_link1", 14), ("thumb_rota_link2", 15)),
    "index": (("index_rota_link1", 1), ("index_rota_link2", 2)),
    "middle": (("mid_link1", 4), ("mid_link2", 5)),
    "ring": (("ring_link1", 10), ("ring_link2", 11)),
    "pinky": (("pinky_link1", 7), ("pinky_link2", 8)),
}
_TIP_MANO = {"thumb": 16, "index": 17, "middle": 18, "ring": 19, "pinky": 20}

# Vendor links: mass, COM, inertia (ixx, iyy, izz, ixy, ixz, iyz), collision shapes (see module doc).
# fmt: off
_LINKS_RIGHT: dict[str, LinkRow] = {
    "right_hand_link": (0.530025, (-0.0071397, 0.00342244, -0.0584807),
        (0.000480675, 0.000677544, 0.000346611, -5.70774e-06, -3.94758e-05, 4.84926e-06),
        (("box", (0.0939, 0.0501, 0.118), (-0.0033, 0.0, -0.059), (0.0, 0.0, 0.0)),)),
    "right_hand_thumb_bend_link": (0.00985529, (0.0145291, -0.000901303, -0.000127926),
        (5.42974e-07, 1.2913e-06, 1.30457e-06, 1.16974e-08, -3.74481e-08, 1.54919e-09),
        (("box", (0.0181, 0.0182, 0.0463), (0.014, -0.0006, 0.0), (1.6792, 1.4267, 1.7076)),)),
    "right_hand_thumb_rota_link1": (0.153265, (0.0279237, -0.000127603, -0.000272577),
        (2.41654e-05, 4.72109e-05, 5.62289e-05, -6.63197e-06, 1.94475e-07, -1.01932e-07),
        (("box", (0.0747, 0.0392, 0.0303), (0.0277, 0.0004, 0.0029), (0.0, 0.0, 0.0)),)),
    "right_hand_thumb_rota_link2": (0.0374004, (0.0224697, -0.000691342, 0.00302232),
        (3.98187e-06, 8.21761e-06, 9.53856e-06, -4.94636e-07, 1.48035e-07, -5.85388e-08),
        (("box", (0.0602, 0.0356, 0.0263), (0.0221, 0.0, 0.002), (0.0, 0.0, 0.0)),)),
    "right_hand_index_bend_link": (0.0677836, (8.08449e-05, 0.000675884, 0.00420851),
        (2.16567e-05, 2.09689e-05, 3.39593e-06, 9.29178e-09, 2.13453e-07, -6.68677e-07),
        (("box", (0.016, 0.0256, 0.0688), (0.0, -0.0032, 0.0068), (0.0, 0.0, 0.0)),)),
    "right_hand_index_rota_link1": (0.0630216, (-0.00013977, -0.000800517, -0.0356039),
        (2.05187e-05, 1.92423e-05, 4.15027e-06, 7.80204e-09, 4.29055e-07, 2.47028e-07),
        (("box", (0.0164, 0.0282, 0.0747), (0.0, -0.003, -0.0294), (0.0, 0.0, 0.0)),)),
    "right_hand_index_rota_link2": (0.0179923, (-0.000338569, 1.93676e-05, -0.0231329),
        (3.0181e-06, 3.01984e-06, 9.88539e-07, -4.92127e-10, 9.09991e-08, 5.999e-08),
        (("box", (0.017, 0.0219, 0.0505), (-0.0001, -0.0003, -0.0172), (0.0, 0.0, 0.0)),)),
    "right_hand_mid_link1": (0.0630216, (-0.000139769, -0.000800517, -0.0356039),
        (2.05187e-05, 1.92423e-05, 4.15027e-06, 7.80208e-09, 4.29055e-07, 2.47028e-07),
        (("box", (0.0164, 0.0282, 0.0747), (0.0, -0.003, -0.0294), (0.0, 0.0, 0.0)),)),
    "right_hand_mid_link2": (0.0179923, (-0.000338569, 1.93676e-05, -0.0231329),
        (3.0181e-06, 3.01984e-06, 9.88539e-07, -4.92127e-10, 9.09991e-08, 5.999e-08),
        (("box", (0.017, 0.0219, 0.0505), (-0.0001, -0.0003, -0.0172), (0.0, 0.0, 0.0)),)),
    "right_hand_ring_link1": (0.0630216, (-0.00013977, -0.000800517, -0.0356039),
        (2.05187e-05, 1.92423e-05, 4.15027e-06, 7.80199e-09, 4.29055e-07, 2.47028e-07),
        (("box", (0.0164, 0.0282, 0.0747), (0.0, -0.003, -0.0294), (0.0, 0.0, 0.0)),)),
    "right_hand_ring_link2": (0.0179923, (-0.000338573, 1.93622e-05, -0.0231328),
        (3.0181e-06, 3.01983e-06, 9.88538e-07, -4.9162e-10, 9.09983e-08, 5.9989e-08),
        (("box", (0.017, 0.0219, 0.0505), (-0.0001, -0.0003, -0.0172), (0.0, 0.0, 0.0)),)),
    "right_hand_pinky_link1": (0.0630216, (-0.000139769, -0.000800517, -0.0356039),
        (2.05187e-05, 1.92423e-05, 4.15027e-06, 7.80223e-09, 4.29055e-07, 2.47028e-07),
        (("box", (0.0164, 0.0282, 0.0747), (0.0, -0.003, -0.0294), (0.0, 0.0, 0.0)),)),
    "right_hand_pinky_link2": (0.0179923, (-0.000338569, 1.93676e-05, -0.0231329),
        (3.0181e-06, 3.01984e-06, 9.88539e-07, -4.92126e-10, 9.09991e-08, 5.999e-08),
        (("box", (0.017, 0.0219, 0.0505), (-0.0001, -0.0003, -0.0172), (0.0, 0.0, 0.0)),)),
}
# Vendor joints: name, type, parent, child, origin xyz, rpy, axis, (lower, upper, velocity).
_JOINTS_RIGHT: tuple[JointRow, ...] = (
    ("right_hand_thumb_bend_joint", "revolute", "right_hand_link", "right_hand_thumb_bend_link",
     (0.0228, 0.0095, -0.0305), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.83, 8.63)),
    ("right_hand_thumb_rota_joint1", "revolute", "right_hand_thumb_bend_link", "right_hand_thumb_rota_link1",
     (0.028599, 0.0083177, 0.00178), (0.2618, 0.0, 0.0407), (0.0, 1.0, 0.0), (-1.05, 1.57, 8.63)),
    ("right_hand_thumb_rota_joint2", "revolute", "right_hand_thumb_rota_link1", "right_hand_thumb_rota_link2",
     (0.0553, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-0.175, 1.83, 14.38)),
    ("right_hand_thumb_rota_joint3", "fixed", "right_hand_thumb_rota_link2", "right_hand_thumb_rota_tip",
     (0.0504025, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("right_hand_index_bend_joint", "revolute", "right_hand_link", "right_hand_index_bend_link",
     (0.0265, 0.0065, -0.0899), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-0.175, 0.175, 14.38)),
    ("right_hand_index_joint1", "revolute", "right_hand_index_bend_link", "right_hand_index_rota_link1",
     (0.0, 0.0, -0.0178), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.92, 8.63)),
    ("right_hand_index_joint2", "revolute", "right_hand_index_rota_link1", "right_hand_index_rota_link2",
     (0.0, 0.0, -0.0558), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.92, 14.38)),
    ("right_hand_index_rota_joint3", "fixed", "right_hand_index_rota_link2", "right_hand_index_rota_tip",
     (0.0, 0.0, -0.0425), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("right_hand_mid_joint1", "revolute", "right_hand_link", "right_hand_mid_link1",
     (0.004, 0.0065, -0.1082), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.92, 8.63)),
    ("right_hand_mid_joint2", "revolute", "right_hand_mid_link1", "right_hand_mid_link2",
     (0.0, 0.0, -0.0558), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.94, 14.38)),
    ("right_hand_mid_joint3", "fixed", "right_hand_mid_link2", "right_hand_mid_tip",
     (0.0, 0.0, -0.042107), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("right_hand_ring_joint1", "revolute", "right_hand_link", "right_hand_ring_link1",
     (-0.016, 0.0065, -0.1052), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.92, 8.63)),
    ("right_hand_ring_joint2", "revolute", "right_hand_ring_link1", "right_hand_ring_link2",
     (0.0, 0.0, -0.0558), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.92, 14.38)),
    ("right_hand_ring_joint3", "fixed", "right_hand_ring_link2", "right_hand_ring_tip",
     (0.0, 0.0, -0.0425), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("right_hand_pinky_joint1", "revolute", "right_hand_link", "right_hand_pinky_link1",
     (-0.036, 0.0065, -0.1022), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.92, 8.63)),
    ("right_hand_pinky_joint2", "revolute", "right_hand_pinky_link1", "right_hand_pinky_link2",
     (0.0, 0.0, -0.0558), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.92, 14.38)),
    ("right_hand_pinky_joint3", "fixed", "right_hand_pinky_link2", "right_hand_pinky_tip",
     (0.0, 0.0, -0.0425), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
)
_LINKS_LEFT: dict[str, LinkRow] = {
    "left_hand_link": (0.529961, (-0.00718397, -0.00342396, -0.0584832),
        (0.000480653, 0.000677891, 0.000346973, 5.62769e-06, -4.0586e-05, -4.83494e-06),
        (("box", (0.0939, 0.0501, 0.118), (-0.0033, 0.0, -0.059), (0.0, 0.0, 0.0)),)),
    "left_hand_thumb_bend_link": (0.00985534, (0.0145291, 0.000901344, -0.000127912),
        (5.42978e-07, 1.2913e-06, 1.30458e-06, -1.1697e-08, -3.74492e-08, -1.5497e-09),
        (("box", (0.0181, 0.0182, 0.0463), (0.0139, 0.0006, 0.0), (1.684, -1.4282, 1.427)),)),
    "left_hand_thumb_rota_link1": (0.153197, (0.0279279, 0.000121046, -0.000277543),
        (2.41524e-05, 4.71912e-05, 5.62123e-05, 6.62856e-06, 1.88729e-07, 1.1395e-07),
        (("box", (0.0747, 0.0392, 0.0303), (0.0277, -0.0004, 0.0029), (0.0, 0.0, 0.0)),)),
    "left_hand_thumb_rota_link2": (0.037401, (0.0224529, 0.000690615, 0.00314279),
        (3.9806e-06, 8.21784e-06, 9.54038e-06, 4.94846e-07, 1.18267e-07, 6.13557e-08),
        (("box", (0.0602, 0.0356, 0.0263), (0.0221, 0.0, 0.0021), (0.0, 0.0, 0.0)),)),
    "left_hand_index_bend_link": (0.0677836, (-0.000134545, -0.000675884, 0.00420851),
        (2.16567e-05, 2.09682e-05, 3.39515e-06, 1.1752e-08, -8.9074e-08, 6.68677e-07),
        (("box", (0.016, 0.0256, 0.0688), (0.0, 0.0032, 0.0068), (0.0, 0.0, 0.0)),)),
    "left_hand_index_rota_link1": (0.0630216, (0.000139769, 0.000800517, -0.0356039),
        (2.05187e-05, 1.92423e-05, 4.15027e-06, 7.80218e-09, -4.29055e-07, -2.47028e-07),
        (("box", (0.0164, 0.0282, 0.0747), (0.0, 0.003, -0.0294), (0.0, 0.0, 0.0)),)),
    "left_hand_index_rota_link2": (0.0179923, (0.000338569, -1.93676e-05, -0.0231329),
        (3.0181e-06, 3.01984e-06, 9.88539e-07, -4.92126e-10, -9.09991e-08, -5.999e-08),
        (("box", (0.017, 0.0219, 0.0505), (0.0001, 0.0003, -0.0172), (0.0, 0.0, 0.0)),)),
    "left_hand_mid_link1": (0.0630216, (0.00013977, 0.000800517, -0.0356039),
        (2.05187e-05, 1.92423e-05, 4.15027e-06, 7.80206e-09, -4.29055e-07, -2.47028e-07),
        (("box", (0.0164, 0.0282, 0.0747), (0.0, 0.003, -0.0294), (0.0, 0.0, 0.0)),)),
    "left_hand_mid_link2": (0.0179923, (0.000338572, -1.93625e-05, -0.0231328),
        (3.0181e-06, 3.01983e-06, 9.88538e-07, -4.9183e-10, -9.09985e-08, -5.9989e-08),
        (("box", (0.017, 0.0219, 0.0505), (0.0001, 0.0003, -0.0172), (0.0, 0.0, 0.0)),)),
    "left_hand_ring_link1": (0.0630216, (0.00013977, 0.000800517, -0.0356039),
        (2.05187e-05, 1.92423e-05, 4.15027e-06, 7.80204e-09, -4.29055e-07, -2.47029e-07),
        (("box", (0.0164, 0.0282, 0.0747), (0.0, 0.003, -0.0294), (0.0, 0.0, 0.0)),)),
    "left_hand_ring_link2": (0.0179923, (0.000338569, -1.93676e-05, -0.0231329),
        (3.0181e-06, 3.01984e-06, 9.88539e-07, -4.9213e-10, -9.09991e-08, -5.999e-08),
        (("box", (0.017, 0.0219, 0.0505), (0.0001, 0.0003, -0.0172), (0.0, 0.0, 0.0)),)),
    "left_hand_pinky_link1": (0.0630216, (0.000139769, 0.000800517, -0.0356039),
        (2.05187e-05, 1.92423e-05, 4.15027e-06, 7.80213e-09, -4.29055e-07, -2.47029e-07),
        (("box", (0.0164, 0.0282, 0.0747), (0.0, 0.003, -0.0294), (0.0, 0.0, 0.0)),)),
    "left_hand_pinky_link2": (0.0179923, (0.000338573, -1.93618e-05, -0.0231328),
        (3.0181e-06, 3.01983e-06, 9.88538e-07, -4.91752e-10, -9.09984e-08, -5.99888e-08),
        (("box", (0.017, 0.0219, 0.0505), (0.0001, 0.0003, -0.0172), (0.0, 0.0, 0.0)),)),
}
_JOINTS_LEFT: tuple[JointRow, ...] = (
    ("left_hand_thumb_bend_joint", "revolute", "left_hand_link", "left_hand_thumb_bend_link",
     (0.0228, -0.0095, -0.0305), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.83, 8.63)),
    ("left_hand_thumb_rota_joint1", "revolute", "left_hand_thumb_bend_link", "left_hand_thumb_rota_link1",
     (0.028599, -0.0083177, 0.00178), (-0.2618, 0.0, -0.0407), (0.0, 1.0, 0.0), (-1.05, 1.57, 8.63)),
    ("left_hand_thumb_rota_joint2", "revolute", "left_hand_thumb_rota_link1", "left_hand_thumb_rota_link2",
     (0.0553, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-0.17, 1.83, 14.38)),
    ("left_hand_thumb_rota_joint3", "fixed", "left_hand_thumb_rota_link2", "left_hand_thumb_rota_tip",
     (0.0504017, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("left_hand_index_bend_joint", "revolute", "left_hand_link", "left_hand_index_bend_link",
     (0.0265, -0.0065, -0.0899), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-0.175, 0.175, 14.38)),
    ("left_hand_index_joint1", "revolute", "left_hand_index_bend_link", "left_hand_index_rota_link1",
     (0.0, 0.0, -0.0178), (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.92, 8.63)),
    ("left_hand_index_joint2", "revolute", "left_hand_index_rota_link1", "left_hand_index_rota_link2",
     (0.0, 0.0, -0.0558), (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.92, 14.38)),
    ("left_hand_index_rota_joint3", "fixed", "left_hand_index_rota_link2", "left_hand_index_rota_tip",
     (0.0, 0.0, -0.0425), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("left_hand_mid_joint1", "revolute", "left_hand_link", "left_hand_mid_link1",
     (0.004, -0.0065, -0.1082), (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.92, 8.63)),
    ("left_hand_mid_joint2", "revolute", "left_hand_mid_link1", "left_hand_mid_link2",
     (0.0, 0.0, -0.0558), (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.92, 14.38)),
    ("left_hand_mid_joint3", "fixed", "left_hand_mid_link2", "left_hand_mid_tip",
     (0.0, 0.0, -0.0425), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("left_hand_ring_joint1", "revolute", "left_hand_link", "left_hand_ring_link1",
     (-0.016, -0.0065, -0.1052), (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.92, 8.63)),
    ("left_hand_ring_joint2", "revolute", "left_hand_ring_link1", "left_hand_ring_link2",
     (0.0, 0.0, -0.0558), (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.92, 14.38)),
    ("left_hand_ring_joint3", "fixed", "left_hand_ring_link2", "left_hand_ring_tip",
     (0.0, 0.0, -0.0425), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("left_hand_pinky_joint1", "revolute", "left_hand_link", "left_hand_pinky_link1",
     (-0.036, -0.0065, -0.1022), (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.92, 8.63)),
    ("left_hand_pinky_joint2", "revolute", "left_hand_pinky_link1", "left_hand_pinky_link2",
     (0.0, 0.0, -0.0558), (0.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.92, 14.38)),
    ("left_hand_pinky_joint3", "fixed", "left_hand_pinky_link2", "left_hand_pinky_tip",
     (0.0, 0.0, -0.0425), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
)
# fmt: on


_LINKS: dict[Side, dict[str, LinkRow]] = {"right": _LINKS_RIGHT, "left": _LINKS_LEFT}
_JOINTS: dict[Side, tuple[JointRow, ...]] = {"right": _JOINTS_RIGHT, "left": _JOINTS_LEFT}


def palm_link(side: Side) -> str:
    """The palm (root) link of the XHand on ``side``."""
    return f"{side}_hand_link"


def description(side: Side) -> RobotDesc:
    """Collision-only robot description of the XHand on ``side`` (wrist included)."""
    links = [link_from_row(name, row) for name, row in _LINKS[side].items()]
    flex = {r[3]: r[6] for r in _JOINTS[side] if r[1] == "revolute"}
    links += [fingertip_link(r[3], r[4], flex[r[2]], TIP_RADIUS) for r in _JOINTS[side] if r[1] == "fixed"]
    joints = joints_from_rows(_JOINTS[side], GAINS_FINGERS.force_limit, {})
    return with_wrist(
        f"{NAME}_{side}",
        links,
        joints,
        palm_link(side),
        MOUNT_RPY[side],
        GAINS_WRIST_TRANS.force_limit,
        GAINS_WRIST_ROT.force_limit,
    )


def _group_of(side: Side) -> dict[str, str]:
    groups = {palm_link(side): "palm"}
    for link in _LINKS[side]:
        for finger, stem, _, _ in FINGERS:
            if link.startswith(f"{side}_hand_{stem}_"):
                groups[link] = finger
    for finger, _, _, tip in FINGERS:
        groups[f"{side}_hand_{tip}"] = finger
    return groups


@register(NAME)
def config(side: Side) -> HandConfig:
    """The XHand :class:`HandConfig` for ``side``."""
    p = f"{side}_hand_"
    kp_links, kp_mano = [palm_link(side)], [0]
    for pairs in _KEYPOINTS.values():
        kp_links += [p + s for s, _ in pairs]
        kp_mano += [i for _, i in pairs]
    kp_links += [p + tip for _, _, _, tip in FINGERS]
    kp_mano += [_TIP_MANO[f] for f, _, _, _ in FINGERS]
    return HandConfig(
        name=NAME,
        side=side,
        urdf=urdf_path(NAME, side),
        finger_joints=tuple(p + j for _, _, joints, _ in FINGERS for j in joints),
        mimic=(),
        gains_wrist_trans=GAINS_WRIST_TRANS,
        gains_wrist_rot=GAINS_WRIST_ROT,
        gains_fingers=GAINS_FINGERS,
        palm_link=palm_link(side),
        fingertip_links=tuple(p + tip for _, _, _, tip in FINGERS),
        keypoint_links=tuple(kp_links),
        keypoint_mano=tuple(kp_mano),
        collision_groups=collision_groups(description(side), _group_of(side).__getitem__),
        retarget_scale=RETARGET_SCALE,
    )
