"""Hand spec files: the built-in hands equal the Python modules they replace, specs are checked field
by field, ``eadex assets import-hand`` builds hand folders (the Ability hand among them) that work
wherever a hand name does, and ARCTIC sequences retarget to the Ability hand."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
import yourdfpy

from eadex import hands
from eadex.cli import main
from eadex.cli.retarget import hand_arg
from eadex.hands.spec import HandSpecError, load_hand_spec
from eadex.paths import assets_dir

BEFORE = json.loads((Path(__file__).parent / "data" / "hand_configs_before_spec.json").read_text())
ABILITY = "data/hands/ability_hand/ability_hand_{side}_6dof.urdf"
INSPIRE = "data/hands/inspire_hand/inspire_hand_{side}.urdf"


def _urdf(path: Path, fk: bool = False) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=fk, build_collision_scene_graph=False)


# ---------------------------------------------------------------- the built-in hands are unchanged
@pytest.mark.parametrize("key", [k for k in BEFORE if not k.startswith("_")])
def test_builtin_hand_equals_the_module_it_replaces(key: str) -> None:
    """Every HandConfig field as the old eadex/hands/<name>.py gave it (captured before the move); the
    URDF moved into the hand's folder byte for byte."""
    name, side = key.split("/")
    want = BEFORE[key]
    cfg = hands.get(name, side)  # type: ignore[arg-type]
    got = json.loads(json.dumps(dataclasses.asdict(cfg), default=str))
    for field in ("urdf", "urdf_sha256"):
        want = {k: v for k, v in want.items() if k != field}
    got.pop("urdf")
    assert got.pop("retarget_alignment") == {
        "anchor": [0.05, 0.03, 0.0],
        "rpy": [0.0, 0.0, 0.0],
        "lateral_from_spread": name != "allegro",  # the old retarget.ALIGNMENT table
    }
    assert got == want
    assert cfg.urdf == assets_dir() / "hands" / name / Path(BEFORE[key]["urdf"]).name
    assert hashlib.sha256(cfg.urdf.read_bytes()).hexdigest() == BEFORE[key]["urdf_sha256"]


def test_registry_resolves_names_folders_and_spec_files(tmp_path: Path) -> None:
    assert hands.names() == ("ability", "allegro", "inspire", "xhand")
    folder = assets_dir() / "hands" / "inspire"
    for how in (folder, str(folder), folder / "spec.yaml"):
        assert hands.resolve(how, "left") == hands.get("inspire", "left")
    assert hands.label(folder) == "inspire" and hands.label("xhand") == "xhand"
    with pytest.raises(KeyError, match=r"unknown hand 'nope'.*ability.*allegro.*hand folder"):
        hands.resolve("nope")
    with pytest.raises(KeyError, match="unknown hand"):
        hands.resolve(str(tmp_path))  # a folder without spec.yaml
    with pytest.raises(ValueError, match="side must be"):
        hands.resolve("ability", "middle")  # type: ignore[arg-type]
    cfg = hands.get("xhand", "left")
    cfg.collision_groups.clear()  # callers get their own copy of the (cached) config
    assert hands.get("xhand", "left").collision_groups


# ---------------------------------------------------------------- field-by-field checks
@pytest.fixture
def inspire_dir(tmp_path: Path) -> Path:
    """A copy of the built-in Inspire folder (project assets) to break."""
    return Path(shutil.copytree(assets_dir() / "hands" / "inspire", tmp_path / "inspire"))


def _edit(folder: Path, old: str, new: str) -> Path:
    spec = folder / "spec.yaml"
    text = spec.read_text()
    assert old in text, old
    spec.write_text(text.replace(old, new, 1))
    return spec


