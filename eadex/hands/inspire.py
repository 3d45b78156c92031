"""Inspire RH56 hand, left and right: 6 actuated joints (thumb yaw, thumb pitch, four finger
proximals) and 6 mimic joints.

Facts (joint origins, axes, limits, masses, inertias, palm primitives) are transcribed from the
vendor URDFs (dex-urdf, CC BY-NC-SA 4.0) into the tables below; the runtime never reads them. The
vendor left hand is modelled separately (different frames), hence one table per side.

Frames: the palm link is the vendor ``hand_base_link`` (origin at the wrist flange, fingers along
−y, palm facing −x); the vendor's extra root ``base`` is dropped. ``palm_mount`` rotates the palm
by rpy (π/2, −π/2, 0), so at zero wrist joints the fingers point along world +x and the palm faces
−z on both sides (right thumb at +y, left at −y).

Mimics (vendor, already flat — every source is actuated; they match DESIGN.md):
thumb_intermediate = 1.334·thumb_pitch, thumb_distal = 0.667·thumb_pitch,
finger_intermediate = 1.06399·finger_proximal − 0.04545.

Collision geometry: the vendor palm primitives (cylinder + boxes); every other link one box that
covers its vendor mesh (measured once with trimesh while authoring: axis-aligned, or oriented when
that is much tighter), and each fingertip link a sphere (r = 6 mm) touching the tip from inside.

Fixes to vendor values: links lighter than 5 g (thumb base 1.9 g, phalanges 3.4–4.6 g) are
scaled up to 5 g with their inertia scaled by the same factor (same radius of gyration); the
massless vendor tip links become 5 g solid spheres.
"""

from __future__ import annotations

import math

from eadex.hands import register
from eadex.hands.config import HandConfig, Mimic, PDGains, Side
from eadex.hands.urdfgen import (
    JointRow,
    LinkRow,
    MimicTag,
    RobotDesc,
    Vec3,
    collision_groups,
    fingertip_link,
    joints_from_rows,
    link_from_row,
    urdf_path,
    with_wrist,
)

NAME = "inspire"
PALM = "hand_base_link"
GAINS_FINGERS = PDGains(20.0, 1.0, 50.0)
GAINS_WRIST_ROT = PDGains(80.0, 5.0, 50.0)
GAINS_WRIST_TRANS = PDGains(350.0, 12.0, 50.0)
RETARGET_SCALE = 1.2
MOUNT_RPY: Vec3 = (math.pi / 2, -math.pi / 2, 0.0)
TIP_RADIUS = 0.006
FINGERS = ("thumb", "index", "middle", "ring", "pinky")
FINGER_JOINTS = (
    "thumb_proximal_yaw_joint",
    "thumb_proximal_pitch_joint",
    "index_proximal_joint",
    "middle_proximal_joint",
    "ring_proximal_joint",
    "pinky_proximal_joint",
)
MIMIC: tuple[Mimic, ...] = (
    Mimic("thumb_intermediate_joint", "thumb_proximal_pitch_joint", 1.334, 0.0),
    Mimic("thumb_distal_joint", "thumb_proximal_pitch_joint", 0.667, 0.0),
) + tuple(Mimic(f"{f}_intermediate_joint", f"{f}_proximal_joint", 1.06399, -0.04545) for f in FINGERS[1:])

