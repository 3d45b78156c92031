"""MuJoCo implementation of :class:`~eadex.backends.base.SimBackend`: one MjModel, one MjData per env.

``step()`` runs ``spec.substeps`` ``mj_step`` per env on every core: the calling thread and a
thread pool each step their own chunk of envs, then steal from the others' (``_run``; ``mj_step``
releases the GIL). Each worker copies its
env's new qpos/qvel, body poses and warning counters into batched arrays right after stepping it
(while they are in its core's cache); those serve ``get_state``, ``link_poses`` and the divergence
test until the state changes. The per-env step with its copies and divergence flag, and the
contact report, run in C (:mod:`eadex.backends._mj_native`, built on first use) where a C
compiler is found, else in numpy; both give the same numbers bit for bit
(``tests/test_mujoco_native.py``), and ``native=False`` or ``EADEX_MJ_NATIVE=0`` picks numpy.
Free-joint angular velocity is body-local in MuJoCo and world frame
in the protocol; it is converted both ways (an unchanged value round-trips bit-exactly through a
batched cache). ``set_state`` resets each written env's MjData first (warm start, time, garbage of
a diverged env) and keeps its PD targets, so a trajectory depends only on state and actions.

After a step, ``link_poses`` are those of the new state (the workers run ``mj_kinematics``, a few
µs, after ``mj_step``), and ``contacts`` are the contact forces MuJoCo solved in the last
substep, at that substep's start state — what PyBullet's ``getContactPoints`` and PhysX report
too. (A full ``mj_forward`` after every step would give contacts of the new state at the price
of half a physics step per control step; after ``set_state`` one is run, so contacts there are
those of the state written.) Contacts of all envs are aggregated in one vectorised pass.

Object assistance (``set_object_assist_*``, law in ``_assist``): the object is free-jointed
(``object/root``). While some env has non-zero assistance gains, ``step`` runs the substeps one
``mj_step`` at a time and, before each, writes every assisted env's wrench from its current state
into ``qfrc_applied`` (free-joint DoFs: the world force at the body origin and the couple in the
body frame; the hinge DoF: its torque); ``qfrc_applied`` of the other envs stays zero.

Divergence (``step`` mask): MuJoCo's own bad-qpos/qvel/qacc warnings during the step, any
non-finite value, ``|qvel| > MAX_QVEL`` or ``|qpos| > MAX_QPOS`` (:func:`eadex.backends.base.exploded`).
MuJoCo's autoreset is disabled in the model, so a diverged env keeps its garbage until ``set_state``.
"""

from __future__ import annotations

import ctypes
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, wait

import mujoco
import numpy as np

from eadex.backends import _mj_native
from eadex.backends._assist import AssistController, AssistMixin
from eadex.backends._lifecycle import Lifecycle
from eadex.backends._mjcf_build import BuiltScene, build_scene
from eadex.backends.base import (
    CONTACT_TARGETS,
    MAX_QPOS,
    MAX_QVEL,
    ContactReport,
    SimState,
    exploded,
    target_columns,
)
from eadex.cores import usable_cores
from eadex.math3d import quat_conj, quat_rotate
from eadex.scene import SceneSpec

_BAD_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate (N, 3) vectors by (N, 4) wxyz quaternions, normalised here (NaN-safe)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return quat_rotate(q, v)


