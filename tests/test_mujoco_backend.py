"""MuJoCo-specific checks: model structure, divergence detection, frames, threading, errors.

Uses the built-in assets where present and a tiny one-finger hand + two-part object written to a
tmp dir (same conventions as the built-ins) for checks that need exact control of the URDF.
"""

from __future__ import annotations

import os
import re
import threading
import time
from dataclasses import fields
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from eadex.backends import auto_workers
from eadex.backends._mjcf_build import LIMIT_SOLREF, MIMIC_SOLREF
from eadex.backends.base import MAX_QVEL, SimState
from eadex.backends.mujoco_backend import MujocoBackend, normal_forces
from eadex.cores import usable_cores
from eadex.hands.config import HandConfig, Mimic, PDGains
from eadex.math3d import axis_angle_to_quat, quat_conj, quat_mul, quat_to_axis_angle
from eadex.objects.config import ObjectConfig
from eadex.scene import SceneSpec, make_scene

_IN = '<inertial><mass value="{m}"/><inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>'
_WRIST = [("wrist_x", "prismatic", "1 0 0"), ("wrist_y", "prismatic", "0 1 0"), ("wrist_z", "prismatic", "0 0 1"),
          ("wrist_roll", "revolute", "1 0 0"), ("wrist_pitch", "revolute", "0 1 0"),
          ("wrist_yaw", "revolute", "0 0 1")]  # fmt: skip


def _tiny_hand_urdf() -> str:
    """base -> 6 wrist joints -> fixed palm_mount -> palm; finger j1 -> j2 (URDF mimic 0.5, 0.1) -> fixed tip."""
    s = ['<robot name="tiny">', '<link name="base"/>']
    parent = "base"
    for name, typ, axis in _WRIST:
        lim = 1.0 if typ == "prismatic" else 6.2
        s.append(f'<link name="{name}_link">{_IN.format(m=0.01, i=1e-6)}</link>')
        s.append(
            f'<joint name="{name}" type="{typ}"><parent link="{parent}"/><child link="{name}_link"/>'
            f'<axis xyz="{axis}"/><limit lower="{-lim}" upper="{lim}" effort="100" velocity="10"/></joint>'
        )
        parent = f"{name}_link"
    cyl = (
        '<collision><origin xyz="0.02 0 0" rpy="0 1.5708 0"/>'
        '<geometry><cylinder radius="0.008" length="0.03"/></geometry></collision>'
    )
    s += [
        f'<link name="palm">{_IN.format(m=0.3, i=2e-4)}'
        '<collision><geometry><box size="0.08 0.08 0.02"/></geometry></collision></link>',
        f'<link name="f1">{_IN.format(m=0.02, i=4e-6)}{cyl}</link>',
        f'<link name="f2">{_IN.format(m=0.02, i=4e-6)}{cyl}</link>',
        '<link name="tip"><collision><geometry><sphere radius="0.009"/></geometry></collision></link>',
        f'<joint name="palm_mount" type="fixed"><parent link="{parent}"/><child link="palm"/></joint>',
        '<joint name="j1" type="revolute"><parent link="palm"/><child link="f1"/><origin xyz="0.04 0 0"/>'
        '<axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="10" velocity="10"/></joint>',
        '<joint name="j2" type="revolute"><parent link="f1"/><child link="f2"/><origin xyz="0.04 0 0"/>'
        '<axis xyz="0 1 0"/><limit lower="0" upper="1.5" effort="10" velocity="10"/>'
        '<mimic joint="j1" multiplier="0.5" offset="0.1"/></joint>',
        '<joint name="jt" type="fixed"><parent link="f2"/><child link="tip"/><origin xyz="0.04 0 0"/></joint>',
        "</robot>",
    ]
    return "\n".join(s)


TINY_MIMIC = Mimic("j2", "j1", 0.7, 0.05)


