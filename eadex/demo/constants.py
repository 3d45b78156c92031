"""Keypoint orders and index maps shared by the demonstration pipeline.

ARCTIC/DexMachina 21-keypoint order ("MANO order"): 0 wrist; 1–3 index; 4–6 middle; 7–9 pinky;
10–12 ring; 13–15 thumb (the 16 MANO joints), then 16–20 the tips of thumb, index, middle, ring,
pinky. MediaPipe order: 0 wrist; 1–4 thumb; 5–8 index; 9–12 middle; 13–16 ring; 17–20 pinky.
"""

from __future__ import annotations

import numpy as np

NUM_KEYPOINTS = 21
NUM_MANO_JOINTS = 16

#: ``mp_points = mano_points[MEDIAPIPE_FROM_MANO]`` (MediaPipe index i takes MANO index map[i]).
MEDIAPIPE_FROM_MANO: tuple[int, ...] = (0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20)
#: ``mano_points = mp_points[MANO_FROM_MEDIAPIPE]`` (the inverse permutation).
MANO_FROM_MEDIAPIPE: tuple[int, ...] = tuple(int(i) for i in np.argsort(MEDIAPIPE_FROM_MANO))

MANO_KEYPOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "index1", "index2", "index3",
    "middle1", "middle2", "middle3",
    "pinky1", "pinky2", "pinky3",
    "ring1", "ring2", "ring3",
    "thumb1", "thumb2", "thumb3",
    "thumb_tip", "index_tip", "middle_tip", "ring_tip", "pinky_tip",
)  # fmt: skip

#: Parent of each of the 21 MANO-order keypoints (-1 for the wrist root).
MANO_PARENTS: tuple[int, ...] = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14, 15, 3, 6, 12, 9)
#: MANO ``kintree_table[0]`` for the 16 joints (parents; root is -1).
MANO_JOINT_PARENTS: tuple[int, ...] = MANO_PARENTS[:NUM_MANO_JOINTS]

#: MANO mesh vertex of each fingertip (thumb, index, middle, ring, pinky), the standard choice of
#: smplx ``vertex_ids['mano']`` used by ARCTIC / DexMachina.
MANO_TIP_VERTICES: tuple[int, ...] = (744, 320, 443, 554, 671)

#: Finger chains in MANO order, base to tip (joint, joint, joint, tip).
FINGERS_MANO: dict[str, tuple[int, int, int, int]] = {
    "thumb": (13, 14, 15, 16),
    "index": (1, 2, 3, 17),
    "middle": (4, 5, 6, 18),
    "ring": (10, 11, 12, 19),
    "pinky": (7, 8, 9, 20),
}

#: Bones (parent, child) of the MediaPipe 21-landmark skeleton, for drawing.
MEDIAPIPE_BONES: tuple[tuple[int, int], ...] = tuple(
    (int(MEDIAPIPE_FROM_MANO.index(p)) if p >= 0 else -1, i)
    for i, p in ((MEDIAPIPE_FROM_MANO.index(m), MANO_PARENTS[m]) for m in range(NUM_KEYPOINTS))
    if p >= 0
)


def mano_to_mediapipe(points: np.ndarray) -> np.ndarray:
    """Reorder (..., 21, D) MANO-order keypoints into MediaPipe order."""
    return np.asarray(points)[..., list(MEDIAPIPE_FROM_MANO), :]


def mediapipe_to_mano(points: np.ndarray) -> np.ndarray:
    """Reorder (..., 21, D) MediaPipe-order landmarks into MANO (ARCTIC) order."""
    return np.asarray(points)[..., list(MANO_FROM_MEDIAPIPE), :]