class MujocoBackend(Lifecycle, AssistMixin):
    """Batched MuJoCo scene for one :class:`SceneSpec` (see module docstring)."""

    #: how far from unit norm a ``set_state`` object quaternion may be (MuJoCo normalises one only
    #: when it integrates, so ``get_state`` would hand a non-unit quaternion back as written)
    STATE_QUAT_TOL = 1e-6

    def __init__(self, spec: SceneSpec, num_envs: int = 1, num_threads: int | None = None, native: bool = True) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.spec = spec
        self.num_envs = int(num_envs)
        self._b: BuiltScene = build_scene(spec)
        self.model: mujoco.MjModel = self._b.model
        self.hand_joint_names = self._b.hand_joint_names
        self.actuated_joint_names = self._b.actuated_joint_names
        self.actuated_limits = self._b.actuated_limits.copy()
        self.hand_link_names = self._b.hand_link_names
        self._datas: list[mujoco.MjData] = []
        for _ in range(self.num_envs):
            d = mujoco.MjData(self.model)
            d.qpos[:] = self._b.qpos_init
            d.ctrl[:] = self._b.ctrl_init
            mujoco.mj_forward(self.model, d)
            self._datas.append(d)
        # batched cache of (local angvel, quat) -> world angvel written by set_state (bit-exact round trip)
        self._cache_local = np.full((self.num_envs, 3), np.nan)
        self._cache_quat = np.full((self.num_envs, 4), np.nan)
        self._cache_world = np.zeros((self.num_envs, 3))
        self._warn_ids = np.array([int(w) for w in _BAD_WARNINGS])
        self._warn_views = [d.warning.number for d in self._datas]  # live views of the counters
        self._qp: np.ndarray | None = None  # (N, nq) / (N, nv) of the current state; None = re-read
        self._qv: np.ndarray | None = None
        self._xpos: np.ndarray | None = None  # (N, nbody, 3) / (N, nbody, 4) body poses; None = re-read
        self._xquat: np.ndarray | None = None
        m, n = self.model, self.num_envs  # the workers copy each stepped env's state into these
        self._out_qp, self._out_qv = np.zeros((n, m.nq)), np.zeros((n, m.nv))
        self._out_xpos, self._out_xquat = np.zeros((n, m.nbody, 3)), np.zeros((n, m.nbody, 4))
        self._out_warn = np.zeros((n, len(self._warn_views[0])), dtype=np.int64)
        self._native = _mj_native.load() if native else None
        if self._native is not None:
            self._init_native()
        nthreads = num_threads if num_threads is not None else min(usable_cores(), self.num_envs)
        self._nthreads = max(1, min(nthreads, self.num_envs))
        # the calling thread works beside the pool: one pool thread fewer to wake per call
        self._pool = ThreadPoolExecutor(self._nthreads - 1) if self._nthreads > 1 else None
        self._all_ids = list(range(self.num_envs))
        self._link_ids: dict[tuple[str, ...], np.ndarray] = {}  # link names -> body ids
        self._cols: dict[tuple[str, ...] | None, np.ndarray] = {}  # contact targets -> geom columns
        self._rng = np.random.default_rng(spec.seed)
        self._assist = AssistController(spec, self.num_envs)
        self._closed = False

    # ------------------------------------------------------------------ MuJoCo-specific access
    def mj_data(self, env: int) -> mujoco.MjData:
        """The live ``MjData`` of env ``env`` (for rendering and diagnostics; writing to it bypasses
        the protocol — call :meth:`set_state` to change state)."""
        self._check_open()
        if not 0 <= env < self.num_envs:
            raise IndexError(f"env {env} out of range [0, {self.num_envs})")
        return self._datas[env]

    @property
    def scene_index(self) -> BuiltScene:
        """Index maps of the compiled model (qpos/dof addresses, geom → contact row/column)."""
        return self._b

    @property
    def native(self) -> bool:
        """Whether the step and contact reads run in C (:mod:`eadex.backends._mj_native`) or numpy."""
        return self._native is not None

    def _init_native(self) -> None:
        """Pointers for the C calls: the model, each env's MjData and its rows of the batched arrays
        (all fixed for the backend's life: mj_resetData keeps an MjData's buffers)."""
        vp = ctypes.c_void_p
        n = self.num_envs
        self._out_bad = np.zeros(n, dtype=np.intc)  # warning count at the control step's start
        self._out_div = np.zeros(n, dtype=np.uint8)
        rows = (self._out_qp, self._out_qv, self._out_xpos, self._out_xquat, self._out_bad, self._out_div)
        self._native_env = [
            (vp(d._address), *(vp(a.ctypes.data + i * a.strides[0]) for a in rows)) for i, d in enumerate(self._datas)
        ]
        self._native_model = vp(self.model._address)
        self._native_datas = np.array([d._address for d in self._datas], dtype=np.uintp)
        self._native_row = np.ascontiguousarray(self._b.geom_row, dtype=np.intc)

    # ------------------------------------------------------------------ helpers

    # ------------------------------------------------------------------ state
    def _read(self) -> tuple[np.ndarray, np.ndarray]:
        """qpos (N, nq) and qvel (N, nv) of every env, read once per state change."""
        if self._qp is None or self._qv is None:
            self._qp = np.stack([d.qpos for d in self._datas])
            self._qv = np.stack([d.qvel for d in self._datas])
        return self._qp, self._qv

    def get_state(self) -> SimState:
        """Current state of every env (copies; object angular velocity in the world frame)."""
        self._check_open()
        qp, qv = self._read()
        st = self._b.sim_state(qp, qv)
        fd = self._b.free_dof_adr
        local, quat = qv[:, fd + 3 : fd + 6], st.object_quat
        same = np.all(self._cache_local == local, axis=1) & np.all(self._cache_quat == quat, axis=1)
        st.object_angvel[same] = self._cache_world[same]
        return st

    def set_state(self, state: SimState, env_ids: np.ndarray | None = None) -> None:
        """Write ``state`` into ``env_ids`` (all by default), reset solver history, run ``mj_forward``."""
        ids, st = self._checked_state(state, env_ids)
        hq, hv, pos, quat = st.hand_qpos, st.hand_qvel, st.object_pos, st.object_quat
        lv, av, ang, angv = st.object_linvel, st.object_angvel, st.object_angle, st.object_angle_vel
        local = _rotate(quat_conj(quat), av)
        b = self._b
        fq, fd = b.free_qpos_adr, b.free_dof_adr
        for r, i in enumerate(ids):
            d = self._datas[i]
            ctrl = d.ctrl.copy()
            mujoco.mj_resetData(self.model, d)
            d.qpos[:] = b.qpos_init
            d.qpos[b.hand_qpos_adr] = hq[r]
            d.qvel[b.hand_dof_adr] = hv[r]
            d.qpos[fq : fq + 3] = pos[r]
            d.qpos[fq + 3 : fq + 7] = quat[r]
            d.qvel[fd : fd + 3] = lv[r]
            d.qvel[fd + 3 : fd + 6] = local[r]
            d.qpos[b.hinge_qpos_adr] = ang[r]
            d.qvel[b.hinge_dof_adr] = angv[r]
            d.ctrl[:] = ctrl if np.all(np.isfinite(ctrl)) else b.ctrl_init
        self._run(self._forward_range, ids)
        self._qp = self._qv = self._xpos = self._xquat = None
        for i in ids:
            d = self._datas[i]
            self._cache_local[i] = d.qvel[fd + 3 : fd + 6]
            self._cache_quat[i] = d.qpos[fq + 3 : fq + 7]
        self._cache_world[ids] = av

    def set_joint_targets(self, targets: np.ndarray, env_ids: np.ndarray | None = None) -> None:
        """PD position targets (N, A) in ``actuated_joint_names`` order; mimic joints follow by equality."""
        ids, t = self._checked_targets(targets, env_ids)
        aid = self._b.actuator_ids
        for r, i in enumerate(ids):
            self._datas[i].ctrl[aid] = t[r]

    def _release_assist(self, env_ids: np.ndarray) -> None:
        """Clear the engine's applied assistance forces of envs whose assistance was switched off."""
        for i in env_ids:
            self._datas[i].qfrc_applied[:] = 0.0

    def _apply_assist(self) -> None:
        """Write the assistance wrench of every assisted env, from its current state, into ``qfrc_applied``."""
        ids = np.flatnonzero(self._assist.active)
        qp = np.stack([self._datas[i].qpos for i in ids])
        qv = np.stack([self._datas[i].qvel for i in ids])
        frc = self._b.assist_qfrc(self._assist, ids, qp, qv)
        for r, i in enumerate(ids.tolist()):
            self._datas[i].qfrc_applied[:] = frc[r]

    # ------------------------------------------------------------------ stepping
    def _warnings(self) -> np.ndarray:
        """(N,) how often each env's MjData has raised a bad-qpos/qvel/qacc warning since its reset."""
        return np.stack(self._warn_views)[:, self._warn_ids].sum(axis=1)

    def _step_range(self, envs: Sequence[int], nstep: int | None = None, first: bool = True, last: bool = True) -> None:
        """Step envs ``nstep`` physics steps (a control step by default). ``first``: the control step
        starts here (the C path records the warning counters); ``last``: it ends here — update the
        envs' kinematics (xpos/xquat of the new qpos) and copy qpos, qvel, body poses and warning
        counters (C: the divergence flag) into the batched ``_out_*`` arrays while the env's data is
        still in this core's cache."""
        m, datas = self.model, self._datas
        n = self.spec.substeps if nstep is None else nstep
        if self._native is not None:
            f, mp = self._native.step, self._native_model
            for i in envs:
                if f(mp, *self._native_env[i], n, first, last, MAX_QPOS, MAX_QVEL):
                    raise mujoco.FatalError(f"env {i}: {self._native.error()}")
            return
        for i in envs:
            d = datas[i]
            mujoco.mj_step(m, d, nstep=n)
            if last:
                mujoco.mj_kinematics(m, d)
                self._out_qp[i], self._out_qv[i] = d.qpos, d.qvel
                self._out_xpos[i], self._out_xquat[i] = d.xpos, d.xquat
                self._out_warn[i] = self._warn_views[i]

    def _forward_range(self, envs: Sequence[int]) -> None:
        m = self.model
        for i in envs:
            mujoco.mj_forward(m, self._datas[i])

    def _run(self, fn: Callable[[Sequence[int]], None], ids: np.ndarray | None = None) -> None:
        """Apply ``fn`` to the env ids (all envs by default), in the pool when there is one.

        Work stealing: the ids are split into one contiguous chunk per thread (the calling thread
        takes the first); each thread steps its own chunk from the front, then takes envs from the
        back of the others' until none is left. Balanced, every thread steps the same envs every
        call (their MjData stay in its core's cache); unbalanced (contacts, another job on a core),
        the call still ends within about one env's step of the ideal. The static split alone waited
        ~2 ms per control step at 64 envs on this project's 2-core VM for the slower chunk
        (``benchmarks/README.md``). Envs own their MjData, so which thread steps an env changes
        nothing in its result."""
        order = self._all_ids if ids is None else np.asarray(ids).tolist()
        k = min(self._nthreads, len(order))
        if self._pool is None or k < 2:
            fn(order)
            return
        bounds = np.linspace(0, len(order), k + 1).astype(int)
        queues = [deque(order[bounds[t] : bounds[t + 1]]) for t in range(k)]  # pops are atomic

        def drain(t: int) -> None:
            others = queues[t + 1 :] + queues[:t]
            for take in [queues[t].popleft] + [q.pop for q in others]:  # own front, then the others' backs
                while True:
                    try:
                        i = take()
                    except IndexError:  # empty: another thread may have taken its last env
                        break
                    fn((i,))

        rest = [self._pool.submit(drain, t) for t in range(1, k)]
        try:
            drain(0)
        finally:
            wait(rest)  # no env is still stepping when this returns or raises
        for f in rest:
            f.result()

    def step(self) -> np.ndarray:
        """One control step (``spec.substeps`` mj_step per env, threaded); return the diverged mask."""
        self._check_open()
        native = self._native is not None
        before = None if native else self._warnings()
        if self._assist.active.any():
            n = self.spec.substeps
            for k in range(n):
                self._apply_assist()
                self._run(lambda envs, k=k: self._step_range(envs, 1, k == 0, k == n - 1))  # type: ignore[misc]
        else:
            self._run(self._step_range)
        self._qp, self._qv, self._xpos, self._xquat = self._out_qp, self._out_qv, self._out_xpos, self._out_xquat
        if native:
            return self._out_div.astype(bool)
        after = self._out_warn[:, self._warn_ids].sum(axis=1)
        return exploded(self._qp, self._qv) | (after != before)

    # ------------------------------------------------------------------ queries
    def link_poses(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """World poses of hand links / ``object/bottom|top``: positions (N, K, 3), wxyz (N, K, 4)."""
        self._check_open()
        key = tuple(names)
        ids = self._link_ids.get(key)
        if ids is None:  # the env asks for the same few name lists every step
            for nm in key:
                if nm not in self._b.body_ids:
                    raise KeyError(f"unknown link {nm!r}; known links: {sorted(self._b.body_ids)}")
            ids = self._link_ids[key] = np.asarray([self._b.body_ids[nm] for nm in key], dtype=np.int64)
        if self._xpos is None or self._xquat is None:  # every body of every env, once per state change
            self._xpos = np.stack([d.xpos for d in self._datas])
            self._xquat = np.stack([d.xquat for d in self._datas])
        return self._xpos[:, ids], self._xquat[:, ids]

    def contacts(self, targets: Sequence[str] | None = None) -> ContactReport:
        """Summed normal contact forces per (env, row body, target) in the world frame, see
        ContactReport (of the last substep; module docstring). One vectorised pass over all envs;
        ``targets``: only those columns (the others zero)."""
        self._check_open()
        n, nb, nt = self.num_envs, len(self.hand_link_names) + 2, len(CONTACT_TARGETS)
        row, col = self._b.geom_row, self._columns(targets)
        size = n * nb * nt
        force: np.ndarray = np.zeros((size, 3))
        wpos: np.ndarray = np.zeros((size, 3))
        wsum: np.ndarray = np.zeros(size)
        if self._native is not None:
            p = ctypes.c_void_p
            self._native.contacts(
                self._native_model, p(self._native_datas.ctypes.data), n, p(self._native_row.ctypes.data),
                p(col.ctypes.data), nb, nt, p(force.ctypes.data), p(wpos.ctypes.data), p(wsum.ctypes.data),
            )  # fmt: skip
            return self._report(force, wpos, n, nb, nt)

        def wanted(g: np.ndarray) -> np.ndarray:  # a hand/object-part body touching a target column
            return ((row[g[:, 1]] >= 0) & (col[g[:, 0]] >= 0)) | ((row[g[:, 0]] >= 0) & (col[g[:, 1]] >= 0))

        env, g, fn, normal, pos = batched_normal_forces(self.model, self._datas, wanted)
        if len(fn):
            # normal points geom1 -> geom2: the force on geom2 is +fn * normal, geom1 gets the opposite.
            # One bincount per sum, both directions concatenated in np.add.at's order (bit-identical to it).
            cells, fs, ps, ws = [], [], [], []
            for body, other, sgn in ((g[:, 1], g[:, 0], 1.0), (g[:, 0], g[:, 1], -1.0)):
                r, t = row[body], col[other]
                keep = (r >= 0) & (t >= 0)
                f = fn[keep]
                cells.append((env[keep] * nb + r[keep]) * nt + t[keep])
                fs.append(sgn * f[:, None] * normal[keep])
                ps.append(np.abs(f)[:, None] * pos[keep])
                ws.append(np.abs(f))
            cell = np.concatenate(cells)
            xyz = (cell[:, None] * 3 + np.arange(3)).ravel()
            force = np.bincount(xyz, np.concatenate(fs).ravel(), minlength=3 * size).reshape(size, 3)
            wpos = np.bincount(xyz, np.concatenate(ps).ravel(), minlength=3 * size).reshape(size, 3)
            wsum = np.bincount(cell, np.concatenate(ws), minlength=size)
        has = wsum > 0
        wpos[has] /= wsum[has][:, None]
        return self._report(force, wpos, n, nb, nt)

    def _columns(self, targets: Sequence[str] | None) -> np.ndarray:
        """(ngeom,) each geom's contact-report column, -1 outside ``targets`` (all columns: None);
        C ints, kept per target list (the env asks for the same one every step)."""
        key = None if targets is None else tuple(targets)
        col = self._cols.get(key)
        if col is None:
            col = self._b.geom_col
            if key is not None:
                allowed = np.zeros(len(CONTACT_TARGETS) + 1, dtype=bool)  # the last entry: no column (-1)
                allowed[sorted(target_columns(key))] = True
                col = np.where(allowed[col], col, -1)
            col = self._cols[key] = np.ascontiguousarray(col, dtype=np.intc)
        return col

    def _report(self, force: np.ndarray, wpos: np.ndarray, n: int, nb: int, nt: int) -> ContactReport:
        return ContactReport(
            bodies=tuple(self.hand_link_names) + ("object/bottom", "object/top"),
            targets=CONTACT_TARGETS,
            force=force.reshape(n, nb, nt, 3),
            position=wpos.reshape(n, nb, nt, 3),
        )

    # ------------------------------------------------------------------ lifecycle

    def close(self) -> None:
        """Shut the thread pool down and drop the MjData; further calls raise RuntimeError."""
        if self._closed:
            return
        if self._pool is not None:
            self._pool.shutdown(wait=True)
        self._datas = []
        self._warn_views = []
        self._closed = True

    def __del__(self) -> None:
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.shutdown(wait=False)


def batched_normal_forces(
    m: mujoco.MjModel,
    datas: Sequence[mujoco.MjData],
    wanted: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Active contacts of every MjData in ``datas``, concatenated: env index (C,), geom pairs (C, 2),
    normal force (C,) (what ``mj_contactForce`` gives first), world normal geom1 -> geom2 (C, 3),
    position (C, 3). Per env only the raw arrays are read; the arithmetic is one vectorised pass.
    ``wanted``: geom pairs (C, 2) -> bool (C,), the contacts to keep (all by default), applied
    before the force arithmetic so that only those are computed."""
    geoms, adrs, dims, frames, poss, efcs, counts = [], [], [], [], [], [], []
    for d in datas:
        nc = d.ncon
        counts.append(nc)
        if nc:
            con = d.contact
            geoms.append(con.geom)
            adrs.append(con.efc_address)
            dims.append(con.dim)
            frames.append(con.frame)
            poss.append(con.pos)
        efcs.append(d.efc_force)
    total = sum(counts)
    if total == 0:
        z = np.zeros((0, 3))
        return np.zeros(0, dtype=np.int64), np.zeros((0, 2), dtype=np.int64), np.zeros(0), z, z
    env = np.repeat(np.arange(len(counts)), counts)
    efc_off = np.cumsum([0] + [len(e) for e in efcs[:-1]])
    efc = np.concatenate(efcs)
    adr = np.concatenate(adrs).astype(np.int64)
    geom = np.concatenate(geoms).astype(np.int64)
    act = adr >= 0
    if wanted is not None:
        act &= wanted(geom)
    env, adr = env[act], adr[act] + efc_off[env[act]]
    dim = np.concatenate(dims)[act]
    if m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC:
        fn = efc[adr].copy()
    else:  # pyramidal: the normal force is the sum of the 2(dim-1) facet forces (1 row when dim == 1)
        nrow = np.where(dim > 1, 2 * (dim - 1), 1)
        k = np.arange(int(nrow.max(initial=1)))
        rows = adr[:, None] + k[None, :]
        if nrow.min(initial=len(k)) == len(k):  # one condim for every contact (the usual case)
            fn = efc[rows].sum(axis=1)
        else:
            use = k[None, :] < nrow[:, None]
            fn = np.where(use, efc[np.where(use, rows, 0)], 0.0).sum(axis=1)
    frame = np.concatenate(frames)[act]
    pos = np.concatenate(poss)[act]
    return env, geom[act], fn, frame[:, :3].copy(), pos


def normal_forces(m: mujoco.MjModel, d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`batched_normal_forces` of one MjData: geom pairs (C, 2), normal force (C,), world
    normal geom1 -> geom2 (C, 3), position (C, 3)."""
    _, g, fn, normal, pos = batched_normal_forces(m, [d])
    return g, fn, normal, pos