def tiny_hand(tmp: Path, side: str, mimic: Mimic = TINY_MIMIC) -> HandConfig:
    """A one-finger hand config (its mimic deliberately differs from the URDF's <mimic>)."""
    p = tmp / f"tiny_{side}.urdf"
    p.write_text(_tiny_hand_urdf())
    return HandConfig(
        name="tiny",
        side=side,  # type: ignore[arg-type]
        urdf=p,
        finger_joints=("j1",),
        mimic=(mimic,),
        gains_wrist_trans=PDGains(350.0, 20.0, 100.0),
        gains_wrist_rot=PDGains(60.0, 5.0, 90.0),
        gains_fingers=PDGains(30.0, 2.0, 80.0),
        palm_link="palm",
        fingertip_links=("tip",),
        keypoint_links=("tip",),
        keypoint_mano=(16,),
        collision_groups={"palm": "palm", "f1": "index", "f2": "index", "tip": "index"},
    )


def tiny_object(tmp: Path) -> ObjectConfig:
    """Two boxes as the bottom (two convex OBJ pieces), one slab as the lid on a hinge."""
    d = tmp / "tinybox"
    (d / "collision").mkdir(parents=True, exist_ok=True)
    pieces = {
        "bottom_0": ((0.1, 0.05, 0.04), (0.0, -0.025, 0.02)),
        "bottom_1": ((0.1, 0.05, 0.04), (0.0, 0.025, 0.02)),
        "top_0": ((0.1, 0.1, 0.01), (-0.05, 0.0, 0.005)),
    }
    for n, (ext, c) in pieces.items():
        m = trimesh.creation.box(extents=ext)
        m.apply_translation(c)
        m.export(d / "collision" / f"{n}.obj")

    def cols(names: list[str]) -> str:
        mesh = '<collision><geometry><mesh filename="collision/{}.obj"/></geometry></collision>'
        return "".join(mesh.format(n) for n in names)

    (d / "tinybox.urdf").write_text(
        f'<robot name="tinybox"><link name="bottom">{_IN.format(m=0.2, i=1e-4)}{cols(["bottom_0", "bottom_1"])}</link>'
        f'<link name="top">{_IN.format(m=0.05, i=5e-5)}{cols(["top_0"])}</link>'
        '<joint name="hinge" type="revolute"><parent link="bottom"/><child link="top"/><origin xyz="0.05 0 0.04"/>'
        '<axis xyz="0 1 0"/><limit lower="0" upper="2.0" effort="0" velocity="10"/></joint></robot>'
    )
    return ObjectConfig(
        name="tinybox",
        urdf=d / "tinybox.urdf",
        hinge_limits=(0.0, 2.0),
        masses=(0.2, 0.05),
        part_meshes=(d / "collision/bottom_0.obj", d / "collision/top_0.obj"),
    )


@pytest.fixture
def tiny_spec(tmp_path: Path) -> SceneSpec:
    """Two tiny hands and the tiny object."""
    return SceneSpec(hands=(tiny_hand(tmp_path, "left"), tiny_hand(tmp_path, "right")), object=tiny_object(tmp_path))


def builtin(hand: str, obj: str, **kw: object) -> SceneSpec:
    """A built-in scene or skip when the assets are missing."""
    try:
        spec = make_scene(hand, obj, ("left", "right"), **kw)
    except (FileNotFoundError, KeyError, ImportError) as e:
        pytest.skip(f"built-in assets unavailable: {e}")
    if not all(p.is_file() for p in [*(h.urdf for h in spec.hands), spec.object.urdf]):
        pytest.skip("built-in asset files missing")
    return spec


# ---------------------------------------------------------------------------------- structure
@pytest.mark.parametrize("obj", ["box", "mixer", "waffleiron"])
def test_one_geom_per_collision_piece(obj: str) -> None:
    """Every <collision> of the object URDF is its own mesh geom (own convex hull) on its part."""
    spec = builtin("allegro", obj)
    b = MujocoBackend(spec, 1)
    m = b.model
    text = spec.object.urdf.read_text()
    for part in ("bottom", "top"):
        block = re.search(rf'<link name="{part}">(.*?)</link>', text, re.DOTALL)
        assert block is not None
        n_urdf = block.group(1).count("<collision")
        bid = m.body(f"object/{part}").id
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == bid]
        assert len(geoms) == n_urdf > 0
        assert all(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH for g in geoms)
        assert len({int(m.geom_dataid[g]) for g in geoms}) == n_urdf, "pieces must not share one hull"
    b.close()


