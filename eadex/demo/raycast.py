"""Vectorised ray casting against capsules, triangles and a plane (numpy only, no renderer).

The virtual RGB-D camera (:mod:`eadex.demo.virtual_camera`) uses it to render depth where the
capture pipeline reads it and to test whether a keypoint is occluded. A :class:`Scene` holds the
geometry of one instant in one frame (metres, usually the camera frame): hand capsules (spheres
swept along the bones), the object's triangles and an optional plane (the table). Rays are
origins ``o`` (N, 3) and unit directions ``d`` (N, 3); a hit is the smallest ray parameter
``t > t_min`` (metres along ``d``), ``inf`` where nothing is hit, together with the ``owner`` id of
the primitive hit (-1 for none). Large ray sets are tested only against the primitives whose
projected bounding box overlaps the ray's query box (``cast_culled``), so the cost stays at
(rays × nearby primitives), not (rays × all primitives).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eadex.math3d import cross

#: owner ids used by the capture simulation
OWNER_RIGHT, OWNER_LEFT, OWNER_OBJECT, OWNER_PLANE = 0, 1, 2, 3


@dataclass(frozen=True)
class Scene:
    """Geometry of one instant in one frame (m).

    Capsules: segment ends ``cap_a``/``cap_b`` (C, 3), radii ``cap_r`` (C,), owners (C,).
    Triangles: first vertex ``tri_v0`` (F, 3) and edges ``tri_e1``/``tri_e2`` (F, 3), owners (F,).
    Plane: points x with ``plane_n · x = plane_d`` (``plane_n`` None for no plane).
    """

    cap_a: np.ndarray
    cap_b: np.ndarray
    cap_r: np.ndarray
    cap_owner: np.ndarray
    tri_v0: np.ndarray
    tri_e1: np.ndarray
    tri_e2: np.ndarray
    tri_owner: np.ndarray
    plane_n: np.ndarray | None = None
    plane_d: float = 0.0

    @staticmethod
    def build(
        capsules: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        triangles: tuple[np.ndarray, np.ndarray] | None = None,
        plane: tuple[np.ndarray, float] | None = None,
    ) -> Scene:
        """From capsules (a, b, r, owner), triangles (vertices (F, 3, 3), owner (F,)) and a plane (n, d)."""
        a, b, r, own = (np.asarray(x) for x in capsules)
        if triangles is None:
            tv, town = np.zeros((0, 3, 3)), np.zeros(0, int)
        else:
            tv, town = np.asarray(triangles[0], np.float64), np.asarray(triangles[1], int)
        n = None if plane is None else np.asarray(plane[0], np.float64)
        return Scene(
            cap_a=np.asarray(a, np.float64),
            cap_b=np.asarray(b, np.float64),
            cap_r=np.asarray(r, np.float64),
            cap_owner=np.asarray(own, int),
            tri_v0=tv[:, 0],
            tri_e1=tv[:, 1] - tv[:, 0],
            tri_e2=tv[:, 2] - tv[:, 0],
            tri_owner=town,
            plane_n=n,
            plane_d=0.0 if plane is None else float(plane[1]),
        )


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def ray_capsule(
    o: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray, r: np.ndarray, t_min: float = 1e-6
) -> np.ndarray:
    """Hit distance of rays (o, d) with capsules (a, b, r), all broadcast together; ``inf`` on a miss.

    Closed form (cylinder body, else the nearer end sphere), after I. Quilez's capsule
    intersection; ``d`` must be unit length.
    """
    ba = b - a
    oa = o - a
    baba = _dot(ba, ba)
    bard = _dot(ba, d)
    baoa = _dot(ba, oa)
    rdoa = _dot(d, oa)
    oaoa = _dot(oa, oa)
    qa = baba - bard * bard
    qb = baba * rdoa - baoa * bard
    qc = baba * oaoa - baoa * baoa - r * r * baba
    h = qb * qb - qa * qc
    with np.errstate(divide="ignore", invalid="ignore"):
        t_body = (-qb - np.sqrt(np.maximum(h, 0.0))) / qa
        y = baoa + t_body * bard
        body_ok = (h >= 0) & (qa > 1e-12) & (y > 0) & (y < baba) & (t_body > t_min)
        # end spheres: test both, keep the nearer valid one
        out = np.where(body_ok, t_body, np.inf)
        for c in (a, b):
            oc = o - c
            sb = _dot(d, oc)
            sc = _dot(oc, oc) - r * r
            sh = sb * sb - sc
            ts = -sb - np.sqrt(np.maximum(sh, 0.0))
            ok = (sh >= 0) & (ts > t_min)
            out = np.minimum(out, np.where(ok, ts, np.inf))
    return out


def ray_triangle(
    o: np.ndarray, d: np.ndarray, v0: np.ndarray, e1: np.ndarray, e2: np.ndarray, t_min: float = 1e-6
) -> np.ndarray:
    """Möller–Trumbore hit distance of rays (o, d) with triangles (v0, e1, e2), broadcast; ``inf`` on a miss."""
    p = cross(d, e2)
    det = _dot(e1, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - v0
        u = _dot(s, p) * inv
        q = cross(s, e1)
        v = _dot(d, q) * inv
        t = _dot(e2, q) * inv
    ok = (np.abs(det) > 1e-14) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > t_min)
    return np.where(ok, t, np.inf)


def ray_plane(o: np.ndarray, d: np.ndarray, n: np.ndarray, c: float, t_min: float = 1e-6) -> np.ndarray:
    """Hit distance of rays (N, 3) with the plane n·x = c; ``inf`` when parallel or behind."""
    den = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (c - o @ n) / den
    return np.where((np.abs(den) > 1e-12) & (t > t_min), t, np.inf)


def _reduce(t_pair: np.ndarray, ray: np.ndarray, owner: np.ndarray, t: np.ndarray, own: np.ndarray) -> None:
    """Fold per-(ray, primitive) hits into the per-ray nearest hit ``t`` and its ``own``er, in place."""
    hit = np.isfinite(t_pair)
    if not hit.any():
        return
    t_pair, ray, owner = t_pair[hit], ray[hit], owner[hit]
    order = np.lexsort((t_pair, ray))  # per ray, nearest first
    ray, t_pair, owner = ray[order], t_pair[order], owner[order]
    first = np.r_[True, ray[1:] != ray[:-1]]
    ray, t_pair, owner = ray[first], t_pair[first], owner[first]
    closer = t_pair < t[ray]
    t[ray[closer]] = t_pair[closer]
    own[ray[closer]] = owner[closer]


def _start(scene: Scene, o: np.ndarray, d: np.ndarray, t_min: float) -> tuple[np.ndarray, ...]:
    """Rays as float arrays (o broadcast to d's (N, 3)) and their nearest hit (N,) and owner (N,)
    so far: the ground plane's, or none (``inf``, -1)."""
    d = np.asarray(d, np.float64)
    o = np.broadcast_to(np.asarray(o, np.float64), d.shape)
    t = np.full(d.shape[0], np.inf)
    own = np.full(d.shape[0], -1, int)
    if scene.plane_n is not None:
        t = ray_plane(o, d, scene.plane_n, scene.plane_d, t_min)
        own = np.where(np.isfinite(t), OWNER_PLANE, -1)
    return o, d, t, own


def _keep_nearer(t: np.ndarray, own: np.ndarray, t_all: np.ndarray, owners: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per ray, the nearer of the hit so far (``t``, ``own``) and the nearest of ``t_all`` (N, P),
    whose primitives belong to ``owners`` (P,)."""
    k = np.argmin(t_all, axis=1)
    tk = t_all[np.arange(len(k)), k]
    better = tk < t
    return np.where(better, tk, t), np.where(better, owners[k], own)


def cast(scene: Scene, o: np.ndarray, d: np.ndarray, t_min: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit (N,) and owner (N,) of rays o (N, 3) or (3,), d (N, 3) against every primitive."""
    o, d, t, own = _start(scene, o, d, t_min)
    if len(scene.cap_r):
        tc = ray_capsule(o[:, None], d[:, None], scene.cap_a[None], scene.cap_b[None], scene.cap_r[None], t_min)
        t, own = _keep_nearer(t, own, tc, scene.cap_owner)
    if len(scene.tri_owner):
        tt = ray_triangle(o[:, None], d[:, None], scene.tri_v0[None], scene.tri_e1[None], scene.tri_e2[None], t_min)
        t, own = _keep_nearer(t, own, tt, scene.tri_owner)
    return t, own


def cast_culled(
    scene: Scene,
    o: np.ndarray,
    d: np.ndarray,
    ray_group: np.ndarray,
    group_boxes: np.ndarray,
    cap_boxes: np.ndarray,
    tri_boxes: np.ndarray,
    t_min: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray]:
    """Like :func:`cast`, testing ray group g only against primitives whose box overlaps ``group_boxes[g]``.

    Boxes are (…, 4) ``[u_min, v_min, u_max, v_max]`` in any common 2D parametrisation (image pixels
    here); a primitive box must contain every ray of a group that can hit it (``ray_group`` (N,) int).
    """
    o, d, t, own = _start(scene, o, d, t_min)
    order = np.argsort(ray_group, kind="stable")
    groups, starts, counts = np.unique(ray_group[order], return_index=True, return_counts=True)
    gb = group_boxes[groups]
    for boxes, kind in ((cap_boxes, "cap"), (tri_boxes, "tri")):
        if len(boxes) == 0:
            continue
        ov = (
            (boxes[None, :, 0] <= gb[:, None, 2])
            & (boxes[None, :, 2] >= gb[:, None, 0])
            & (boxes[None, :, 1] <= gb[:, None, 3])
            & (boxes[None, :, 3] >= gb[:, None, 1])
        )
        gi, pi = np.nonzero(ov)
        if gi.size == 0:
            continue
        # expand each (group, primitive) pair to every ray of that group
        cnt = counts[gi]
        rep_start = np.repeat(starts[gi], cnt)
        offs = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        ray = order[rep_start + offs]
        prim = np.repeat(pi, cnt)
        if kind == "cap":
            tp = ray_capsule(o[ray], d[ray], scene.cap_a[prim], scene.cap_b[prim], scene.cap_r[prim], t_min)
            _reduce(tp, ray, scene.cap_owner[prim], t, own)
        else:
            tp = ray_triangle(o[ray], d[ray], scene.tri_v0[prim], scene.tri_e1[prim], scene.tri_e2[prim], t_min)
            _reduce(tp, ray, scene.tri_owner[prim], t, own)
    return t, own
