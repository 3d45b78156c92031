"""Human hand–object contacts per MANO link and object part, and their retargeting to robot links.

Human side: the hand surface is 16 MANO links approximated by capsules between the 21 keypoints
(the palm by capsules from the wrist to the knuckles); an object-surface sample is in contact
when it lies within ``threshold`` (10 mm) of the hand surface and is then assigned to the nearest
link (as DexMachina assigns object vertices). Per (frame, link) the contact is the centroid of its
samples on the part holding most of them, in that part's frame. Processed ARCTIC sequences carry
such per-link centroids already (world frame) and are only converted into part frames.

Robot side: each human link contact goes to the nearest robot collision link of the same finger
(``HandConfig.collision_groups``; the palm to the palm, any link when the robot lacks that finger)
at the reference pose; contacts landing on one robot link are averaged.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from eadex.demo.constants import FINGERS_MANO, NUM_MANO_JOINTS
from eadex.math3d import quat_to_mat

#: Finger (collision group) of each of the 16 MANO links.
MANO_LINK_FINGER: tuple[str, ...] = ("palm",) + tuple(
    next(f for f, ch in FINGERS_MANO.items() if j in ch[:3]) for j in range(1, NUM_MANO_JOINTS)
)
#: Capsule radii (m): palm, then proximal / middle / distal phalanx.
PALM_RADIUS = 0.012
PHALANX_RADII: tuple[float, float, float] = (0.010, 0.009, 0.008)
DEFAULT_THRESHOLD = 0.01


@dataclass(frozen=True)
class PartFrames:
    """World poses of the object's two part frames per frame: R (T, 2, 3, 3), p (T, 2, 3); 0 bottom, 1 top."""

    rot: np.ndarray
    pos: np.ndarray

    def to_part(self, points: np.ndarray, part: np.ndarray) -> np.ndarray:
        """World points (T, L, 3) into the frame of part (T, L) (0/1; -1 gives zeros)."""
        p = np.clip(part, 0, 1)
        t = np.arange(points.shape[0])[:, None]
        r, o = self.rot[t, p], self.pos[t, p]
        out = np.einsum("tlji,tlj->tli", r, points - o)
        return np.where((part >= 0)[..., None], out, 0.0)

    def to_world(self, points: np.ndarray, part: np.ndarray) -> np.ndarray:
        """Part-frame points (T, L, 3) of parts (T, L) into the world frame (zeros where part is -1)."""
        p = np.clip(part, 0, 1)
        t = np.arange(points.shape[0])[:, None]
        out = np.einsum("tlij,tlj->tli", self.rot[t, p], points) + self.pos[t, p]
        return np.where((part >= 0)[..., None], out, 0.0)


