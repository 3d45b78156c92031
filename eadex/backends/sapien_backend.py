"""SAPIEN 3 (PhysX CPU) implementation of :class:`~eadex.backends.base.SimBackend`.

Modules: scene building and the physical constants in ``_sapien_build``, float64 forward
kinematics in ``_sapien_fk``; drives, mimic coupling, state and contacts here.

Layout: one ``sapien.Scene`` with its own ``PhysxCpuSystem`` per env and no render system, ever
(URDF ``<visual>`` elements are stripped before SAPIEN's loader sees them). Measured on this
2-core machine (CPU time, two Allegro hands + box): per-env scenes 3.4k / 2.1k env-substeps/s
at 4 / 16 envs, one shared scene with envs 2 m apart 2.8k / 2.6k; co-located envs separated by
collision bits fell behind at 32 envs (cross-env broad phase) and cap at 32. Sharing gains
nothing clear, costs float32 precision through the world offsets, and couples envs; per-env
scenes keep every env independent and bit-identical for equal inputs. ``scene.step`` holds the
GIL, so envs are stepped one after the other (a thread pool measured slower).

Every URDF is parsed and validated by :func:`eadex.scene.load_scene_urdfs` before SAPIEN sees it.

Each scene holds: a ground plane (z = 0, collision only), the platform (static box), each hand
(URDF, root link fixed at the world origin, ``<mimic>`` NOT turned into a tendon) and the object
(URDF, free root ``bottom``, passive undriven ``hinge``). Physical parameters (constants in ``_sapien_build``):
PhysX PGS (TGS reports a spurious joint velocity on a drive holding a static load), timestep
``spec.timestep``, ``SOLVER_ITERATIONS`` per articulation, sleeping off, joint friction and link
damping 0 (SAPIEN defaults 0.05), link speed caps raised, friction ``FRICTION`` on hands, object
and ground and ``spec.platform.friction`` on the platform (PhysX does not use it as is below 1:
PlatformSpec), restitution 0, SAPIEN's default contact offset (1 cm) and rest offset (0).

Drives: PhysX articulation drives in ``force`` mode, ``set_drive_properties(kp, kv,
force_limit)`` with the config's gains: force = kp (q* - q) - kv q' in N or N·m (tests: static
sag = m g / kp, a step response that follows the torque-PD ODE). Mimic joints get their own
drive with the finger gains and target ``mult * q_src* + offset`` (PhysX fixed tendons measured
unstable on the Inspire hand); the settled residual is ~1e-7 rad, up to ~0.011 rad transiently.

Gravity compensation: 1.0 -> ``disable_gravity`` on every hand link; a fraction c -> gravity
stays on and each hand link gets ``-c m g`` at its COM before every substep.

Collision groups (``_collision_words``): SAPIEN kills a shape pair when ``word2 & word2 != 0``
and ``word3`` is equal, so each (hand, group) gets a word2 bit and palm links also carry every
finger bit of their hand; without ``spec.hand_self_collision`` all links of a hand share one
more bit. Parent/child links never collide (PhysX articulation default).

State: PhysX's root linear velocity is the COM's; the protocol's is the ``bottom`` origin's
(converted both ways). ``set_state`` zeroes joint accelerations (the solver reads the last
ones), and until an env's next ``step``, ``get_state`` and ``link_poses`` return the written
float64 numbers (links by float64 forward kinematics) instead of PhysX's float32 copies, so a
round trip is exact. Replaying from a written state reproduces a trajectory bit for bit in the
usual case, not always: PhysX keeps history that ``set_state`` cannot clear when two
articulations (e.g. both hands) are in contact, and also after fast motion without any contact
(an object slid at 10 m/s for 2 steps, then written back: 6.6e-5 rad/s apart at the first step;
at 0.5 m/s, equal over 20 steps). Replays then differ at float32 noise that contact chaos can grow.

Contacts come from ``get_contacts()`` after the last substep (like MuJoCo: the last physics
step's forces, not a sum over substeps). A point's ``impulse`` is the normal impulse acting on
``bodies[0]`` (tests: resting box, fingertip on a lid); force = impulse / timestep on
``bodies[0]`` and minus that on ``bodies[1]``, summed in a canonical order. Rows are the hand
collision links in depth-first URDF order (as MuJoCo and PyBullet), then the object parts.
After ``set_state`` an env reports no contacts until its next ``step``.

Object assistance (``set_object_assist_*``, ``_sapien_assist``): while some env is assisted,
``step`` runs substep by substep over all envs, each assisted env's wrench computed from its
object state read from PhysX before each substep.

Divergence (``step`` mask): :func:`eadex.backends.base.exploded` of the state (non-finite,
``|qvel| > MAX_QVEL`` or ``|qpos| > MAX_QPOS``). A diverged env is not stepped again and stays flagged until
``set_state`` writes it.

Speed (``benchmarks/README.md``): each env's ``PhysxCpuSystem.pack()`` (root poses and velocities,
qpos, qvel of every articulation in one float32 buffer; layout checked against the getters at
construction, the getters are the fallback) is taken right after its last substep and after
``set_state``; ``get_state`` and the divergence check slice those rows for all envs at once (the
values are PhysX's, as the getters return them). ``contacts()`` gathers the touching points of all
envs, then sums them in one vectorised pass; the cost left is SAPIEN's per-object Python access
(~2.5 µs per contact pair, ~0.8 µs per point). ``link_poses`` after a step: from ``FK_MIN_ENVS``
envs on, float64 kinematics of those rows in one batched pass (``_sapien_fk.FkForest``) instead
of an ``entity_pose`` getter per link and env (64 envs: 14.6 → 4.4 ms a control step).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields

import numpy as np
import sapien

from eadex.backends._assist import AssistController, AssistMixin
from eadex.backends._lifecycle import Lifecycle
from eadex.backends._sapien_assist import assist_wrench, object_rows, send_assist
from eadex.backends._sapien_build import SapienEnv, build_env, collision_words, pack_offsets, state_row
from eadex.backends._sapien_fk import FkForest, fk_table, pose64
from eadex.backends._state import contact_report, initial_state
from eadex.backends.base import (
    CONTACT_TARGETS,
    ContactReport,
    SimState,
    exploded,
    target_columns,
)
from eadex.joints import JointLayout
from eadex.math3d import cross, quat_rotate, quat_to_mat
from eadex.scene import SceneSpec, load_scene_urdfs

_COL = {name: i for i, name in enumerate(CONTACT_TARGETS)}
#: from this many envs on, ``link_poses`` after a step is float64 forward kinematics of the packed
#: state rows, all envs in one batched pass (``_sapien_fk.FkForest``; it agrees with PhysX's float32
#: link poses to ≤ 1.3e-7 m); below, one ``entity_pose`` getter per link and env. Measured
#: (Allegro × box, 60 links, 2 cores): the batched pass 0.53 ms at 1 env, 2.8 ms at 64; the getters
#: ~3.4 µs per link and env (36 links a step: 0.12 ms at 1 env, 7.8 ms at 64). So the same env's
#: link poses (and the keypoint and contact terms built on them) differ at the 1e-7 level between a
#: batch below and one from this size on; envs within a batch stay independent either way.
FK_MIN_ENVS = 8
_COL_HAND = _COL["hand"]
_ZERO3 = np.zeros(3, dtype=np.float32)


class SapienBackend(Lifecycle, AssistMixin):
    """Batched SAPIEN 3 scene for one :class:`SceneSpec` (see module docstring)."""

    #: PhysX's CPU step is called with the GIL held: ``eadex.backends.make`` splits many envs over
    #: worker processes (``eadex/backends/subproc.py``); each gets >= ENVS_PER_WORKER (8) envs, so
    #: its link poses come from the same path (``FK_MIN_ENVS``) as in one process
    GIL_BOUND = True
    #: how far from unit norm a ``set_state`` object quaternion may be (written as float32 poses)
    STATE_QUAT_TOL = 1e-3

    def __init__(self, spec: SceneSpec, num_envs: int = 1) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if spec.gravity_compensation < 0:
            raise ValueError(f"SceneSpec.gravity_compensation must be >= 0, got {spec.gravity_compensation}")
        self.spec = spec
        self.num_envs = int(num_envs)
        self._closed = False
        self._rng = np.random.default_rng(spec.seed)
        self._models = load_scene_urdfs(spec)  # hands, then the object: refused before SAPIEN sees them
        self._words = collision_words(spec, self._models)
        self._envs: list[SapienEnv] = []
        try:
            for _ in range(self.num_envs):
                self._envs.append(build_env(spec, self._models, self._words))
        except Exception:
            self._envs = []
            self._closed = True
            raise
        self._index()
        self._assist = AssistController(spec, self.num_envs)
        self._init_state()

    # ------------------------------------------------------------------ building
    def _index(self) -> None:
        """Names, joint index maps, drives, contact rows (from env 0, same in every env)."""
        spec = self.spec
        env0 = self._envs[0]
        #: actuated <-> full hand-joint vectors (names, mimic table, initial pose); per hand too
        self.joints = JointLayout.from_spec(spec)
        self._hand_layouts = [self.joints.hand(h) for h in range(len(spec.hands))]
        limits: list[np.ndarray] = []
        link_names: list[str] = []
        #: per hand: articulation index of each of its joints in state order (actuated, then mimic)
        self._state_idx: list[np.ndarray] = []
        self._dof: list[int] = []
        for h, hand in enumerate(spec.hands):
            art = env0.hands[h]
            names = [j.name for j in env0.hand_joints[h]]
            missing = [j for j in hand.all_joints if j not in names]
            extra = [j for j in names if j not in hand.all_joints]
            if missing or extra:
                raise ValueError(
                    f"hand {hand.name}/{hand.side}: URDF joints do not match the config "
                    f"(missing in URDF: {missing}; not in config: {extra})"
                )
            pos = {n: k for k, n in enumerate(names)}
            self._state_idx.append(np.array([pos[j] for j in hand.all_joints], dtype=np.int64))
            self._dof.append(art.dof)
            lim = np.array([env0.hand_joints[h][pos[j]].get_limits()[0] for j in hand.actuated_joints])
            limits.append(lim.astype(np.float64))
            shaped = {lk.name for lk in art.links if len(lk.collision_shapes) > 0}
            link_names += [hand.qualify(n) for n in self._models[h].dfs_links() if n in shaped]
        tables = [fk_table(env0.hands[h], f"{hand.side}/") for h, hand in enumerate(spec.hands)]
        arts = [*env0.hands, env0.obj]
        self._fk = FkForest([*tables, fk_table(env0.obj, "object/")], [art.dof for art in arts])
        self.hand_joint_names: tuple[str, ...] = self.joints.names
        self.actuated_joint_names: tuple[str, ...] = self.joints.actuated_names
        self.actuated_limits: np.ndarray = np.concatenate(limits, axis=0)
        self.hand_link_names: tuple[str, ...] = tuple(link_names)
        self._bodies = self.hand_link_names + ("object/bottom", "object/top")
        for env in self._envs:
            self._set_drives(env)
            self._classify_links(env)
            env.drive_setters = [
                env.hand_joints[h][k].set_drive_target for h in range(len(spec.hands)) for k in self._state_idx[h]
            ]
        self._steps = [env.scene.physx_system.step for env in self._envs]
        self._layout()

    def _layout(self) -> None:
        """Columns of the state rows (``pack()``'s layout, see :func:`pack_offsets`); whether
        ``pack()`` can be used (checked on env 0 with distinct values, which ``_init_state``
        then overwrites)."""
        env0 = self._envs[0]
        for k, art in enumerate([*env0.hands, env0.obj]):
            art.set_qpos(np.linspace(0.01, 0.02, art.dof, dtype=np.float32) * (k + 1))
            art.set_qvel(np.linspace(0.03, 0.04, art.dof, dtype=np.float32) * (k + 1))
        env0.obj.set_root_pose(sapien.Pose([0.1, 0.2, 0.3], np.array([0.9, 0.1, 0.2, 0.3]) / np.sqrt(0.95)))
        env0.obj.set_root_linear_velocity(np.array([0.4, 0.5, 0.6], dtype=np.float32))
        env0.obj.set_root_angular_velocity(np.array([0.7, 0.8, 0.9], dtype=np.float32))
        self._packed = pack_offsets(env0) is not None
        offsets, total = [], 0
        for art in [*env0.hands, env0.obj]:
            offsets.append(total)
            total += 13 + 4 * art.dof
        self._art_cols = [(off, art.dof) for off, art in zip(offsets, [*env0.hands, env0.obj])]
        o, dofs = offsets[-1], [a.dof for a in env0.hands]
        self._q_cols = np.concatenate([off + 13 + idx for off, idx in zip(offsets, self._state_idx)])
        self._qd_cols = np.concatenate([off + 13 + d + idx for off, d, idx in zip(offsets, dofs, self._state_idx)])
        self._obj_col = o
        span = [np.arange(off + 13, off + 13 + 2 * d) for off, d in zip(offsets, dofs)]
        self._p_cols = np.concatenate([np.arange(o + 4, o + 7), np.array([o + 13])] + [x[: len(x) // 2] for x in span])
        self._v_cols = np.concatenate([np.arange(o + 7, o + 13), np.array([o + 14])] + [x[len(x) // 2 :] for x in span])
        self._rows = np.zeros((self.num_envs, total))
        self._row_fk: tuple[np.ndarray, np.ndarray] | None = None  # link poses of the rows (_rows_fk)
        self._com_off = np.array([env.obj.root.get_cmass_local_pose().p for env in self._envs], dtype=np.float64)

    def _read_rows(self, ids: list[int], packs: list[bytes] | None = None) -> None:
        """Refresh the state rows of envs ``ids`` (``packs``: their ``pack()`` if already taken)."""
        if not ids:
            return
        if self._packed:
            if packs is None:
                packs = [self._envs[i].scene.physx_system.pack() for i in ids]
            rows = np.frombuffer(b"".join(packs), dtype=np.float32).reshape(len(ids), -1)
        else:
            rows = np.stack([state_row(self._envs[i]) for i in ids])
        self._rows[ids] = rows
        self._row_fk = None

    def _set_drives(self, env: SapienEnv) -> None:
        """Force-mode PD drives: the config's gains on actuated joints, the finger gains on mimic joints."""
        for h, hand in enumerate(self.spec.hands):
            joints, idx, lh = env.hand_joints[h], self._state_idx[h], self._hand_layouts[h]
            for k, jn in zip(idx[list(lh.actuated_index)], hand.actuated_joints):
                gn = hand.gains_of(jn)
                joints[k].set_drive_properties(gn.kp, gn.kv, gn.force_limit, "force")
            fg = hand.gains_fingers
            for m in lh.mimic:
                joints[idx[m.column]].set_drive_properties(fg.kp, fg.kv, fg.force_limit, "force")

    def _classify_links(self, env: SapienEnv) -> None:
        """Contact row / column of every link, and gravity compensation of the hand links."""
        rows = {n: k for k, n in enumerate(self._bodies)}
        g = np.asarray(self.spec.gravity, dtype=np.float64)
        c = float(self.spec.gravity_compensation)
        for name, link in env.links.items():
            env.bodies.append(link)
            if name.startswith("object/"):
                env.kinds[link.entity.per_scene_id] = (rows[name], _COL[name])
            else:
                env.kinds[link.entity.per_scene_id] = (rows.get(name, -1), _COL_HAND)
                if c == 1.0:
                    link.set_disable_gravity(True)
                elif c != 0.0 and link.mass > 0:
                    env.gc_links.append((link, (-c * link.mass * g).astype(np.float32)))
            env.kinds_by_obj[id(link)] = env.kinds[link.entity.per_scene_id]

    def _init_state(self) -> None:
        """Write the spec's initial state and PD targets into every env."""
        spec = self.spec
        n = self.num_envs
        targets = self.joints.initial_actuated(spec, self.actuated_limits)
        state = initial_state(spec, self.joints.expand(targets), n)
        self._targets = np.tile(targets, (n, 1))
        self.set_state(state)
        self.set_joint_targets(self._targets.copy())

    # ------------------------------------------------------------------ SAPIEN-specific access
    @property
    def scenes(self) -> tuple[sapien.Scene, ...]:
        """The ``sapien.Scene`` of each env (for benchmarks and diagnostics; stepping them directly
        bypasses the mimic coupling, gravity compensation and the state rows: ``set_state`` after)."""
        self._check_open()
        return tuple(e.scene for e in self._envs)

    # ------------------------------------------------------------------ helpers

    # ------------------------------------------------------------------ state
    def get_state(self) -> SimState:
        """Current state of every env (copies; object linear velocity of the bottom frame origin)."""
        self._check_open()
        r, o = self._rows, self._obj_col
        quat = r[:, o : o + 4].copy()
        angvel = r[:, o + 10 : o + 13].copy()
        # PhysX's root linear velocity is the COM's: v_origin = v_com - w x (R c)
        unit = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        linvel = r[:, o + 7 : o + 10] - cross(angvel, quat_rotate(unit, self._com_off))
        out = SimState(
            hand_qpos=r[:, self._q_cols],
            hand_qvel=r[:, self._qd_cols],
            object_pos=r[:, o + 4 : o + 7].copy(),
            object_quat=quat,
            object_linvel=linvel,
            object_angvel=angvel,
            object_angle=r[:, o + 13].copy(),
            object_angle_vel=r[:, o + 14].copy(),
        )
        # an env not stepped since set_state returns the float64 values written (PhysX keeps
        # float32 and renormalises quaternions), so a set/get round trip is exact
        for i, env in enumerate(self._envs):
            if env.written is not None:
                for f in fields(out):
                    getattr(out, f.name)[i] = getattr(env.written, f.name)[0]
        return out

    def set_state(self, state: SimState, env_ids: np.ndarray | None = None) -> None:
        """Write ``state`` into ``env_ids`` (all by default); keeps PD targets, clears divergence and contacts."""
        ids, st = self._checked_state(state, env_ids)
        hq, hv, pos, quat = st.hand_qpos, st.hand_qvel, st.object_pos, st.object_quat
        lv, av, ang, angv = st.object_linvel, st.object_angvel, st.object_angle, st.object_angle_vel
        for r, i in enumerate(ids):
            env = self._envs[i]
            for h, art in enumerate(env.hands):
                sl = self.joints.hand_full[h]
                q = np.zeros(self._dof[h], dtype=np.float32)
                v = np.zeros(self._dof[h], dtype=np.float32)
                q[self._state_idx[h]] = hq[r, sl]
                v[self._state_idx[h]] = hv[r, sl]
                art.set_qpos(q)
                art.set_qvel(v)
                art.set_qacc(np.zeros(self._dof[h], dtype=np.float32))  # TGS reads the last qacc
            obj = env.obj
            obj.set_root_pose(sapien.Pose(pos[r].astype(np.float32), quat[r].astype(np.float32)))
            obj.set_qpos(np.array([ang[r]], dtype=np.float32))
            obj.set_qvel(np.array([angv[r]], dtype=np.float32))
            obj.set_qacc(np.zeros(obj.dof, dtype=np.float32))
            # the protocol's velocity is the bottom origin's; PhysX wants the COM's
            p = obj.get_root_pose()
            rc = quat_to_mat(np.asarray(p.q, dtype=np.float64)) @ np.asarray(obj.root.get_cmass_local_pose().p)
            av32 = av[r].astype(np.float32)
            v_com = lv[r] + np.cross(av32.astype(np.float64), rc)
            obj.set_root_linear_velocity(v_com.astype(np.float32))
            obj.set_root_angular_velocity(av32)
            env.diverged = False
            env.contacts_valid = False
            env.written = SimState(
                hand_qpos=hq[r : r + 1].copy(),
                hand_qvel=hv[r : r + 1].copy(),
                object_pos=pos[r : r + 1].copy(),
                object_quat=quat[r : r + 1].copy(),
                object_linvel=lv[r : r + 1].copy(),
                object_angvel=av[r : r + 1].copy(),
                object_angle=ang[r : r + 1].copy(),
                object_angle_vel=angv[r : r + 1].copy(),
            )
        self._read_rows([int(i) for i in ids])

    def set_joint_targets(self, targets: np.ndarray, env_ids: np.ndarray | None = None) -> None:
        """PD position targets (N, A) in ``actuated_joint_names`` order; mimic joints get coupled targets."""
        ids, t = self._checked_targets(targets, env_ids)
        self._targets[ids] = t
        # actuated targets, then the mimic joints' coupled targets mult * source + offset
        for i, row in zip(ids.tolist(), self.joints.expand(t).tolist()):
            for setter, val in zip(self._envs[i].drive_setters, row):
                setter(val)

    def _release_assist(self, env_ids: np.ndarray) -> None:
        """Clear the engine's applied assistance forces of envs whose assistance was switched off."""
        for i in env_ids:
            self._envs[i].obj.set_qf(np.zeros(1, dtype=np.float32))  # PhysX keeps joint forces

    def _substep(self, i: int) -> None:
        """One PhysX step of env ``i`` (gravity compensation forces first)."""
        for link, f in self._envs[i].gc_links:
            link.add_force_torque(f, _ZERO3)
        self._steps[i]()

    def step(self) -> np.ndarray:
        """One control step (``spec.substeps`` PhysX steps per env); return the diverged mask."""
        self._check_open()
        bad = np.zeros(self.num_envs, dtype=bool)
        stepped: list[int] = []
        packs: list[bytes] = []
        assisted = self._assist.active.any()
        live = [i for i, env in enumerate(self._envs) if not env.diverged]
        bad[[i for i, env in enumerate(self._envs) if env.diverged]] = True
        if assisted:  # substep by substep: each assisted env's wrench from its state before the substep
            aid = np.array([i for i in live if self._assist.active[i]], dtype=np.int64)
            for _ in range(self.spec.substeps):
                if len(aid):
                    envs = [self._envs[i] for i in aid]
                    w, tau = assist_wrench(self._assist, aid, object_rows(envs), self._com_off[aid])
                    for env, wr, t in zip(envs, w, tau):
                        send_assist(env, wr[0:3], t, float(wr[6]))
                for i in live:
                    self._substep(i)
        for i in live:
            env = self._envs[i]
            if not assisted:
                for _ in range(self.spec.substeps):
                    self._substep(i)
            env.written = None
            stepped.append(i)
            if self._packed:  # read while the scene's data is still in the CPU caches
                packs.append(env.scene.physx_system.pack())
        self._read_rows(stepped, packs if self._packed else None)
        bad[stepped] = self._diverged(self._rows[stepped])
        for i in stepped:
            env = self._envs[i]
            env.diverged = bool(bad[i])
            env.contacts_valid = not env.diverged  # a diverged env reports no contacts
        return bad

    def _diverged(self, rows: np.ndarray) -> np.ndarray:
        """Per state row: :func:`~eadex.backends.base.exploded` (NaN/inf, or beyond the thresholds)."""
        p, v = rows[:, self._p_cols], rows[:, self._v_cols]
        return exploded(p, v)

    # ------------------------------------------------------------------ queries
    def link_poses(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """World poses of hand links / ``object/bottom|top``: positions (N, K, 3), wxyz (N, K, 4)."""
        self._check_open()
        names = tuple(names)
        known = self._envs[0].links
        for nm in names:
            if nm not in known:
                raise KeyError(f"unknown link {nm!r}; known links: {sorted(known)}")
        cols = [self._fk.index[nm] for nm in names]
        written = [i for i, env in enumerate(self._envs) if env.written is not None]
        if self.num_envs >= FK_MIN_ENVS:
            pos, quat = self._rows_fk()
            pos, quat = pos[:, cols], quat[:, cols]
        else:  # PhysX's float32 poses, a getter per link and stepped env
            pos, quat = np.zeros((self.num_envs, len(names), 3)), np.zeros((self.num_envs, len(names), 4))
            live = [i for i, env in enumerate(self._envs) if env.written is None]
            if live and names:
                pose = [self._envs[i].links[nm].entity_pose for i in live for nm in names]
                out = np.array([(*ps.p, *ps.q) for ps in pose], dtype=np.float64).reshape(len(live), len(names), 7)
                pos[live], quat[live] = out[..., :3], out[..., 3:]
        if written:  # exact float64 poses of the states just written
            wp, wq = self._written_fk(written)
            pos[written], quat[written] = wp[:, cols], wq[:, cols]
        return pos, quat

    def _rows_fk(self) -> tuple[np.ndarray, np.ndarray]:
        """Every link's world position (N, L, 3) and wxyz (N, L, 4) (``FkForest.names`` order) in
        float64 from the state rows' root poses and joint positions (PhysX's, float32): one batched
        pass per state, for all envs."""
        if self._row_fk is None:
            r = self._rows
            roots = np.stack([r[:, off : off + 7] for off, _ in self._art_cols], axis=1)  # wxyz, position
            quat = roots[..., :4] / np.linalg.norm(roots[..., :4], axis=-1, keepdims=True)
            q = np.concatenate([r[:, off + 13 : off + 13 + dof] for off, dof in self._art_cols], axis=1)
            self._row_fk = self._fk.poses(roots[..., 4:], quat, q)
        return self._row_fk

    def _written_fk(self, ids: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Link poses (K, L, 3), (K, L, 4) of envs ``ids``' written (not yet stepped) states, in
        float64 from their own numbers (each object's root as written, its quaternion made unit), in one
        batched pass."""
        pos, quat, q = [], [], []
        for i in ids:
            env, w = self._envs[i], self._envs[i].written
            assert w is not None
            oq = w.object_quat[0] / np.linalg.norm(w.object_quat[0])  # unit within STATE_QUAT_TOL: made unit
            roots = [pose64(art.get_root_pose()) for art in env.hands] + [(w.object_pos[0], oq)]
            pos.append(np.stack([p for p, _ in roots]))
            quat.append(np.stack([r for _, r in roots]))
            qs = []
            for h in range(len(env.hands)):
                qh = np.zeros(self._dof[h])
                qh[self._state_idx[h]] = w.hand_qpos[0, self.joints.hand_full[h]]
                qs.append(qh)
            q.append(np.concatenate([*qs, np.atleast_1d(w.object_angle[0]).astype(np.float64)]))
        return self._fk.poses(np.stack(pos), np.stack(quat), np.stack(q))

    def contacts(self, targets: Sequence[str] | None = None) -> ContactReport:
        """Normal contact forces of the last substep per (env, row body, target), world frame: the
        touching points of all envs gathered, then summed in one vectorised pass. With ``targets``
        only those columns are read (pairs with no such column are skipped before their points)."""
        self._check_open()
        nb, nt = len(self._bodies), len(CONTACT_TARGETS)
        allowed = target_columns(targets)
        cell0: list[int] = []  # per touching point: flat (env, row, col) cell of bodies[0], or -1
        cell1: list[int] = []  # the same for bodies[1] (which receives minus the impulse)
        imps: list[list[float]] = []
        poss: list[list[float]] = []
        miss = (-1, -1)
        for e, env in enumerate(self._envs):
            if not env.contacts_valid:
                continue
            kinds, by_obj = env.kinds, env.kinds_by_obj
            base = e * nb * nt
            for c in env.scene.physx_system.get_contacts():
                b0, b1 = c.bodies
                k = by_obj.get(id(b0))
                r0, c0 = k if k is not None else kinds.get(b0.entity.per_scene_id, miss)
                k = by_obj.get(id(b1))
                r1, c1 = k if k is not None else kinds.get(b1.entity.per_scene_id, miss)
                k0 = base + r0 * nt + c1 if r0 >= 0 and c1 in allowed else -1
                k1 = base + r1 * nt + c0 if r1 >= 0 and c0 in allowed else -1
                if k0 < 0 and k1 < 0:
                    continue
                for p in c.points:
                    imp = p.impulse.tolist()
                    if imp[0] or imp[1] or imp[2]:  # else speculative (within the contact offset)
                        cell0.append(k0)
                        cell1.append(k1)
                        imps.append(imp)
                        poss.append(p.position.tolist())
        f0 = np.array(imps, dtype=np.float64).reshape(-1, 3) * (1.0 / self.spec.timestep)  # on bodies[0]
        p0 = np.array(poss, dtype=np.float64).reshape(-1, 3)
        idx = np.array(cell0 + cell1, dtype=np.int64)
        f, pts = np.concatenate([f0, -f0]), np.concatenate([p0, p0])
        keep = idx >= 0
        idx, f, pts = idx[keep], f[keep], pts[keep]
        # PhysX lists contacts in an order that can differ between identical scenes: sum in a
        # canonical order (cell, position, force) so equal contact sets give equal sums
        order = np.lexsort((*f.T[::-1], *pts.T[::-1], idx))
        return contact_report(self._bodies, self.num_envs, idx[order], f[order], pts[order])

    # ------------------------------------------------------------------ lifecycle

    def close(self) -> None:
        """Drop every scene; further calls raise RuntimeError."""
        if self._closed:
            return
        for env in self._envs:
            env.scene.clear()
        self._envs = []
        self._closed = True