def test_model_structure(tiny_spec: SceneSpec) -> None:
    """Fixed links survive, gravcomp on every hand body, PD actuators from the config, mimic equality."""
    spec = SceneSpec(hands=tiny_spec.hands, object=tiny_spec.object, gravity_compensation=0.8, timestep=0.005)
    b = MujocoBackend(spec, 1)
    m = b.model
    assert m.opt.timestep == 0.005
    for side in ("left", "right"):
        assert m.body(f"{side}/tip").id > 0 and m.body(f"{side}/palm").id > 0  # fusestatic off
        for i in range(m.nbody):
            if m.body(i).name.startswith(f"{side}/"):
                assert m.body_gravcomp[i] == 0.8, m.body(i).name
    assert m.body_gravcomp[m.body("object/bottom").id] == 0.0
    assert b.hand_link_names == ("left/palm", "left/f1", "left/f2", "left/tip") + (
        "right/palm", "right/f1", "right/f2", "right/tip",
    )  # fmt: skip
    gains = {"right/wrist_y": (350, 20, 100), "right/wrist_yaw": (60, 5, 90), "left/j1": (30, 2, 80)}
    for name, (kp, kv, fl) in gains.items():
        a = m.actuator(name).id
        np.testing.assert_array_equal(m.actuator_gainprm[a, :1], [kp])
        # kv is the joint's damping, not the actuator's bias (the test URDFs have no <dynamics>)
        np.testing.assert_array_equal(m.actuator_biasprm[a, :3], [0, -kp, 0])
        assert m.dof_damping[m.jnt_dofadr[m.actuator_trnid[a, 0]]] == kv
        np.testing.assert_array_equal(m.actuator_forcerange[a], [-fl, fl])
        assert m.actuator_forcelimited[a] and not m.actuator_ctrllimited[a]
        assert not m.jnt_actfrclimited[m.actuator_trnid[a, 0]], "URDF effort must not limit twice"
    # mimic from the config (0.7, 0.05), not the URDF's <mimic> (0.5, 0.1); one per hand
    assert m.neq == 2
    for e in range(m.neq):
        assert m.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT
        assert m.joint(m.eq_obj1id[e]).name.endswith("/j2") and m.joint(m.eq_obj2id[e]).name.endswith("/j1")
        np.testing.assert_array_equal(m.eq_data[e, :5], [0.05, 0.7, 0, 0, 0])
        np.testing.assert_array_equal(m.eq_solref[e], MIMIC_SOLREF)
    np.testing.assert_array_equal(m.jnt_solref[m.joint("right/j1").id], LIMIT_SOLREF)
    # initial mimic state consistent with the config; hinge passive (no actuator on it)
    s = b.get_state()
    j1, j2 = b.hand_joint_names.index("right/j1"), b.hand_joint_names.index("right/j2")
    assert s.hand_qpos[0, j2] == pytest.approx(0.7 * s.hand_qpos[0, j1] + 0.05)
    assert all(m.actuator_trnid[a, 0] != m.joint("object/hinge").id for a in range(m.nu))
    b.close()


def _excluded(m: mujoco.MjModel) -> set[frozenset[str]]:
    return {frozenset((m.body(m.exclude_signature[i] >> 16).name, m.body(m.exclude_signature[i] & 0xFFFF).name))
            for i in range(m.nexclude)}  # fmt: skip


def test_self_collision_filter(tiny_spec: SceneSpec) -> None:
    """Same group and finger-vs-palm pairs excluded; without self collision every same-hand pair is."""
    b = MujocoBackend(tiny_spec, 1)
    ex = _excluded(b.model)
    assert frozenset(("right/palm", "right/tip")) in ex and frozenset(("right/f1", "right/tip")) in ex
    assert not any(len({n.split("/")[0] for n in pair}) > 1 for pair in ex), "hands must collide with each other"
    b.close()


def test_self_collision_groups_builtin() -> None:
    """Allegro: index vs thumb links collide (not excluded), index links among themselves do not."""
    spec = builtin("allegro", "box")
    b = MujocoBackend(spec, 1)
    ex = _excluded(b.model)
    assert frozenset(("right/link_3.0_tip", "right/link_15.0_tip")) not in ex
    assert frozenset(("right/link_1.0", "right/link_3.0_tip")) in ex
    assert frozenset(("right/base_link", "right/link_15.0_tip")) in ex
    b.close()
    b = MujocoBackend(builtin("allegro", "box", hand_self_collision=False), 1)
    assert frozenset(("right/link_3.0_tip", "right/link_15.0_tip")) in _excluded(b.model)
    b.close()


