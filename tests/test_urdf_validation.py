"""The one URDF loader (:mod:`eadex.urdf_model`): malformed variants of the real box asset are refused
with the same clear error (file, element, problem) by ``load_urdf``, ``eadex assets check`` and all
three backends; the shipped assets and the vendor hand URDFs pass."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from backend_helpers import require_backend
from lxml import etree

from eadex import hands, objects
from eadex import scene as scene_mod
from eadex.backends import make
from eadex.cli import main as cli_main
from eadex.demo.kinematics import Kinematics
from eadex.objects.importer import load_object
from eadex.paths import assets_dir
from eadex.scene import SceneSpec, file_key, trust_validated, validate_scene
from eadex.urdf_model import URDFError, inspect_urdf, load_urdf

BACKENDS = ("mujoco", "pybullet", "sapien")
_INERTIAL = (
    '<inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.05"/>'
    '<inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>'
)
Edit = Callable[[etree._Element, Path], None]


def _joint(root: etree._Element, name: str = "hinge") -> etree._Element:
    return root.find(f"joint[@name='{name}']")


def _link(root: etree._Element, name: str) -> etree._Element:
    return root.find(f"link[@name='{name}']")


def _add_knob(root: etree._Element, mimic: str | None) -> None:
    """A third link ``knob`` on revolute ``knob_joint`` (child of ``top``), optionally a mimic of ``mimic``."""
    root.append(etree.fromstring(f'<link name="knob">{_INERTIAL}</link>'))
    extra = f'<mimic joint="{mimic}"/>' if mimic else ""
    root.append(
        etree.fromstring(
            '<joint name="knob_joint" type="revolute"><parent link="top"/><child link="knob"/>'
            f'<axis xyz="0 0 1"/><limit lower="0" upper="1" effort="1" velocity="1"/>{extra}</joint>'
        )
    )


def _two_roots(root: etree._Element, folder: Path) -> None:
    root.append(etree.fromstring(f'<link name="extra">{_INERTIAL}</link>'))


def _unknown_parent(root: etree._Element, folder: Path) -> None:
    _joint(root).find("parent").set("link", "nowhere")


def _mimic_cycle(root: etree._Element, folder: Path) -> None:
    _add_knob(root, mimic="hinge")
    _joint(root).append(etree.fromstring('<mimic joint="knob_joint" multiplier="1" offset="0"/>'))


def _mimic_unknown(root: etree._Element, folder: Path) -> None:
    _add_knob(root, mimic="ghost_joint")


def _negative_mass(root: etree._Element, folder: Path) -> None:
    _link(root, "top").find("inertial/mass").set("value", "-0.13")


def _invalid_inertia(root: etree._Element, folder: Path) -> None:
    _link(root, "top").find("inertial/inertia").set("ixx", "-0.001")


def _reversed_limits(root: etree._Element, folder: Path) -> None:
    lim = _joint(root).find("limit")
    lim.set("lower", "2.6")
    lim.set("upper", "0")


def _partial_inertia(root: etree._Element, folder: Path) -> None:
    for attr in ("iyy", "izz"):  # yourdfpy would read each missing moment as 1 kg·m²
        del _link(root, "top").find("inertial/inertia").attrib[attr]


def _flat_box(root: etree._Element, folder: Path) -> None:
    _link(root, "top").append(etree.fromstring('<collision><geometry><box size="0.1 0 0.1"/></geometry></collision>'))


def _limits_without_bounds(root: etree._Element, folder: Path) -> None:
    lim = _joint(root).find("limit")
    for attr in ("lower", "upper"):
        del lim.attrib[attr]


def _missing_mesh(root: etree._Element, folder: Path) -> None:
    (folder / "collision" / "top_000.obj").unlink()


def _outside_mesh(folder: Path) -> Path:
    """A real mesh file next to (outside) the asset folder."""
    out = folder.parent / "outside.obj"
    shutil.copy(folder / "collision" / "top_000.obj", out)
    return out


def _escape_relative(root: etree._Element, folder: Path) -> None:
    _outside_mesh(folder)
    _link(root, "top").find("collision/geometry/mesh").set("filename", "../outside.obj")


def _escape_absolute(root: etree._Element, folder: Path) -> None:
    path = _outside_mesh(folder)
    _link(root, "top").find("collision/geometry/mesh").set("filename", str(path))


def _package_uri(root: etree._Element, folder: Path) -> None:
    _link(root, "top").find("collision/geometry/mesh").set("filename", "package://box/collision/top_000.obj")


#: variant -> (edit, texts the error must contain besides the file name: element and problem)
VARIANTS: dict[str, tuple[Edit, tuple[str, ...]]] = {
    "two_roots": (_two_roots, ("robot", "exactly one root link, found 2", "'extra'")),
    "unknown_parent": (_unknown_parent, ("joint 'hinge'", "parent link 'nowhere' is not a link")),
    "mimic_cycle": (_mimic_cycle, ("mimic cycle", "hinge", "knob_joint")),
    "mimic_unknown": (_mimic_unknown, ("joint 'knob_joint'", "mimics unknown joint 'ghost_joint'")),
    "negative_mass": (_negative_mass, ("link 'top'", "mass must be > 0 kg, got -0.13")),
    "invalid_inertia": (_invalid_inertia, ("link 'top'", "negative principal moment")),
    "reversed_limits": (_reversed_limits, ("joint 'hinge'", "lower limit 2.6 > upper limit 0")),
    "partial_inertia": (_partial_inertia, ("link 'top'", "<inertia> has no iyy, izz (all six needed)")),
    "flat_box": (_flat_box, ("link 'top'", "<box size='0.1 0 0.1'>: every dimension must be > 0 m")),
    "limits_without_bounds": (_limits_without_bounds, ("joint 'hinge'", "<limit> needs 'lower' and 'upper'")),
    "missing_mesh": (_missing_mesh, ("link 'top' collision 'top_000'", "'collision/top_000.obj' not found")),
    "escape_relative": (_escape_relative, ("link 'top' collision 'top_000'", "'../outside.obj'", "outside the asset")),
    "escape_absolute": (_escape_absolute, ("link 'top' collision 'top_000'", "absolute path outside the asset")),
    "package_uri": (_package_uri, ("link 'top' collision 'top_000'", "package:// URIs are not supported")),
}


def _copy_box(tmp_path: Path) -> Path:
    """A copy of the built-in box asset folder (meta.json, URDF, meshes) under ``tmp_path``."""
    folder = tmp_path / "box"
    shutil.copytree(objects.get("box").urdf.parent, folder)
    return folder


def _variant(tmp_path: Path, name: str) -> tuple[Path, tuple[str, ...]]:
    """The box asset copied and broken as ``name`` says; (its URDF, expected texts)."""
    edit, expected = VARIANTS[name]
    folder = _copy_box(tmp_path)
    urdf = folder / "box.urdf"
    tree = etree.parse(str(urdf))
    edit(tree.getroot(), folder)
    tree.write(str(urdf))
    return urdf, expected


def _assert_clear(msg: str, urdf: Path, expected: tuple[str, ...]) -> None:
    assert str(urdf) in msg, msg
    for text in expected:
        assert text in msg, f"{text!r} not in {msg!r}"


def _object(urdf: Path) -> objects.ObjectConfig:
    """The box's config pointing at ``urdf`` (no read_meta: the backend must catch the defect itself)."""
    return dataclasses.replace(objects.get("box"), urdf=urdf)


