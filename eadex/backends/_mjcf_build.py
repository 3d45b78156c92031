"""Build one ``mujoco.MjModel`` for a :class:`~eadex.scene.SceneSpec` with ``mujoco.MjSpec``.

Choices (documented so the other backends can match them):

* URDFs are parsed by MuJoCo's own importer with ``fusestatic="false"`` (fixed-joint links such as
  fingertips stay bodies), ``discardvisual="true"``, ``strippath="false"``; mesh paths resolve
  against the URDF's folder. Every ``<collision>`` becomes its own geom, so each coacd piece is
  its own convex geom.
* Hands are attached under the world with prefixes ``left/`` / ``right/``; their root ``base``
  has no joint, i.e. it is welded to the world at the origin. The object gets prefix ``object/``
  and a free joint ``object/root`` on ``object/bottom``; its hinge keeps the URDF's
  ``<dynamics>`` (no actuator).
* Position actuator per actuated joint: ``kp`` from the config (``gainprm[0] = kp``,
  ``biasprm = [0, -kp, 0]``), force limit = ``forcerange``; the URDF ``effort`` joint
  limit is dropped so the config's force limit is the only one. Control is unclamped.
  ``kv`` is added to the joint's own damping instead of the actuator's bias: the force is
  ``clip(kp (u - q), ±limit) - kv q'``, so only the spring term saturates. MuJoCo drops a
  clamped actuator's derivatives from the implicit metric, so with ``kv`` in a saturated
  actuator nothing damped the joint any more: the Ability hand's fingers (kp 40, limit 50 on
  ~5 g links) blew up within one control step on a target > 1.25 rad away, and a 3 rad wrist
  roll step did on the Ability, Inspire and Allegro hands (2026-12-24). The joint's damping is
  integrated implicitly whatever the actuator does; a saturated joint then runs at most at
  ``limit / kv`` (17 rad/s on the Ability fingers; PyBullet and SAPIEN, which clip the whole
  PD force, peak at ~22 rad/s there). Unsaturated, the two forms are the same force (3e-15 rad
  apart after 120 steps on the Ability scene).
* Integrator ``discrete`` (MuJoCo >= 3.13; ``implicitfast`` on older versions): the constraint
  solve runs in the metric M + hD + h²K, so the stiff finger PD loops (kp ≈ 20-30 N·m/rad, kv
  1-2 on ~1e-5 kg·m² links) and the mimic equalities stay stable and consistent at 1/120 s.
  With ``implicitfast`` the solver ignores the implicit actuator damping and the Inspire
  mimic chains blow up within a few steps (measured), so no armature is needed or added.
* Mimic joints: joint equality ``q_mimic = offset + multiplier * q_source`` from the config
  (the importer's own mimic equalities are dropped and rebuilt from the config table), stiff:
  ``solref = MIMIC_SOLREF``, ``solimp = MIMIC_SOLIMP`` (tracking error < 1e-3 rad while the
  source sweeps 60 % of its range in 0.75 s, with the default (0.02, 1) it is ~0.04 rad).
* Joint limits are stiff: ``solref = LIMIT_SOLREF``, ``solimp = LIMIT_SOLIMP`` on every joint,
  and ``refsafe`` is disabled (the discrete integrator keeps such rows stable): a finger PD
  target 1 rad past a limit settles < 1e-3 rad past it and overshoots ~0.04 rad on the way in
  (default soft limits: 0.36 rad past the limit at rest).
* ``autoreset`` disabled: a diverged env keeps its NaNs until ``set_state`` (as the protocol
  says) rather than being reset by MuJoCo to the model's zero pose.
* Self collision: explicit ``<exclude>`` body pairs: links of one collision group, every finger
  group vs the palm group, and (without ``spec.hand_self_collision``) every pair of one hand.
  Parent/child pairs are filtered by MuJoCo as usual. Hands always collide with each other.
* Gravity compensation ``body.gravcomp = spec.gravity_compensation`` on every hand body.
* Friction: hands, object and ground sliding 1.0 (torsional 0.005, rolling 1e-4, MuJoCo
  defaults); platform ``spec.platform.friction``, which its contacts use whatever the other
  geom's (geom priority 1; MuJoCo would combine a pair of equal priority with the max, and a
  platform friction below 1 would do nothing).
  Contacts with the ground plane are simulated but not reported (no ContactReport column).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from eadex.backends._assist import AssistController
from eadex.backends.base import SimState
from eadex.hands.config import HandConfig
from eadex.joints import JointLayout
from eadex.math3d import quat_conj, quat_normalize, quat_rotate
from eadex.scene import SceneSpec, validate_scene

HAND_FRICTION = (1.0, 0.005, 0.0001)
GROUND_FRICTION = (1.0, 0.005, 0.0001)
OBJECT_FRICTION = (1.0, 0.005, 0.0001)
#: columns of the contact report, by geom kind
COL_BOTTOM, COL_TOP, COL_PLATFORM, COL_HAND = 0, 1, 2, 3
MIMIC_SOLREF = (0.005, 1.0)
MIMIC_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
LIMIT_SOLREF = (0.002, 1.0)
LIMIT_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
INTEGRATOR = getattr(mujoco.mjtIntegrator, "mjINT_DISCRETE", mujoco.mjtIntegrator.mjINT_IMPLICITFAST)


@dataclass
class BuiltScene:
    """The compiled model plus every index map the backend needs."""

    model: mujoco.MjModel
    joints: JointLayout  # actuated <-> full hand-joint vectors, mimic table
    hand_joint_names: tuple[str, ...]
    actuated_joint_names: tuple[str, ...]
    hand_link_names: tuple[str, ...]
    hand_qpos_adr: np.ndarray  # (J,) qpos address of each hand joint (state order)
    hand_dof_adr: np.ndarray  # (J,) dof address
    actuator_ids: np.ndarray  # (A,) actuator id of each actuated joint (target order)
    actuated_limits: np.ndarray  # (A, 2)
    free_qpos_adr: int
    free_dof_adr: int
    hinge_qpos_adr: int
    hinge_dof_adr: int
    body_ids: dict[str, int]  # every qualified hand link + object/bottom, object/top
    geom_row: np.ndarray  # (ngeom,) contact-report row of the geom's body, -1 if none
    geom_col: np.ndarray  # (ngeom,) contact-report column when this geom is the target, -1 if none
    qpos_init: np.ndarray  # (nq,)
    ctrl_init: np.ndarray  # (nu,)

    def sim_state(self, qpos: np.ndarray, qvel: np.ndarray) -> SimState:
        """The protocol's :class:`SimState` (copies) of batched qpos (N, nq) and qvel (N, nv): the
        object's angular velocity rotated from MuJoCo's body frame into the world by its quaternion
        (normalised; NaN-safe). One home for MuJoCo's layout, shared by the native and the Warp backend."""
        fq, fd = self.free_qpos_adr, self.free_dof_adr
        quat = qpos[:, fq + 3 : fq + 7].copy()
        with np.errstate(invalid="ignore", divide="ignore"):
            angvel = quat_rotate(quat / np.linalg.norm(quat, axis=-1, keepdims=True), qvel[:, fd + 3 : fd + 6])
        return SimState(
            hand_qpos=qpos[:, self.hand_qpos_adr],
            hand_qvel=qvel[:, self.hand_dof_adr],
            object_pos=qpos[:, fq : fq + 3].copy(),
            object_quat=quat,
            object_linvel=qvel[:, fd : fd + 3].copy(),
            object_angvel=angvel,
            object_angle=qpos[:, self.hinge_qpos_adr].copy(),
            object_angle_vel=qvel[:, self.hinge_dof_adr].copy(),
        )

    def assist_qfrc(self, assist: AssistController, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """(K, nv) ``qfrc_applied`` rows of the object-assistance wrench of envs ``ids`` at their
        state (qpos (K, nq), qvel (K, nv)): the free joint's force (world) and couple (rotated
        into the body frame, MuJoCo's free-joint angular dofs) and the hinge torque; non-finite
        states give 0. One home for MuJoCo's layout, shared by the native and the Warp backend."""
        fq, fd, hq, hd = self.free_qpos_adr, self.free_dof_adr, self.hinge_qpos_adr, self.hinge_dof_adr
        quat = qpos[:, fq + 3 : fq + 7]
        with np.errstate(invalid="ignore", divide="ignore"):
            unit = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
            f = assist.wrench(
                ids,
                qpos[:, fq : fq + 3],
                quat,
                qvel[:, fd : fd + 3],
                quat_rotate(unit, qvel[:, fd + 3 : fd + 6]),
                qpos[:, hq],
                qvel[:, hd],
            )
            local = quat_rotate(quat_conj(unit), f[:, 3:6])
        frc = np.zeros((len(ids), self.model.nv))
        frc[:, fd : fd + 3] = f[:, 0:3]
        frc[:, fd + 3 : fd + 6] = local
        frc[:, hd] = f[:, 6]
        return np.nan_to_num(frc)


_COMPILER_TAG = (
    '<mujoco><compiler fusestatic="false" discardvisual="true" strippath="false" '
    'balanceinertia="true" meshdir="{meshdir}"/></mujoco>'
)


def load_urdf_spec(path: Path) -> mujoco.MjSpec:
    """Parse a URDF with MuJoCo's importer, keeping fixed-joint links and resolving meshes next to it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"URDF not found: {path}")
    # an asset's own <mujoco> block (compiler hints) is replaced by ours
    text = re.sub(r"<mujoco\b[^>]*/>|<mujoco\b.*?</mujoco>", "", path.read_text(), flags=re.DOTALL)
    m = re.search(r"<robot\b[^>]*>", text)
    if m is None:
        raise ValueError(f"{path}: no <robot> element; not a URDF")
    tag = _COMPILER_TAG.format(meshdir=str(path.resolve().parent))
    text = text[: m.end()] + tag + text[m.end() :]
    try:
        return mujoco.MjSpec.from_string(text)
    except Exception as e:  # mujoco raises ValueError with the parser message
        raise ValueError(f"MuJoCo could not load URDF {path}: {e}") from e


def _geom_bodies(s: mujoco.MjSpec, prefix: str) -> list[str]:
    """Names of the bodies under ``prefix`` that carry at least one geom, in spec order."""
    return [b.name for b in s.bodies if b.name.startswith(prefix) and len(b.geoms) > 0]


def _add_exclusions(root: mujoco.MjSpec, spec: SceneSpec, hand: HandConfig, links: list[str]) -> None:
    """Exclude same-group, finger-vs-palm (and, without self collision, all) pairs of one hand."""
    pre = f"{hand.side}/"
    group = {name: hand.collision_groups.get(name[len(pre) :], name) for name in links}
    palm = hand.collision_groups.get(hand.palm_link, "palm")
    for i, a in enumerate(links):
        for b in links[i + 1 :]:
            ga, gb = group[a], group[b]
            if (not spec.hand_self_collision) or ga == gb or ga == palm or gb == palm:
                root.add_exclude(bodyname1=a, bodyname2=b)


def build_scene(spec: SceneSpec) -> BuiltScene:
    """Compile the scene of ``spec`` into one MjModel and collect the index maps (every URDF is
    validated by :func:`eadex.scene.validate_scene` before MuJoCo parses it)."""
    validate_scene(spec)
    root = mujoco.MjSpec()
    root.modelname = "eadex_scene"
    root.compiler.fusestatic = False
    root.option.timestep = spec.timestep
    root.option.gravity = np.asarray(spec.gravity, dtype=np.float64)
    root.option.integrator = INTEGRATOR
    if INTEGRATOR != mujoco.mjtIntegrator.mjINT_IMPLICITFAST:
        root.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_REFSAFE
    # a diverged env keeps its garbage (protocol) instead of MuJoCo silently resetting it to qpos0
    root.option.disableflags |= getattr(mujoco.mjtDisableBit, "mjDSBL_AUTORESET", 0)
    wb = root.worldbody
    wb.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0], friction=GROUND_FRICTION)
    p = spec.platform
    wb.add_geom(
        name="platform",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[p.size[0] / 2, p.size[1] / 2, p.size[2] / 2],
        pos=[p.center_xy[0], p.center_xy[1], p.size[2] / 2],
        friction=[p.friction, 0.005, 0.0001],
        priority=1,  # its contacts take its friction (PlatformSpec.friction), not the pair's max
    )

    for hand in spec.hands:
        hs = load_urdf_spec(hand.urdf)
        for e in list(hs.equalities):
            hs.delete(e)
        for j in hs.joints:
            j.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
        names = {j.name for j in hs.joints}
        missing = [j for j in hand.all_joints if j not in names]
        if missing:
            raise ValueError(
                f"{hand.urdf}: joints {missing} of the {hand.name} config not in URDF; has {sorted(names)}"
            )
        for g in hs.geoms:
            g.friction = HAND_FRICTION
        root.attach(hs, prefix=f"{hand.side}/", frame=wb.add_frame())

    os_ = load_urdf_spec(spec.object.urdf)
    for g in os_.geoms:
        g.friction = OBJECT_FRICTION
    onames = {b.name for b in os_.bodies}
    if not {"bottom", "top"} <= onames:
        raise ValueError(f"{spec.object.urdf}: links 'bottom' and 'top' expected, got {sorted(onames - {'world'})}")
    os_.body("bottom").add_freejoint(name="root")
    root.attach(os_, prefix="object/", frame=wb.add_frame())

    hand_links: list[str] = []
    for hand in spec.hands:
        pre = f"{hand.side}/"
        for b in root.bodies:
            if b.name.startswith(pre):
                b.gravcomp = spec.gravity_compensation
        links = _geom_bodies(root, pre)
        hand_links += links
        _add_exclusions(root, spec, hand, links)
        for jn in hand.actuated_joints:
            gains = hand.gains_of(jn)
            a = root.add_actuator(name=pre + jn, target=pre + jn, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_position(kp=gains.kp, kv=0.0)  # kv is the joint's damping (module docstring)
            joint = root.joint(pre + jn)
            damping = np.array(joint.damping, dtype=np.float64)
            damping[0] += gains.kv
            joint.damping = damping
            a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            a.forcerange = [-gains.force_limit, gains.force_limit]
            a.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        for mm in hand.mimic:
            e = root.add_equality(name=f"{pre}mimic/{mm.joint}", type=mujoco.mjtEq.mjEQ_JOINT)
            e.name1, e.name2 = pre + mm.joint, pre + mm.source
            e.objtype = mujoco.mjtObj.mjOBJ_JOINT
            data = np.zeros(len(e.data))
            data[:2] = (mm.offset, mm.multiplier)
            e.data = data
            e.solref = MIMIC_SOLREF
            e.solimp = MIMIC_SOLIMP

    for j in root.joints:
        j.solref_limit = LIMIT_SOLREF
        j.solimp_limit = LIMIT_SOLIMP
    try:
        model = root.compile()
    except Exception as e:
        raise ValueError(f"MuJoCo could not compile the scene: {e}") from e
    return _index(spec, model, tuple(hand_links))


def _index(spec: SceneSpec, model: mujoco.MjModel, hand_links: tuple[str, ...]) -> BuiltScene:
    """Collect addresses, limits, initial state and geom -> contact row/column maps."""
    layout = JointLayout.from_spec(spec)
    jn, act = layout.names, layout.actuated_names
    jid = [model.joint(n).id for n in jn]
    qadr = np.array([model.jnt_qposadr[i] for i in jid], dtype=np.int64)
    dadr = np.array([model.jnt_dofadr[i] for i in jid], dtype=np.int64)
    aid = np.array([model.actuator(n).id for n in act], dtype=np.int64)
    ajid = [model.joint(n).id for n in act]
    limits = np.array(
        [model.jnt_range[i] if model.jnt_limited[i] else (-np.inf, np.inf) for i in ajid], dtype=np.float64
    )
    free = model.joint("object/root").id
    hinge = model.joint(f"object/{spec.object.joint}").id

    bodies = {n: model.body(n).id for n in hand_links}
    for hand in spec.hands:
        for i in range(model.nbody):
            name = model.body(i).name
            if name.startswith(f"{hand.side}/"):
                bodies[name] = i
    bodies["object/bottom"] = model.body("object/bottom").id
    bodies["object/top"] = model.body("object/top").id

    rows = {model.body(n).id: k for k, n in enumerate(hand_links)}
    rows[bodies["object/bottom"]] = len(hand_links)
    rows[bodies["object/top"]] = len(hand_links) + 1
    hand_bodies = {bodies[n] for n in bodies if not n.startswith("object/")}
    geom_row = np.full(model.ngeom, -1, dtype=np.int64)
    geom_col = np.full(model.ngeom, -1, dtype=np.int64)
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        geom_row[g] = rows.get(b, -1)
        if b == bodies["object/bottom"]:
            geom_col[g] = COL_BOTTOM
        elif b == bodies["object/top"]:
            geom_col[g] = COL_TOP
        elif b in hand_bodies:
            geom_col[g] = COL_HAND
    geom_col[model.geom("platform").id] = COL_PLATFORM

    qpos = model.qpos0.copy()
    ctrl = np.zeros(model.nu)
    q_act = layout.initial_actuated(spec, limits)
    qpos[qadr] = layout.expand(q_act)
    ctrl[aid] = q_act
    fq = model.jnt_qposadr[free]
    qpos[fq : fq + 3] = spec.initial_object_pos
    qpos[fq + 3 : fq + 7] = quat_normalize(np.asarray(spec.object_quat, dtype=np.float64))
    qpos[model.jnt_qposadr[hinge]] = spec.object_angle

    return BuiltScene(
        model=model,
        joints=layout,
        hand_joint_names=jn,
        actuated_joint_names=act,
        hand_link_names=hand_links,
        hand_qpos_adr=qadr,
        hand_dof_adr=dadr,
        actuator_ids=aid,
        actuated_limits=limits,
        free_qpos_adr=int(fq),
        free_dof_adr=int(model.jnt_dofadr[free]),
        hinge_qpos_adr=int(model.jnt_qposadr[hinge]),
        hinge_dof_adr=int(model.jnt_dofadr[hinge]),
        body_ids=bodies,
        geom_row=geom_row,
        geom_col=geom_col,
        qpos_init=qpos,
        ctrl_init=ctrl,
    )
