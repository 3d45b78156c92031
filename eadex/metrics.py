"""Evaluation metrics: the paper's success criterion and the part-wise ADD-AUC for ARCTIC sequences.

ADD-AUC is DexMachina's metric (Mandi et al., arXiv 2505.24853), which EaDex's Table 1 reports as
"ADD-AUC3". DexMachina describes it as the ADD accuracy-threshold AUC of PoseCNN (Xiang et al.,
arXiv 1711.00199) with "ADD computed for each articulated object part separately, then averaged
across parts, and finally an AUC (up to some distance threshold)"; the paper itself could not be
read here, so that wording and the 3 cm threshold and 1 mm integration step are taken from the
public implementation in ``fspinola/dexmachina`` @569f3af (``dexmachina/utils/part_add_metrics.py``:
``compute_part_add_step``, ``auc_under_threshold``), a fork of DexMachina's code. As there:

1. **ADD per part and frame**: the mean distance (m) between the part's sample points posed by the
   simulated object and posed by the demonstration (:func:`sample_part_points`: 500 per part).
2. **Per frame, the mean over the parts** (bottom and top).
3. **Over the full demo horizon**: an episode that ended early (object dropped, divergence) has
   no simulated pose for its remaining frames; those frames count as failures (ADD = ∞), so
   stopping early can never raise the score.
4. **AUC**: success(t) = the fraction of frames with ADD ≤ t on t = 0, Δ, 2Δ, …, t_max
   (Δ = 1 mm), integrated by the trapezoid rule and divided by t_max: a value in [0, 1].
   ``add_auc3`` uses t_max = 3 cm (ADD-AUC3); ``add_auc`` 10 cm (PoseCNN's range; EaDex's choice,
   DexMachina reports ADD-AUC3 only).
"""

from __future__ import annotations

import numpy as np

from eadex.demo.contacts import part_frames
from eadex.objects.config import ObjectConfig

#: AUC integration step (m) and the upper thresholds (m) of ADD-AUC and ADD-AUC3
ADD_STEP = 0.001
ADD_MAX = 0.10
ADD3_MAX = 0.03
ADD_THRESHOLDS = np.arange(0, round(ADD_MAX / ADD_STEP) + 1) * ADD_STEP
ADD3_THRESHOLDS = np.arange(0, round(ADD3_MAX / ADD_STEP) + 1) * ADD_STEP


def add_per_frame(
    points: np.ndarray, rot_a: np.ndarray, pos_a: np.ndarray, rot_b: np.ndarray, pos_b: np.ndarray
) -> np.ndarray:
    """Mean distance (m) between ``points`` (P, 3) posed by (rot_a (T, 3, 3), pos_a (T, 3)) and by pose b,
    per frame (T,)."""
    pa = np.einsum("tij,pj->tpi", rot_a, points) + pos_a[:, None]
    pb = np.einsum("tij,pj->tpi", rot_b, points) + pos_b[:, None]
    return np.linalg.norm(pa - pb, axis=-1).mean(axis=-1)


def auc(add: np.ndarray, thresholds: np.ndarray = ADD_THRESHOLDS) -> float:
    """Area under the accuracy-threshold curve: success(t) = fraction of frames with ADD ≤ t at the
    evenly spaced ``thresholds`` (from 0), trapezoid rule, divided by the last threshold
    (non-finite ADD = a failed frame)."""
    add = np.asarray(add, dtype=np.float64)
    if add.size == 0:
        raise ValueError("auc: no frames")
    t = np.asarray(thresholds, dtype=np.float64)
    if t.ndim != 1 or len(t) < 2 or t[0] != 0.0:
        raise ValueError(f"auc: thresholds must be a 1-D grid from 0, got {t[:3]}...")
    add = np.where(np.isfinite(add), add, np.inf)
    succ = np.mean(add[None, :] <= t[:, None], axis=1)
    return float(np.sum((succ[1:] + succ[:-1]) * np.diff(t)) / 2 / t[-1])


def add_auc(
    obj: ObjectConfig,
    part_points: tuple[np.ndarray, np.ndarray],
    sim: tuple[np.ndarray, np.ndarray, np.ndarray],
    demo: tuple[np.ndarray, np.ndarray, np.ndarray],
    horizon: int | None = None,
) -> dict[str, float]:
    """ADD-AUC and ADD-AUC3 of one episode against its demo (module docstring).

    ``part_points`` = (bottom, top) sample points in part frames (m); ``sim`` and ``demo`` =
    (bottom_pos (T, 3) m, bottom_quat (T, 4) wxyz, angle (T,) rad), frame-aligned; ``horizon``
    = the demo's number of frames the episode should have covered (default: the sim's length);
    frames beyond the simulated ones count as failures.
    """
    t_sim = len(sim[0])
    horizon = t_sim if horizon is None else int(horizon)
    if t_sim > horizon or len(demo[0]) != t_sim:
        raise ValueError(f"add_auc: {t_sim} simulated frames, {len(demo[0])} demo frames, horizon {horizon}")
    fa = part_frames(*sim, obj.hinge_axis, obj.hinge_origin)
    fb = part_frames(*demo, obj.hinge_axis, obj.hinge_origin)
    parts = [
        add_per_frame(p, fa.rot[:, k], fa.pos[:, k], fb.rot[:, k], fb.pos[:, k]) for k, p in enumerate(part_points)
    ]
    add = np.full(horizon, np.inf)
    add[:t_sim] = np.mean(parts, axis=0)  # per frame, the mean over the parts
    return {"add_auc": auc(add, ADD_THRESHOLDS), "add_auc3": auc(add, ADD3_THRESHOLDS)}


def sample_part_points(obj: ObjectConfig, n: int = 500, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The points of each part mesh that ADD is measured on: ``n`` of its vertices, drawn without
    repeats (seeded), or every vertex once where it has at most ``n`` (DexMachina uses 500
    vertices per part). No vertex counts twice."""
    import trimesh

    rng = np.random.default_rng(seed)
    out = []
    for path in obj.part_meshes:
        mesh = trimesh.load(path, force="mesh")
        v = np.asarray(mesh.vertices)  # type: ignore[attr-defined]
        out.append(v if len(v) <= n else v[rng.choice(len(v), size=n, replace=False)])
    return out[0], out[1]
