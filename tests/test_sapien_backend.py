"""SAPIEN backend: drive units, gravity compensation, mimic coupling, contact sign/magnitude,
state round trip, determinism, no render system. Real PhysX on small generated assets whose
masses and geometry are known exactly."""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest

sapien = pytest.importorskip("sapien")

from eadex.backends import make  # noqa: E402
from eadex.backends.base import PROTOCOL_MEMBERS, SimBackend, SimState  # noqa: E402
from eadex.backends.sapien_backend import SapienBackend  # noqa: E402
from eadex.hands.config import WRIST_JOINTS, HandConfig, Mimic, PDGains  # noqa: E402
from eadex.math3d import quat_to_mat  # noqa: E402
from eadex.objects.config import ObjectConfig  # noqa: E402
from eadex.scene import SceneSpec  # noqa: E402

G = 9.81
DUMMY_MASS = 0.01
PALM_MASS = 0.5
TRANS = PDGains(350.0, 12.0, 50.0)
ROT = PDGains(80.0, 5.0, 50.0)
FING = PDGains(20.0, 1.0, 50.0)
THUMB_MASS, THUMB_COM = 0.2, 0.03  # thumb link: point-ish mass 3 cm below its joint
LID_TOP_Z = 0.1 + 0.05 + 0.01  # platform top + wall height + lid thickness


def _inertial(mass: float, xyz: str = "0 0 0", i: float = 1e-5) -> str:
    return (
        f'<inertial><origin xyz="{xyz}"/><mass value="{mass}"/>'
        f'<inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )


def _wrist() -> str:
    """base + the six virtual wrist joints ending in ``wyaw``, dummy links on the joint axes."""
    names = ["base", "wx", "wy", "wz", "wroll", "wpitch", "wyaw"]
    out = [f'<link name="{n}">{_inertial(DUMMY_MASS)}</link>' for n in names]
    axes = ["1 0 0", "0 1 0", "0 0 1", "1 0 0", "0 1 0", "0 0 1"]
    for k, (j, ax) in enumerate(zip(WRIST_JOINTS, axes)):
        kind, lim = ("prismatic", "-1 1.5") if k < 3 else ("revolute", "-6.2 6.2")
        lo, hi = lim.split()
        out.append(
            f'<joint name="{j}" type="{kind}"><parent link="{names[k]}"/><child link="{names[k + 1]}"/>'
            f'<axis xyz="{ax}"/><limit lower="{lo}" upper="{hi}" effort="100" velocity="10"/></joint>'
        )
    return "\n".join(out)


def _link(name: str, inertial: str, geom: str, xyz: str = "0 0 0") -> str:
    return (
        f'<link name="{name}">{inertial}<collision><origin xyz="{xyz}"/><geometry>{geom}</geometry></collision></link>'
    )


def _joint(name: str, parent: str, child: str, xyz: str, lim: str = "", extra: str = "") -> str:
    kind = "revolute" if lim else "fixed"
    body = f'<parent link="{parent}"/><child link="{child}"/><origin xyz="{xyz}"/>'
    if lim:
        lo, hi = lim.split()
        body += f'<axis xyz="0 1 0"/><limit lower="{lo}" upper="{hi}" effort="10" velocity="10"/>'
    return f'<joint name="{name}" type="{kind}">{body}{extra}</joint>'


def _hand_urdf(fingers: bool) -> str:
    """Palm box centred on the wrist origin (no gravity torque on the wrist); optional index finger
    (two links, distal one a mimic, fixed tip sphere) and thumb (one link)."""
    body = [_wrist()]
    body.append(_link("palm", _inertial(PALM_MASS, i=3e-4), '<box size="0.08 0.08 0.02"/>'))
    body.append('<joint name="palm_mount" type="fixed"><parent link="wyaw"/><child link="palm"/></joint>')
    if fingers:
        box = '<box size="0.015 0.015 0.05"/>'
        body += [
            _link("f_prox", _inertial(0.05, "0 0 -0.025"), box, "0 0 -0.025"),
            _link("f_dist", _inertial(0.03, "0 0 -0.02"), '<box size="0.012 0.012 0.04"/>', "0 0 -0.02"),
            _link("f_tip", _inertial(0.005, i=1e-7), '<sphere radius="0.008"/>'),
            _link("t_prox", _inertial(THUMB_MASS, f"0 0 -{THUMB_COM}"), box, "0 0 -0.025"),
            _joint("f_j1", "palm", "f_prox", "0.04 0 -0.01", "-0.5 1.6"),
            _joint(
                "f_j2",
                "f_prox",
                "f_dist",
                "0 0 -0.05",
                "-0.5 1.6",
                '<mimic joint="f_j1" multiplier="0.8" offset="0.05"/>',
            ),
            _joint("f_tipj", "f_dist", "f_tip", "0 0 -0.045"),
            _joint("t_j1", "palm", "t_prox", "-0.04 0 -0.01", "-1.6 1.6"),
        ]
    return f'<?xml version="1.0"?><robot name="probe">{"".join(body)}</robot>'


def _box_obj(path: Path, lo: tuple[float, ...], hi: tuple[float, ...]) -> None:
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0), (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    f = [(1, 3, 2), (1, 4, 3), (5, 6, 7), (5, 7, 8), (1, 2, 6), (1, 6, 5)]
    f += [(2, 3, 7), (2, 7, 6), (3, 4, 8), (3, 8, 7), (4, 1, 5), (4, 5, 8)]
    path.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v) + "".join(f"f {a} {b} {c}\n" for a, b, c in f))


