"""Built-in robot hands: generated URDFs, HandConfigs, and agreement with the vendor URDFs."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
import yourdfpy
from scipy.spatial.transform import Rotation

from eadex import hands
from eadex.hands import urdfgen
from eadex.hands.config import WRIST_JOINTS, HandConfig
from eadex.hands.urdfgen import Box, Inertial, Joint, Limit, Link, MimicTag, RobotDesc
from eadex.paths import assets_dir

logging.getLogger("yourdfpy").setLevel(logging.ERROR)

HANDS = ("ability", "allegro", "inspire", "xhand")
CASES = [(name, side) for name in HANDS for side in ("left", "right")]
N_ACTUATED = {"ability": 6, "allegro": 16, "inspire": 6, "xhand": 12}
N_MIMIC = {"ability": 4, "allegro": 0, "inspire": 6, "xhand": 0}
WRIST_KP = {"ability": 300.0, "allegro": 350.0, "inspire": 350.0, "xhand": 350.0}
VENDOR = {
    "ability": "ability_hand/ability_hand_{side}_6dof.urdf",
    "allegro": "allegro_hand/allegro_hand_{side}.urdf",
    "inspire": "inspire_hand/inspire_hand_{side}.urdf",
    "xhand": "xhand/xhand_{side}.urdf",
}
#: vendor joints of the wrist chain DexMachina's Ability URDFs carry (left out by import-hand)
VENDOR_WRIST = {"ability": 6}
#: our link name -> the vendor's, where import-hand renamed it
VENDOR_NAME = {"ability": {"hand_base": "base"}}
FLEX = {
    "ability": "middle_q1",
    "allegro": "joint_5.0",
    "inspire": "middle_proximal_joint",
    "xhand": "{side}_hand_mid_joint1",
}
GROUPS = {"palm", "thumb", "index", "middle", "ring", "pinky"}


def _load(path: Path) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)


@pytest.fixture(scope="module")
def built() -> dict[tuple[str, str], tuple[HandConfig, yourdfpy.URDF]]:
    return {(n, s): (hands.get(n, s), _load(hands.get(n, s).urdf)) for n, s in CASES}  # type: ignore[arg-type]


def _vendor(shared: Path, name: str, side: str) -> yourdfpy.URDF:
    return _load(shared / "data" / "hands" / VENDOR[name].format(side=side))


def test_registry_names_and_errors() -> None:
    assert hands.names() == ("ability", "allegro", "inspire", "xhand")
    with pytest.raises(KeyError, match=r"unknown hand 'nope'.*allegro.*inspire.*xhand"):
        hands.get("nope")
    with pytest.raises(ValueError, match="side must be 'left' or 'right'"):
        hands.get("allegro", "middle")  # type: ignore[arg-type]


@pytest.mark.parametrize("name,side", CASES)
def test_urdf_structure(built, name: str, side: str) -> None:
    cfg, robot = built[(name, side)]
    assert cfg.urdf == assets_dir() / "hands" / name / f"{name}_{side}.urdf"
    assert robot.base_link == "base"
    assert tuple(robot.actuated_joint_names[:6]) == WRIST_JOINTS
    assert sorted(robot.actuated_joint_names[6:]) == sorted(cfg.finger_joints)
    assert len(cfg.finger_joints) == N_ACTUATED[name] and len(cfg.mimic) == N_MIMIC[name]
    jm = robot.joint_map
    for k, j in enumerate(WRIST_JOINTS):
        assert jm[j].type == ("prismatic" if k < 3 else "revolute")
        assert np.allclose(jm[j].axis, np.eye(3)[k % 3])
        assert jm[j].limit.upper == -jm[j].limit.lower == (1.0 if k < 3 else 6.2)
    assert jm["palm_mount"].type == "fixed" and jm["palm_mount"].child == cfg.palm_link
    assert jm["palm_mount"].parent == "wrist_yaw_link"
    for j in robot.robot.joints:
        if j.type != "fixed":
            assert j.limit.effort > 0 and j.limit.velocity > 0, j.name
    text = cfg.urdf.read_text()
    assert "<visual" not in text and "<mesh" not in text and "capsule" not in text


@pytest.mark.parametrize("name,side", CASES)
def test_config_matches_urdf(built, name: str, side: str) -> None:
    cfg, robot = built[(name, side)]
    links = robot.link_map
    with_geometry = {n for n, lk in links.items() if lk.collisions}
    assert set(cfg.collision_groups) == with_geometry
    assert set(cfg.collision_groups.values()) <= GROUPS and cfg.collision_groups[cfg.palm_link] == "palm"
    assert len(cfg.fingertip_links) == (4 if name == "allegro" else 5)
    for tip, finger in zip(cfg.fingertip_links, ("thumb", "index", "middle", "ring", "pinky")):
        assert cfg.collision_groups[tip] == finger
    assert len(cfg.keypoint_links) == len(cfg.keypoint_mano) and set(cfg.keypoint_links) <= set(links)
    assert 0 in cfg.keypoint_mano and len(set(cfg.keypoint_mano)) == len(cfg.keypoint_mano)
    tips = dict(zip(cfg.keypoint_links, cfg.keypoint_mano))
    mano_tip = {"thumb": 16, "index": 17, "middle": 18, "ring": 19, "pinky": 20}
    for tip, finger in zip(cfg.fingertip_links, mano_tip):
        assert tips[tip] == mano_tip[finger]
    for m in cfg.mimic:
        tag = robot.joint_map[m.joint].mimic
        assert (tag.joint, tag.multiplier, tag.offset) == (m.source, m.multiplier, m.offset)
        assert m.source in cfg.finger_joints
    assert {j.name for j in robot.robot.joints if j.mimic} == set(cfg.mimic_joints)
    assert cfg.gains_of("wrist_x").kp == WRIST_KP[name] and cfg.gains_of(cfg.finger_joints[0]) == cfg.gains_fingers


@pytest.mark.parametrize("name,side", CASES)
def test_inertials_physical(built, name: str, side: str) -> None:
    _, robot = built[(name, side)]
    for link in robot.robot.links:
        assert link.inertial is not None, link.name
        i = link.inertial.inertia
        ev = np.linalg.eigvalsh(i)
        assert ev[0] > 0, (link.name, ev)
        assert ev[0] + ev[1] >= ev[2] * (1 - 1e-9), (link.name, ev)
        if link.collisions:
            assert link.inertial.mass >= 0.005, link.name


@pytest.mark.parametrize("name,side", CASES)
def test_palm_mount_orientation(built, name: str, side: str) -> None:
    """Zero wrist: fingers along world +x, palm facing −z, thumb on +y (right) / −y (left)."""
    cfg, robot = built[(name, side)]
    middle = cfg.fingertip_links[2]
    flex = FLEX[name].format(side=side)
    robot.update_cfg(np.zeros(robot.num_actuated_joints))
    palm = robot.get_transform(cfg.palm_link, "base")[:3, 3]
    tip0 = robot.get_transform(middle, "base")[:3, 3]
    d = (tip0 - palm) / np.linalg.norm(tip0 - palm)
    assert d[0] > 0.99, d
    robot.update_cfg({flex: 0.6})
    tip1 = robot.get_transform(middle, "base")[:3, 3]
    assert tip1[2] - tip0[2] < -0.02  # curling the middle finger moves its tip down
    thumb_base = robot.get_transform(robot.joint_map[cfg.finger_joints[0]].child, "base")[:3, 3]
    assert np.sign(thumb_base[1]) == (1 if side == "right" else -1)


@pytest.mark.parametrize("name,side", CASES)
def test_vendor_urdf_loads(shared: Path, name: str, side: str) -> None:
    vendor = _vendor(shared, name, side)
    assert vendor.num_actuated_joints == N_ACTUATED[name] + VENDOR_WRIST.get(name, 0)
    assert sum(j.mimic is not None for j in vendor.robot.joints) == N_MIMIC[name]


@pytest.mark.parametrize("name,side", CASES)
def test_fk_matches_vendor(shared: Path, built, name: str, side: str) -> None:
    """Fingertips and keypoints in the palm frame agree with the vendor model within 3 mm (the vendor
    model coupled by our mimic table, at its own wrist's zero)."""
    cfg, ours = built[(name, side)]
    vendor = _vendor(shared, name, side)
    fingers = [j for j in vendor.actuated_joint_names if j not in cfg.finger_joints]
    assert len(fingers) == VENDOR_WRIST.get(name, 0)
    assert set(vendor.actuated_joint_names) - set(fingers) == set(cfg.finger_joints)
    table = {m.joint: m for m in cfg.mimic}
    for j in vendor.robot.joints:
        if j.mimic is not None:
            j.mimic.joint, j.mimic.multiplier, j.mimic.offset = (
                table[j.name].source,
                table[j.name].multiplier,
                table[j.name].offset,
            )
    vname = lambda link: VENDOR_NAME.get(name, {}).get(link, link)  # noqa: E731
    frames = [f for f in dict.fromkeys(cfg.fingertip_links + cfg.keypoint_links) if vname(f) in vendor.link_map]
    assert set(cfg.fingertip_links) <= set(frames) and len(frames) == len(set(cfg.fingertip_links + cfg.keypoint_links))
    lims = np.array([[ours.joint_map[j].limit.lower, ours.joint_map[j].limit.upper] for j in cfg.finger_joints])
    rng = np.random.default_rng(1234)
    worst = 0.0
    for _ in range(100):
        q = dict(zip(cfg.finger_joints, rng.uniform(lims[:, 0], lims[:, 1])))
        wrist = dict(zip(WRIST_JOINTS, rng.uniform(-0.5, 0.5, 6)))
        ours.update_cfg({**q, **wrist})
        vendor.update_cfg({**q, **dict.fromkeys(fingers, 0.0)})
        for f in frames:
            a = ours.get_transform(f, cfg.palm_link)[:3, 3]
            b = vendor.get_transform(vname(f), vname(cfg.palm_link))[:3, 3]
            worst = max(worst, float(np.linalg.norm(a - b)))
    print(f"FK max error {name}/{side}: {worst * 1e3:.6f} mm")
    assert worst < 3e-3


@pytest.mark.parametrize("name,side", [c for c in CASES if N_MIMIC[c[0]]])
def test_mimic_joints_follow_source(built, name: str, side: str) -> None:
    cfg, robot = built[(name, side)]
    rng = np.random.default_rng(7)
    for m in cfg.mimic:
        src = robot.joint_map[m.source]
        q = float(rng.uniform(src.limit.lower, src.limit.upper))
        robot.update_cfg({m.source: q})
        j = robot.joint_map[m.joint]
        rel = robot.get_transform(j.child, j.parent)[:3, :3]
        rot = Rotation.from_matrix(j.origin[:3, :3].T @ rel).as_rotvec()
        assert np.allclose(np.cross(rot, j.axis), 0.0, atol=1e-9)
        assert float(rot @ j.axis) == pytest.approx(m.multiplier * q + m.offset, abs=1e-9)


def _tiny(joints: tuple[Joint, ...], links: tuple[Link, ...] | None = None) -> RobotDesc:
    inertial = Inertial(0.01, (1e-6, 1e-6, 1e-6, 0.0, 0.0, 0.0))
    links = links or (Link("a", inertial), Link("b", inertial, (urdfgen.Collision(Box((0.01, 0.01, 0.01))),)))
    return RobotDesc("tiny", links, joints)


def test_writer_roundtrip(tmp_path: Path) -> None:
    hinge = Joint("j", "revolute", "a", "b", limit=Limit(-1.0, 1.0, 2.0, 3.0))
    path = urdfgen.write_urdf(_tiny((hinge,)), tmp_path / "tiny.urdf")
    robot = _load(path)
    assert robot.actuated_joint_names == ["j"] and robot.joint_map["j"].limit.effort == 2.0
    assert list(tmp_path.iterdir()) == [path]  # no temp file left behind


@pytest.mark.parametrize(
    "joints,message",
    [
        ((Joint("j", "revolute", "nowhere", "b", limit=Limit(-1, 1, 1, 1)),), "joint 'j': parent link 'nowhere'"),
        ((Joint("j", "revolute", "a", "ghost", limit=Limit(-1, 1, 1, 1)),), "joint 'j': child link 'ghost'"),
        ((Joint("j", "revolute", "a", "b"),), "joint 'j': a revolute joint needs a limit"),
        ((Joint("j", "fixed", "a", "b", limit=Limit(-1, 1, 1, 1)),), "fixed joint takes no limit"),
        ((Joint("j", "revolute", "a", "b", limit=Limit(1, -1, 1, 1)),), "lower < upper"),
        ((Joint("j", "revolute", "a", "b", axis=(0, 0, 2), limit=Limit(-1, 1, 1, 1)),), "unit vector"),
        (
            (Joint("j", "revolute", "a", "b", limit=Limit(-1, 1, 1, 1), mimic=MimicTag("missing", 1.0)),),
            "mimic source 'missing'",
        ),
        ((), "expected exactly one root link"),
    ],
)
def test_description_rejects_bad_joints(joints: tuple[Joint, ...], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        urdfgen.to_urdf(_tiny(joints))


def test_description_rejects_bad_links_and_chained_mimic() -> None:
    good = Inertial(0.01, (1e-6, 1e-6, 1e-6, 0.0, 0.0, 0.0))
    flat = Inertial(0.01, (1e-6, 1e-6, 3e-6, 0.0, 0.0, 0.0))  # 1 + 1 < 3: not a rigid body
    hinge = Joint("j", "revolute", "a", "b", limit=Limit(-1, 1, 1, 1))
    with pytest.raises(ValueError, match="link 'b' inertial: .*triangle inequality"):
        urdfgen.to_urdf(_tiny((hinge,), (Link("a", good), Link("b", flat))))
    with pytest.raises(ValueError, match="duplicate link 'a'"):
        urdfgen.to_urdf(_tiny((hinge,), (Link("a", good), Link("a", good), Link("b", good))))
    lim = Limit(-1, 1, 1, 1)
    chain = (
        hinge,
        Joint("k", "revolute", "b", "c", limit=lim, mimic=MimicTag("j", 1.0)),
        Joint("m", "revolute", "c", "d", limit=lim, mimic=MimicTag("k", 1.0)),
    )
    links = tuple(Link(n, good) for n in "abcd")
    with pytest.raises(ValueError, match="joint 'm': mimic source 'k' is itself a mimic"):
        urdfgen.to_urdf(_tiny(chain, links))
    with pytest.raises(ValueError, match=r"link 'x': expected box .* or sphere .*got capsule"):
        urdfgen.geometry("capsule", (0.01, 0.02), "link 'x'")
    assert urdfgen.geometry("cylinder", (0.01, 0.02), "link 'x'") == urdfgen.Cylinder(0.01, 0.02)


@pytest.mark.parametrize("name,side", CASES)
def test_finger_groups_do_not_overlap_at_rest(name: str, side: str) -> None:
    """PyBullet: at rest (zero, clipped to limits) no two links of different fingers touch."""
    pybullet = pytest.importorskip("pybullet")
    cfg = hands.get(name, side)  # type: ignore[arg-type]
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(cfg.urdf), useFixedBase=True, physicsClientId=cid)
        index = {}
        for i in range(pybullet.getNumJoints(body, physicsClientId=cid)):
            info = pybullet.getJointInfo(body, i, physicsClientId=cid)
            index[info[12].decode()] = i
            if info[2] != pybullet.JOINT_FIXED:
                pybullet.resetJointState(body, i, float(np.clip(0.0, info[8], info[9])), physicsClientId=cid)
        fingers = [(link, g) for link, g in cfg.collision_groups.items() if g != "palm"]
        for k, (a, ga) in enumerate(fingers):
            for b, gb in fingers[k + 1 :]:
                if ga != gb:
                    pts = pybullet.getClosestPoints(body, body, 0.0, index[a], index[b], physicsClientId=cid)
                    assert not pts, (a, b)
    finally:
        pybullet.disconnect(cid)
