# PSYONIC Ability Hand, left and right, as DexMachina ships it (the hand of the paper's ARCTIC
# experiment, Table 1): 6 actuated joints (thumb q1 rotation, thumb q2 flexion, one flexion joint
# per finger) and 4 mimic joints (the distal q2 of each finger).
#
# Built from the vendor URDFs with
#   eadex assets import-hand $EADEX_SHARED/data/hands/ability_hand/ability_hand_{left,right}_6dof.urdf \
#       --spec assets/hands/ability/spec.yaml -o assets/hands/ability
# (tests/test_hand_spec.py rebuilds it and checks the committed URDFs are what that gives).
#
# Wrist: DexMachina's URDFs carry their own 6-DoF wrist above the hand's `base` link (root ->
# {L,R}_forearm_{tx,ty,tz} prismatic along x, y, z, then roll about z, pitch about x, yaw about -y,
# ±5 m / ±6.2 rad, 0.1 kg dummy links). It is dropped (everything outside palm_link's subtree is),
# and EaDex's own virtual wrist is put in its place, as on every hand: prismatic wrist_x/y/z,
# revolute wrist_roll/pitch/yaw (x, y, z), then palm_mount. So wrist joint values are EaDex's (the
# palm origin in the world and Rx Ry Rz of the mount), not DexMachina's forearm joint values; the
# retargeter computes them directly. The vendor `base` link (the wrist adapter, DexMachina's
# wrist_link_name and its retargeting origin) is renamed `hand_base`: `base` is EaDex's wrist root.
#
# Frames: in `hand_base` the fingers point along +z, the palm faces +y, the thumb is at -x (right)
# or +x (left); palm_mount rpy (-π/2, 0, -π/2) turns that into fingers along world +x, palm facing
# -z, right thumb at +y and left thumb at -y.
#
# Mimic joints: the URDF's linkage, q2 = 1.05851325 · q1 + 0.72349796 (PSYONIC's fit of the finger
# four-bar). Its image of q1's range [0, 2.0944] reaches 2.9404 rad, past the URDF's q2 limit of
# 2.6586 rad: a mimic joint's own limit would fight the coupling, so q2 may go to 2.9405.
# (DexMachina's hand config drops the offset and starts q1 at 0.26 rad; without the offset the
# distal phalanges of the open hand bend 0.72 rad backwards, so EaDex keeps the URDF's coupling.)
# Gains are DexMachina's (dexmachina/envs/hand_cfgs/ability.py: fingers 40/3/50, wrist rotation
# 80/4.5/50, wrist translation 300/4/100). Keypoints are DexMachina's retargeting correspondence
# (retarget_config.yaml: origin `base` <-> MANO wrist, the five tips, the L1 links <-> the thumb
# MCP and the finger knuckles), at its scale 1.0.
#
# Fixes to vendor values: the vendor inertias are not those of the parts (radii of gyration of
# 5-20 cm on 3-6 g phalanges, thumb_L2 with ixy = ixx), so every link gets a solid box over its
# collision shapes with its vendor mass; links lighter than 5 g (thumb_L1, 2.7 g) are raised to
# 5 g; the left palm (`thumb_base`, 0.4 kg in the vendor file, 0.2 kg on the right, the same part
# mirrored) weighs 0.2 kg on both sides. Collision meshes become their oriented bounding boxes;
# the vendor's primitive spheres and boxes are kept; each massless tip frame gets a 7 mm sphere
# (the radius of the vendor's fingertip spheres) touching it from inside.
format: eadex-hand/1
name: ability
description: "PSYONIC Ability Hand (DexMachina's bimanual URDFs): 6 actuated joints, 4 mimic joints"
urdf: "ability_{side}.urdf"
palm_link: hand_base
mount_rpy: [-1.5707963267948966, 0.0, -1.5707963267948966]
gains:  # kp, kv, force limit (DexMachina's values)
  wrist_trans: {kp: 300.0, kv: 4.0, force_limit: 100.0}
  wrist_rot: {kp: 80.0, kv: 4.5, force_limit: 50.0}
  fingers: {kp: 40.0, kv: 3.0, force_limit: 50.0}
finger_joints: [thumb_q1, thumb_q2, index_q1, middle_q1, ring_q1, pinky_q1]
mimic:
  - {joint: index_q2, source: index_q1, multiplier: 1.05851325, offset: 0.72349796}
  - {joint: middle_q2, source: middle_q1, multiplier: 1.05851325, offset: 0.72349796}
  - {joint: ring_q2, source: ring_q1, multiplier: 1.05851325, offset: 0.72349796}
  - {joint: pinky_q2, source: pinky_q1, multiplier: 1.05851325, offset: 0.72349796}
fingertip_links: [thumb_tip, index_tip, middle_tip, ring_tip, pinky_tip]
keypoints:
  - [hand_base, 0]
  - [thumb_L1, 14]
  - [index_L1, 1]
  - [middle_L1, 4]
  - [ring_L1, 10]
  - [pinky_L1, 7]
  - [thumb_tip, 16]
  - [index_tip, 17]
  - [middle_tip, 18]
  - [ring_tip, 19]
  - [pinky_tip, 20]
collision_groups:
  palm: [hand_base, thumb_base]
  thumb: [thumb_L1, thumb_L2, thumb_tip]
  index: [index_L1, index_L2, index_tip]
  middle: [middle_L1, middle_L2, middle_tip]
  ring: [ring_L1, ring_L2, ring_tip]
  pinky: [pinky_L1, pinky_L2, pinky_tip]
retarget:
  scale: 1.0
import:
  rename: {base: hand_base}
  mesh_collision: obb
  inertia: box
  min_link_mass: 0.005
  fingertip_radius: 0.007
  masses: {thumb_base: 0.2}
  joint_limits:  # the mimic joints' range holds their coupling's image (see above)
    index_q2: [0.0, 2.9405]
    middle_q2: [0.0, 2.9405]
    ring_q2: [0.0, 2.9405]
    pinky_q2: [0.0, 2.9405]