@pytest.fixture(scope="module")
def assets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Generated URDFs: two hands and an open box (floor + two walls) with a lid on a hinge."""
    d = tmp_path_factory.mktemp("sapien_assets")
    (d / "hand_fingers.urdf").write_text(_hand_urdf(True))
    (d / "hand_palm.urdf").write_text(_hand_urdf(False))
    _box_obj(d / "b1.obj", (-0.05, -0.05, 0.0), (0.05, 0.05, 0.01))
    _box_obj(d / "b2.obj", (-0.05, -0.05, 0.01), (-0.04, 0.05, 0.05))
    _box_obj(d / "b3.obj", (0.04, -0.05, 0.01), (0.05, 0.05, 0.05))
    _box_obj(d / "t1.obj", (0.0, -0.05, 0.0), (0.1, 0.05, 0.01))
    # the <visual> must be dropped by the backend (a render body cannot be made without a GPU)
    (d / "box.urdf").write_text(
        '<?xml version="1.0"?><robot name="box">'
        f'<link name="bottom">{_inertial(0.3, "0 0 0.02", 3e-4)}'
        '<visual><geometry><box size="0.1 0.1 0.01"/></geometry></visual>'
        '<collision><geometry><mesh filename="b1.obj"/></geometry></collision>'
        '<collision><geometry><mesh filename="b2.obj"/></geometry></collision>'
        '<collision><geometry><mesh filename="b3.obj"/></geometry></collision></link>'
        f'<link name="top">{_inertial(0.1, "0.05 0 0.005", 1e-4)}'
        '<collision><geometry><mesh filename="t1.obj"/></geometry></collision></link>'
        '<joint name="hinge" type="revolute"><parent link="bottom"/><child link="top"/>'
        '<origin xyz="-0.05 0 0.05"/><axis xyz="0 -1 0"/><limit lower="0" upper="2.0" effort="0" velocity="10"/>'
        "</joint></robot>"
    )
    return {"fingers": d / "hand_fingers.urdf", "palm": d / "hand_palm.urdf", "box": d / "box.urdf"}


def _hand(assets: dict[str, Path], with_fingers: bool = True, **gains: PDGains) -> HandConfig:
    fingers = with_fingers
    groups = {"palm": "palm"}
    if fingers:
        groups.update({"f_prox": "index", "f_dist": "index", "f_tip": "index", "t_prox": "thumb"})
    return HandConfig(
        name="probe",
        side="right",
        urdf=assets["fingers" if fingers else "palm"],
        finger_joints=("f_j1", "t_j1") if fingers else (),
        mimic=(Mimic("f_j2", "f_j1", 0.8, 0.05),) if fingers else (),
        gains_wrist_trans=gains.get("trans", TRANS),
        gains_wrist_rot=gains.get("rot", ROT),
        gains_fingers=gains.get("fingers", FING),
        palm_link="palm",
        fingertip_links=("t_prox", "f_tip") if fingers else (),
        keypoint_links=("palm",),
        keypoint_mano=(0,),
        collision_groups=groups,
    )


def _box(assets: dict[str, Path]) -> ObjectConfig:
    return ObjectConfig(
        name="probe_box",
        urdf=assets["box"],
        hinge_limits=(0.0, 2.0),
        masses=(0.3, 0.1),
        part_meshes=(assets["box"], assets["box"]),
        rest_height=0.0,
    )


def _spec(
    assets: dict[str, Path], fingers: bool = True, qpos: tuple[float, ...] | None = None, **kw: object
) -> SceneSpec:
    hand = _hand(assets, fingers, **kw.pop("gains", {}))  # type: ignore[arg-type]
    if qpos is None:
        qpos = (0.3, -0.3, 0.4, 0.0, 0.0, 0.0) + ((0.0, 0.0) if fingers else ())
    return SceneSpec(hands=(hand,), object=_box(assets), hand_qpos=(qpos,), **kw)  # type: ignore[arg-type]


def _run(b: SapienBackend, steps: int) -> np.ndarray:
    bad = np.zeros(b.num_envs, dtype=bool)
    for _ in range(steps):
        bad |= b.step()
    return bad


def _idx(b: SapienBackend, joint: str) -> int:
    return b.hand_joint_names.index(f"right/{joint}")


# ---------------------------------------------------------------------------------------- tests
def test_protocol_names_and_registry(assets: dict[str, Path]) -> None:
    b = make("sapien", _spec(assets), num_envs=2)
    assert isinstance(b, SimBackend)
    for m in PROTOCOL_MEMBERS:
        assert hasattr(b, m), m
    assert b.actuated_joint_names == tuple(f"right/{j}" for j in WRIST_JOINTS + ("f_j1", "t_j1"))
    assert b.hand_joint_names == b.actuated_joint_names + ("right/f_j2",)
    # depth-first, children in URDF joint order (the MuJoCo/PyBullet order)
    assert b.hand_link_names == ("right/palm", "right/f_prox", "right/f_dist", "right/f_tip", "right/t_prox")
    np.testing.assert_allclose(b.actuated_limits[2], [-1.0, 1.5], atol=1e-6)
    np.testing.assert_allclose(b.actuated_limits[6], [-0.5, 1.6], atol=1e-6)
    s = b.get_state()
    np.testing.assert_allclose(s.hand_qpos[:, -1], 0.05, atol=1e-7)  # mimic starts coupled
    np.testing.assert_allclose(s.object_pos, [[0.0, 0.0, 0.1]] * 2, atol=1e-7)
    b.close()


def test_no_render_system_is_created(assets: dict[str, Path]) -> None:
    b = SapienBackend(_spec(assets), 2)  # the object URDF has a <visual>: it is dropped
    for env in b._envs:
        with pytest.raises(RuntimeError, match="render"):
            env.scene.get_system("render")
        for ent in env.scene.entities:
            for comp in ent.components:
                assert "Render" not in type(comp).__name__, (ent.name, type(comp).__name__)
    b.close()


def test_drive_gain_is_kp_in_newton_per_metre(assets: dict[str, Path]) -> None:
    """No gravity compensation: the wrist z drive carries the weight with a static error m g / kp."""
    b = SapienBackend(_spec(assets, fingers=False, gravity_compensation=0.0), 1)
    z0 = b.get_state().hand_qpos[0, 2]
    assert not _run(b, 240).any()
    s = b.get_state()
    moved = 4 * DUMMY_MASS + PALM_MASS  # everything beyond the wrist_z joint
    sag = z0 - s.hand_qpos[0, 2]
    assert sag == pytest.approx(moved * G / TRANS.kp, rel=0.02)
    assert np.abs(s.hand_qvel).max() < 1e-3
    b.close()


def test_gravity_compensation_fraction_and_full(assets: dict[str, Path]) -> None:
    moved = 4 * DUMMY_MASS + PALM_MASS
    for c in (0.5, 1.0):
        b = SapienBackend(_spec(assets, fingers=False, gravity_compensation=c), 1)
        q0 = b.get_state().hand_qpos[0].copy()
        _run(b, 240)
        q = b.get_state().hand_qpos[0]
        assert q0[2] - q[2] == pytest.approx((1 - c) * moved * G / TRANS.kp, abs=3e-4)
        if c == 1.0:
            assert np.abs(q - q0).max() < 1e-5  # holds the pose
        b.close()
    with pytest.raises(ValueError, match="gravity_compensation"):
        SapienBackend(_spec(assets, fingers=False, gravity_compensation=-0.5), 1)


def test_revolute_gain_static_torque(assets: dict[str, Path]) -> None:
    """Thumb held horizontal against gravity: static error = m g l / kp (N·m/rad)."""
    q = (0.3, -0.3, 0.4, 0.0, 0.0, 0.0, 0.0, np.pi / 2)
    stiff = PDGains(5000.0, 100.0, 500.0)  # a stiff wrist so the palm stays level
    b = SapienBackend(_spec(assets, qpos=q, gravity_compensation=0.0, gains={"rot": stiff, "trans": stiff}), 1)
    _run(b, 360)
    s = b.get_state()
    err = np.pi / 2 - s.hand_qpos[0, _idx(b, "t_j1")]
    tau = THUMB_MASS * G * THUMB_COM  # rotating about +y by pi/2 swings the thumb to -x: gravity pulls it back down
    assert err == pytest.approx(tau / FING.kp, rel=0.05)
    b.close()


def test_pd_step_response_matches_torque_pd(assets: dict[str, Path]) -> None:
    """Force-mode drive: a thumb step follows I q'' = kp (q* - q) - kv q' (not an acceleration drive)."""
    kp, kv, step = 0.5, 0.02, 0.4
    stiff = PDGains(5000.0, 100.0, 500.0)
    spec = _spec(
        assets,
        gravity_compensation=1.0,
        timestep=1 / 1000,
        substeps=2,
        gains={"fingers": PDGains(kp, kv, 50.0), "rot": stiff, "trans": stiff},
    )
    b = SapienBackend(spec, 1)
    t = b._targets.copy()
    t[0, 7] = step
    b.set_joint_targets(t)
    n = 150
    sim = np.zeros(n)
    for k in range(n):
        b.step()
        sim[k] = b.get_state().hand_qpos[0, _idx(b, "t_j1")]
    inertia = 1e-5 + THUMB_MASS * THUMB_COM**2
    # reference: fine explicit integration of the torque PD
    h, q, v, ref = 1e-5, 0.0, 0.0, np.zeros(n)
    per = int(round(spec.control_dt / h))
    for k in range(n):
        for _ in range(per):
            v += h * (kp * (step - q) - kv * v) / inertia
            q += h * v
        ref[k] = q
    assert np.abs(sim - ref).max() < 0.05 * step
    b.close()


