# Allegro Hand (Wonik), left and right: 16 actuated joints, 4 per finger (3 fingers + thumb).
#
# Facts (joint origins, axes, limits, link masses, collision boxes) are transcribed from the
# vendor URDFs (BSD, dex-urdf layout) into the URDFs next to this file (by the former
# eadex/hands/allegro.py); the runtime never reads the vendor files.
#
# Frames: the palm link is the vendor ``base_link`` (origin on the knuckle line, fingers along +z,
# palm facing +x). ``palm_mount`` rotates it by rpy (0, π/2, 0), so at zero wrist joints the
# fingers point along world +x and the palm faces −z, on both sides (right thumb at +y, left at
# −y).
#
# Fingers: the right hand has the index chain ``joint_0..3`` on +y, middle ``4..7``, ring
# ``8..11`` on −y, thumb ``12..15`` on +y. The vendor left hand mirrors only the thumb (to −y), so
# there the chain next to the thumb, ``8..11``, is the index and ``0..3`` the ring finger.
#
# Fixes to vendor values: most vendor inertia tensors are not physical (their principal moments
# violate the triangle inequality, e.g. ``link_1.0``), and ``link_4.0``/``link_8.0`` carry 5 g
# with a 10 cm radius of gyration. Every finger link therefore keeps its vendor mass but gets the
# inertia of a solid box the size of its collision box (COM at the box centre); fingertips get a
# solid sphere (vendor mass, r = 12 mm) in place of the vendor tip mesh. The palm's inertial is
# the vendor's. The vendor's virtual ``wrist`` marker (9.5 cm below the knuckles) is kept, as the
# keypoint matched to the MANO wrist.
#
# The two URDFs are that module's generated output, byte for byte (tests/test_hand_spec.py).
format: eadex-hand/1
name: allegro
description: "Allegro Hand (Wonik), left and right: 16 actuated joints, 4 per finger (3 fingers + thumb)"
urdf: "allegro_{side}.urdf"
palm_link: base_link
mount_rpy: [0.0, 1.5707963267948966, 0.0]
gains:  # kp, kv, force limit (DexMachina's values)
  wrist_trans: {kp: 350.0, kv: 20.0, force_limit: 100.0}
  wrist_rot: {kp: 60.0, kv: 5.0, force_limit: 100.0}
  fingers: {kp: 30.0, kv: 2.0, force_limit: 100.0}
retarget:
  scale: 1.6
  lateral_from_spread: false
mimic: []
left:
  finger_joints: [joint_12.0, joint_13.0, joint_14.0, joint_15.0, joint_8.0, joint_9.0, joint_10.0, joint_11.0, joint_4.0, joint_5.0, joint_6.0, joint_7.0, joint_0.0, joint_1.0, joint_2.0, joint_3.0]
  fingertip_links: [link_15.0_tip, link_11.0_tip, link_7.0_tip, link_3.0_tip]
  keypoints:
    - [wrist, 0]
    - [link_12.0, 13]
    - [link_14.0, 14]
    - [link_15.0, 15]
    - [link_15.0_tip, 16]
    - [link_9.0, 1]
    - [link_10.0, 2]
    - [link_11.0, 3]
    - [link_11.0_tip, 17]
    - [link_5.0, 4]
    - [link_6.0, 5]
    - [link_7.0, 6]
    - [link_7.0_tip, 18]
    - [link_1.0, 10]
    - [link_2.0, 11]
    - [link_3.0, 12]
    - [link_3.0_tip, 19]
  collision_groups:
    palm: [base_link]
    thumb: [link_12.0, link_13.0, link_14.0, link_15.0, link_15.0_tip]
    index: [link_8.0, link_9.0, link_10.0, link_11.0, link_11.0_tip]
    middle: [link_4.0, link_5.0, link_6.0, link_7.0, link_7.0_tip]
    ring: [link_0.0, link_1.0, link_2.0, link_3.0, link_3.0_tip]
right:
  finger_joints: [joint_12.0, joint_13.0, joint_14.0, joint_15.0, joint_0.0, joint_1.0, joint_2.0, joint_3.0, joint_4.0, joint_5.0, joint_6.0, joint_7.0, joint_8.0, joint_9.0, joint_10.0, joint_11.0]
  fingertip_links: [link_15.0_tip, link_3.0_tip, link_7.0_tip, link_11.0_tip]
  keypoints:
    - [wrist, 0]
    - [link_12.0, 13]
    - [link_14.0, 14]
    - [link_15.0, 15]
    - [link_15.0_tip, 16]
    - [link_1.0, 1]
    - [link_2.0, 2]
    - [link_3.0, 3]
    - [link_3.0_tip, 17]
    - [link_5.0, 4]
    - [link_6.0, 5]
    - [link_7.0, 6]
    - [link_7.0_tip, 18]
    - [link_9.0, 10]
    - [link_10.0, 11]
    - [link_11.0, 12]
    - [link_11.0_tip, 19]
  collision_groups:
    palm: [base_link]
    thumb: [link_12.0, link_13.0, link_14.0, link_15.0, link_15.0_tip]
    index: [link_0.0, link_1.0, link_2.0, link_3.0, link_3.0_tip]
    middle: [link_4.0, link_5.0, link_6.0, link_7.0, link_7.0_tip]
    ring: [link_8.0, link_9.0, link_10.0, link_11.0, link_11.0_tip]