BAD_SPECS = [
    ("name: inspire", "name: inspire\ncolour: red", r"colour: unknown key; expected one of \['format', 'name'"),
    ("format: eadex-hand/1", "format: eadex-hand/2", r"format: expected 'eadex-hand/1', got 'eadex-hand/2'"),
    ("palm_link: hand_base_link\n", "", r"palm_link: missing \(required"),
    ("fingers: {kp: 20.0,", "fingers: {kpp: 20.0,", r"gains.fingers.kpp: unknown key; expected one of \['kp', 'kv'"),
    ("fingers: {kp: 20.0,", "fingers: {kp: high,", r"gains.fingers.kp: expected a number, got str 'high'"),
    ("fingers: {kp: 20.0,", "fingers: {kp: 2e1,", r"gains.fingers.kp: .*YAML reads '2e1' as a string"),
    ("fingers: {kp: 20.0,", "fingers: {kp: -20.0,", r"gains.fingers.kp: expected a number > 0, got -20.0"),
    ("  scale: 1.2", "  scale: [1.2]", r"retarget.scale: expected a number, got a list"),
    ("finger_joints: [", "finger_joints: [nope_joint, ", r"finger_joints\[0\]: joint 'nope_joint' is not in inspire_"),
    (
        "finger_joints: [thumb_proximal_yaw_joint, ",
        "finger_joints: [",
        r"finger_joints: actuated joints of .*yaw_joint",
    ),
    ("multiplier: 1.334", "multiplier: 1.5", r"mimic\[0\]: .* disagrees with the URDF's <mimic>"),
    ("  - [hand_base_link, 0]\n", "", r"keypoints: MANO indices \[0\] missing"),
    (
        "  - [hand_base_link, 0]",
        "  - [hand_base_link, 21]",
        r"keypoints\[0\]\[1\]: expected a MANO keypoint index 0..20",
    ),
    ("  - [hand_base_link, 0]", "  - [no_such_link, 0]", r"keypoints\[0\]: link 'no_such_link' is not in inspire_"),
    (
        "  palm: [hand_base_link]",
        "  palm: [hand_base_link, thumb_tip]",
        r"collision_groups.thumb: link 'thumb_tip' is alr",
    ),
    ("thumb_tip]", "]", r"collision_groups: links with collision geometry in no group: \['thumb_tip'\]"),
    ("  palm: [hand_base_link]", "  paws: [hand_base_link]", r"collision_groups.paws: unknown key"),
    (
        "palm_link: hand_base_link",
        "palm_link: thumb_proximal",
        r"palm_link: 'thumb_proximal', but palm_mount .* ends in",
    ),
    ("mount_rpy: [1.57", "mount_rpy: [0.57", r"mount_rpy: .* disagrees with palm_mount"),
    ("palm_link: hand_base_link", "palm_link: {side}", r"palm_link: expected a non-empty string, got a dict.*quote"),
    ("palm_link: hand_base_link", "palm_link: {side}_link", r"\(file\): not valid YAML \(quote names that contain"),
    ("urdf: ", "urdf: missing_{side}.urdf\nx_urdf: ", r"x_urdf: unknown key"),
    ('urdf: "inspire_{side}.urdf"', 'urdf: "missing_{side}.urdf"', r"urdf: URDF not found: .*missing_right.urdf"),
    ("name: inspire", "name: inspire\nname: again", r"name: key written twice \(line"),
    ("name: inspire", "name: [inspire", r"\(file\): not valid YAML"),
    ("name: inspire", 'name: !!python/object/apply:os.system ["touch PWNED"]', r"\(file\): not valid YAML.*python/obj"),
    ("gains:", "import: {mesh_collision: convex}\ngains:", r"import.mesh_collision: expected one of \['obb', 'aabb'"),
    ("gains:", "import: {collisions: {a: [{capsule: 1.0}]}}\ngains:", r"import.collisions.a\[0\].capsule: unknown key"),
    ("gains:", "left: {gains: 3}\ngains:", r"left.gains: expected a mapping with keys"),
]


@pytest.mark.parametrize("old,new,message", BAD_SPECS, ids=[m.split(":")[0][:30] for _, _, m in BAD_SPECS])
def test_bad_spec_names_file_field_and_expectation(inspire_dir: Path, old: str, new: str, message: str) -> None:
    spec = _edit(inspire_dir, old, new)
    with pytest.raises(HandSpecError, match=message) as e:
        load_hand_spec(spec, "right")
    assert str(e.value).startswith(f"{spec}: ")
    assert not (Path.cwd() / "PWNED").exists() and not (inspire_dir / "PWNED").exists()  # safe_load only