def test_mimic_joint_follows_source(assets: dict[str, Path]) -> None:
    b = SapienBackend(_spec(assets, hand_self_collision=False), 2)  # the curled index may touch the thumb
    t = b._targets.copy()
    t[:, 6] = [0.8, 1.2]
    b.set_joint_targets(t)
    _run(b, 120)
    s = b.get_state()
    src, mim = s.hand_qpos[:, _idx(b, "f_j1")], s.hand_qpos[:, _idx(b, "f_j2")]
    np.testing.assert_allclose(src, [0.8, 1.2], atol=0.01)
    assert np.abs(mim - (0.8 * src + 0.05)).max() < 0.01
    assert np.abs(mim - (0.8 * src + 0.05)).max() < 1e-3  # settled: far tighter
    b.close()


def test_resting_object_contact_is_weight(assets: dict[str, Path]) -> None:
    b = SapienBackend(_spec(assets), 2)
    assert not _run(b, 90).any()
    c = b.contacts()
    f = c.force[:, c.body_index("object/bottom"), c.target_index("platform")]
    np.testing.assert_allclose(f[:, 2], 0.4 * G, rtol=0.02)  # bottom + top masses, pushed UP
    assert np.abs(f[:, :2]).max() < 1e-2
    p = c.position[:, c.body_index("object/bottom"), c.target_index("platform")]
    np.testing.assert_allclose(p[:, 2], 0.1, atol=2e-3)  # on the platform top
    assert np.abs(p[:, :2]).max() < 0.05
    assert np.abs(c.force[:, c.body_index("object/top")]).max() < 1e-6
    assert np.abs(c.force[:, : len(b.hand_link_names)]).max() < 1e-6
    for env in b._envs:  # PhysX hands back the very component wrappers the backend keys on
        for con in env.scene.get_contacts():
            assert all(id(x) in env.kinds_by_obj for x in con.bodies)
    b.close()


