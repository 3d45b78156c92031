"""``eadex.hands.importer`` on a tiny vendor hand (three one-joint fingers and a fixed fingertip
frame): vendor fields the importer used to misread, each as its own case."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yourdfpy

from eadex.hands.importer import import_hand
from eadex.hands.spec import load_hand_spec
from eadex.urdf_model import URDFError

LIMIT = '<limit lower="0" upper="1.5" effort="1" velocity="5"/>'
INERTIA = '<inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/>'
INERTIAL = f'<inertial><mass value="0.02"/>{INERTIA}</inertial>'
FINGER = f'{INERTIAL}<collision><geometry><box size="0.02 0.02 0.04"/></geometry><origin xyz="0 0 0.02"/></collision>'
SPEC = """\
format: eadex-hand/1
name: tiny
urdf: "tiny_{side}.urdf"
palm_link: palm
mount_rpy: [0.0, 0.0, 0.0]
gains:
  wrist_trans: {kp: 350.0, kv: 12.0, force_limit: 50.0}
  wrist_rot: {kp: 80.0, kv: 5.0, force_limit: 50.0}
  fingers: {kp: 20.0, kv: 1.0, force_limit: 5.0}
fingertip_links: [tip]
keypoints: [[palm, 0], [f1, 1], [f2, 4], [f3, 10]]
collision_groups: {palm: [palm], index: [f1, tip], middle: [f2], ring: [f3]}
"""


def _joint(name: str, parent: str, child: str, xyz: str, rest: str, kind: str = 'type="revolute"') -> str:
    """A URDF joint about y; ``rest``: what follows its axis (limit, mimic tags)."""
    return (
        f'<joint name="{name}" {kind}><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}"/><axis xyz="0 1 0"/>{rest}</joint>'
    )


def _vendor(j1: str = f'type="revolute">{LIMIT}', tip_rpy: str = "0 0 0", extra: str = "") -> str:
    """The tiny hand's URDF; ``j1``: the first finger joint's type attribute and limit tag."""
    fingers = "".join(f'<link name="f{i}">{FINGER}</link>' for i in (1, 2, 3))
    j1_type, j1_limit = j1.split(">", 1)
    palm = '<collision><geometry><box size="0.08 0.08 0.02"/></geometry></collision>'
    joints = (
        _joint("j1", "palm", "f1", "0.03 0 0.01", j1_limit, j1_type)
        + _joint("j2", "palm", "f2", "0 0 0.01", LIMIT)
        + _joint("j3", "palm", "f3", "-0.03 0 0.01", LIMIT)
    )
    tip = (
        '<joint name="jt" type="fixed"><parent link="f1"/><child link="tip"/>'
        f'<origin xyz="0 0 0.04" rpy="{tip_rpy}"/></joint>'
    )
    return f"""<?xml version="1.0"?>
<robot name="tiny">
  <link name="palm">{INERTIAL}{palm}</link>
  {fingers}<link name="tip"/>
  {joints}
  {tip}
  {extra}
</robot>
"""


def _import(tmp_path: Path, urdf: str, options: str = "fingertip_radius: 0.006", group_of_f4: str = "") -> Path:
    """Import ``urdf`` as both sides with the tiny spec plus ``import: {options}`` (and link f4 in
    collision group ``group_of_f4``): the hand folder."""
    for side in ("left", "right"):
        (tmp_path / f"vendor_{side}.urdf").write_text(urdf)
    spec = SPEC.replace("middle: [f2]", f"middle: [f2{', f4' if group_of_f4 == 'middle' else ''}]")
    (tmp_path / "spec.yaml").write_text(spec + f"import: {{{options}}}\n")
    out = tmp_path / "out"
    import_hand(tmp_path / "vendor_left.urdf", tmp_path / "vendor_right.urdf", tmp_path / "spec.yaml", out)
    return out


def test_a_continuous_joint_takes_the_limits_the_spec_gives(tmp_path: Path) -> None:
    out = _import(tmp_path, _vendor('type="continuous">'), "fingertip_radius: 0.006, joint_limits: {j1: [0.0, 1.2]}")
    u = yourdfpy.URDF.load(str(out / "tiny_left.urdf"), load_meshes=False, build_collision_scene_graph=False)
    j1 = u.joint_map["j1"]
    assert j1.type == "revolute" and (j1.limit.lower, j1.limit.upper) == (0.0, 1.2)


def test_a_joint_without_lower_and_upper_limits_is_refused_naming_the_file(tmp_path: Path) -> None:
    with pytest.raises(URDFError, match=r"vendor_left.urdf: joint 'j1': a revolute joint's <limit> needs 'lower'"):
        _import(tmp_path, _vendor('type="revolute"><limit effort="1" velocity="5"/>'))
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("tip_rpy", ["0 0 0", "0 3.141592653589793 0", "1.2 0.3 -0.7"])
def test_the_fingertip_sphere_touches_the_tip_from_inside_whatever_the_tip_frame(tmp_path: Path, tip_rpy: str) -> None:
    """The tip frame is 0.04 m along f1's z: the 6 mm sphere's centre is 6 mm back from it, at z = 0.034
    in f1's frame, however the vendor rotated the tip frame."""
    out = _import(tmp_path, _vendor(tip_rpy=tip_rpy))
    u = yourdfpy.URDF.load(str(out / "tiny_right.urdf"), load_meshes=False, build_collision_scene_graph=False)
    centre = np.asarray(u.link_map["tip"].collisions[0].origin)[:3, 3]
    t = u.get_transform("tip", "f1")
    np.testing.assert_allclose(t[:3, :3] @ centre + t[:3, 3], [0.0, 0.0, 0.034], atol=1e-9)


def test_a_mimic_multiplier_of_zero_is_kept(tmp_path: Path) -> None:
    mimic = '<mimic joint="j2" multiplier="0" offset="0.2"/>'
    extra = f'<link name="f4">{FINGER}</link>' + _joint("j4", "f2", "f4", "0 0 0.04", LIMIT + mimic)
    out = _import(tmp_path, _vendor(extra=extra), group_of_f4="middle")
    (m,) = load_hand_spec(out).mimic
    assert (m.joint, m.source, m.multiplier, m.offset) == ("j4", "j2", 0.0, 0.2)