def _axis_angle_mat(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    a = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def part_frames(
    obj_pos: np.ndarray,
    obj_quat: np.ndarray,
    angle: np.ndarray,
    hinge_axis: tuple[float, float, float],
    hinge_origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> PartFrames:
    """Part frames from the bottom pose (T, 3)/(T, 4 wxyz) and angle (T,): T_top = T_bottom·[Rot(axis, angle), origin].

    The top frame sits at ``hinge_origin`` (EaDex assets; ARCTIC's hinge passes through the origin,
    axis (0, 0, -1))."""
    r_b = quat_to_mat(obj_quat)
    r_t = r_b @ _axis_angle_mat(np.asarray(hinge_axis), np.asarray(angle, np.float64))
    p_t = obj_pos + r_b @ np.asarray(hinge_origin, np.float64)
    return PartFrames(np.stack([r_b, r_t], 1), np.stack([np.asarray(obj_pos, np.float64), p_t], 1))


@dataclass(frozen=True)
class HumanContacts:
    """One side's contacts per MANO link (MANO joint order, 0 = palm): pos (T, 16, 3) in the part frame,
    part (T, 16) 0 bottom / 1 top / -1 none."""

    pos: np.ndarray
    part: np.ndarray

    @property
    def num_frames(self) -> int:
        """Number of frames T."""
        return int(self.part.shape[0])


#: Processed ARCTIC (DexMachina) link order -> MANO joint order: palm, thumb 1-3, index, middle, ring, pinky.
PROCESSED_LINK_TO_MANO: tuple[int, ...] = (0, 13, 14, 15, 1, 2, 3, 4, 5, 6, 10, 11, 12, 7, 8, 9)


def from_processed_links(links: np.ndarray, frames: PartFrames) -> HumanContacts:
    """Convert processed-ARCTIC ``contact_links_{side}`` (T, 16, 4: world xyz, part 1 top / 2 bottom / 0 none).

    The processed file orders links palm, thumb, index, middle, ring, pinky (3 each; checked against
    the keypoints); the result is in MANO joint order like :func:`from_keypoints`."""
    links = np.asarray(links, np.float64)
    if links.ndim != 3 or links.shape[1:] != (NUM_MANO_JOINTS, 4):
        raise ValueError(f"contact_links: expected shape (T, 16, 4), got {links.shape}")
    links = links[:, np.argsort(PROCESSED_LINK_TO_MANO)]
    pid = np.rint(links[..., 3]).astype(int)
    part = np.select([pid == 2, pid == 1], [0, 1], -1)
    return HumanContacts(frames.to_part(links[..., :3], part), part)


def capsules(kp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hand capsules of (T, 21, 3) keypoints: ends a, b (T, C, 3), radii (C,), MANO link (C,)."""
    seg: list[tuple[int, int, float, int]] = [(0, k, PALM_RADIUS, 0) for k in (1, 4, 7, 10, 13)]
    seg += [(1, 10, PALM_RADIUS, 0), (4, 7, PALM_RADIUS, 0)]
    for chain in FINGERS_MANO.values():
        for i in range(3):
            seg.append((chain[i], chain[i + 1], PHALANX_RADII[i], chain[i]))
    ia = [s[0] for s in seg]
    ib = [s[1] for s in seg]
    return kp[:, ia], kp[:, ib], np.array([s[2] for s in seg]), np.array([s[3] for s in seg])


def load_mesh(path: str | Path) -> trimesh.Trimesh:
    """A part mesh file as one :class:`trimesh.Trimesh` (clear error otherwise)."""
    m = trimesh.load(str(path), force="mesh")
    if not isinstance(m, trimesh.Trimesh) or len(m.faces) == 0:
        raise ValueError(f"{path}: not a triangle mesh")
    return m


def surface_samples(mesh: trimesh.Trimesh | str | Path, count: int = 1500, seed: int = 0) -> np.ndarray:
    """(N, 3) points on a part mesh surface: its vertices plus ``count`` even samples (seeded)."""
    m = mesh if isinstance(mesh, trimesh.Trimesh) else load_mesh(mesh)
    pts, _ = trimesh.sample.sample_surface_even(m, count, seed=seed)
    return np.concatenate([np.asarray(m.vertices), np.asarray(pts)], 0)


def _segment_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances (P, C) of points x (P, 3) to segments a-b (C, 3)."""
    ab = b - a
    denom = np.maximum((ab * ab).sum(-1), 1e-12)  # (C,)
    ax = x[:, None] - a[None]  # (P, C, 3)
    u = np.clip((ax * ab[None]).sum(-1) / denom[None], 0.0, 1.0)
    return np.linalg.norm(ax - u[..., None] * ab[None], axis=-1)


def from_keypoints(
    kp: np.ndarray,
    part_points: tuple[np.ndarray, np.ndarray],
    frames: PartFrames,
    threshold: float = DEFAULT_THRESHOLD,
) -> HumanContacts:
    """Contacts of one hand's keypoints (T, 21, 3) with part surface samples (bottom, top) in part frames."""
    kp = np.asarray(kp, np.float64)
    t_len = kp.shape[0]
    pos = np.zeros((t_len, NUM_MANO_JOINTS, 3))
    part = -np.ones((t_len, NUM_MANO_JOINTS), dtype=int)
    counts = np.zeros((t_len, NUM_MANO_JOINTS, 2))
    sums = np.zeros((t_len, NUM_MANO_JOINTS, 2, 3))
    margin = threshold + PALM_RADIUS
    for pi, pts in enumerate(part_points):
        # hand in the part frame (the samples stay put): a bounding-box prefilter, then exact distances
        local_kp = np.einsum("tji,tkj->tki", frames.rot[:, pi], kp - frames.pos[:, pi, None])
        a, b, rad, link = capsules(local_kp)
        lo, hi = local_kp.min(1) - margin, local_kp.max(1) + margin
        for t in range(t_len):
            near = np.nonzero(np.all((pts >= lo[t]) & (pts <= hi[t]), axis=1))[0]
            if near.size == 0:
                continue
            x = pts[near]
            d = _segment_distance(x, a[t], b[t]) - rad
            c = np.argmin(d, 1)
            hit = d[np.arange(len(near)), c] < threshold
            if not hit.any():
                continue
            lk = link[c[hit]]
            np.add.at(counts[t, :, pi], lk, 1.0)
            np.add.at(sums[t, :, pi], lk, x[hit])
    has = counts.sum(-1) > 0
    best = np.argmax(counts, -1)
    t_idx, l_idx = np.nonzero(has)
    bp = best[t_idx, l_idx]
    part[t_idx, l_idx] = bp
    pos[t_idx, l_idx] = sums[t_idx, l_idx, bp] / counts[t_idx, l_idx, bp][:, None]
    return HumanContacts(pos, part)


@dataclass(frozen=True)
class RobotContacts:
    """Retargeted contacts: qualified robot links, pos (T, L, 3) in the part frame, part (T, L)."""

    links: tuple[str, ...]
    pos: np.ndarray
    part: np.ndarray


def retarget_contacts(
    human: HumanContacts,
    frames: PartFrames,
    link_names: tuple[str, ...],
    link_groups: tuple[str, ...],
    link_world: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Map one side's human link contacts onto robot links with groups and world centres (T, L, 3).

    Returns pos (T, L, 3) in part frames and part (T, L) (-1 where a robot link gets no contact)."""
    t_len, n_l = link_world.shape[0], len(link_names)
    groups = np.asarray(link_groups)
    sums = np.zeros((t_len, n_l, 2, 3))
    counts = np.zeros((t_len, n_l, 2))
    world = frames.to_world(human.pos, human.part)
    rows = np.arange(t_len)
    for j in range(NUM_MANO_JOINTS):
        cand = np.nonzero(groups == MANO_LINK_FINGER[j])[0]
        if cand.size == 0:
            cand = np.arange(n_l)
        active = human.part[:, j] >= 0
        if not active.any():
            continue
        d = np.linalg.norm(link_world[:, cand] - world[:, j, None], axis=-1)
        pick = cand[np.argmin(d, 1)]
        p = np.clip(human.part[:, j], 0, 1)
        r, li, pp = rows[active], pick[active], p[active]
        np.add.at(sums, (r, li, pp), human.pos[active, j])
        np.add.at(counts, (r, li, pp), 1.0)
    part = np.where(counts.sum(-1) > 0, np.argmax(counts, -1), -1)
    safe = np.clip(part, 0, 1)
    c = np.take_along_axis(counts, safe[..., None], -1)[..., 0]
    s = np.take_along_axis(sums, safe[..., None, None].repeat(3, -1), 2)[:, :, 0]
    pos = np.where((part >= 0)[..., None], s / np.maximum(c, 1.0)[..., None], 0.0)
    return pos, part
