# Inspire RH56 hand, left and right: 6 actuated joints (thumb yaw, thumb pitch, four finger
# proximals) and 6 mimic joints.
#
# Facts (joint origins, axes, limits, masses, inertias, palm primitives) are transcribed from the
# vendor URDFs (dex-urdf, CC BY-NC-SA 4.0) into the URDFs next to this file (by the former
# eadex/hands/inspire.py); the runtime never reads them. The vendor left hand is modelled
# separately (different frames), hence separate values per side.
#
# Frames: the palm link is the vendor ``hand_base_link`` (origin at the wrist flange, fingers
# along −y, palm facing −x); the vendor's extra root ``base`` is dropped. ``palm_mount`` rotates
# the palm by rpy (π/2, −π/2, 0), so at zero wrist joints the fingers point along world +x and the
# palm faces −z on both sides (right thumb at +y, left at −y).
#
# Mimics (vendor, already flat — every source is actuated; they match DESIGN.md):
# thumb_intermediate = 1.334·thumb_pitch, thumb_distal = 0.667·thumb_pitch, finger_intermediate =
# 1.06399·finger_proximal − 0.04545.
#
# Collision geometry: the vendor palm primitives (cylinder + boxes); every other link one box that
# covers its vendor mesh (measured once with trimesh while authoring: axis-aligned, or oriented
# when that is much tighter), and each fingertip link a sphere (r = 6 mm) touching the tip from
# inside.
#
# Fixes to vendor values: links lighter than 5 g (thumb base 1.9 g, phalanges 3.4–4.6 g) are
# scaled up to 5 g with their inertia scaled by the same factor (same radius of gyration); the
# massless vendor tip links become 5 g solid spheres.
#
# The two URDFs are that module's generated output, byte for byte (tests/test_hand_spec.py).
format: eadex-hand/1
name: inspire
description: "Inspire RH56 hand, left and right: 6 actuated joints and 6 mimic joints"
urdf: "inspire_{side}.urdf"
palm_link: hand_base_link
mount_rpy: [1.5707963267948966, -1.5707963267948966, 0.0]
gains:  # kp, kv, force limit (DexMachina's values)
  wrist_trans: {kp: 350.0, kv: 12.0, force_limit: 50.0}
  wrist_rot: {kp: 80.0, kv: 5.0, force_limit: 50.0}
  fingers: {kp: 20.0, kv: 1.0, force_limit: 50.0}
retarget:
  scale: 1.2
finger_joints: [thumb_proximal_yaw_joint, thumb_proximal_pitch_joint, index_proximal_joint, middle_proximal_joint, ring_proximal_joint, pinky_proximal_joint]
mimic:
  - {joint: thumb_intermediate_joint, source: thumb_proximal_pitch_joint, multiplier: 1.334, offset: 0.0}
  - {joint: thumb_distal_joint, source: thumb_proximal_pitch_joint, multiplier: 0.667, offset: 0.0}
  - {joint: index_intermediate_joint, source: index_proximal_joint, multiplier: 1.06399, offset: -0.04545}
  - {joint: middle_intermediate_joint, source: middle_proximal_joint, multiplier: 1.06399, offset: -0.04545}
  - {joint: ring_intermediate_joint, source: ring_proximal_joint, multiplier: 1.06399, offset: -0.04545}
  - {joint: pinky_intermediate_joint, source: pinky_proximal_joint, multiplier: 1.06399, offset: -0.04545}
fingertip_links: [thumb_tip, index_tip, middle_tip, ring_tip, pinky_tip]
keypoints:
  - [hand_base_link, 0]
  - [thumb_proximal, 13]
  - [thumb_intermediate, 14]
  - [thumb_distal, 15]
  - [index_proximal, 1]
  - [index_intermediate, 2]
  - [middle_proximal, 4]
  - [middle_intermediate, 5]
  - [ring_proximal, 10]
  - [ring_intermediate, 11]
  - [pinky_proximal, 7]
  - [pinky_intermediate, 8]
  - [thumb_tip, 16]
  - [index_tip, 17]
  - [middle_tip, 18]
  - [ring_tip, 19]
  - [pinky_tip, 20]
collision_groups:
  palm: [hand_base_link]
  thumb: [thumb_proximal_base, thumb_proximal, thumb_intermediate, thumb_distal, thumb_tip]
  index: [index_proximal, index_intermediate, index_tip]
  middle: [middle_proximal, middle_intermediate, middle_tip]
  ring: [ring_proximal, ring_intermediate, ring_tip]
  pinky: [pinky_proximal, pinky_intermediate, pinky_tip]