# ---------------------------------------------------------------------------------- behaviour
def test_divergence_flags_only_the_bad_env(tiny_spec: SceneSpec) -> None:
    """A NaN (or a velocity above MAX_QVEL) in one env flags that env only; set_state clears it."""
    b = MujocoBackend(tiny_spec, 3)
    good = b.get_state()
    b.mj_data(1).qvel[b.scene_index.hand_dof_adr[3]] = np.nan  # set_state refuses non-finite states
    np.testing.assert_array_equal(b.step(), [False, True, False])
    after = b.get_state()
    assert not np.isfinite(after.hand_qvel[1]).all(), "the diverged env keeps its garbage"
    assert np.isfinite(after.hand_qvel[[0, 2]]).all()
    np.testing.assert_array_equal(b.step(), [False, True, False])
    b.set_state(good)
    np.testing.assert_array_equal(b.step(), [False, False, False])
    fast = good.select(np.array([2]))
    fast.object_linvel[0] = [0.0, 0.0, 2 * MAX_QVEL]
    b.set_state(fast, env_ids=np.array([2]))
    np.testing.assert_array_equal(b.step(), [False, False, True])
    b.close()


def test_angular_velocity_world_frame(tiny_spec: SceneSpec) -> None:
    """State angvel is world frame: matches mj_objectVelocity and rotates the body as integrated."""
    spec = SceneSpec(hands=tiny_spec.hands, object=tiny_spec.object, object_pos=(0.0, 0.0, 1.0), gravity=(0, 0, 0))
    b = MujocoBackend(spec, 1)
    s = b.get_state()
    s.object_quat[0] = axis_angle_to_quat(np.array([0.4, -0.9, 0.3]))
    s.object_angvel[0] = [0.0, 0.0, 1.5]  # spin about world z
    b.set_state(s)
    v = np.zeros(6)
    m, d = b.model, b._datas[0]
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, m.body("object/bottom").id, v, 0)
    np.testing.assert_allclose(v[:3], [0.0, 0.0, 1.5], atol=1e-12)
    b.step()
    after = b.get_state()
    # the orientation advanced by ~ω·dt about WORLD z (a body-frame ω would tilt the axis)
    delta = quat_to_axis_angle(quat_mul(after.object_quat[0], quat_conj(s.object_quat[0])))
    np.testing.assert_allclose(delta, [0.0, 0.0, 1.5 * spec.control_dt], atol=2e-4)
    b.close()


def test_contact_sign_and_position(tiny_spec: SceneSpec) -> None:
    """Resting tiny object: platform pushes the bottom up with m·g at points on the platform top."""
    b = MujocoBackend(tiny_spec, 2)
    for _ in range(30):
        b.step()
    c = b.contacts()
    f = c.force[:, c.body_index("object/bottom"), c.target_index("platform")]
    np.testing.assert_allclose(f[:, 2], 0.25 * 9.81, rtol=1e-3)
    p = c.position[:, c.body_index("object/bottom"), c.target_index("platform")]
    np.testing.assert_allclose(p[:, 2], spec_top(tiny_spec), atol=2e-3)
    assert np.all(c.force[:, : len(b.hand_link_names)] == 0.0)
    b.close()


def test_contacts_after_set_state_are_of_the_state_written(tiny_spec: SceneSpec) -> None:
    """After ``set_state`` the written envs report the contacts of the state written (its
    ``mj_forward``), the others those of their last step: no contact data read before the write
    survives it (a cache of contact arrays taken at the step would)."""
    b, fresh = MujocoBackend(tiny_spec, 2), MujocoBackend(tiny_spec, 2)
    for _ in range(30):
        b.step()
    resting = b.get_state()
    before = b.contacts().force
    assert np.any(before[1] != 0.0)  # the object rests on the platform
    lifted = SimState(**{f.name: getattr(resting, f.name)[1:].copy() for f in fields(SimState)})
    lifted.object_pos[:, 2] += 0.5
    b.set_state(lifted, env_ids=np.array([1]))
    after = b.contacts().force
    np.testing.assert_array_equal(after[0], before[0])
    assert np.all(after[1] == 0.0)
    b.set_state(resting)
    fresh.set_state(resting)
    np.testing.assert_array_equal(b.contacts().force, fresh.contacts().force)
    for x in (b, fresh):
        x.close()


