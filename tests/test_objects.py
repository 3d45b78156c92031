"""Built-in articulated objects, coacd decomposition + cache, the importer on real ARCTIC meshes."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh
import yourdfpy

from eadex import objects
from eadex.cli import main as cli_main
from eadex.objects import builtin, decompose, generate
from eadex.objects.importer import (
    arctic_hinge,
    check_urdf_meshes,
    import_arctic,
    import_object,
    load_object,
    read_meta,
)
from eadex.objects.urdf import check_inertia
from eadex.scene import PlatformSpec

BUILTIN = ("box", "mixer", "waffleiron")
LIMITS = {"box": (0.0, 2.6), "mixer": (0.0, np.pi), "waffleiron": (0.0, 2.8)}
MASSES = {"box": (0.964, 0.13), "mixer": (0.59, 0.183), "waffleiron": (1.068, 0.145)}
FAST = decompose.CoacdParams(threshold=0.1, resolution=500, mcts_iterations=30, preprocess_mode="off")


@pytest.fixture()
def tmp_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh coacd cache (env EADEX_CACHE)."""
    d = tmp_path / "cache"
    monkeypatch.setenv("EADEX_CACHE", str(d))
    return d


def _mesh(path: Path) -> trimesh.Trimesh:
    m = trimesh.load(path, force="mesh")
    assert isinstance(m, trimesh.Trimesh)
    return m


def _l_shape() -> trimesh.Trimesh:
    a = trimesh.creation.box(extents=(0.1, 0.02, 0.02))
    b = trimesh.creation.box(extents=(0.02, 0.1, 0.02))
    b.apply_translation((0.04, 0.04, 0.0))
    return trimesh.boolean.union([a, b], engine="manifold")


# ---------------------------------------------------------------- registry
def test_names_and_unknown() -> None:
    assert builtin.names() == BUILTIN == objects.names()
    with pytest.raises(KeyError, match="box, mixer, waffleiron"):
        objects.get("kettle")


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_urdf_loads(name: str) -> None:
    cfg = objects.get(name)
    assert cfg.name == name and cfg.joint == "hinge" and cfg.rest_height == 0.0
    assert cfg.hinge_limits == pytest.approx(LIMITS[name]) and cfg.masses == pytest.approx(MASSES[name])
    assert cfg.hinge_axis == generate.SPECS[name].hinge_axis and cfg.hinge_origin == generate.SPECS[name].hinge_origin
    robot = yourdfpy.URDF.load(str(cfg.urdf), load_collision_meshes=True, build_collision_scene_graph=True)
    assert set(robot.link_map) == {"bottom", "top"}
    joint = robot.joint_map["hinge"]
    assert joint.type == "revolute" and (joint.parent, joint.child) == ("bottom", "top")
    assert (joint.limit.lower, joint.limit.upper) == pytest.approx(LIMITS[name])
    files = check_urdf_meshes(cfg.urdf)  # every mesh file present
    meta = read_meta(cfg.urdf.parent)
    for part, mass in zip(("bottom", "top"), MASSES[name], strict=True):
        link = robot.link_map[part]
        assert not link.visuals
        assert len(link.collisions) == len(meta.raw["coacd"]["parts"][part]["pieces"]) >= 1
        assert link.inertial.mass == pytest.approx(mass)
        check_inertia(link.inertial.inertia, f"{name} {part}")
        assert np.all(np.linalg.eigvalsh(link.inertial.inertia) > 0)
    assert len(files) == sum(len(robot.link_map[p].collisions) for p in ("bottom", "top"))
    for mesh_path in cfg.part_meshes:
        assert _mesh(mesh_path).is_watertight


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_inertia_matches_mesh(name: str) -> None:
    """URDF inertials are those of the stored part meshes at uniform density."""
    cfg = objects.get(name)
    robot = yourdfpy.URDF.load(str(cfg.urdf), load_meshes=False)
    for part, path, mass in zip(("bottom", "top"), cfg.part_meshes, cfg.masses, strict=True):
        m = _mesh(path)
        m.density = mass / m.volume
        ine = robot.link_map[part].inertial
        assert ine.origin[:3, 3] == pytest.approx(m.center_mass, abs=1e-6)
        assert np.allclose(ine.inertia, m.moment_inertia, rtol=1e-4, atol=1e-9)