def test_a_spec_that_is_not_utf8_is_a_spec_error(inspire_dir: Path) -> None:
    spec = inspire_dir / "spec.yaml"
    spec.write_bytes(spec.read_bytes().replace(b"name: inspire", "name: inspir\u00e9".encode("latin-1")))
    with pytest.raises(HandSpecError, match=r"spec.yaml: \(file\): not UTF-8 text"):
        load_hand_spec(spec, "right")


def _alias_bomb(levels: int) -> str:
    """``levels`` nested lists of ten aliases each: a few hundred bytes naming 10**levels strings."""
    lines = ["x0: &x0 [boom]"]
    lines += [f"x{i}: &x{i} [{', '.join([f'*x{i - 1}'] * 10)}]" for i in range(1, levels + 1)]
    return "\n".join(lines)


@pytest.mark.parametrize(
    "old,new",
    [
        ("palm_link: hand_base_link", "palm_link: &palm hand_base_link\nleft: {palm_link: *palm}"),
        ("retarget:\n  scale: 1.2\n", "retarget: &r\n  scale: 1.2\nleft: {retarget: *r}\n"),
        ("retarget:\n  scale: 1.2\n", "retarget: &r\n  scale: 1.2\nleft: {retarget: {<<: *r, anchor: [0.05, 0, 0]}}\n"),
        ("gains:", _alias_bomb(7) + "\ngains:"),
    ],
    ids=["scalar", "mapping", "merge-key", "bomb"],
)
def test_yaml_aliases_are_refused_quickly(inspire_dir: Path, old: str, new: str) -> None:
    """``safe_load`` keeps ``*x`` as a shared object that every walk over the document expands (the
    bomb: 10**7 strings from a ~500-byte file). Aliases are refused while reading, before anything
    expands; even harmless ones (the packaged specs use none)."""
    spec = _edit(inspire_dir, old, new)
    t0 = time.perf_counter()
    with pytest.raises(HandSpecError, match=r"\(file\): YAML aliases \(\*name\) are not allowed in hand specs") as e:
        load_hand_spec(spec, "right")
    assert time.perf_counter() - t0 < 2.0
    assert str(e.value).startswith(f"{spec}: ")


def test_deeply_nested_yaml_is_a_spec_error(inspire_dir: Path) -> None:
    spec = _edit(inspire_dir, "gains:", "deep: " + "[" * 5000 + "]" * 5000 + "\ngains:")
    with pytest.raises(HandSpecError, match=r"\(file\): YAML nested too deeply"):
        load_hand_spec(spec, "right")


def test_per_side_values_and_side_templates(inspire_dir: Path) -> None:
    """A ``left:`` value replaces the shared one on that side only; ``{side}`` is substituted."""
    spec = _edit(
        inspire_dir, 'urdf: "inspire_{side}.urdf"', 'urdf: "inspire_{side}.urdf"\nright: {retarget: {scale: 2.0}}'
    )
    assert load_hand_spec(spec, "right").retarget_scale == 2.0
    assert load_hand_spec(spec, "left").retarget_scale == 1.2
    assert load_hand_spec(spec, "left").urdf == inspire_dir / "inspire_left.urdf"


def test_assets_check_reports_a_broken_spec(inspire_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["assets", "check", str(inspire_dir)]) == 0
    assert "OK    " + str(inspire_dir / "spec.yaml") in capsys.readouterr().out
    _edit(inspire_dir, "multiplier: 1.334", "multiplier: 1.5")
    assert main(["assets", "check", str(inspire_dir)]) == 1
    out = capsys.readouterr().out
    assert "FAIL  " + str(inspire_dir / "spec.yaml") in out and "disagrees with the URDF's <mimic>" in out