def spec_top(spec: SceneSpec) -> float:
    """Platform top height."""
    return spec.platform.top_z


def test_threads_match_serial(tiny_spec: SceneSpec) -> None:
    """Stepping envs in a thread pool gives bit-identical results to stepping them serially."""
    rng = np.random.default_rng(0)
    a, s = MujocoBackend(tiny_spec, 4, num_threads=2), MujocoBackend(tiny_spec, 4, num_threads=1)
    base = a.get_state().hand_qpos[:, [a.hand_joint_names.index(n) for n in a.actuated_joint_names]]
    for _ in range(20):
        t = base + rng.normal(0, 0.05, base.shape)
        a.set_joint_targets(t)
        s.set_joint_targets(t)
        a.step()
        s.step()
    np.testing.assert_array_equal(a.get_state().hand_qpos, s.get_state().hand_qpos)
    np.testing.assert_array_equal(a.get_state().object_pos, s.get_state().object_pos)
    a.close()
    s.close()


def test_pool_steals_from_a_slow_chunk(tiny_spec: SceneSpec) -> None:
    """The step pool balances by work stealing: while the calling thread is slow on its own chunk,
    the pool thread, done with its chunk, takes envs from the back of the caller's. Every env is
    still run exactly once, for all envs and for a subset of ids."""
    b = MujocoBackend(tiny_spec, 8, num_threads=2)
    main, seen = threading.get_ident(), []

    def fn(envs: tuple[int, ...]) -> None:
        for i in envs:
            if i < 4:  # the calling thread's chunk is slow
                time.sleep(0.05)
            seen.append((i, threading.get_ident() == main))

    try:
        b._run(fn)
        assert sorted(i for i, _ in seen) == list(range(8))
        assert any(not on_main for i, on_main in seen if i < 4), seen  # the pool stole from the caller
        seen.clear()
        b._run(fn, np.array([6, 1, 5]))
        assert sorted(i for i, _ in seen) == [1, 5, 6]
    finally:
        b.close()


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs Linux CPU affinity")
def test_default_threads_follow_cpu_affinity(tiny_spec: SceneSpec) -> None:
    """Under ``taskset`` (one allowed core) the default step pool and worker count are one, not the
    machine's core count: every default counts :func:`eadex.cores.usable_cores`."""
    allowed = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, {min(allowed)})
        assert usable_cores() == 1 and auto_workers("pybullet", 64) == 1
        b = MujocoBackend(tiny_spec, 4)
        assert b._nthreads == 1 and b._pool is None
        b.close()
    finally:
        os.sched_setaffinity(0, allowed)
    b = MujocoBackend(tiny_spec, 4)
    assert usable_cores() == len(allowed) and b._nthreads == min(len(allowed), 4)  # restored
    b.close()


def test_set_state_makes_history_irrelevant(tiny_spec: SceneSpec) -> None:
    """After set_state the trajectory depends only on state + targets (solver warm start reset)."""
    b = MujocoBackend(tiny_spec, 1)
    s0 = b.get_state()
    targets = s0.hand_qpos[:, [b.hand_joint_names.index(n) for n in b.actuated_joint_names]] + 0.05

    def roll() -> np.ndarray:
        b.set_state(s0)
        b.set_joint_targets(targets)
        for _ in range(10):
            b.step()
        return b.get_state().hand_qpos

    first = roll()
    b.set_joint_targets(targets - 0.3)
    for _ in range(7):
        b.step()
    np.testing.assert_array_equal(roll(), first)
    b.close()