@pytest.mark.parametrize("name", BUILTIN)
def test_coacd_pieces_cover_parts(name: str) -> None:
    """Summed convex-piece volume within 1.0–1.3× of each part mesh volume; pieces convex."""
    cfg = objects.get(name)
    meta = read_meta(cfg.urdf.parent)
    folder = cfg.urdf.parent
    for part, mesh_path in zip(("bottom", "top"), cfg.part_meshes, strict=True):
        pieces = [_mesh(folder / p) for p in meta.raw["coacd"]["parts"][part]["pieces"]]
        for p in pieces:
            assert p.volume == pytest.approx(p.convex_hull.volume, rel=1e-3)
        ratio = decompose.hull_volume(pieces) / _mesh(mesh_path).volume
        assert 0.999 <= ratio <= 1.3, f"{name} {part}: hull/mesh volume {ratio:.3f}"
        # pieces lie on the part: every piece vertex within 2 mm of the mesh surface or inside it
        part_mesh = _mesh(mesh_path)
        v = np.concatenate([p.vertices for p in pieces])
        _, dist, _ = trimesh.proximity.closest_point(part_mesh, v)
        assert np.all((dist < 2e-3) | part_mesh.contains(v))
    params = json.loads((folder / "collision" / "coacd.json").read_text())["params"]
    assert params == builtin.BUILTIN_COACD.to_dict() == meta.raw["coacd"]["params"]


