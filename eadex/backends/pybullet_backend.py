"""PyBullet implementation of :class:`~eadex.backends.base.SimBackend`: one ``p.DIRECT`` client per env.

Modules: loading and index maps in ``_pybullet_build``, the stable-PD control in ``_pybullet_pd``,
state, stepping and contacts here.

Choices (matched to the MuJoCo backend, see ``_mjcf_build``):

* One DIRECT client per env, not several envs offset in one client. Measured (4 bimanual
  Allegro envs, ``stepSimulation`` only, CPU time, loaded 2-core machine): one shared client was
  0.98–1.3× as fast as four clients, noisy, while the per-env Python PD work is the same either
  way; but a shared client couples the envs (Bullet solves all islands together with one
  residual; perturbing env 0 moved env 1's object by 0.9 mm within 100 steps), a NaN in one env
  poisons all, and a diverged env could not be rebuilt alone. Envs stay independent here.
  PyBullet holds the GIL in every call, so threads cannot step clients in parallel; from 16
  envs ``eadex.backends.make`` splits the envs over worker processes instead (``subproc``).
* Hands: ``loadURDF(useFixedBase=True)`` at the world origin with ``URDF_USE_SELF_COLLISION |
  ..._EXCLUDE_PARENT`` (parent/child pairs filtered as in MuJoCo) and ``URDF_USE_INERTIA_FROM_FILE``;
  then ``setCollisionFilterPair`` switches off same-group and finger-vs-palm pairs (every pair of a
  hand without ``spec.hand_self_collision``). Object: free base, inertia from file, no self collision.
* PD in physical units (N·m/rad, N/m): every default motor is disabled (``VELOCITY_CONTROL``,
  force 0, on hand, mimic and hinge joints) and each physics step applies ``TORQUE_CONTROL``
  torques of a *stable PD* (Tan et al. 2011): ``τ = kp (q* − q − dt q̇) − kv (q̇ + dt q̈)``, clipped
  to the force limit, with ``q̈`` predicted from the hand's joint-space dynamics
  ``(M + dt·kv) q̈ = kp (q* − q − dt q̇) − kv q̇ + τ_gc − bias`` (``calculateMassMatrix`` /
  ``calculateInverseDynamics``). ``kv`` thus acts implicitly, as in MuJoCo's ``implicitfast``
  position actuators; explicit ``kp e − kv q̇`` torques are unstable here (kv·dt/M_jj reaches
  10²–10³ on the finger joints at 1/120 s). Free-space step responses match MuJoCo's (same
  10–90 % rise times). Static gain is exactly ``kp`` against every load in the prediction
  (gravity, the hand's own dynamics). LIMITATION: a load the prediction does not know (a contact)
  meets a joint stiffness of only about ``kp·M_jj/(M_jj + dt·kv)``: measured 0.2 % of kp on the
  test thumb pressed on the platform (0.14 rad deflection for 0.005 N·m), ~80 % on the wrist
  translations; pressed fingers deflect, then spring back at ~kp·e/kv (in a noisy Allegro press on
  the lid: median |q̇| 8 rad/s vs MuJoCo's 1.4). A torque law that ignores the contact cannot be
  much stiffer (≈ 2·M_jj/(dt·kv)·kp) and stay stable, and Bullet's velocity motors do not help:
  against a contact, PGS raises a motor's impulse by only m_eff·Δv per iteration (0.06 of a
  0.92 N·m cap after 50 iterations, measured; the Dantzig/MLCP solvers leave motors to PGS).
  A contact-aware prediction (the last step's contacts added to it over a friction-cone active
  set) gave exact static gains in contact but was 2–6× slower and not robust in multi-finger
  presses (Inspire: 4 divergences in 400 noisy steps), so it was removed.
  URDF joint damping ``d`` of the hand joints is moved into the same implicit solve. PD targets are
  clipped to the joint limits, so the implicit PD stops a joint at its limit instead of driving it
  through Bullet's limit constraint (which only acts once the limit is passed).
* Mimic joints (PyBullet ignores ``<mimic>``): an equality ``q_m = mult·q_src + offset`` on the
  predicted end-of-step positions, solved with the PD prediction (KKT); its multiplier is applied
  as a torque on both joints (clipped to the finger force limit), like MuJoCo's joint equality.
* Gravity compensation: ``spec.gravity_compensation · G(q)`` joint torques, ``G`` from
  ``calculateInverseDynamics(q, 0, 0)`` (the same as MuJoCo's per-body ``gravcomp`` forces at the
  COMs mapped through the Jacobians), not clipped.
* Bullet's defaults that MuJoCo lacks are switched off: linear/angular damping 0.04 → 0, sleeping,
  joint velocity clamp 100 → 1e4. Friction: hands, object, ground 1.0, platform
  ``spec.platform.friction`` (Bullet multiplies the pair's coefficients; MuJoCo uses the platform's by geom priority).
* Frames: PyBullet's base pose and velocity are those of the base link's inertial (COM) frame,
  and ``getLinkState``'s link-frame output is single precision; every pose here is computed in
  double precision from the COM frames and the links' local inertial frames. Quaternions are
  xyzw at the PyBullet edge and wxyz everywhere else. The COM <-> bottom-frame conversion rounds
  (~1e-17); like the MuJoCo backend, a per-env cache makes an unchanged state round-trip
  bit-exactly (the values written are returned while PyBullet still holds what they became).
* ``set_state`` rebuilds the env's contact caches (see :meth:`PybulletBackend.set_state`) so the
  trajectory after it depends only on the state written and the targets.
* Contacts come from ``getContactPoints`` after the last physics step: ``normalForce`` (index 9)
  along ``contactNormalOnB`` (index 7, pointing from B to A) acts on A, its opposite on B; the
  reported point is the midpoint of the two surface points (MuJoCo's contact position).
* Speed (``benchmarks/README.md``): envs go through a control step in chunks of ``ENV_CHUNK``;
  per physics step the PD math is numpy over the chunk's envs and hands (``_pybullet_pd``), and
  each client is read right after its ``stepSimulation`` while its data is still in the CPU
  caches (joint states, inverse dynamics and mass matrix for the next physics step; after the
  last one also the object and ``getContactPoints``). That read is a state cache: ``get_state``,
  the next step's first PD and the divergence check use it, ``set_state`` refreshes it. Stepping a
  client directly (``client_ids``) bypasses it. ``contacts()`` sums the points of all envs in one
  vectorised pass.
* Object assistance (``set_object_assist_*``): see ``_pybullet_assist``; while an env is
  assisted, every env's object is read after every physics step (not only the last), the wrench
  being computed from the state at the start of each physics step.
* Memory: a DIRECT client costs ~25 MB (PyBullet's two 8.5 MB command buffers and Bullet's pools,
  fixed in C++) once its TinyRenderer plugin is unloaded (~10 MB more, see ``_pybullet_build``).
  Several envs per client would share that, but are not independent: co-located envs separated
  by collision bits differed from the same env in its own client from the first control step,
  even with ``minimumSolverIslandSize=1`` and ``solverResidualThreshold=0`` (each object by
  ~1e-7 m, growing to O(1) within 10 steps; ``benchmarks/README.md``). So: one client per env.
  What makes that cheap is copy-on-write: most of a client's memory is written at connect and
  load and never again, so split over workers forked from one template process
  (``FORK_WORKERS``, ``_fork_template``; Linux) a worker owns ~2.3 MB per env instead of ~26.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pybullet as p

from eadex.backends._assist import AssistController, AssistMixin
from eadex.backends._lifecycle import Lifecycle
from eadex.backends._pybullet_assist import assist_wrench, send_assist
from eadex.backends._pybullet_build import (
    Frames,
    HandIndex,
    build_client,
    index_hand,
    index_object,
    inertial_frame,
    link_names,
)
from eadex.backends._pybullet_pd import DynamicsReader, pd_groups, pd_torques, send_torques
from eadex.backends._state import contact_report, initial_state
from eadex.backends.base import (
    CONTACT_TARGETS,
    ContactReport,
    SimState,
    exploded,
    target_columns,
)
from eadex.joints import JointLayout
from eadex.math3d import cross, wxyz_to_xyzw, xyzw_to_wxyz
from eadex.scene import SceneSpec, validate_scene

_COL = {name: i for i, name in enumerate(CONTACT_TARGETS)}
#: envs stepped together through all physics steps of a control step (PD batched over them, their
#: clients' data still in the CPU caches at the next physics step)
ENV_CHUNK = 8


class PybulletBackend(Lifecycle, AssistMixin):
    """Batched PyBullet scene for one :class:`SceneSpec` (see module docstring).

    Args:
        spec: the scene.
        num_envs: number of environments (one DIRECT client each).
    """

    #: ``stepSimulation`` and the PD's queries hold the GIL: ``eadex.backends.make`` splits many
    #: envs over worker processes (``eadex/backends/subproc.py``)
    GIL_BOUND = True
    #: its workers are forked from one template process that built their clients, so the memory per
    #: client that Bullet fills at connect and never writes again exists once (``_fork_template``)
    FORK_WORKERS = True
    #: how far from unit norm a ``set_state`` object quaternion may be (PyBullet renormalises none)
    STATE_QUAT_TOL = 1e-6

    def __init__(self, spec: SceneSpec, num_envs: int = 1) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.spec = spec
        self.num_envs = n = int(num_envs)
        self._closed = False
        self._clients: list[int] = []
        self._hands: list[HandIndex] = []
        validate_scene(spec)  # refused here, before p.loadURDF (which can crash on e.g. two root links)
        #: actuated <-> full hand-joint vectors (names, mimic table, initial pose)
        self.joints = JointLayout.from_spec(spec)
        try:
            for _ in range(n):
                self._clients.append(self._build_client())
            self._index()
        except BaseException:
            self._disconnect_all()
            self._closed = True
            raise
        init_q = self.joints.initial_actuated(spec, self.actuated_limits)
        self._targets = np.tile(init_q, (n, 1))
        self._diverged = np.zeros(n, dtype=bool)
        self._stale_contacts = np.zeros(n, dtype=bool)
        self._last_contacts: list[tuple] = [()] * n  # getContactPoints after the last physics step
        # state cache (what PyBullet holds, read right after writing or stepping an env; valid where
        # _fresh): per env a DynamicsReader row (per hand q, q̇, bias, G in PyBullet DoF order) and
        # the hands' mass matrices at that state; object COM pose (wxyz) / velocity, hinge angle / rate
        self._fresh = np.zeros(n, dtype=bool)
        rd = self._reader()
        self._vec = np.zeros((n, rd.width))
        self._mass = np.zeros((n, rd.mass_width))
        self._obj = np.zeros((n, 15))  # com pos 3, wxyz 4, lin 3, ang 3, angle, rate
        # per env: the raw COM pose/velocity read back after set_state (13) and the protocol values
        # written (13); get_state returns the latter while PyBullet still holds the former
        self._fc_raw = np.zeros((n, 13))
        self._fc_val = np.zeros((n, 13))
        self._fc_has = np.zeros(n, dtype=bool)
        self._rng = np.random.default_rng(spec.seed)
        self._assist = AssistController(spec, n)
        self.set_state(initial_state(spec, self.joints.expand(init_q), n))

    # ------------------------------------------------------------------ building
    def _build_client(self) -> int:
        """Connect a DIRECT client and load the scene into it (body ids are the same in every client)."""
        c, self._bodies, self._hand_bodies = build_client(self.spec)
        return c

    def _index(self) -> None:
        """Collect joint/link maps, gains, limits and frames from client 0."""
        c = self._clients[0]
        spec = self.spec
        self._hands = [index_hand(c, body, h) for h, body in zip(spec.hands, self._hand_bodies)]
        #: qualified link -> (body, link index)
        self._link_keys: dict[str, tuple[int, int]] = {}
        for h, hand in zip(spec.hands, self._hands):
            for i, nm in link_names(c, hand.body):
                self._link_keys[h.qualify(nm)] = (hand.body, i)
        obj = self._bodies["object"]
        self._hinge, self._top = index_object(c, obj, spec)
        self._link_keys["object/bottom"] = (obj, -1)
        self._link_keys["object/top"] = (obj, self._top)
        self._frame_row = {key: k for k, key in enumerate(self._link_keys)}
        com, quat = zip(*(inertial_frame(c, b, i) for b, i in self._link_keys.values()))
        self._frames = Frames(np.asarray(com, dtype=np.float64), np.asarray(quat, dtype=np.float64))
        self._base_frame = self._frames_of(["object/bottom"])
        self._plans: dict[tuple[str, ...], tuple[list[tuple[int, list[int], bool]], np.ndarray, Frames]] = {}

        self.hand_joint_names = self.joints.names
        self.actuated_joint_names = self.joints.actuated_names
        self.actuated_limits = np.concatenate(
            [np.stack([hd.lower[hd.act_dof], hd.upper[hd.act_dof]], axis=1) for hd in self._hands]
        ).reshape(-1, 2)
        self.hand_link_names = tuple(
            h.qualify(nm) for h, hd in zip(spec.hands, self._hands) for nm in hd.collision_links
        )
        self._report_bodies = self.hand_link_names + ("object/bottom", "object/top")
        self._pds = pd_groups(self._hands, spec.timestep)
        # columns of the full hand-joint vector's q and q̇ in a DynamicsReader row (per hand q, q̇, bias, G)
        start = np.cumsum([0] + [4 * len(h.dof_joints) for h in self._hands])
        self._q_cols = np.concatenate([s + h.state_dof for s, h in zip(start, self._hands)])
        self._qd_cols = np.concatenate([s + len(h.dof_joints) + h.state_dof for s, h in zip(start, self._hands)])
        # links whose collision filter set_state re-inserts (see _reset_contact_cache)
        self._filter_links = [
            (b, link) for b in [obj, *self._hand_bodies] for link in range(-1, p.getNumJoints(b, physicsClientId=c))
        ]

        # contact maps: (body, link) -> report row / target column, as flat lookup tables
        nbody = p.getNumBodies(physicsClientId=c)
        self._nlink = 1 + max(p.getNumJoints(b, physicsClientId=c) for b in range(nbody))
        self._row_of = np.full(nbody * self._nlink, -1, dtype=np.int64)
        self._col_of = np.full(nbody * self._nlink, -1, dtype=np.int64)
        for k, nm in enumerate(self._report_bodies):
            self._row_of[self._key(*self._link_keys[nm])] = k
        for b in self._hand_bodies:
            self._col_of[self._key(b, -1) : self._key(b, -1) + self._nlink] = _COL["hand"]
        platform = self._bodies["platform"]
        self._col_of[self._key(platform, -1) : self._key(platform, -1) + self._nlink] = _COL["platform"]
        self._col_of[self._key(obj, -1)] = _COL["object/bottom"]
        self._col_of[self._key(obj, self._top)] = _COL["object/top"]

    def _key(self, body: int, link: int) -> int:
        """Index of (body, link) in the contact lookup tables."""
        return body * self._nlink + link + 1

    def _frames_of(self, names: Sequence[str]) -> Frames:
        """The inertial frames of qualified links ``names``."""
        rows = [self._frame_row[n] for n in names]
        return Frames(self._frames.com[rows], self._frames.quat[rows])

    # ------------------------------------------------------------------ PyBullet-specific access
    @property
    def client_ids(self) -> tuple[int, ...]:
        """The ``physicsClientId`` of each env (for benchmarks and diagnostics; stepping them directly
        bypasses the PD, the mimic coupling and the backend's state cache: ``set_state`` afterwards)."""
        self._check_open()
        return tuple(self._clients)

    # ------------------------------------------------------------------ helpers

    def _reader(self) -> DynamicsReader:
        return DynamicsReader(self._hands, self.spec.gravity_compensation)

    def _read_env(
        self, e: int, reader: DynamicsReader, rows: list[tuple[float, ...]], last: bool, read_obj: bool = False
    ) -> None:
        """Read env ``e`` right after it was written or stepped, while its client's data is in the
        CPU caches: hand states and dynamics; with ``last`` also the object and the contacts, with
        ``read_obj`` the object."""
        c = self._clients[e]
        reader.add(c)
        if last or read_obj:
            obj = self._bodies["object"]
            pos, orn = p.getBasePositionAndOrientation(obj, physicsClientId=c)
            lin, ang = p.getBaseVelocity(obj, physicsClientId=c)
            a, av = p.getJointState(obj, self._hinge, physicsClientId=c)[:2]
            rows.append((*pos, orn[3], orn[0], orn[1], orn[2], *lin, *ang, a, av))
        if last:
            self._last_contacts[e] = p.getContactPoints(physicsClientId=c)

    def _store(self, ids: list[int], reader: DynamicsReader, rows: list[tuple[float, ...]]) -> None:
        """Write what :meth:`_read_env` collected for envs ``ids`` into the cache."""
        if not ids:
            return
        vec, mass = reader.stack()
        in_order = len(ids) == self.num_envs and all(e == i for i, e in enumerate(ids))
        idx: slice | list[int] = slice(None) if in_order else ids  # a slice where it is every env in order
        self._vec[idx], self._mass[idx] = vec, mass
        if rows:
            self._obj[idx] = rows
            self._fresh[idx] = True

    def _read(self, ids: Sequence[int] | np.ndarray) -> None:
        """Refresh the whole cache of envs ``ids`` (any order) from PyBullet."""
        reader, rows = self._reader(), list[tuple[float, ...]]()
        ids = [int(e) for e in ids]
        for e in ids:
            self._read_env(e, reader, rows, last=True)
        self._store(ids, reader, rows)

    # ------------------------------------------------------------------ state
    def get_state(self) -> SimState:
        """Current state of every env (bottom-frame pose and origin velocity, world angular velocity)."""
        self._check_open()
        stale = np.flatnonzero(~self._fresh)
        if len(stale):
            self._read(stale)
        o = self._obj
        cp, cq, cl, ca = o[:, 0:3], o[:, 3:7], o[:, 7:10], o[:, 10:13].copy()
        pos, quat = self._base_frame.link_from_com(cp[:, None], cq[:, None])
        pos, quat = pos[:, 0], quat[:, 0]
        # v_origin = v_com + ω × (origin − com)
        lin = cl + cross(ca, pos - cp)
        same = self._fc_has & np.all(o[:, :13] == self._fc_raw, axis=1)
        if same.any():
            v = self._fc_val[same]
            pos[same], quat[same], lin[same], ca[same] = v[:, 0:3], v[:, 3:7], v[:, 7:10], v[:, 10:13]
        return SimState(
            hand_qpos=self._vec[:, self._q_cols],
            hand_qvel=self._vec[:, self._qd_cols],
            object_pos=pos,
            object_quat=quat,
            object_linvel=lin,
            object_angvel=ca,
            object_angle=o[:, 13].copy(),
            object_angle_vel=o[:, 14].copy(),
        )

    def set_state(self, state: SimState, env_ids: np.ndarray | None = None) -> None:
        """Write ``state`` into ``env_ids`` (all by default); PD targets are kept.

        A diverged env's client is rebuilt first; otherwise the env's contact caches are dropped
        (Bullet warm-starts its solver from them), so the trajectory depends only on state and
        targets. Until the next ``step`` the env's :meth:`contacts` are zero.
        """
        ids, st = self._checked_state(state, env_ids)
        hq, hv, pos, quat = st.hand_qpos, st.hand_qvel, st.object_pos, st.object_quat
        lv, av, ang, angv = st.object_linvel, st.object_angvel, st.object_angle, st.object_angle_vel
        cpos, cquat = self._base_frame.com_from_link(pos[:, None], quat[:, None])
        cpos, cquat = cpos[:, 0], cquat[:, 0]
        clin = lv + cross(av, cpos - pos)
        cxyzw = wxyz_to_xyzw(cquat)
        obj = self._bodies["object"]
        for r, e in enumerate(ids):
            if self._diverged[e]:
                p.disconnect(self._clients[e])
                self._clients[e] = self._build_client()
                self._diverged[e] = False
            c = self._clients[e]
            kw = {"physicsClientId": c}
            for hand, sl in zip(self._hands, self.joints.hand_full):
                qs, vs = hq[r, sl], hv[r, sl]
                for col, d in enumerate(hand.state_dof):
                    p.resetJointState(hand.body, hand.dof_joints[d], qs[col], vs[col], **kw)
            p.resetBasePositionAndOrientation(obj, cpos[r].tolist(), cxyzw[r].tolist(), **kw)
            p.resetBaseVelocity(obj, clin[r].tolist(), av[r].tolist(), **kw)
            p.resetJointState(obj, self._hinge, ang[r], angv[r], **kw)
            self._reset_contact_cache(c)
            self._stale_contacts[e] = True
            self._last_contacts[e] = ()
        self._read(ids)
        self._fc_raw[ids] = self._obj[ids, :13]
        self._fc_val[ids] = np.concatenate([pos, quat, lv, av], axis=1)
        self._fc_has[ids] = True

    def _reset_contact_cache(self, c: int) -> None:
        """Drop the persistent contact manifolds (solver warm start) of client ``c``."""
        # Re-inserting every collision object removes its broadphase pairs and their manifolds.
        for body, link in self._filter_links:
            p.setCollisionFilterGroupMask(body, link, -1, -1, physicsClientId=c)

    def set_joint_targets(self, targets: np.ndarray, env_ids: np.ndarray | None = None) -> None:
        """PD position targets (N, A) in ``actuated_joint_names`` order (not clipped); mimic joints follow."""
        ids, t = self._checked_targets(targets, env_ids)
        self._targets[ids] = t

    def step(self) -> np.ndarray:
        """One control step (``spec.substeps`` physics steps per env); return the (N,) diverged mask."""
        self._check_open()
        bad = self._diverged.copy()
        active = np.flatnonzero(~bad)
        stale = active[~self._fresh[active]]
        if len(stale):  # not in normal use: set_state and step leave every active env read
            self._read(stale)
        stepped = active
        self._fresh[stepped] = False  # until read after the last physics step
        self._fc_has[stepped] = False
        self._stale_contacts[stepped] = False
        with np.errstate(all="ignore"):
            for start in range(0, len(stepped), ENV_CHUNK):
                active = stepped[start : start + ENV_CHUNK]
                for sub in range(self.spec.substeps):
                    if not len(active):
                        break
                    failed = self._physics_step(active, last=sub == self.spec.substeps - 1)
                    bad[failed] = True
                    active = active[~bad[active]]
            for e in stepped[bad[stepped]]:
                self._last_contacts[e] = ()
            ok = stepped[~bad[stepped]]
            if len(ok):
                bad[ok] = self._exploded(ok)
        self._diverged |= bad
        return bad

    def _physics_step(self, active: np.ndarray, last: bool) -> np.ndarray:
        """PD torques from the cached dynamics and one ``stepSimulation`` for envs ``active``
        (ascending), each client read again right after its step; the envs that failed (a PyBullet
        error or a singular PD prediction)."""
        every = len(active) == self.num_envs
        vec = self._vec if every else self._vec[active]
        mass = self._mass if every else self._mass[active]
        targets = self._targets if every else self._targets[active]
        ok = np.ones(len(active), dtype=bool)
        comp, dt = self.spec.gravity_compensation, self.spec.timestep
        taus: list[list[list[float]]] = [[] for _ in active]  # per env, per hand
        for g in self._pds:
            tau, good = pd_torques(g, vec, mass, targets, dt, comp)
            for t, per_hand in zip(taus, tau.tolist()):
                t += per_hand
            ok &= good
        assisting = bool(self._assist.active.any())
        wrench: dict[int, tuple[list[float], list[float]]] = {}
        if assisting and self._assist.active[active].any():
            aid = active[self._assist.active[active]]
            f, origin = assist_wrench(self._assist, aid, self._obj[aid], self._base_frame)
            wrench = dict(zip(aid.tolist(), zip(f.tolist(), origin.tolist())))
        obj, hinge = self._bodies["object"], self._hinge
        reader, rows = self._reader(), list[tuple[float, ...]]()
        done: list[int] = []
        for i in np.flatnonzero(ok).tolist():
            e = int(active[i])
            c = self._clients[e]
            try:
                for hand, forces in zip(self._hands, taus[i]):
                    send_torques(c, hand, forces)
                if e in wrench:
                    send_assist(c, obj, hinge, *wrench[e])
                p.stepSimulation(physicsClientId=c)
                self._read_env(e, reader, rows, last, assisting)
                done.append(e)
            except p.error:
                ok[i] = False
                reader.truncate(len(done))
                del rows[len(done) :]
        self._store(done, reader, rows)
        return active[~ok]

    def _exploded(self, ids: np.ndarray) -> np.ndarray:
        """(len(ids),) non-finite or exploding cached state."""
        o = self._obj[ids]
        vec = self._vec[ids]
        vel = np.concatenate([o[:, 7:13], o[:, 14:15], vec[:, self._qd_cols]], axis=1)
        rest = np.concatenate([o[:, 0:7], o[:, 13:14], vec[:, self._q_cols]], axis=1)
        return exploded(rest, vel)

    # ------------------------------------------------------------------ queries
    def _plan(self, names: tuple[str, ...]) -> tuple[list[tuple[int, list[int], bool]], np.ndarray, Frames]:
        """How to read the poses of ``names`` (cached per name tuple): per body (body, its link
        indices >= 0, whether its base is wanted), each column's index in the read order, the
        columns' inertial frames."""
        plan = self._plans.get(names)
        if plan is not None:
            return plan
        for nm in names:
            if nm not in self._link_keys:
                raise KeyError(f"unknown link {nm!r}; known links: {sorted(self._link_keys)}")
        by_body: dict[int, list[tuple[int, int]]] = {}
        for col, nm in enumerate(names):
            b, link = self._link_keys[nm]
            by_body.setdefault(b, []).append((col, link))
        groups: list[tuple[int, list[int], bool]] = []
        read_of = np.zeros(len(names), dtype=np.int64)
        reads = 0
        for b, cols in by_body.items():
            base = [col for col, link in cols if link < 0]
            read_of[base] = reads  # one base read serves every base column
            reads += bool(base)
            links = [(col, link) for col, link in cols if link >= 0]
            for col, _ in links:
                read_of[col] = reads
                reads += 1
            groups.append((b, [link for _, link in links], bool(base)))
        plan = (groups, read_of, self._frames_of(names))
        if len(self._plans) < 64:
            self._plans[names] = plan
        return plan

    def link_poses(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """World poses of hand links / ``object/bottom|top``: positions (N, K, 3), wxyz (N, K, 4)."""
        self._check_open()
        groups, read_of, frames = self._plan(tuple(names))
        rows: list[list[float]] = []
        for c in self._clients:
            row: list[float] = []
            for b, links, base in groups:
                if base:
                    pos, orn = p.getBasePositionAndOrientation(b, physicsClientId=c)
                    row += (*pos, *orn)
                if links:
                    for s in p.getLinkStates(b, links, computeForwardKinematics=1, physicsClientId=c):
                        row += (*s[0], *s[1])
            rows.append(row)
        raw = np.asarray(rows, dtype=np.float64).reshape(self.num_envs, -1, 7)[:, read_of]
        return frames.link_from_com(raw[..., :3], xyzw_to_wxyz(raw[..., 3:]))

    def contacts(self, targets: Sequence[str] | None = None) -> ContactReport:
        """Summed normal contact forces per (env, row body, target) in the world frame (last physics
        step), one vectorised pass over the contact points of all envs; ``targets``: only those
        columns (the others zero)."""
        self._check_open()
        nb, nt = len(self._report_bodies), len(CONTACT_TARGETS)
        col_of = self._col_of
        if targets is not None:
            allowed = np.zeros(nt + 1, dtype=bool)  # the last entry: a key without a column (-1)
            allowed[sorted(target_columns(targets))] = True
            col_of = np.where(allowed[col_of], col_of, -1)
        pts = []
        for e in range(self.num_envs):
            if self._stale_contacts[e] or self._diverged[e]:
                continue
            pts += [(e, cp[1], cp[3], cp[2], cp[4], cp[9], *cp[7], *cp[5], *cp[6]) for cp in self._last_contacts[e]]
        a = np.asarray(pts, dtype=np.float64).reshape(-1, 15)
        a = a[a[:, 5] != 0.0]
        env = a[:, 0].astype(np.int64)
        ids = a[:, 1:5].astype(np.int64)
        key_a = ids[:, 0] * self._nlink + ids[:, 1] + 1  # see _key
        key_b = ids[:, 2] * self._nlink + ids[:, 3] + 1
        fn = a[:, 5]

        def cells(body: np.ndarray, other: np.ndarray) -> np.ndarray:
            r, t = self._row_of[body], col_of[other]
            return np.where((r >= 0) & (t >= 0), (env * nb + r) * nt + t, -1)

        # force on A is +fn · n (n points from B to A); B gets the opposite
        f = fn[:, None] * a[:, 6:9]
        mid = 0.5 * (a[:, 9:12] + a[:, 12:15])
        w = np.abs(fn)
        cell = np.concatenate([cells(key_a, key_b), cells(key_b, key_a)])
        return contact_report(
            self._report_bodies,
            self.num_envs,
            cell,
            np.concatenate([f, -f]),
            np.concatenate([mid, mid]),
            np.concatenate([w, w]),
        )

    # ------------------------------------------------------------------ lifecycle

    def _disconnect_all(self) -> None:
        for c in self._clients:
            try:
                p.disconnect(c)
            except p.error:
                pass
        self._clients = []

    def close(self) -> None:
        """Disconnect every client; further calls raise RuntimeError."""
        if self._closed:
            return
        self._disconnect_all()
        self._closed = True

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            self._disconnect_all()