# Vendor links: mass, COM, inertia (ixx, iyy, izz, ixy, ixz, iyz), collision shapes (see module doc).
# fmt: off
_LINKS_RIGHT: dict[str, LinkRow] = {
    "hand_base_link": (0.14143, (-0.0025264, -0.066047, 0.0019598),
        (0.00012281, 8.3832e-05, 7.6663e-05, 2.1711e-06, 1.7709e-06, -1.6551e-06),
        (("cylinder", (0.028, 0.0278), (0.0, -0.0136, 0.0), (1.57079, 0.0, 0.0)),
         ("box", (0.0391, 0.0202, 0.0574), (-0.0032, -0.038, 0.0), (0.0, 0.0, 0.0)),
         ("box", (0.0391, 0.04, 0.0814), (-0.0032, -0.0682, 0.0), (0.0, 0.0, 0.0)),
         ("box", (0.0322, 0.04, 0.0814), (0.0, -0.1081, 0.0), (0.0, 0.0, 0.0)),
         ("box", (0.0125, 0.0111, 0.0089), (-0.0016, -0.134, 0.0309), (0.0, 0.0, 0.0)),
         ("box", (0.0125, 0.0111, 0.0089), (-0.0016, -0.134, 0.0118), (0.0, 0.0, 0.0)),
         ("box", (0.0125, 0.0111, 0.0089), (-0.0016, -0.134, -0.007), (0.0, 0.0, 0.0)),
         ("box", (0.0125, 0.0111, 0.0089), (-0.0016, -0.134, -0.0262), (0.0, 0.0, 0.0)),)),
    "thumb_proximal_base": (0.0018869, (-0.0048064, 0.0009382, -0.00757),
        (5.816e-08, 7.9161e-08, 6.7433e-08, 1.4539e-08, 4.491e-09, -1.8727e-09),
        (("box", (0.0125, 0.0169, 0.0218), (-0.0033, -0.0006, -0.0067), (1.4409, 0.0, -1.8537)),)),
    "thumb_proximal": (0.0066075, (0.021932, 0.012785, -0.0080386),
        (1.5686e-06, 1.7353e-06, 2.786e-06, -7.8296e-07, 8.9143e-10, -1.0191e-09),
        (("box", (0.0194, 0.0324, 0.0678), (0.0249, 0.0159, -0.0078), (-2.6798, 1.557, -2.1116)),)),
    "thumb_intermediate": (0.0037847, (0.0095544, -0.0016282, -0.0071997),
        (3.6981e-07, 3.2394e-07, 4.6531e-07, -9.8581e-08, -4.7469e-12, 1.0939e-12),
        (("box", (0.0163, 0.0225, 0.0419), (0.0074, -0.0014, -0.0072), (1.0305, 1.5707, 1.803)),)),
    "thumb_distal": (0.0033441, (0.0092888, 0.0049529, -0.0060033),
        (1.3632e-07, 1.4052e-07, 2.0026e-07, -5.6788e-08, -9.2764e-11, -1.2283e-10),
        (("box", (0.0148, 0.0152, 0.0304), (0.0081, 0.0046, -0.0059), (-3.1416, -1.5544, -2.3506)),)),
    "index_proximal": (0.0042403, (0.0012259, 0.011942, -0.0060001),
        (6.6232e-07, 2.1146e-07, 6.9398e-07, -1.5775e-08, 1.8515e-12, -5.0828e-12),
        (("box", (0.0214, 0.0452, 0.0143), (0.0005, 0.013, -0.006), (0.0, 0.0, 0.0)),)),
    "index_intermediate": (0.0045683, (0.0019697, 0.019589, -0.005),
        (7.6111e-07, 9.6076e-08, 7.8179e-07, 8.7637e-08, 0.0, 0.0),
        (("box", (0.0169, 0.0532, 0.0127), (0.0025, 0.0187, -0.005), (0.0, 0.0, 0.0)),)),
    "middle_proximal": (0.0042403, (0.001297, 0.011934, -0.0060001),
        (6.6211e-07, 2.1167e-07, 6.9397e-07, -1.8461e-08, 1.8002e-12, -6.6808e-12),
        (("box", (0.0214, 0.0452, 0.0143), (0.0005, 0.013, -0.006), (0.0, 0.0, 0.0)),)),
    "middle_intermediate": (0.0050396, (0.001921, 0.020796, -0.005),
        (9.5822e-07, 1.0646e-07, 9.8384e-07, 1.1425e-07, -2.4791e-12, 5.9173e-12),
        (("box", (0.017, 0.0565, 0.0126), (0.0024, 0.0204, -0.005), (0.0, 0.0, 0.0)),)),
    "ring_proximal": (0.0042403, (0.001297, 0.011934, -0.0060002),
        (6.6211e-07, 2.1167e-07, 6.9397e-07, -1.8461e-08, 1.5793e-12, -6.6868e-12),
        (("box", (0.0214, 0.0452, 0.0143), (0.0005, 0.013, -0.006), (0.0, 0.0, 0.0)),)),
    "ring_intermediate": (0.0045683, (0.0021753, 0.019567, -0.005),
        (7.6286e-07, 9.431e-08, 7.8177e-07, 8.0635e-08, 0.0, 0.0),
        (("box", (0.0169, 0.0532, 0.0127), (0.0025, 0.0187, -0.005), (0.0, 0.0, 0.0)),)),
    "pinky_proximal": (0.0042403, (0.001297, 0.011934, -0.0060001),
        (6.6211e-07, 2.1167e-07, 6.9397e-07, -1.8461e-08, 1.6907e-12, -6.9334e-12),
        (("box", (0.0214, 0.0452, 0.0143), (0.0005, 0.013, -0.006), (0.0, 0.0, 0.0)),)),
    "pinky_intermediate": (0.0035996, (0.0024748, 0.016203, -0.0050031),
        (4.3913e-07, 7.0247e-08, 4.4867e-07, 4.1418e-08, 3.7168e-11, 5.8613e-11),
        (("box", (0.0154, 0.0453, 0.0127), (0.0031, 0.0148, -0.005), (0.0, 0.0, 0.0)),)),
}
# Vendor joints: name, type, parent, child, origin xyz, rpy, axis, (lower, upper, velocity).
_JOINTS_RIGHT: tuple[JointRow, ...] = (
    ("thumb_proximal_yaw_joint", "revolute", "hand_base_link", "thumb_proximal_base",
     (-0.01696, -0.0691, -0.02045), (1.5708, -1.5708, 0.0), (0.0, 0.0, -1.0), (0.0, 1.308, 0.5)),
    ("thumb_proximal_pitch_joint", "revolute", "thumb_proximal_base", "thumb_proximal",
     (-0.0088099, 0.010892, -0.00925), (1.5708, 0.0, 2.8587), (0.0, 0.0, 1.0), (0.0, 0.6, 0.5)),
    ("thumb_intermediate_joint", "revolute", "thumb_proximal", "thumb_intermediate",
     (0.04407, 0.034553, -0.0008), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.8, 0.5)),
    ("thumb_distal_joint", "revolute", "thumb_intermediate", "thumb_distal",
     (0.020248, 0.010156, -0.0012), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.4, 0.5)),
    ("index_proximal_joint", "revolute", "hand_base_link", "index_proximal",
     (0.00028533, -0.13653, -0.032268), (-3.1067, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.47, 0.5)),
    ("index_intermediate_joint", "revolute", "index_proximal", "index_intermediate",
     (-0.0026138, 0.032026, -0.001), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (-0.04545, 1.56, 0.5)),
    ("middle_proximal_joint", "revolute", "hand_base_link", "middle_proximal",
     (0.00028533, -0.1371, -0.01295), (-3.1416, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.47, 0.5)),
    ("middle_intermediate_joint", "revolute", "middle_proximal", "middle_intermediate",
     (-0.0024229, 0.032041, -0.001), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (-0.04545, 1.56, 0.5)),
    ("ring_proximal_joint", "revolute", "hand_base_link", "ring_proximal",
     (0.00028533, -0.13691, 0.0062872), (3.0892, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.47, 0.5)),
    ("ring_intermediate_joint", "revolute", "ring_proximal", "ring_intermediate",
     (-0.0024229, 0.032041, -0.001), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (-0.04545, 1.56, 0.5)),
    ("pinky_proximal_joint", "revolute", "hand_base_link", "pinky_proximal",
     (0.00028533, -0.13571, 0.025488), (3.0369, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.47, 0.5)),
    ("pinky_intermediate_joint", "revolute", "pinky_proximal", "pinky_intermediate",
     (-0.0024229, 0.032041, -0.001), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (-0.04545, 1.56, 0.5)),
    ("thumb_tip_joint", "fixed", "thumb_distal", "thumb_tip",
     (0.0202, 0.014, -0.006), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("index_tip_joint", "fixed", "index_intermediate", "index_tip",
     (-0.0008, 0.045, -0.005), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("middle_tip_joint", "fixed", "middle_intermediate", "middle_tip",
     (-0.001, 0.048, -0.005), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("ring_tip_joint", "fixed", "ring_intermediate", "ring_tip",
     (-0.0008, 0.045, -0.005), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("pinky_tip_joint", "fixed", "pinky_intermediate", "pinky_tip",
     (-0.0008, 0.037, -0.005), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
)
_LINKS_LEFT: dict[str, LinkRow] = {
    "hand_base_link": (0.14143, (-0.0025264, -0.066047, -0.0019598),
        (0.00012281, 8.3832e-05, 7.6663e-05, 2.1711e-06, 1.7709e-06, -1.6551e-06),
        (("cylinder", (0.028, 0.0278), (0.0, -0.0136, 0.0), (1.57079, 0.0, 0.0)),
         ("box", (0.0391, 0.0202, 0.0574), (-0.0032, -0.038, 0.0), (0.0, 0.0, 0.0)),
         ("box", (0.0391, 0.04, 0.0814), (-0.0032, -0.0682, 0.0), (0.0, 0.0, 0.0)),
         ("box", (0.0322, 0.04, 0.0814), (0.0, -0.1081, 0.0), (0.0, 0.0, 0.0)),
         ("box", (0.0125, 0.0111, 0.0089), (-0.0016, -0.134, -0.0309), (0.0, 0.0, 0.0)),
         ("box", (0.0125, 0.0111, 0.0089), (-0.0016, -0.134, -0.0118), (0.0, 0.0, 0.0)),
         ("box", (0.0125, 0.0111, 0.0089), (-0.0016, -0.134, 0.007), (0.0, 0.0, 0.0)),
         ("box", (0.0125, 0.0111, 0.0089), (-0.0016, -0.134, 0.0262), (0.0, 0.0, 0.0)),)),
    "thumb_proximal_base": (0.0018869, (0.0048817, 0.0009382, -0.00722),
        (5.816e-08, 7.9161e-08, 6.7433e-08, -1.4539e-08, -4.491e-09, -1.8727e-09),
        (("box", (0.0126, 0.0169, 0.0213), (0.0039, -0.0004, -0.0058), (1.5708, 0.0, -1.2879)),)),
    "thumb_proximal": (0.0066075, (0.021932, -0.012785, -0.0080386),
        (1.5686e-06, 1.7353e-06, 2.786e-06, 7.8296e-07, 8.9143e-10, 1.0191e-09),
        (("box", (0.0194, 0.0324, 0.0678), (0.0249, -0.0159, -0.0078), (2.6878, 1.557, 2.1196)),)),
    "thumb_intermediate": (0.0037847, (0.0095544, 0.0016282, -0.0071997),
        (3.6981e-07, 3.2394e-07, 4.6531e-07, 9.8581e-08, -4.7469e-12, -1.0939e-12),
        (("box", (0.0163, 0.0225, 0.0419), (0.0074, 0.0014, -0.0072), (-1.0305, 1.5706, -1.8031)),)),
    "thumb_distal": (0.0033441, (0.0092888, -0.0049529, -0.0060033),
        (1.3632e-07, 1.4052e-07, 2.0026e-07, 5.6788e-08, -9.2764e-11, 1.2283e-10),
        (("box", (0.0148, 0.0152, 0.0304), (0.0081, -0.0046, -0.0059), (-3.1416, -1.5544, 2.3507)),)),
    "index_proximal": (0.0042403, (0.0012259, -0.011942, -0.0060001),
        (6.6232e-07, 2.1146e-07, 6.9398e-07, 1.5775e-08, 1.8515e-12, 5.0828e-12),
        (("box", (0.0214, 0.0452, 0.0143), (0.0005, -0.013, -0.006), (0.0, 0.0, 0.0)),)),
    "index_intermediate": (0.0045683, (0.0019697, -0.019589, -0.005),
        (7.6111e-07, 9.6076e-08, 7.8179e-07, -8.7637e-08, 0.0, 0.0),
        (("box", (0.0169, 0.0532, 0.0127), (0.0025, -0.0187, -0.005), (0.0, 0.0, 0.0)),)),
    "middle_proximal": (0.0042403, (0.001297, -0.011934, -0.0060001),
        (6.6211e-07, 2.1167e-07, 6.9397e-07, 1.8461e-08, 1.8002e-12, 6.6808e-12),
        (("box", (0.0214, 0.0452, 0.0143), (0.0005, -0.013, -0.006), (0.0, 0.0, 0.0)),)),
    "middle_intermediate": (0.0050396, (0.001921, -0.020796, -0.005),
        (9.5822e-07, 1.0646e-07, 9.8384e-07, -1.1425e-07, -2.4791e-12, -5.9173e-12),
        (("box", (0.017, 0.0565, 0.0126), (0.0024, -0.0204, -0.005), (0.0, 0.0, 0.0)),)),
    "ring_proximal": (0.0042403, (0.001297, -0.011934, -0.0060002),
        (6.6211e-07, 2.1167e-07, 6.9397e-07, 1.8461e-08, 1.5793e-12, 6.6868e-12),
        (("box", (0.0214, 0.0452, 0.0143), (0.0005, -0.013, -0.006), (0.0, 0.0, 0.0)),)),
    "ring_intermediate": (0.0045683, (0.0021753, -0.019567, -0.005),
        (7.6286e-07, 9.431e-08, 7.8177e-07, -8.0635e-08, 0.0, 0.0),
        (("box", (0.0169, 0.0532, 0.0127), (0.0025, -0.0187, -0.005), (0.0, 0.0, 0.0)),)),
    "pinky_proximal": (0.0042403, (0.001297, -0.011934, -0.0060001),
        (6.6211e-07, 2.1167e-07, 6.9397e-07, 1.8461e-08, 1.6907e-12, 6.9334e-12),
        (("box", (0.0214, 0.0452, 0.0143), (0.0005, -0.013, -0.006), (0.0, 0.0, 0.0)),)),
    "pinky_intermediate": (0.0035996, (0.0024748, -0.016203, -0.0050031),
        (4.3913e-07, 7.0247e-08, 4.4867e-07, -4.1418e-08, 3.7168e-11, -5.8613e-11),
        (("box", (0.0154, 0.0453, 0.0127), (0.0031, -0.0148, -0.005), (0.0, 0.0, 0.0)),)),
}
_JOINTS_LEFT: tuple[JointRow, ...] = (
    ("thumb_proximal_yaw_joint", "revolute", "hand_base_link", "thumb_proximal_base",
     (-0.01696, -0.0691, 0.02045), (1.5708, -1.5708, 0.0), (0.0, 0.0, 1.0), (0.0, 1.308, 0.5)),
    ("thumb_proximal_pitch_joint", "revolute", "thumb_proximal_base", "thumb_proximal",
     (0.0099867, 0.0098242, -0.0089), (-1.5708, 0.0, 0.16939), (0.0, 0.0, -1.0), (0.0, 0.6, 0.5)),
    ("thumb_intermediate_joint", "revolute", "thumb_proximal", "thumb_intermediate",
     (0.04407, -0.034553, -0.0008), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 0.8, 0.5)),
    ("thumb_distal_joint", "revolute", "thumb_intermediate", "thumb_distal",
     (0.020248, -0.010156, -0.0012), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 0.4, 0.5)),
    ("index_proximal_joint", "revolute", "hand_base_link", "index_proximal",
     (0.00028533, -0.13653, 0.032268), (-0.034907, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.47, 0.5)),
    ("index_intermediate_joint", "revolute", "index_proximal", "index_intermediate",
     (-0.0026138, -0.032026, -0.001), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (-0.04545, 1.56, 0.5)),
    ("middle_proximal_joint", "revolute", "hand_base_link", "middle_proximal",
     (0.00028533, -0.1371, 0.01295), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.47, 0.5)),
    ("middle_intermediate_joint", "revolute", "middle_proximal", "middle_intermediate",
     (-0.0024229, -0.032041, -0.001), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (-0.04545, 1.56, 0.5)),
    ("ring_proximal_joint", "revolute", "hand_base_link", "ring_proximal",
     (0.00028533, -0.13691, -0.0062872), (0.05236, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.47, 0.5)),
    ("ring_intermediate_joint", "revolute", "ring_proximal", "ring_intermediate",
     (-0.0024229, -0.032041, -0.001), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (-0.04545, 1.56, 0.5)),
    ("pinky_proximal_joint", "revolute", "hand_base_link", "pinky_proximal",
     (0.00028533, -0.13571, -0.025488), (0.10472, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.47, 0.5)),
    ("pinky_intermediate_joint", "revolute", "pinky_proximal", "pinky_intermediate",
     (-0.0024229, -0.032041, -0.001), (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (-0.04545, 1.56, 0.5)),
    ("thumb_tip_joint", "fixed", "thumb_distal", "thumb_tip",
     (0.0202, -0.014, -0.006), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("index_tip_joint", "fixed", "index_intermediate", "index_tip",
     (-0.0008, -0.045, -0.005), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("middle_tip_joint", "fixed", "middle_intermediate", "middle_tip",
     (-0.001, -0.048, -0.005), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("ring_tip_joint", "fixed", "ring_intermediate", "ring_tip",
     (-0.0008, -0.045, -0.005), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
    ("pinky_tip_joint", "fixed", "pinky_intermediate", "pinky_tip",
     (-0.0008, -0.037, -0.005), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None),
)
# fmt: on


_LINKS: dict[Side, dict[str, LinkRow]] = {"right": _LINKS_RIGHT, "left": _LINKS_LEFT}
_JOINTS: dict[Side, tuple[JointRow, ...]] = {"right": _JOINTS_RIGHT, "left": _JOINTS_LEFT}


def description(side: Side) -> RobotDesc:
    """Collision-only robot description of the Inspire hand on ``side`` (wrist included)."""
    links = [link_from_row(name, row) for name, row in _LINKS[side].items()]
    links += [fingertip_link(r[3], r[4], (0.0, 0.0, 1.0), TIP_RADIUS) for r in _JOINTS[side] if r[1] == "fixed"]
    mimic = {m.joint: MimicTag(m.source, m.multiplier, m.offset) for m in MIMIC}
    joints = joints_from_rows(_JOINTS[side], GAINS_FINGERS.force_limit, mimic)
    return with_wrist(
        f"{NAME}_{side}", links, joints, PALM, MOUNT_RPY, GAINS_WRIST_TRANS.force_limit, GAINS_WRIST_ROT.force_limit
    )


def _group(link: str) -> str:
    return "palm" if link == PALM else link.split("_", 1)[0]


@register(NAME)
def config(side: Side) -> HandConfig:
    """The Inspire :class:`HandConfig` for ``side``."""
    kp_links = [PALM, "thumb_proximal", "thumb_intermediate", "thumb_distal"]
    kp_mano = [0, 13, 14, 15]
    # MANO ids of (MCP, PIP) per finger; the Inspire fingers have no separate distal phalanx.
    for finger, ids in (("index", (1, 2)), ("middle", (4, 5)), ("ring", (10, 11)), ("pinky", (7, 8))):
        kp_links += [f"{finger}_proximal", f"{finger}_intermediate"]
        kp_mano += list(ids)
    kp_links += [f"{f}_tip" for f in FINGERS]
    kp_mano += [16, 17, 18, 19, 20]
    return HandConfig(
        name=NAME,
        side=side,
        urdf=urdf_path(NAME, side),
        finger_joints=FINGER_JOINTS,
        mimic=MIMIC,
        gains_wrist_trans=GAINS_WRIST_TRANS,
        gains_wrist_rot=GAINS_WRIST_ROT,
        gains_fingers=GAINS_FINGERS,
        palm_link=PALM,
        fingertip_links=tuple(f"{f}_tip" for f in FINGERS),
        keypoint_links=tuple(kp_links),
        keypoint_mano=tuple(kp_mano),
        collision_groups=collision_groups(description(side), _group),
        retarget_scale=RETARGET_SCALE,
    )