def _world_vertices(name: str, angle: float) -> tuple[np.ndarray, np.ndarray]:
    cfg = objects.get(name)
    meta = read_meta(cfg.urdf.parent)
    bottom = _mesh(cfg.part_meshes[0]).vertices
    top = trimesh.transform_points(_mesh(cfg.part_meshes[1]).vertices, meta.top_pose(angle))
    return bottom, top


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_frames_and_footprint(name: str) -> None:
    """z-up, bottom face at z = 0, footprint on the 0.2 x 0.2 platform closed; the lid stays above the table."""
    platform = PlatformSpec()
    bottom, top = _world_vertices(name, 0.0)
    both = np.concatenate([bottom, top])
    assert bottom[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    assert both[:, 2].min() >= -1e-9
    assert platform.contains_xy(both[:, :2]).all(), np.abs(both[:, :2]).max(axis=0)
    assert top[:, 2].min() >= bottom[:, 2].max() - 0.05  # lid sits on the bottom when closed
    lo, hi = LIMITS[name]
    z_closed = top[:, 2].mean()
    for angle in np.linspace(lo, hi, 7)[1:]:
        _, top_a = _world_vertices(name, float(angle))
        if angle <= np.pi / 2:
            assert top_a[:, 2].mean() > z_closed  # opening lifts the lid
        assert top_a[:, 2].min() > 0.0  # never through the table


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_mujoco(name: str) -> None:
    """MuJoCo imports the URDF: one geom per piece, right limits, positive angle lifts the lid."""
    cfg = objects.get(name)
    model = mujoco.MjSpec.from_file(str(cfg.urdf)).compile()
    meta = read_meta(cfg.urdf.parent)
    n_pieces = sum(len(meta.raw["coacd"]["parts"][p]["pieces"]) for p in ("bottom", "top"))
    assert model.ngeom == n_pieces and model.njnt == 1 and model.nbody == 3
    assert model.jnt_range[0] == pytest.approx(LIMITS[name])
    assert model.body_mass[1:] == pytest.approx(MASSES[name], rel=1e-6)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    z0 = data.xipos[2, 2]
    data.qpos[0] = 0.5
    mujoco.mj_kinematics(model, data)
    assert data.xipos[2, 2] > z0 + 0.01
    expected = meta.top_pose(0.5)  # T_top = Trans(hinge_origin) · Rot(axis, angle), bottom at the origin
    assert data.xpos[2] == pytest.approx(expected[:3, 3], abs=1e-9)
    assert data.xmat[2].reshape(3, 3) == pytest.approx(expected[:3, :3], abs=1e-9)


@pytest.mark.parametrize("name", BUILTIN)
def test_generator_matches_committed(name: str) -> None:
    """The committed part meshes are what the generator builds now (assets not stale)."""
    cfg = objects.get(name)
    meta = read_meta(cfg.urdf.parent)
    bottom, top = generate.parts(name)
    assert _mesh(cfg.part_meshes[0]).volume == pytest.approx(bottom.volume, rel=1e-6)
    stored_top = _mesh(cfg.part_meshes[1])
    assert stored_top.volume == pytest.approx(top.volume, rel=1e-6)
    assert stored_top.bounds + np.asarray(meta.hinge_origin) == pytest.approx(top.bounds, abs=1e-6)


# ---------------------------------------------------------------- coacd cache
def test_coacd_cache_hit(tmp_cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []
    real = decompose._run_coacd

    def counting(v: np.ndarray, f: np.ndarray, p: decompose.CoacdParams) -> list[tuple[np.ndarray, np.ndarray]]:
        calls.append(1)
        return real(v, f, p)

    monkeypatch.setattr(decompose, "_run_coacd", counting)
    mesh = _l_shape()
    first = decompose.decompose(mesh, FAST)
    assert len(calls) == 1 and not first.cached and first.folder.parent == tmp_cache / "coacd"
    assert json.loads((first.folder / "params.json").read_text())["params"] == FAST.to_dict()
    ratio = decompose.hull_volume(first.pieces) / mesh.volume
    assert 1.0 - 1e-3 <= ratio <= 1.3
    second = decompose.decompose(mesh, FAST)
    assert len(calls) == 1 and second.cached and second.key == first.key
    assert len(second.pieces) == len(first.pieces)
    for a, b in zip(first.pieces, second.pieces, strict=True):
        assert np.allclose(a.vertices, b.vertices, atol=1e-7) and np.array_equal(a.faces, b.faces)
    other = decompose.CoacdParams(threshold=0.2, resolution=500, mcts_iterations=30)
    assert decompose.cache_key(mesh, other) != first.key
    decompose.decompose(mesh, other)
    assert len(calls) == 2


def test_coacd_params_validated() -> None:
    with pytest.raises(ValueError, match="threshold"):
        decompose.CoacdParams(threshold=0.0)
    with pytest.raises(ValueError, match="unknown parameter"):
        decompose.CoacdParams.from_dict({"threshhold": 0.1})


# ---------------------------------------------------------------- importer on real ARCTIC objects
@pytest.mark.parametrize("name", BUILTIN)
def test_import_arctic(name: str, shared: Path, tmp_path: Path, tmp_cache: Path) -> None:
    src = shared / "data" / "arctic" / "objects" / name
    cfg = import_arctic(src, tmp_path / name, coacd_params=FAST)
    hinge = arctic_hinge(src / f"{name}.urdf")
    assert cfg.masses == pytest.approx(hinge["masses"]) and cfg.hinge_limits == pytest.approx(hinge["limits"])
    assert hinge["hinge_axis"] == [0, 0, -1] and hinge["hinge_origin"] == [0, 0, 0]
    # ARCTIC frames kept: the stored part meshes are the input meshes, unmoved
    for part, path in zip(("bottom", "top"), cfg.part_meshes, strict=True):
        original = _mesh(src / f"{part}_watertight_tiny.obj")
        assert _mesh(path).bounds == pytest.approx(original.bounds, abs=1e-7)
        assert _mesh(path).volume == pytest.approx(original.volume, rel=1e-6)
    lowest = min(_mesh(src / f"{p}_watertight_tiny.obj").vertices[:, 2].min() for p in ("bottom", "top"))
    assert cfg.rest_height == pytest.approx(-lowest)
    assert cfg.hinge_axis == (0.0, 0.0, -1.0) and cfg.hinge_origin == (0.0, 0.0, 0.0)
    assert load_object(tmp_path / name) == cfg
    robot = yourdfpy.URDF.load(str(cfg.urdf), load_collision_meshes=True, build_collision_scene_graph=True)
    assert robot.joint_map["hinge"].axis == pytest.approx([0, 0, -1])
    for part in ("bottom", "top"):
        check_inertia(robot.link_map[part].inertial.inertia, part)
    model = mujoco.MjSpec.from_file(str(cfg.urdf)).compile()
    assert model.njnt == 1 and model.ngeom == len(check_urdf_meshes(cfg.urdf))
    assert model.jnt_axis[0] == pytest.approx([0, 0, -1])
    assert model.body_mass[1:] == pytest.approx(hinge["masses"], rel=1e-6)
    meta = json.loads((tmp_path / name / "meta.json").read_text())
    assert meta["coacd"]["params"] == FAST.to_dict()
    assert len(meta["coacd"]["parts"]["bottom"]["hash"]) == 64


_INERT = '<inertial><mass value="{m}"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>'


@pytest.mark.parametrize(
    ("rpy", "axis", "expected"),
    [
        ("0 0 0", "0 0 -1", (0, 0, -1)),
        (f"{math.pi / 2} 0 0", "0 0 1", (0, -1, 0)),
        (f"0 0 {math.pi / 2}", "1 0 0", (0, 1, 0)),
    ],
)
def test_arctic_hinge_rotated_origin(rpy: str, axis: str, expected: tuple, tmp_path: Path) -> None:
    """The hinge axis comes back in the bottom frame (rotated by the joint origin's rpy); origin unchanged."""
    urdf = tmp_path / "obj.urdf"
    urdf.write_text(
        f'''<robot name="obj">
<link name="bottom">{_INERT.format(m=0.5)}</link><link name="top">{_INERT.format(m=0.1)}</link>
<joint name="hinge" type="revolute"><parent link="bottom"/><child link="top"/>
<origin xyz="0.1 0 0.05" rpy="{rpy}"/><axis xyz="{axis}"/><limit lower="0" upper="2" effort="1" velocity="1"/>
</joint></robot>'''
    )
    h = arctic_hinge(urdf)
    assert h["hinge_axis"] == pytest.approx(expected, abs=1e-12)
    assert h["hinge_origin"] == pytest.approx([0.1, 0.0, 0.05]) and h["limits"] == [0.0, 2.0]
    assert h["masses"] == [0.5, 0.1]


def test_reimport_failure_keeps_old_asset(tmp_path: Path, tmp_cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A re-import that fails in the decomposition leaves the previous asset byte-identical and loadable."""
    pieces = 2

    def hull(v: np.ndarray, f: np.ndarray, p: decompose.CoacdParams) -> list[tuple[np.ndarray, np.ndarray]]:
        h = trimesh.Trimesh(v, f).convex_hull
        return [(h.vertices, h.faces)] * pieces

    def snapshot(folder: Path) -> dict[str, bytes]:
        return {str(f.relative_to(folder)): f.read_bytes() for f in sorted(folder.rglob("*")) if f.is_file()}

    monkeypatch.setattr(decompose, "_run_coacd", hull)
    b, t = trimesh.creation.box((0.1, 0.1, 0.05)), trimesh.creation.box((0.1, 0.1, 0.01))
    b.apply_translation((0, 0, 0.025))
    t.apply_translation((0, 0, 0.055))
    out = tmp_path / "out"
    hinge = {"hinge_axis": (0, 1, 0), "hinge_origin": (0.05, 0, 0.05), "limits": (0, 2), "masses": (0.5, 0.1)}
    cfg = import_object(b, t, "thing", out_dir=out, **hinge)
    before = snapshot(out)
    assert "collision/top_001.obj" in before

    calls: list[int] = []

    def flaky(v: np.ndarray, f: np.ndarray, p: decompose.CoacdParams) -> list[tuple[np.ndarray, np.ndarray]]:
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("coacd crashed on the top part")
        return hull(v, f, p)

    monkeypatch.setattr(decompose, "_run_coacd", flaky)
    b2 = trimesh.creation.box((0.12, 0.1, 0.05))
    b2.apply_translation((0, 0, 0.025))
    t2 = t.copy().apply_scale(1.01)
    with pytest.raises(RuntimeError, match="top part"):
        import_object(b2, t2, "thing", out_dir=out, **hinge)
    assert snapshot(out) == before
    assert load_object(out) == cfg
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache", "out"]  # no scratch folder left
    pieces = 1  # a successful re-import replaces the asset and drops the pieces it no longer names
    new = import_object(b2, t2, "thing", out_dir=out, **hinge)  # (bottom's 2 pieces were cached by the failed run)
    named = [p for part in ("bottom", "top") for p in read_meta(out).raw["coacd"]["parts"][part]["pieces"]]
    assert named == ["collision/bottom_000.obj", "collision/bottom_001.obj", "collision/top_000.obj"]
    assert sorted(f"collision/{p.name}" for p in (out / "collision").iterdir()) == sorted(
        [*named, "collision/coacd.json"]
    )
    assert (out / "bottom.obj").read_bytes() != before["bottom.obj"] and load_object(out) == new


@pytest.mark.parametrize("name", BUILTIN)
def test_arctic_urdf_reports_missing_stl(name: str, shared: Path) -> None:
    urdf = shared / "data" / "arctic" / "objects" / name / f"{name}.urdf"
    with pytest.raises(FileNotFoundError) as e:
        check_urdf_meshes(urdf)
    msg = str(e.value)
    assert "bottom_watertight_tiny.stl" in msg and "top_watertight_tiny.stl" in msg and "2 mesh file(s)" in msg
    assert "_tiny.obj" not in msg  # the OBJ collision meshes are present


def test_check_urdf_meshes_missing_urdf(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="nope.urdf"):
        check_urdf_meshes(tmp_path / "nope.urdf")


# ---------------------------------------------------------------- bad inputs
def _write(mesh: trimesh.Trimesh, path: Path) -> Path:
    mesh.export(path)
    return path


GOOD = {"hinge_axis": (0, 1, 0), "hinge_origin": (0, 0, 0.02), "limits": (0, 2), "masses": (1.0, 0.1)}


@pytest.mark.parametrize(
    ("override", "exc", "pattern"),
    [
        ({"hinge_axis": (0, 1)}, ValueError, "hinge_axis"),
        ({"hinge_axis": (0, 0, 0)}, ValueError, "hinge_axis.*non-zero"),
        ({"hinge_origin": (0, 0, float("nan"))}, ValueError, "hinge_origin"),
        ({"limits": (2.0, 1.0)}, ValueError, "limits.*lower"),
        ({"limits": (0.0,)}, ValueError, "limits"),
        ({"masses": (1.0, 0.0)}, ValueError, "masses.*top"),
        ({"masses": (-1.0, 0.1)}, ValueError, "masses.*bottom"),
        ({"name": "bad name/"}, ValueError, "name"),
    ],
)
def test_import_bad_arguments(override: dict, exc: type, pattern: str, tmp_path: Path, tmp_cache: Path) -> None:
    plate = trimesh.creation.box(extents=(0.1, 0.1, 0.02))
    kw = {**GOOD, "name": "thing", **override}
    name = kw.pop("name")
    with pytest.raises(exc, match=pattern):
        import_object(plate, plate, name, out_dir=tmp_path / "out", coacd_params=FAST, **kw)
    assert not (tmp_path / "out").exists()  # nothing written on bad input


@pytest.mark.parametrize(
    ("field", "value", "pattern"),
    [
        ("rest_height", None, "rest_height: expected a finite number"),
        ("rest_height", float("nan"), "rest_height: expected a finite number"),
        ("rest_height", float("inf"), "rest_height: expected a finite number"),
        ("rest_height", "0.1", "rest_height: expected a finite number"),
        ("part_meshes", 5, "part_meshes: expected a list of file names"),
        ("part_meshes", [1, 2], "part_meshes: expected a list of file names"),
        ("hinge_axis", {"x": 1}, "hinge_axis: expected 3 finite numbers"),
        ("urdf", None, "urdf: expected a non-empty string"),
    ],
)
def test_read_meta_bad_fields(field: str, value: object, pattern: str, tmp_path: Path) -> None:
    """A meta.json field of the wrong type or a non-finite number: ValueError naming the file and field."""
    folder = tmp_path / "box"
    shutil.copytree(objects.get("box").urdf.parent, folder)
    meta = json.loads((folder / "meta.json").read_text())
    (folder / "meta.json").write_text(json.dumps({**meta, field: value}))
    with pytest.raises(ValueError, match=re.escape(str(folder / "meta.json")) + ": " + pattern):
        read_meta(folder)


def test_import_bad_meshes(tmp_path: Path, tmp_cache: Path) -> None:
    plate = _write(trimesh.creation.box(extents=(0.1, 0.1, 0.02)), tmp_path / "plate.obj")
    open_box = trimesh.creation.box(extents=(0.1, 0.1, 0.02))
    open_box.update_faces(np.arange(len(open_box.faces)) != 0)
    holed = _write(open_box, tmp_path / "holed.obj")
    out = tmp_path / "out"
    with pytest.raises(FileNotFoundError, match="bottom_mesh.*missing.obj"):
        import_object(tmp_path / "missing.obj", plate, "x", out_dir=out, **GOOD)
    with pytest.raises(ValueError, match="top_mesh.*holed.obj.*not watertight"):
        import_object(plate, holed, "x", out_dir=out, **GOOD)
    with pytest.raises(FileNotFoundError, match="meta.json"):
        load_object(tmp_path)


def test_cli_import_object(tmp_path: Path, tmp_cache: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bottom, top = generate.waffleiron_parts()
    b, t = _write(bottom, tmp_path / "b.obj"), _write(top, tmp_path / "t.obj")
    out = tmp_path / "waffle"
    args = ["assets", "import-object", "--bottom", str(b), "--top", str(t), "--name", "waffle"]
    args += ["--axis", "0", "1", "0", "--origin", "0.075", "0", "0.02", "--limits", "0", "2.8"]
    args += ["--masses", "1.068", "0.145", "-o", str(out), "--threshold", "0.1", "--resolution", "500"]
    assert cli_main(args) == 0
    cfg = load_object(out)
    assert cfg.name == "waffle" and cfg.rest_height == pytest.approx(0.0) and cfg.hinge_limits == (0.0, 2.8)
    assert "waffle.urdf" in capsys.readouterr().out
    mujoco.MjSpec.from_file(str(cfg.urdf)).compile()
    bad = args[:]
    bad[bad.index("--limits") + 1 : bad.index("--limits") + 3] = ["3", "1"]
    assert cli_main(bad) == 1
    assert "limits" in capsys.readouterr().err


def test_cli_build_one(tmp_path: Path, tmp_cache: Path) -> None:
    """``eadex assets build`` regenerates an object; same pieces as the committed asset."""
    assert cli_main(["assets", "build", "-o", str(tmp_path), "waffleiron"]) == 0
    new = read_meta(tmp_path / "waffleiron")
    committed = read_meta(objects.get("waffleiron").urdf.parent)
    for part in ("bottom", "top"):
        a, c = new.raw["coacd"]["parts"][part], committed.raw["coacd"]["parts"][part]
        assert a["hash"] == c["hash"]  # same mesh, params and coacd version
        assert a["hull_volume"] == pytest.approx(c["hull_volume"], rel=0.05)
    assert os.path.getsize(new.urdf) > 0


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_pybullet_and_sapien(name: str) -> None:
    """PyBullet and SAPIEN (no render device) load the URDF with every piece as a collision shape."""
    import pybullet as pb
    import sapien

    cfg = objects.get(name)
    n = {p: len(read_meta(cfg.urdf.parent).raw["coacd"]["parts"][p]["pieces"]) for p in ("bottom", "top")}
    client = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(cfg.urdf), flags=pb.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        assert pb.getNumJoints(body, physicsClientId=client) == 1
        info = pb.getJointInfo(body, 0, physicsClientId=client)
        assert info[1] == b"hinge" and (info[8], info[9]) == pytest.approx(LIMITS[name])
        assert len(pb.getCollisionShapeData(body, -1, physicsClientId=client)) == n["bottom"]
        assert pb.getDynamicsInfo(body, 0, physicsClientId=client)[0] == pytest.approx(MASSES[name][1])
    finally:
        pb.disconnect(client)
    scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])
    art = scene.create_urdf_loader().load(str(cfg.urdf))
    links = {link.name: link for link in art.get_links()}
    assert set(links) == {"bottom", "top"}
    assert [len(links[p].collision_shapes) for p in ("bottom", "top")] == [n["bottom"], n["top"]]
    assert art.get_active_joints()[0].get_limits()[0] == pytest.approx(LIMITS[name], rel=1e-6)