def test_env_ids_bool_mask_and_errors(tiny_spec: SceneSpec, tmp_path: Path) -> None:
    """Bool masks select envs; bad env ids, bad URDFs and closed backends give clear errors."""
    b = MujocoBackend(tiny_spec, 3)
    a = len(b.actuated_joint_names)
    b.set_joint_targets(np.full((1, a), 0.1), env_ids=np.array([False, True, False]))
    assert b._datas[1].ctrl[0] == 0.1 and b._datas[0].ctrl[0] != 0.1
    with pytest.raises(IndexError, match="out of range"):
        b.set_joint_targets(np.zeros((1, a)), env_ids=np.array([3]))
    with pytest.raises(KeyError, match="known links"):
        b.link_poses(["left/nope"])
    b.close()
    b.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        b.seed(1)
    missing = SceneSpec(hands=(tiny_hand(tmp_path, "right"),), object=tiny_spec.object)
    object.__setattr__(missing.hands[0], "urdf", tmp_path / "missing.urdf")
    with pytest.raises(FileNotFoundError, match="missing.urdf"):
        MujocoBackend(missing, 1)
    with pytest.raises(ValueError, match="num_envs"):
        MujocoBackend(tiny_spec, 0)


def test_single_hand_scene(tiny_spec: SceneSpec) -> None:
    """A scene with only the right hand builds; names carry the side prefix."""
    spec = SceneSpec(hands=(tiny_spec.hands[1],), object=tiny_spec.object)
    b = MujocoBackend(spec, 1)
    assert b.hand_joint_names[0] == "right/wrist_x" and len(b.actuated_joint_names) == 7
    assert not b.step().any()
    b.close()


def test_queries_are_current_and_trajectory_neutral(tiny_spec: SceneSpec) -> None:
    """link_poses/contacts after a step describe the new state, and calling them changes nothing."""
    a, b = MujocoBackend(tiny_spec, 2), MujocoBackend(tiny_spec, 2)
    targets = a.get_state().hand_qpos[:, [a.hand_joint_names.index(n) for n in a.actuated_joint_names]] + 0.1
    a.set_joint_targets(targets)
    b.set_joint_targets(targets)
    names = ["right/tip", "left/palm", "object/top"]
    for _ in range(15):
        a.step()
        b.step()
        pos, quat = a.link_poses(names)
        a.contacts()
    np.testing.assert_array_equal(a.get_state().hand_qpos, b.get_state().hand_qpos)
    np.testing.assert_array_equal(a.get_state().object_pos, b.get_state().object_pos)
    fresh = MujocoBackend(tiny_spec, 2)
    fresh.set_state(a.get_state())
    fpos, fquat = fresh.link_poses(names)
    np.testing.assert_allclose(pos, fpos, atol=1e-12)
    np.testing.assert_allclose(quat, fquat, atol=1e-12)
    for x in (a, b, fresh):
        x.close()


def test_vectorised_normal_forces_match_mj_contact_force() -> None:
    """normal_forces agrees with mujoco.mj_contactForce contact by contact (fingers on a box)."""
    spec = builtin("allegro", "box", hand_qpos=None)
    b = MujocoBackend(spec, 1)
    s = b.get_state()
    s.object_pos[0, 2] += 0.002  # drop a little: many box-platform contacts
    b.set_state(s)
    for _ in range(5):
        b.step()
    b.contacts()
    m, d = b.model, b._datas[0]
    g, fn, normal, pos = normal_forces(m, d)
    assert len(fn) >= 4
    f6 = np.zeros(6)
    active = [c for c in range(d.ncon) if d.contact[c].efc_address >= 0]
    for k, c in enumerate(active):
        mujoco.mj_contactForce(m, d, c, f6)
        assert fn[k] == pytest.approx(f6[0], rel=1e-12, abs=1e-12)
        np.testing.assert_array_equal(normal[k], d.contact[c].frame[:3])
    b.close()


def test_linear_velocity_is_frame_origin_velocity() -> None:
    """object_linvel is the velocity of the bottom frame origin (not the COM): spinning with zero
    linvel about an axis through the origin leaves the origin in place (box COM is 2.5 cm up)."""
    spec = builtin("allegro", "box", object_pos=(0.0, 0.0, 1.0), gravity=(0.0, 0.0, 0.0))
    b = MujocoBackend(spec, 1)
    m = b.model
    assert np.linalg.norm(m.body_ipos[m.body("object/bottom").id]) > 0.01
    s = b.get_state()
    s.object_angvel[0] = [2.0, 0.0, 0.0]
    b.set_state(s)
    b.step()
    after = b.get_state()
    np.testing.assert_allclose(after.object_pos[0], [0.0, 0.0, 1.0], atol=5e-5)  # COM velocity would move 8e-4
    b.close()