def test_fingertip_pressing_lid_is_pushed_up(assets: dict[str, Path]) -> None:
    # tip is 0.113 m below the wrist origin; lower it 1 cm into the lid above the box centre
    q = (-0.04, 0.0, LID_TOP_Z + 0.113 + 0.02, 0.0, 0.0, 0.0, 0.0, 0.0)
    b = SapienBackend(_spec(assets, qpos=q), 1)
    t = b._targets.copy()
    t[0, 2] = LID_TOP_Z + 0.113 - 0.01
    b.set_joint_targets(t)
    assert not _run(b, 120).any()
    c = b.contacts()
    tip, top, hand = c.body_index("right/f_tip"), c.body_index("object/top"), c.target_index("hand")
    f_tip = c.force[0, tip, c.target_index("object/top")]
    f_lid = c.force[0, top, hand]
    weight = (4 * DUMMY_MASS + PALM_MASS) * 0  # gravity compensated
    assert f_tip[2] > 1.0 + weight  # the lid pushes the fingertip UP
    np.testing.assert_allclose(f_lid, -f_tip, atol=1e-6)  # and the fingertip pushes the lid down
    assert f_tip[2] == pytest.approx(TRANS.kp * 0.01, rel=0.1)  # the wrist z drive's push
    np.testing.assert_allclose(c.position[0, tip, c.target_index("object/top"), 2], LID_TOP_Z, atol=3e-3)
    # the box carries its weight plus the push
    fb = c.force[0, c.body_index("object/bottom"), c.target_index("platform"), 2]
    assert fb == pytest.approx(0.4 * G + f_tip[2], rel=0.05)
    b.close()


