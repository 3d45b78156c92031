# ROBOTERA XHAND1, left and right: 12 actuated joints — thumb 3 (bend, rota1, rota2), index 3
# (abduction ``bend``, joint1, joint2), middle, ring and pinky 2 each. No mimic joints.
#
# Facts (joint origins, axes, limits, masses, inertias) are transcribed from the vendor URDFs into
# the URDFs next to this file (by the former eadex/hands/xhand.py); the runtime never reads them.
# The vendor sides differ in small details (e.g. the left middle tip is 0.4 mm longer), hence separate
# values per side. Names are the vendor's (``{side}_hand_*``). The vendor joint damping/friction
# tags are dropped (gains live in :class:`~eadex.hands.config.HandConfig`), as is the massless
# marker ``{side}_hand_ee_link``.
#
# Frames: the palm link is the vendor ``{side}_hand_link`` (origin at the wrist flange, fingers
# along −z, palm facing +y on the right and −y on the left). ``palm_mount`` rotates it by rpy
# (−π/2, 0, π/2) on the right and (π/2, 0, −π/2) on the left, so at zero wrist joints the fingers
# point along world +x and the palm faces −z on both sides (right thumb at +y, left at −y).
#
# Collision geometry: one box per link covering its vendor STL (measured once with trimesh while
# authoring: axis-aligned, or oriented when that is much tighter), plus a sphere (r = 8 mm)
# touching each fingertip frame from inside.
#
# Fixes to vendor values: the vendor tip links weigh 3.5e-8 kg (CAD markers); they become 5 g
# solid spheres of the collision radius.
#
# The two URDFs are that module's generated output, byte for byte (tests/test_hand_spec.py).
format: eadex-hand/1
name: xhand
description: "ROBOTERA XHAND1, left and right: 12 actuated joints, no mimic joints"
urdf: "xhand_{side}.urdf"
palm_link: "{side}_hand_link"
gains:  # kp, kv, force limit (DexMachina's values)
  wrist_trans: {kp: 350.0, kv: 15.0, force_limit: 100.0}
  wrist_rot: {kp: 60.0, kv: 3.0, force_limit: 100.0}
  fingers: {kp: 20.0, kv: 1.5, force_limit: 100.0}
retarget:
  scale: 1.4
finger_joints: ["{side}_hand_thumb_bend_joint", "{side}_hand_thumb_rota_joint1", "{side}_hand_thumb_rota_joint2", "{side}_hand_index_bend_joint", "{side}_hand_index_joint1", "{side}_hand_index_joint2", "{side}_hand_mid_joint1", "{side}_hand_mid_joint2", "{side}_hand_ring_joint1", "{side}_hand_ring_joint2", "{side}_hand_pinky_joint1", "{side}_hand_pinky_joint2"]
mimic: []
fingertip_links: ["{side}_hand_thumb_rota_tip", "{side}_hand_index_rota_tip", "{side}_hand_mid_tip", "{side}_hand_ring_tip", "{side}_hand_pinky_tip"]
keypoints:
  - ["{side}_hand_link", 0]
  - ["{side}_hand_thumb_bend_link", 13]
  - ["{side}_hand_thumb_rota_link1", 14]
  - ["{side}_hand_thumb_rota_link2", 15]
  - ["{side}_hand_index_rota_link1", 1]
  - ["{side}_hand_index_rota_link2", 2]
  - ["{side}_hand_mid_link1", 4]
  - ["{side}_hand_mid_link2", 5]
  - ["{side}_hand_ring_link1", 10]
  - ["{side}_hand_ring_link2", 11]
  - ["{side}_hand_pinky_link1", 7]
  - ["{side}_hand_pinky_link2", 8]
  - ["{side}_hand_thumb_rota_tip", 16]
  - ["{side}_hand_index_rota_tip", 17]
  - ["{side}_hand_mid_tip", 18]
  - ["{side}_hand_ring_tip", 19]
  - ["{side}_hand_pinky_tip", 20]
collision_groups:
  palm: ["{side}_hand_link"]
  thumb: ["{side}_hand_thumb_bend_link", "{side}_hand_thumb_rota_link1", "{side}_hand_thumb_rota_link2", "{side}_hand_thumb_rota_tip"]
  index: ["{side}_hand_index_bend_link", "{side}_hand_index_rota_link1", "{side}_hand_index_rota_link2", "{side}_hand_index_rota_tip"]
  middle: ["{side}_hand_mid_link1", "{side}_hand_mid_link2", "{side}_hand_mid_tip"]
  ring: ["{side}_hand_ring_link1", "{side}_hand_ring_link2", "{side}_hand_ring_tip"]
  pinky: ["{side}_hand_pinky_link1", "{side}_hand_pinky_link2", "{side}_hand_pinky_tip"]
left:
  mount_rpy: [1.5707963267948966, 0.0, -1.5707963267948966]
right:
  mount_rpy: [-1.5707963267948966, 0.0, 1.5707963267948966]
