"""Evaluation metrics: the paper's success criterion and DexMachina's ADD-AUC for ARCTIC sequences."""

from __future__ import annotations

import numpy as np

from eadex.math3d import axis_angle_to_quat, quat_mul, quat_to_mat
from eadex.objects.config import ObjectConfig

#: ADD thresholds (m) of the ADD-AUC metric (DexMachina: 1 cm … 9 cm) and of the 3 cm-capped variant.
ADD_THRESHOLDS = np.linspace(0.01, 0.09, 9)
ADD3_THRESHOLDS = np.linspace(0.01, 0.03, 3)


def top_pose(
    obj: ObjectConfig, bottom_pos: np.ndarray, bottom_quat: np.ndarray, angle: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World pose of the ``top`` part from the bottom pose (..., 3), (..., 4) and hinge angle (...)."""
    axis = np.asarray(obj.hinge_axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    origin = np.asarray(obj.hinge_origin, dtype=np.float64)
    q_rel = axis_angle_to_quat(np.asarray(angle)[..., None] * axis)
    # URDF: T_top = T_bottom · Trans(hinge_origin) · Rot(axis, angle)
    pos = np.asarray(bottom_pos) + np.einsum("...ij,j->...i", quat_to_mat(bottom_quat), origin)
    return pos, quat_mul(bottom_quat, q_rel)


def add_per_frame(
    points: np.ndarray, pos_a: np.ndarray, quat_a: np.ndarray, pos_b: np.ndarray, quat_b: np.ndarray
) -> np.ndarray:
    """Mean distance (m) between ``points`` (P, 3) posed by pose a and by pose b, per frame (T,)."""
    pa = np.einsum("tij,pj->tpi", quat_to_mat(quat_a), points) + pos_a[:, None]
    pb = np.einsum("tij,pj->tpi", quat_to_mat(quat_b), points) + pos_b[:, None]
    return np.linalg.norm(pa - pb, axis=-1).mean(axis=-1)


def auc(add: np.ndarray, thresholds: np.ndarray = ADD_THRESHOLDS) -> float:
    """Area under the success-vs-threshold curve: mean over thresholds of the fraction of frames with ADD < t."""
    add = np.asarray(add, dtype=np.float64)
    if add.size == 0:
        raise ValueError("auc: no frames")
    return float(np.mean([(add < t).mean() for t in thresholds]))


def add_auc(
    obj: ObjectConfig,
    part_points: tuple[np.ndarray, np.ndarray],
    sim: tuple[np.ndarray, np.ndarray, np.ndarray],
    demo: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> dict[str, float]:
    """ADD-AUC of a rollout against its demo: mean over the two parts (DexMachina), plus the 3 cm variant.

    ``part_points`` = (bottom, top) sample points in part frames; ``sim`` and ``demo`` =
    (bottom_pos (T,3), bottom_quat (T,4), angle (T,)).
    """
    out_full, out_3 = [], []
    poses = []
    for pos, quat, ang in (sim, demo):
        poses.append(((pos, quat), top_pose(obj, pos, quat, ang)))
    for k, pts in enumerate(part_points):
        (pa, qa), (pb, qb) = poses[0][k], poses[1][k]
        add = add_per_frame(pts, pa, qa, pb, qb)
        out_full.append(auc(add, ADD_THRESHOLDS))
        out_3.append(auc(add, ADD3_THRESHOLDS))
    return {"add_auc": float(np.mean(out_full)), "add_auc3": float(np.mean(out_3))}


def sample_part_points(obj: ObjectConfig, n: int = 500, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` surface points of each part mesh (DexMachina uses 500 vertices per part), seeded."""
    import trimesh

    rng = np.random.default_rng(seed)
    out = []
    for path in obj.part_meshes:
        mesh = trimesh.load(path, force="mesh")
        v = np.asarray(mesh.vertices)  # type: ignore[attr-defined]
        idx = rng.choice(len(v), size=min(n, len(v)), replace=len(v) < n)
        out.append(v[idx])
    return out[0], out[1]