def test_collision_groups(assets: dict[str, Path]) -> None:
    """Finger vs palm never collide (they touch at rest); index vs thumb only with self collision."""
    q = (0.3, -0.3, 0.4, 0.0, 0.0, 0.0, 1.0, -1.0)  # index and thumb swung into each other
    for self_col in (True, False):
        b = SapienBackend(_spec(assets, qpos=q, hand_self_collision=self_col), 1)
        _run(b, 5)
        c = b.contacts()
        hand = c.target_index("hand")
        mag = np.linalg.norm(c.force[0, :, hand], axis=-1)
        palm = mag[c.body_index("right/palm")]
        thumb = mag[c.body_index("right/t_prox")]
        assert palm < 1e-6
        assert (thumb > 1e-3) == self_col
        b.close()


def test_state_round_trip_is_exact_and_origin_velocity(assets: dict[str, Path]) -> None:
    b = SapienBackend(_spec(assets), 3)
    rng = np.random.default_rng(1)
    s = b.get_state()
    s.hand_qpos[:, :3] += rng.uniform(-0.05, 0.05, (3, 3))
    s.hand_qvel[:] = rng.normal(0, 0.3, s.hand_qvel.shape)
    s.object_pos[:] = [0.3, 0.2, 0.8]
    q = rng.normal(size=(3, 4))
    s.object_quat[:] = q / np.linalg.norm(q, axis=1, keepdims=True)
    s.object_linvel[:] = rng.normal(0, 0.5, (3, 3))
    s.object_angvel[:] = rng.normal(0, 5.0, (3, 3))
    s.object_angle[:] = [0.1, 0.5, 1.0]
    s.object_angle_vel[:] = [0.0, 1.0, -1.0]
    b.set_state(s)
    s2 = b.get_state()
    s3 = SimState(**{f.name: getattr(s2, f.name) for f in fields(s2)})
    b.set_state(s3)
    s4 = b.get_state()
    for f in fields(s):
        np.testing.assert_allclose(getattr(s2, f.name), getattr(s, f.name), atol=1e-6, err_msg=f.name)
        assert np.array_equal(getattr(s4, f.name), getattr(s2, f.name)), f.name  # bit-exact
    # the linear velocity is the bottom frame origin's: one control step of free flight
    pos, _ = b.link_poses(["object/bottom"])
    np.testing.assert_allclose(pos[:, 0], s2.object_pos, atol=1e-7)
    b.step()
    moved = b.get_state().object_pos - s2.object_pos
    n, h = b.spec.substeps, b.spec.timestep
    fall = np.asarray(b.spec.gravity) * h * h * n * (n + 1) / 2  # semi-implicit Euler
    pred = s2.object_linvel * n * h + fall
    com = np.einsum("nij,j->ni", quat_to_mat(s2.object_quat), [0.0, 0.0, 0.02])
    v_com = s2.object_linvel + np.cross(s2.object_angvel, com)
    wrong = v_com * n * h + fall  # had the velocity been the COM's
    err = np.linalg.norm(moved - pred, axis=1)
    assert np.all(err < 0.3 * np.linalg.norm(moved - wrong, axis=1)), err
    b.close()


