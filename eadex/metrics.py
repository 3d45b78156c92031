"""Evaluation metrics: the paper's success criterion and DexMachina's ADD-AUC for ARCTIC sequences."""

from __future__ import annotations

import numpy as np

from eadex.demo.contacts import part_frames
from eadex.objects.config import ObjectConfig

#: ADD thresholds (m) of the ADD-AUC metric (DexMachina: 1 cm … 9 cm) and of the 3 cm-capped variant.
ADD_THRESHOLDS = np.linspace(0.01, 0.09, 9)
ADD3_THRESHOLDS = np.linspace(0.01, 0.03, 3)


def add_per_frame(
    points: np.ndarray, rot_a: np.ndarray, pos_a: np.ndarray, rot_b: np.ndarray, pos_b: np.ndarray
) -> np.ndarray:
    """Mean distance (m) between ``points`` (P, 3) posed by (rot_a (T, 3, 3), pos_a (T, 3)) and by pose b,
    per frame (T,)."""
    pa = np.einsum("tij,pj->tpi", rot_a, points) + pos_a[:, None]
    pb = np.einsum("tij,pj->tpi", rot_b, points) + pos_b[:, None]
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
    fa = part_frames(*sim, obj.hinge_axis, obj.hinge_origin)
    fb = part_frames(*demo, obj.hinge_axis, obj.hinge_origin)
    out_full, out_3 = [], []
    for k, pts in enumerate(part_points):
        add = add_per_frame(pts, fa.rot[:, k], fa.pos[:, k], fb.rot[:, k], fb.pos[:, k])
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
