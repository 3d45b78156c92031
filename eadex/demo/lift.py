"""Lift 2D hand landmarks to 3D camera-frame keypoints (paper eq. 1 + MediaPipe world landmarks).

The wrist is back-projected, ``x = (u − cx) z / fx, y = (v − cy) z / fy``, with a robust depth:
the median of the valid pixels in a window around the wrist after rejecting outliers (MAD).
The other 20 keypoints come from MediaPipe's metric world landmarks (origin near the hand centre),
rotated into the camera frame and anchored at the wrist. The rotation is estimated either

* ``"rays"`` (default): the rotation that makes the anchored world landmarks project onto the
  detected 2D landmarks — orthogonal iteration (Lu, Hager & Mjolsness 2000) about the fixed wrist:
  alternate projecting each point onto its pixel ray and a Kabsch fit; needs only wrist depth;
* ``"kabsch"``: Kabsch of the world landmarks onto depth-back-projected landmarks where depth is
  valid (≥ 4 points), which suffers from finger-surface offsets and self-occlusion in depth;
* ``"surface"``: "rays", then the hand's distance along the wrist ray is re-estimated from the
  depth at *every* landmark (:func:`surface_wrist_depth`): a depth camera sees the skin, not the
  joint centre, and around the wrist pixel it sees the forearm (2.5–6 cm in front of the joint when
  the forearm points at the camera). Each landmark's depth plus the hand model's radius at that
  joint (the capsule radii of :mod:`eadex.demo.contacts`: palm 12 mm, phalanges 10/9/8 mm) minus
  its depth offset from the wrist in the rotated skeleton votes for the wrist depth; the estimate
  is the trimmed median of the votes (occluded landmarks vote too near, flying pixels too far).
  Then the rotation is solved again about the new wrist (twice).

On synthetic views (tests/test_demo_lift.py) "rays" gives a lower rotation/keypoint error than
"kabsch"; on the modelled D435 captures (``benchmarks/capture_error.py``) "surface" removes most
of the wrist bias that "rays" has (the ``floor`` column).
Camera frame: x right, y down, z forward (OpenCV / RealSense).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from eadex.demo.contacts import PALM_RADIUS, PHALANX_RADII
from eadex.demo.frames import Intrinsics
from eadex.demo.skeleton import kabsch

#: (21,) hand-model radius (m) at each MediaPipe landmark (thickest capsule ending there): the depth
#: between the skin a camera sees and the joint centre; the wrist's (0) is unused (forearm surface).
KEYPOINT_RADIUS_M: np.ndarray = np.array([0.0] + [PALM_RADIUS, *PHALANX_RADII] * 5)


def backproject(u: np.ndarray | float, v: np.ndarray | float, z: np.ndarray | float, k: Intrinsics) -> np.ndarray:
    """Pixel (u, v) at depth z (m) → camera-frame point(s) (..., 3), paper eq. 1."""
    u, v, z = np.asarray(u, np.float64), np.asarray(v, np.float64), np.asarray(z, np.float64)
    return np.stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z], axis=-1)


def project(points: np.ndarray, k: Intrinsics) -> np.ndarray:
    """Camera-frame points (..., 3) → pixels (..., 2)."""
    p = np.asarray(points, np.float64)
    return np.stack([k.fx * p[..., 0] / p[..., 2] + k.cx, k.fy * p[..., 1] / p[..., 2] + k.cy], axis=-1)


def robust_depth(
    depth: np.ndarray, u: float, v: float, radius: int = 5, min_valid: int = 3, max_depth: float = 10.0
) -> float | None:
    """Robust depth (m) at (u, v): median of the nearest large depth cluster in a (2r+1)² window.

    The cluster is 3-MAD trimmed; None when fewer than ``min_valid`` valid pixels remain.
    """
    h, w = depth.shape
    iu, iv = int(round(u)), int(round(v))
    if not (0 <= iu < w and 0 <= iv < h):
        return None
    win = depth[max(iv - radius, 0) : iv + radius + 1, max(iu - radius, 0) : iu + radius + 1].ravel()
    win = win[np.isfinite(win) & (win > 0) & (win < max_depth)]
    if win.size < min_valid:
        return None
    # split the sorted depths at gaps > 2 cm; the nearest cluster holding >= 25 % of the valid pixels
    # wins (the hand is in front of the background; flying pixels make only tiny clusters)
    win = np.sort(win)
    clusters = np.split(win, np.flatnonzero(np.diff(win) > 0.02) + 1)
    big = [c for c in clusters if c.size >= max(min_valid, 0.25 * win.size)]
    best = big[0] if big else max(clusters, key=lambda c: c.size)
    med = np.median(best)
    mad = 1.4826 * np.median(np.abs(best - med))
    keep = best[np.abs(best - med) <= max(3.0 * mad, 0.01)]
    return float(np.median(keep)) if keep.size >= min_valid else None


def _rays(pixels: np.ndarray, k: Intrinsics) -> np.ndarray:
    d = np.stack([(pixels[:, 0] - k.cx) / k.fx, (pixels[:, 1] - k.cy) / k.fy, np.ones(len(pixels))], 1)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def rotation_from_rays(
    world: np.ndarray, pixels: np.ndarray, wrist: np.ndarray, k: Intrinsics, iterations: int = 30
) -> np.ndarray:
    """Rotation R with ``wrist + R (world_i − world_0)`` on the pixel rays (orthogonal iteration)."""
    q = world - world[0]
    rays = _rays(pixels, k)
    proj = rays[:, :, None] * rays[:, None, :]  # (N, 3, 3) ray projectors

    def solve(r: np.ndarray) -> tuple[np.ndarray, float]:
        for _ in range(iterations):
            p = wrist + q @ r.T
            tgt = np.einsum("nij,nj->ni", proj, p)  # closest points on the rays
            r = kabsch_rotation_about(q, tgt - wrist)
        p = wrist + q @ r.T
        err = float(np.linalg.norm(project(p, k) - pixels, axis=1).mean())
        return r, err

    # MediaPipe world landmarks are roughly camera-aligned: start from identity and from weak perspective
    starts = [np.eye(3), kabsch_rotation_about(q, rays * wrist[2] / rays[:, 2:3] - wrist)]
    return min((solve(r0) for r0 in starts), key=lambda x: x[1])[0]


def kabsch_rotation_about(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Rotation R minimising Σ‖R src_i − dst_i‖² (both about the origin, no translation)."""
    u, _, vt = np.linalg.svd(src.T @ dst)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    return vt.T @ np.diag([1.0, 1.0, d]) @ u.T