def test_same_seed_same_trajectory_and_replay(assets: dict[str, Path]) -> None:
    spec = _spec(assets)
    b1, b2 = SapienBackend(spec, 2), SapienBackend(spec, 2)
    rng = np.random.default_rng(0)
    targets = [b1._targets + rng.normal(0, 0.05, b1._targets.shape) for _ in range(20)]
    start = b1.get_state()
    for t in targets:
        for b in (b1, b2):
            b.set_joint_targets(t)
            b.step()
    s1, s2 = b1.get_state(), b2.get_state()
    for f in fields(s1):
        assert np.array_equal(getattr(s1, f.name), getattr(s2, f.name)), f.name
    # replay from a written state (no contacts involved here): identical again
    b1.set_state(start)
    for t in targets:
        b1.set_joint_targets(t)
        b1.step()
    s3 = b1.get_state()
    for f in fields(s1):
        assert np.array_equal(getattr(s1, f.name), getattr(s3, f.name)), f.name
    b1.close()
    b2.close()


def test_divergence_mask_and_misuse(assets: dict[str, Path]) -> None:
    b = SapienBackend(_spec(assets), 3)
    good = b.get_state()
    bad = good.copy()
    bad.object_pos[1] = [500.0, 0.0, 1.0]  # flung away
    b.set_state(bad)
    mask = b.step()
    assert mask.tolist() == [False, True, False]
    assert b.step().tolist() == [False, True, False]  # stays flagged until written
    b.set_state(good.select(np.array([1])), env_ids=np.array([1]))
    assert not b.step().any()
    with pytest.raises(ValueError, match="hand_qpos"):
        b.set_state(good.select(np.array([0, 1])))
    nan = good.copy()
    nan.hand_qvel[0, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        b.set_state(nan)
    with pytest.raises(ValueError, match="targets"):
        b.set_joint_targets(np.zeros((3, 2)))
    with pytest.raises(IndexError):
        b.set_joint_targets(np.zeros((1, 8)), env_ids=np.array([7]))
    with pytest.raises(KeyError, match="known links"):
        b.link_poses(["right/nope"])
    b.seed(3)
    b.close()
    b.close()
    for call in (b.get_state, b.step, b.contacts, lambda: b.seed(1)):
        with pytest.raises(RuntimeError, match="closed"):
            call()


def test_config_urdf_mismatch_is_reported(assets: dict[str, Path]) -> None:
    hand = replace(_hand(assets), mimic=())
    spec = SceneSpec(hands=(hand,), object=_box(assets))
    with pytest.raises(ValueError, match="f_j2"):
        SapienBackend(spec, 1)


def test_builtin_assets_load_and_rest(assets: dict[str, Path]) -> None:
    """The real allegro hands and box (when the assets exist): no divergence, the box rests."""
    from eadex.scene import make_scene

    try:
        spec = make_scene("allegro", "box")
    except (FileNotFoundError, KeyError, ValueError) as e:  # pragma: no cover - assets missing
        pytest.skip(f"built-in assets unavailable: {e}")
    b = SapienBackend(spec, 2)
    assert not _run(b, 60).any()
    c = b.contacts()
    fz = c.force[:, c.body_index("object/bottom"), c.target_index("platform"), 2]
    fz = fz + c.force[:, c.body_index("object/top"), c.target_index("platform"), 2]
    np.testing.assert_allclose(fz, sum(spec.object.masses) * G, rtol=0.05)
    b.close()


def test_written_state_link_poses_match_physx(assets: dict[str, Path]) -> None:
    """Right after set_state link poses come from float64 kinematics; they agree with PhysX's."""
    b = SapienBackend(_spec(assets), 2)
    s = b.get_state()
    s.hand_qpos[:] += np.random.default_rng(2).uniform(-0.3, 0.3, s.hand_qpos.shape)
    s.object_angle[:] = [0.3, 1.1]
    b.set_state(s)
    names = [n for n in b._envs[0].links]
    pos, quat = b.link_poses(names)
    for i, env in enumerate(b._envs):
        for k, nm in enumerate(names):
            p = env.links[nm].entity_pose
            np.testing.assert_allclose(pos[i, k], p.p, atol=2e-6, err_msg=nm)
            d = min(np.abs(quat[i, k] - p.q).max(), np.abs(quat[i, k] + p.q).max())
            assert d < 2e-6, nm
    b.close()


def test_stepped_link_poses_by_batched_kinematics_match_physx(assets: dict[str, Path]) -> None:
    """From FK_MIN_ENVS envs on, link poses after a step are float64 kinematics of the packed state
    rows: every link of the real Allegro × box scene agrees with PhysX's own poses after noisy
    steps, and fewer envs give PhysX's values (the getters)."""
    from eadex.backends.sapien_backend import FK_MIN_ENVS
    from eadex.scene import make_scene

    try:
        spec = make_scene("allegro", "box")
    except (FileNotFoundError, KeyError, ValueError) as e:  # pragma: no cover - assets missing
        pytest.skip(f"built-in assets unavailable: {e}")
    rng = np.random.default_rng(0)
    for n in (FK_MIN_ENVS, 1):
        b = SapienBackend(spec, n)
        names = list(b._envs[0].links)
        lo, hi = b.actuated_limits[:, 0], b.actuated_limits[:, 1]
        worst = 0.0
        for _ in range(10):
            b.set_joint_targets(rng.uniform(lo, hi, (n, len(lo))))
            assert not b.step().any()
            pos, quat = b.link_poses(names)
            for i, env in enumerate(b._envs):
                for k, nm in enumerate(names):
                    p = env.links[nm].entity_pose
                    worst = max(worst, float(np.abs(pos[i, k] - p.p).max()))
                    worst = max(worst, float(min(np.abs(quat[i, k] - p.q).max(), np.abs(quat[i, k] + p.q).max())))
        if n >= FK_MIN_ENVS:
            assert 0.0 < worst < 2e-6  # float64 kinematics, not PhysX's float32 numbers
        else:
            assert worst == 0.0
        b.close()