# ---------------------------------------------------------------- import-hand
def test_import_hand_rebuilds_the_builtin_ability_hand(shared: Path, tmp_path: Path) -> None:
    """The committed assets/hands/ability/ is exactly what import-hand makes of DexMachina's URDFs."""
    out = tmp_path / "ability"
    src = assets_dir() / "hands" / "ability"
    args = [str(shared / ABILITY.format(side=s)) for s in ("left", "right")]
    assert main(["assets", "import-hand", *args, "--spec", str(src / "spec.yaml"), "-o", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in src.iterdir())
    for p in src.iterdir():
        assert (out / p.name).read_bytes() == p.read_bytes(), p.name
    for side in ("left", "right"):
        assert hands.resolve(out, side) == replace(hands.get("ability", side), urdf=out / f"ability_{side}.urdf")  # type: ignore[arg-type]


@pytest.mark.parametrize("side", ["left", "right"])
def test_ability_keeps_the_vendor_kinematics_under_our_wrist(shared: Path, side: str) -> None:
    """Vendor `base` becomes `hand_base`, DexMachina's forearm chain gives way to the 6 virtual wrist
    joints; keypoint frames in the hand frame match the vendor model (same mimic table) within 1e-7."""
    cfg = hands.get("ability", side)  # type: ignore[arg-type]
    ours, vendor = _urdf(cfg.urdf, fk=True), _urdf(shared / ABILITY.format(side=side), fk=True)
    assert not [j for j in ours.joint_map if "forearm" in j] and "root" not in ours.link_map
    assert ours.actuated_joint_names[:6] == list(hands.WRIST_JOINTS)
    assert sorted(ours.actuated_joint_names[6:]) == sorted(cfg.finger_joints)
    assert ours.joint_map["palm_mount"].child == "hand_base" and "base" in vendor.link_map
    lim = {n: (j.limit.lower, j.limit.upper) for n, j in ours.joint_map.items() if j.limit is not None}
    assert lim["index_q1"] == (0.0, 2.0943951) and lim["index_q2"] == (0.0, 2.9405)  # holds 1.0585·q1 + 0.7235
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = {j: rng.uniform(*lim[j]) for j in cfg.finger_joints}
        ours.update_cfg({**q, **{w: rng.uniform(-1, 1) for w in hands.WRIST_JOINTS}})
        vendor.update_cfg({**q, **{j: 0.0 for j in vendor.actuated_joint_names if "forearm" in j}})
        for link in set(cfg.keypoint_links) - {"hand_base"}:
            a = ours.get_transform(link, "hand_base")
            b = vendor.get_transform(link, "base")
            assert np.allclose(a, b, atol=1e-7), link  # 9 significant digits in the URDF


INSPIRE_SPEC = """\
format: eadex-hand/1
name: my_inspire
urdf: "hand_{side}.urdf"
palm_link: hand_base_link
mount_rpy: [1.5707963267948966, -1.5707963267948966, 0.0]
gains:
  wrist_trans: {kp: 350.0, kv: 12.0, force_limit: 50.0}
  wrist_rot: {kp: 80.0, kv: 5.0, force_limit: 50.0}
  fingers: {kp: 20.0, kv: 1.0, force_limit: 50.0}
fingertip_links: [thumb_tip, index_tip, middle_tip, ring_tip, pinky_tip]
keypoints:
  - [hand_base_link, 0]
  - [index_proximal, 1]
  - [middle_proximal, 4]
  - [ring_proximal, 10]
  - [thumb_tip, 16]
  - [index_tip, 17]
  - [middle_tip, 18]
  - [ring_tip, 19]
  - [pinky_tip, 20]
collision_groups:
  palm: [hand_base_link]
  thumb: [thumb_proximal_base, thumb_proximal, thumb_intermediate, thumb_distal, thumb_tip]
  index: [index_proximal, index_intermediate, index_tip]
  middle: [middle_proximal, middle_intermediate, middle_tip]
  ring: [ring_proximal, ring_intermediate, ring_tip]
  pinky: [pinky_proximal, pinky_intermediate, pinky_tip]
import: {fingertip_radius: 0.006}
"""


@pytest.fixture
def my_inspire(shared: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> Path:
    """A hand folder import-hand makes of the vendor Inspire URDFs and a small spec (no finger joints
    or mimic table given: both are read from the vendor's joints and <mimic> tags)."""
    spec = tmp_path / "my_inspire.yaml"
    spec.write_text(INSPIRE_SPEC)
    out = tmp_path / "hands" / "my_inspire"
    vendor = [str(shared / INSPIRE.format(side=s)) for s in ("left", "right")]
    assert main(["assets", "import-hand", *vendor, "--spec", str(spec), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"use it as --hand {out}" in printed and "left out 1 link(s) outside the hand: ['base']" in printed
    return out


def test_imported_folder_is_a_hand_everywhere(my_inspire: Path) -> None:
    from eadex.env import EaDexEnv
    from eadex.task import hold_demo

    assert sorted(p.name for p in my_inspire.iterdir()) == ["hand_left.urdf", "hand_right.urdf", "spec.yaml"]
    cfg = hands.resolve(my_inspire, "right")
    builtin = hands.get("inspire", "right")
    assert cfg.name == "my_inspire" and cfg.finger_joints == builtin.finger_joints and cfg.mimic == builtin.mimic
    assert set(cfg.collision_groups.items()) == set(builtin.collision_groups.items())
    assert hand_arg(str(my_inspire)) == str(my_inspire)
    env = EaDexEnv(backend="mujoco", hand=str(my_inspire), object="box", num_envs=2, seed=0,
                   demo=hold_demo(str(my_inspire), frames=20))  # fmt: skip
    try:
        env.reset()
        for _ in range(10):
            obs, reward, *_ = env.step(torch.zeros((2, env.action_dim)))
        assert env.action_dim == 2 * (6 + 6) and torch.isfinite(obs).all() and torch.isfinite(reward).all()
    finally:
        env.close()


def test_import_hand_refuses_what_it_cannot_build(shared: Path, tmp_path: Path) -> None:
    from eadex.hands.importer import import_hand

    vendor = [shared / INSPIRE.format(side=s) for s in ("left", "right")]
    cases = [
        ("palm_link: hand_base_link", "palm_link: wrist_plate", r"palm_link: link 'wrist_plate' does not exist"),
        ("import: {fingertip_radius: 0.006}", "", r"bad.yaml: collision_groups.thumb: link 'thumb_tip' has no coll"),
        ("import: {", "import: {joint_limits: {index_proximal_joint: [0.0, 1.6]}, ", r"mimic joint 'index_inter"),
        ("import: {", "import: {drop_links: [nope], ", r"import.drop_links\[0\]: link 'nope' does not exist"),
        ("mount_rpy: [1.5707963267948966, -1.5707963267948966, 0.0]\n", "", r"mount_rpy: required by import-hand"),
    ]
    for old, new, message in cases:
        spec = tmp_path / "bad.yaml"
        spec.write_text(INSPIRE_SPEC.replace(old, new))
        with pytest.raises(HandSpecError, match=message):
            import_hand(*vendor, spec, tmp_path / "out")
        assert not (tmp_path / "out").exists()  # nothing written when the folder would not load
    ability = (assets_dir() / "hands" / "ability" / "spec.yaml").read_text()
    spec = tmp_path / "ability.yaml"
    spec.write_text(ability.replace("  rename: {base: hand_base}\n", "").replace("hand_base", "base"))
    abl = [shared / ABILITY.format(side=s) for s in ("left", "right")]
    with pytest.raises(HandSpecError, match=r"import.rename: link 'base' clashes with EaDex's virtual wrist"):
        import_hand(*abl, spec, tmp_path / "out")
    with pytest.raises(SystemExit):  # argparse: neither a hand name nor a hand folder
        main(["retarget", "x.npy", "--hand", str(tmp_path)])


# ---------------------------------------------------------------- the Ability hand in use
def _pose_demo(hand: str, frac: float, frames: int = 90):  # type: ignore[no-untyped-def]
    """A still reference with every finger joint at ``frac`` of its range."""
    from eadex.demo.retargeted import RetargetedDemo
    from eadex.scene import default_wrist_pose

    cols = []
    for side in ("left", "right"):
        cfg = hands.get(hand, side)  # type: ignore[arg-type]
        j = _urdf(cfg.urdf).joint_map
        fingers = [(1 - frac) * j[n].limit.lower + frac * j[n].limit.upper for n in cfg.finger_joints]
        cols.append(np.array(default_wrist_pose(side) + tuple(fingers)))
    q = np.concatenate(cols)
    return RetargetedDemo.from_arrays(
        hand, np.tile(q, (frames, 1)), np.zeros((frames, 3)), np.tile([1.0, 0, 0, 0], (frames, 1)), np.zeros(frames),
        fps=60.0, sides=("left", "right"), name="pose",
    )  # fmt: skip


@pytest.mark.parametrize("backend", ["mujoco", "pybullet", "sapien"])
def test_ability_builds_steps_and_tracks_on_every_backend(backend: str) -> None:
    """Fingers at 30 % of their range (thumb clear of the fingers): PD tracking and the mimic
    coupling q2 = 1.0585 q1 + 0.7235 hold on every simulator."""
    from eadex.env import EaDexEnv

    pytest.importorskip(backend)
    demo = _pose_demo("ability", 0.3)
    env = EaDexEnv(backend=backend, hand="ability", object="box", num_envs=2, seed=0, demo=demo, mode="replay")
    try:
        env.reset()
        for _ in range(60):
            obs, reward, *_ = env.step(torch.zeros((2, env.action_dim)))
        assert torch.isfinite(obs).all() and torch.isfinite(reward).all()
        st = env.sim.get_state()
        q = env.joints.actuated(st.hand_qpos)
        ref = env.hand_reference(env.frame).numpy()
        assert np.abs(q - ref).max() < 0.02
        for m in env.joints.mimic:
            assert np.allclose(st.hand_qpos[:, m.column], m.multiplier * q[:, m.source] + m.offset, atol=0.02)
        assert len(env.joints.mimic) == 8 and env.action_dim == 24
    finally:
        env.close()


def test_arctic_sequence_retargets_to_ability(shared: Path) -> None:
    """ARCTIC's ketchup_use_01 (Table 1), every third frame: finite joint targets inside the URDF
    limits, fingertips near the human's, contacts on the robot's collision links."""
    from eadex.demo.arctic import read_processed
    from eadex.demo.contacts import HumanContacts
    from eadex.demo.quality import build_report
    from eadex.demo.retarget import hand_model, human_from_processed, retarget_demo

    h = human_from_processed(read_processed(shared / "data/arctic/sequences/ketchup_use_01.npy"))
    s = slice(None, None, 3)
    assert h.contacts is not None
    h = replace(
        h,
        fps=h.fps / 3,
        keypoints={k: v[s] for k, v in h.keypoints.items()},
        object_pos=h.object_pos[s],
        object_quat=h.object_quat[s],
        object_angle=h.object_angle[s],
        contacts={k: HumanContacts(v.pos[s], v.part[s]) for k, v in h.contacts.items()},
    )
    demo, results = retarget_demo(h, "ability")
    assert demo.qpos.shape == (h.num_frames, 2 * 12) and np.isfinite(demo.qpos).all()
    for i, side in enumerate(("left", "right")):
        m = hand_model("ability", side)  # type: ignore[arg-type]
        q = demo.qpos[:, 12 * i : 12 * (i + 1)]
        assert np.all(q >= m.kin.lower - 1e-9) and np.all(q <= m.kin.upper + 1e-9), side
        assert np.ptp(q[:, 6:], axis=0).max() > 0.3  # the fingers move
    report = build_report(demo.name, "ability", results, demo.fps)
    for side, qual in report.sides.items():
        assert qual.joint_limit_violations == 0 and qual.fingertip_error_mm_median < 20.0, (side, qual)
    assert demo.contact_part is not None and (demo.contact_part >= 0).sum() > 100
    assert {n.split("/", 1)[1] for n in demo.contact_links} <= set(hands.get("ability").collision_groups)