def rotation_from_depth(world: np.ndarray, pixels: np.ndarray, depth: np.ndarray, k: Intrinsics) -> np.ndarray | None:
    """Kabsch rotation of the world landmarks onto depth-back-projected landmarks (None: < 4 valid)."""
    pts, idx = [], []
    for i, (u, v) in enumerate(pixels):
        z = robust_depth(depth, u, v, radius=2)
        if z is not None:
            pts.append(backproject(u, v, z, k))
            idx.append(i)
    if len(idx) < 4:
        return None
    r, _ = kabsch(world[idx], np.stack(pts))
    return r


@dataclass(frozen=True)
class Hand3D:
    """Camera-frame 3D keypoints (21, 3) m in MediaPipe order, the wrist depth and the reprojection error."""

    keypoints: np.ndarray
    wrist_depth: float
    rotation: np.ndarray
    reprojection_px: float
    method: str


def lift_hand(
    pixels: np.ndarray,
    world: np.ndarray,
    depth: np.ndarray,
    k: Intrinsics,
    method: Literal["rays", "kabsch", "surface"] = "rays",
    radius: int = 5,
) -> Hand3D | None:
    """3D keypoints from 2D landmarks (21, 2) px + world landmarks (21, 3) m + depth; None without wrist depth."""
    pixels, world = np.asarray(pixels, np.float64), np.asarray(world, np.float64)
    if pixels.shape != (21, 2) or world.shape != (21, 3):
        raise ValueError(f"expected pixels (21, 2) and world landmarks (21, 3), got {pixels.shape}, {world.shape}")
    z = robust_depth(depth, pixels[0, 0], pixels[0, 1], radius=radius)
    if z is None:
        return None
    wrist = backproject(pixels[0, 0], pixels[0, 1], z, k)
    r = None
    if method == "kabsch":
        r = rotation_from_depth(world, pixels, depth, k)
    elif method not in ("rays", "surface"):
        raise ValueError(f"method must be 'rays', 'kabsch' or 'surface', got {method!r}")
    if r is None:
        r = rotation_from_rays(world, pixels, wrist, k)
    if method == "surface":
        for _ in range(2):
            zs = surface_wrist_depth(world, pixels, depth, r)
            if zs is None:
                break
            z = zs
            wrist = backproject(pixels[0, 0], pixels[0, 1], z, k)
            r = rotation_from_rays(world, pixels, wrist, k)
    kp = wrist + (world - world[0]) @ r.T
    err = float(np.linalg.norm(project(kp, k) - pixels, axis=1).mean())
    return Hand3D(keypoints=kp, wrist_depth=z, rotation=r, reprojection_px=err, method=method)


def surface_wrist_depth(
    world: np.ndarray, pixels: np.ndarray, depth: np.ndarray, r: np.ndarray, min_votes: int = 4
) -> float | None:
    """Wrist depth (m) from the depth seen at landmarks 1–20 (``"surface"`` lifting, module docstring).

    Landmark i votes ``depth_i + KEYPOINT_RADIUS_M[i] − (R (world_i − world_0))_z``; the result is
    the median of the votes after a 3-MAD trim (at least ±1 cm kept). None with fewer than
    ``min_votes`` votes. (Tried on the modelled captures of benchmarks/capture_error.py, box, seed 0:
    the trimmed median gives a wrist error of 18/15 mm (right/left), the upper mode of the votes
    23/13 mm, palm landmarks only 18/14 mm with larger fingertip errors; "rays" 25/20 mm.)
    """
    dz = ((world - world[0]) @ r.T)[:, 2]
    votes = []
    for i in range(1, 21):
        zi = robust_depth(depth, pixels[i, 0], pixels[i, 1], radius=2)
        if zi is not None:
            votes.append(zi + KEYPOINT_RADIUS_M[i] - dz[i])
    if len(votes) < min_votes:
        return None
    v = np.asarray(votes)
    med = np.median(v)
    mad = 1.4826 * np.median(np.abs(v - med))
    return float(np.median(v[np.abs(v - med) <= max(3.0 * mad, 0.01)]))