def _scene(urdf: Path) -> SceneSpec:
    return SceneSpec(hands=(hands.get("allegro", "right"),), object=_object(urdf))


# ---------------------------------------------------------------- load_urdf, asset folders, CLI
@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_load_urdf_refuses(name: str, tmp_path: Path) -> None:
    urdf, expected = _variant(tmp_path, name)
    with pytest.raises(URDFError) as e:
        load_urdf(urdf)
    _assert_clear(str(e.value), urdf, expected)
    assert e.value.path == urdf and e.value.defects
    with pytest.raises(URDFError):  # loading the asset folder validates its URDF
        load_object(urdf.parent)
    with pytest.raises(URDFError):  # and so does every other URDF reader
        Kinematics.from_urdf(urdf)


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_cli_check_reports(name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    urdf, expected = _variant(tmp_path, name)
    assert cli_main(["assets", "check", str(urdf.parent)]) == 1  # the asset folder
    out = capsys.readouterr().out
    assert f"FAIL  {urdf}" in out and f"OK    {urdf.parent / 'meta.json'}" in out
    _assert_clear(out, urdf, expected)
    assert cli_main(["assets", "check", str(urdf)]) == 1  # the URDF alone
    _assert_clear(capsys.readouterr().out, urdf, expected)


def test_every_defect_listed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Several defects in one file: one error listing all of them, not only the first."""
    folder = _copy_box(tmp_path)
    urdf = folder / "box.urdf"
    tree = etree.parse(str(urdf))
    for edit in (_negative_mass, _reversed_limits, _two_roots, _missing_mesh):
        edit(tree.getroot(), folder)
    tree.write(str(urdf))
    with pytest.raises(URDFError) as e:
        load_urdf(urdf)
    msg = str(e.value)
    assert msg.startswith(f"{urdf}: 4 defects:") and len(e.value.defects) == 4
    for key in ("negative_mass", "reversed_limits", "two_roots", "missing_mesh"):
        _assert_clear(msg, urdf, VARIANTS[key][1])
    assert cli_main(["assets", "check", str(urdf)]) == 1
    assert "4 defect(s)" in capsys.readouterr().out


def test_invalid_xml_and_missing_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(URDFError, match=r"bad\.urdf: file: not valid XML"):
        load_urdf(bad)
    latin1 = tmp_path / "latin1.urdf"
    latin1.write_bytes("<robot name='caf\u00e9'><link name='a'/></robot>".encode("latin-1"))
    with pytest.raises(URDFError, match=r"latin1\.urdf: file: not valid XML \(Invalid bytes in character encoding"):
        load_urdf(latin1)
    with pytest.raises(FileNotFoundError, match="nope.urdf"):
        load_urdf(tmp_path / "nope.urdf")
    assert cli_main(["assets", "check", str(tmp_path / "nope.urdf")]) == 1


@pytest.mark.parametrize("field", ["part_meshes", "urdf", "coacd"])
def test_meta_paths_stay_inside(field: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Paths named by meta.json may not leave the asset folder either."""
    folder = _copy_box(tmp_path)
    outside = _outside_mesh(folder)
    shutil.copy(folder / "box.urdf", tmp_path / "box.urdf")
    meta = json.loads((folder / "meta.json").read_text())
    if field == "part_meshes":
        meta["part_meshes"][0] = "../outside.obj"
    elif field == "urdf":
        meta["urdf"] = str(tmp_path / "box.urdf")
    else:
        meta["coacd"]["parts"]["top"]["pieces"][0] = str(outside)
    (folder / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(URDFError, match="outside the asset folder") as e:
        objects.get(str(folder))
    assert str(folder / "meta.json") in str(e.value) and field in str(e.value)
    assert cli_main(["assets", "check", str(folder)]) == 1
    assert f"FAIL  {folder / 'meta.json'}" in capsys.readouterr().out


# ---------------------------------------------------------------- every backend, same error
@pytest.mark.parametrize("backend", BACKENDS)
def test_backend_builds_unbroken_copy(backend: str, tmp_path: Path) -> None:
    """Control: the unedited copy builds, so the refusals below come from the edits."""
    require_backend(backend)
    b = make(backend, _scene(_copy_box(tmp_path) / "box.urdf"), 1)
    b.close()


#: PyBullet's two-roots case runs in a subprocess (test_pybullet_two_roots_no_segfault)
_IN_PROCESS = [(n, b) for n in sorted(VARIANTS) for b in BACKENDS if (n, b) != ("two_roots", "pybullet")]


@pytest.mark.parametrize(("name", "backend"), _IN_PROCESS)
def test_backend_refuses(name: str, backend: str, tmp_path: Path) -> None:
    require_backend(backend)
    urdf, expected = _variant(tmp_path, name)
    with pytest.raises(URDFError) as e:
        make(backend, _scene(urdf), 1)
    _assert_clear(str(e.value), urdf, expected)


_PYBULLET_SCRIPT = """
import dataclasses, sys
from pathlib import Path
from eadex import hands, objects
from eadex.backends import make
from eadex.scene import SceneSpec
from eadex.urdf_model import URDFError
obj = dataclasses.replace(objects.get("box"), urdf=Path(sys.argv[1]))
try:
    make("pybullet", SceneSpec(hands=(hands.get("allegro", "right"),), object=obj), 1)
except URDFError as e:
    print(e)
    sys.exit(3)
print("built")
"""


def test_pybullet_two_roots_no_segfault(tmp_path: Path) -> None:
    """PyBullet's loadURDF segfaults on two root links: in a subprocess, a crash fails this test
    (exit -11) instead of killing pytest; the backend must refuse the file before loadURDF."""
    require_backend("pybullet")
    urdf, expected = _variant(tmp_path, "two_roots")
    r = subprocess.run([sys.executable, "-c", _PYBULLET_SCRIPT, str(urdf)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 3, f"exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    _assert_clear(r.stdout, urdf, expected)


def test_trusted_files_are_not_parsed_again(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """validate_scene parses every URDF unless this process trusts its key (what a backend worker
    is given by the process that validated the files); a file changed since is parsed again."""
    urdf, expected = _variant(tmp_path, "two_roots")
    spec = _scene(urdf)
    monkeypatch.setattr(scene_mod, "_TRUSTED", set())  # this test's trust only
    with pytest.raises(URDFError):
        validate_scene(spec)
    trust_validated([file_key(urdf)])
    assert file_key(urdf) in validate_scene(spec)  # trusted as it is: not parsed
    urdf.write_text(urdf.read_text() + "\n")  # another size: another key
    with pytest.raises(URDFError) as e:
        validate_scene(spec)
    _assert_clear(str(e.value), urdf, expected)


def test_split_backend_refuses_a_bad_urdf_before_any_worker(tmp_path: Path) -> None:
    """A backend split over worker processes validates the scene in the calling process."""
    require_backend("pybullet")
    from eadex.backends import backend_class
    from eadex.backends.subproc import SubprocBackend

    urdf, expected = _variant(tmp_path, "two_roots")
    with pytest.raises(URDFError) as e:
        SubprocBackend(backend_class("pybullet"), _scene(urdf), 2, workers=2)
    _assert_clear(str(e.value), urdf, expected)


# ---------------------------------------------------------------- what ships, and the vendor hands, pass
def test_shipped_assets_pass(capsys: pytest.CaptureFixture[str]) -> None:
    urdfs = sorted((assets_dir() / "hands").glob("*/*.urdf"))
    assert len(urdfs) == 8  # 4 hand folders (eadex.hands.names()) x left, right
    for p in urdfs:
        model = load_urdf(p)
        assert model.root == "base" and not model.warnings
    for name in objects.names():
        cfg = objects.get(name)  # meta.json paths + URDF validated
        model = load_urdf(cfg.urdf)
        assert model.root == "bottom" and model.dfs_links() == ["bottom", "top"] and not model.warnings
        assert all(m.kind == "collision" and m.path is not None and m.path.is_file() for m in model.meshes)
    assert cli_main(["assets", "check", str(assets_dir())]) == 0
    out = capsys.readouterr().out
    assert "FAIL" not in out and "18 file(s) checked, 0 with defects" in out  # + the 4 hand specs


def test_vendor_hands_pass(shared: Path, capsys: pytest.CaptureFixture[str]) -> None:
    urdfs = sorted((shared / "data" / "hands").rglob("*.urdf"))
    assert len(urdfs) == 8
    for p in urdfs:
        report = inspect_urdf(p)
        assert report.ok, report.defects
    # the Ability hand names visual meshes it does not ship: said (a warning), collision kept
    ability = inspect_urdf(shared / "data/hands/ability_hand/ability_hand_left_6dof.urdf")
    assert any("meshes/visual" in str(w) and "not found" in str(w) for w in ability.warnings)
    assert cli_main(["assets", "check", str(shared / "data" / "hands")]) == 0
    assert "8 file(s) checked, 0 with defects" in capsys.readouterr().out
