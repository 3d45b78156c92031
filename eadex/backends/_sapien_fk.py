"""Float64 forward kinematics of SAPIEN articulations (PhysX keeps float32 poses).

Used by :class:`~eadex.backends.sapien_backend.SapienBackend` for the link poses of a state just
written by ``set_state``, from the numbers written (so a write / read round trip is exact), and,
from ``FK_MIN_ENVS`` envs on, after a step, from the root poses and joint positions of
``PhysxCpuSystem.pack()`` batched over all envs (PhysX computes its float32 link poses from the
same joint positions; an ``entity_pose`` getter costs ~3.4 µs a link and env). Per link
(PhysX's joint frames, joint axis = x of the joint frame)::

    T_child = T_parent · pose_in_parent · J(q) · pose_in_child⁻¹

with ``J(q)`` a rotation by q (rad) about x (revolute), a translation by q (m) along x
(prismatic), or the identity (fixed). Positions in m, quaternions wxyz. Checked against PhysX's
own (float32) link poses after noisy steps: ≤ 1.3e-7 m, ≤ 3.6e-7 per quaternion component
(Allegro × box, Inspire × mixer, XHand × waffle iron, 60 noisy steps; Allegro × box in
``tests/test_sapien_backend.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien
from sapien import physx

from eadex.math3d import quat_conj, quat_rotate

Pose = tuple[np.ndarray, np.ndarray]


def pose64(pose: sapien.Pose) -> Pose:
    """A SAPIEN pose as float64 (position (3,) m, unit wxyz (4,), sign kept)."""
    q = np.asarray(pose.q, dtype=np.float64)
    return np.asarray(pose.p, dtype=np.float64), q / np.linalg.norm(q)


@dataclass(frozen=True)
class FkLink:
    """One articulation link: child = parent * pip * J(q) * pic_inv.

    Attributes:
        name: qualified link name.
        parent: index of the parent in the articulation's link list, -1 for the root.
        pip: the joint frame in the parent link (``pose_in_parent``).
        pic_inv: the child link in the joint frame (``pose_in_child`` inverted).
        kind: ``"fixed"``, ``"revolute"`` or ``"prismatic"``.
        dof: index into the articulation's qpos (-1 for fixed).
    """

    name: str
    parent: int
    pip: Pose
    pic_inv: Pose
    kind: str
    dof: int


def fk_table(art: physx.PhysxArticulation, prefix: str) -> list[FkLink]:
    """Kinematic table of ``art`` (links in articulation order, parents first), names ``prefix + link``."""
    names = [lk.name for lk in art.links]
    dofs = {j.name: k for k, j in enumerate(art.get_active_joints())}
    out = []
    for lk in art.links:
        j = lk.joint
        parent = -1 if j.parent_link is None else names.index(j.parent_link.name)
        p, q = pose64(j.pose_in_child)
        qi = quat_conj(q)
        kind = "revolute" if j.type.startswith("revolute") else str(j.type)
        if kind not in ("revolute", "prismatic"):
            kind = "fixed"
        out.append(
            FkLink(
                prefix + lk.name,
                parent,
                pose64(j.pose_in_parent),
                (-quat_rotate(qi, p), qi),
                kind,
                dofs.get(j.name, -1),
            )
        )
    return out


def _mat(pose: Pose) -> np.ndarray:
    """(4, 4) homogeneous transform of a float64 pose."""
    m = np.eye(4)
    m[:3, :3] = _rot(pose[1][None])[0]
    m[:3, 3] = pose[0]
    return m


def _rot(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of unit wxyz quaternions (..., 4)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    out[..., 2, 0], out[..., 2, 1], out[..., 2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return out


def _quat(m: np.ndarray) -> np.ndarray:
    """Unit wxyz quaternions (..., 4), w >= 0, of rotation matrices (..., 3, 3) (Shepperd: each from
    the largest of 1 + trace and the diagonal terms, so no division by a small number)."""
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    t = np.stack([m00 + m11 + m22, m00, m11, m22], axis=-1)
    k = np.argmax(t, axis=-1)
    d21, d02, d10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    s21, s02, s10 = m[..., 2, 1] + m[..., 1, 2], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 0] + m[..., 0, 1]
    cand = np.stack(
        [
            np.stack([1 + m00 + m11 + m22, d21, d02, d10], axis=-1),
            np.stack([d21, 1 + m00 - m11 - m22, s10, s02], axis=-1),
            np.stack([d02, s10, 1 - m00 + m11 - m22, s21], axis=-1),
            np.stack([d10, s02, s21, 1 - m00 - m11 + m22], axis=-1),
        ],
        axis=-2,
    )
    q = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


class FkForest:
    """Float64 forward kinematics of several articulations at once (e.g. both hands and the object
    of one env), batched over envs and over the links of equal tree depth: one 4×4 transform
    product per depth instead of a few quaternion operations per link (so its cost hardly grows
    with the number of envs). Roots come back exactly as given; every other link's quaternion is
    canonical (w >= 0)."""

    def __init__(self, tables: list[list[FkLink]], dofs: list[int]) -> None:
        links = [(t, e) for t, table in enumerate(tables) for e in table]
        first = np.cumsum([0] + [len(table) for table in tables])[:-1]
        qcol = np.cumsum([0] + list(dofs))[:-1]
        self.names = [e.name for _, e in links]
        self.index = {nm: k for k, nm in enumerate(self.names)}
        self.num_dof = int(sum(dofs))
        parent = [-1 if e.parent < 0 else int(first[t] + e.parent) for t, e in links]
        depth: list[int] = []
        for par in parent:  # tables list parents first
            depth.append(0 if par < 0 else depth[par] + 1)
        self._roots = np.array([k for k, par in enumerate(parent) if par < 0])  # one per table, in order
        if len(self._roots) != len(tables):
            raise ValueError(f"FkForest: expected one root per articulation, got {len(self._roots)} roots")
        pip = np.stack([_mat(e.pip) if e.parent >= 0 else np.eye(4) for _, e in links])
        pic = np.stack([_mat(e.pic_inv) if e.parent >= 0 else np.eye(4) for _, e in links])
        # J(q) = I + a·E1 + b·E2 with (a, b) = (cos q − 1, sin q) about x (revolute), (0, q) along x
        # (prismatic), (0, 0) (fixed): so pip·J·pic = C0 + a·C1 + b·C2 with constant C's per link
        e_cos, e_sin, e_lin = np.zeros((4, 4)), np.zeros((4, 4)), np.zeros((4, 4))
        e_cos[1, 1] = e_cos[2, 2] = 1.0
        e_sin[2, 1], e_sin[1, 2], e_lin[0, 3] = 1.0, -1.0, 1.0
        kind = [e.kind for _, e in links]
        c0 = pip @ pic
        c1 = np.where(np.array([k == "revolute" for k in kind])[:, None, None], pip @ e_cos @ pic, 0.0)
        c2 = np.stack([pip[k] @ (e_sin if kd == "revolute" else e_lin) @ pic[k] for k, kd in enumerate(kind)])
        self._levels = []
        for d in range(1, max(depth) + 1):
            idx = np.array([k for k in range(len(links)) if depth[k] == d])
            moving = np.array([kind[k] != "fixed" for k in idx])
            col = np.array([int(qcol[links[k][0]] + links[k][1].dof) if kind[k] != "fixed" else 0 for k in idx])
            rev = np.array([kind[k] == "revolute" for k in idx])
            ups = np.array([parent[k] for k in idx])
            self._levels.append((idx, ups, c0[idx], c1[idx], c2[idx], col, moving, rev))

    def poses(self, root_pos: np.ndarray, root_quat: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (N, L, 3) and wxyz (N, L, 4) of every link (``names`` order) from each
        articulation's root position (N, T, 3) and unit wxyz (N, T, 4) and the joint positions of
        all of them, concatenated in table order (N, num_dof)."""
        n, nl = len(root_pos), len(self.names)
        tf = np.zeros((n, nl, 4, 4))
        root = np.zeros((n, len(self._roots), 4, 4))
        root[..., :3, :3], root[..., :3, 3], root[..., 3, 3] = _rot(root_quat), root_pos, 1.0
        tf[:, self._roots] = root
        for idx, ups, c0, c1, c2, col, moving, rev in self._levels:
            x = np.where(moving, q[:, col], 0.0)  # (N, l) joint positions, 0 for fixed joints
            a = np.where(rev, np.cos(x) - 1.0, 0.0)
            b = np.where(rev, np.sin(x), x)
            tf[:, idx] = tf[:, ups] @ (c0 + a[..., None, None] * c1 + b[..., None, None] * c2)
        quat = _quat(tf[..., :3, :3])
        quat[:, self._roots] = root_quat
        pos = tf[..., :3, 3].copy()
        pos[:, self._roots] = root_pos
        return pos, quat
