"""Nothing read from a data file executes code; data errors name the file and the field.

Every malicious file here is a real file in tmp_path whose pickle would, if loaded by plain
``pickle`` / ``np.load(allow_pickle=True)``, create a marker file. Each is refused by the library
call and by the ``eadex`` command that reads it, and the marker never appears.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import os
import pickle
import sys
import types
import urllib.request
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.lib.format as npy_format
import pytest
import scipy.sparse
from test_demo_arctic import make_sequence
from test_retargeted_demo import _demo

from eadex import objects
from eadex.cli import main
from eadex.demo import detect
from eadex.demo.arctic import object_from_name, read_processed, read_raw, write_raw
from eadex.demo.builtin import DATA_DIR
from eadex.demo.mano import load_mano_pickle
from eadex.demo.retargeted import RetargetedDemo
from eadex.safe_pickle import RefusedPickleError, dump_npy, load_npy, load_pickle, npy_header

REFUSED = r"refused to unpickle '{}' \(only numpy arrays"


class Payload:
    """Pickles as ``func(*args)``: what a malicious file makes the unpickler call."""

    def __init__(self, func: Callable[..., Any], *args: Any) -> None:
        self.func, self.args = func, args

    def __reduce__(self) -> tuple[Any, ...]:
        return self.func, self.args


def payloads(marker: Path) -> dict[str, Payload]:
    """Payloads that would each create ``marker``, by the global they name."""
    return {
        "io.open": Payload(open, str(marker), "w"),
        "posix.system": Payload(os.system, f"touch '{marker}'"),
        "numpy.save": Payload(np.save, str(marker), np.zeros(1)),  # numpy, but not an array constructor
    }


def evil_npy(path: Path, payload: Payload) -> Path:
    """An object-array .npy (a dict, like ARCTIC's) holding ``payload`` next to real data."""
    path.write_bytes(dump_npy({"joints": np.zeros((3, 21, 3)), "evil": payload}))
    return path


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    rc = main(argv)
    return rc, capsys.readouterr().err


# --- the restricted unpickler on legitimate data -----------------------------------------------


def test_legit_arrays_dicts_and_scalars_load(tmp_path: Path) -> None:
    data = {
        "a": np.arange(6.0).reshape(2, 3),
        "i": np.arange(4, dtype=np.int32),
        "b": np.ones(3, bool),
        "rec": np.zeros(2, dtype=[("x", "f4"), ("n", "i8")]),
        "scalars": [np.float32(1.5), np.int64(3), np.bool_(True), 1 + 2j, None, b"raw", "text"],
        "set": {1, 2},
        "nested": {"t": (1, 2.0), "fs": frozenset({3})},
    }
    for proto in (2, 3, 4, 5):  # 2: _codecs.encode bytes, __builtin__ names; 5: numeric._frombuffer
        p = tmp_path / f"d{proto}.pkl"
        p.write_bytes(pickle.dumps(data, protocol=proto))
        back = load_pickle(p)
        assert back["set"] == {1, 2} and back["scalars"][3] == 1 + 2j and back["scalars"][5] == b"raw"
        np.testing.assert_array_equal(back["a"], data["a"])
        assert back["rec"].dtype == data["rec"].dtype
    (tmp_path / "d.npy").write_bytes(dump_npy(data))
    back = load_npy(tmp_path / "d.npy").item()
    np.testing.assert_array_equal(back["i"], data["i"])
    np.save(tmp_path / "plain.npy", np.arange(5.0))
    np.testing.assert_array_equal(load_npy(tmp_path / "plain.npy"), np.arange(5.0))
    assert npy_header(tmp_path / "plain.npy") == ((5,), False, np.dtype("f8"))
    assert npy_header(tmp_path / "d.npy")[2].hasobject


def test_numpy_1x_and_2x_module_paths_load(tmp_path: Path) -> None:
    # numpy 1.x writes numpy.core.multiarray, 2.x numpy._core.multiarray; both load under either
    arr = np.array([{"x": np.arange(3.0), "s": np.float64(2.0)}], dtype=object)
    raw = pickle.dumps(arr, protocol=2)  # GLOBAL opcodes are text lines: the module can be respelled
    for a, b in ((b"numpy._core.", b"numpy.core."), (b"numpy.core.", b"numpy._core.")):
        spelled = raw.replace(a, b)
        assert b"numpy.core.multiarray" in spelled or b"numpy._core.multiarray" in spelled
        (tmp_path / "old.pkl").write_bytes(spelled)
        np.testing.assert_array_equal(load_pickle(tmp_path / "old.pkl")[0]["x"], np.arange(3.0))
        buf = io.BytesIO()
        npy_format.write_array_header_1_0(buf, npy_format.header_data_from_array_1_0(arr))
        (tmp_path / "old.npy").write_bytes(buf.getvalue() + spelled)
        back = load_npy(tmp_path / "old.npy")
        assert back.shape == (1,) and back[0]["s"] == 2.0


def test_real_arctic_and_builtin_files_still_load(shared: Path) -> None:
    for p in sorted((shared / "data" / "arctic" / "sequences").glob("*.npy")):
        d = load_npy(p).item()
        assert {"world_coord", "params"} <= set(d), p
        assert read_processed(p).num_frames > 0
    for name in ("builtin_box", "builtin_mixer", "builtin_waffleiron"):
        assert read_raw(DATA_DIR, name).num_frames > 0


# --- malicious files: refused by the library and by the CLI, payload never runs ----------------


def test_payload_is_real_under_plain_pickle(tmp_path: Path) -> None:
    # control: the harmless numpy.save payload does create the marker when loaded the unsafe way
    marker = tmp_path / "marker.npy"
    evil_npy(tmp_path / "evil.npy", payloads(marker)["numpy.save"])
    np.load(tmp_path / "evil.npy", allow_pickle=True)
    assert marker.exists()


@pytest.mark.parametrize("glob", ["io.open", "posix.system", "numpy.save"])
def test_malicious_npy_refused(glob: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    marker = tmp_path / "marker.npy"
    p = evil_npy(tmp_path / "evil.npy", payloads(marker)[glob])
    msg = rf"evil\.npy: {REFUSED.format(glob)}"
    with pytest.raises(RefusedPickleError, match=msg):
        load_npy(p)
    with pytest.raises(ValueError, match=msg):
        read_processed(p)
    rc, err = _cli(["view", str(p), "--out", str(tmp_path / "v.png")], capsys)
    assert rc == 1 and "eadex view: error:" in err and f"refused to unpickle '{glob}'" in err and str(p) in err
    rc, err = _cli(["retarget", str(p), "--hand", "allegro", "--json"], capsys)
    assert rc == 1 and f"refused to unpickle '{glob}'" in err
    assert not marker.exists() and not (tmp_path / "v.png").exists()


def _forged_object_scalar(address: int, marker: Path | None = None) -> bytes:
    """A pickle built from allow-listed globals only: ``dtype('O8')`` whose BUILD state sets its
    flags to 0 (no references held), then ``multiarray.scalar`` of it over 8 bytes holding
    ``address``, which numpy would take as an object pointer; with ``marker``, that object is
    called with ``touch <marker>``."""
    glob = lambda mod, name: f"c{mod}\n{name}\n".encode()  # noqa: E731
    zero_flags = b"(K\x03X\x01\x00\x00\x00|NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tb"
    forged = (
        glob("numpy._core.multiarray", "scalar")
        + glob("numpy", "dtype")
        + b"X\x02\x00\x00\x00O8\x89\x88\x87R"
        + zero_flags
        + b"C\x08"
        + address.to_bytes(8, "little")
        + b"\x86R"
    )
    call = b""
    if marker is not None:
        cmd = f"touch '{marker}'".encode()
        call = b"X" + len(cmd).to_bytes(4, "little") + cmd + b"\x85R"
    return b"\x80\x02" + forged + call + b"."


class _DtypeState:
    """Pickles as ``numpy.dtype(*args)`` with the BUILD state ``state`` (any state, numpy's or not)."""

    def __init__(self, args: tuple[Any, ...], state: tuple[Any, ...]) -> None:
        self.args, self.state = args, state

    def __reduce__(self) -> tuple[Any, ...]:
        return (np.dtype, self.args, self.state)


def test_a_dtype_state_that_forges_an_object_pointer_is_refused(tmp_path: Path) -> None:
    """numpy.dtype and multiarray.scalar are allowed, but a dtype whose pickled state rewrites its
    flags is not built, so no 8 bytes of a file ever become an object (here os.system, called)."""
    marker = tmp_path / "marker"
    p = tmp_path / "evil.pkl"
    p.write_bytes(_forged_object_scalar(id(os.system), marker))
    with pytest.raises(RefusedPickleError, match=r"evil\.pkl: refused a pickled dtype state .*flags"):
        load_pickle(p)
    assert not marker.exists()
    assert np.dtype("O").flags == np.dtype("O", copy=True).flags  # the shared object dtype is intact
    overlap = _DtypeState(  # an object field and an integer field on the same 8 bytes
        ("V8", False, True), (3, "|", None, ("o", "i"), {"o": (np.dtype("O"), 0), "i": (np.dtype("u8"), 0)}, 8, 8, 63)
    )
    p.write_bytes(pickle.dumps(overlap, protocol=2))
    with pytest.raises(RefusedPickleError, match="overlapping object fields"):
        load_pickle(p)
    for proto in (0, 2, 5):  # what numpy itself pickles still loads, byte order and layout kept
        for a in (
            np.arange(6.0).reshape(2, 3).T,
            np.array(["ab", "c"]),
            np.arange(3, dtype=">i4"),
            np.float32(2),
            np.zeros(2, dtype=[("o", "O"), ("a", ("f4", 2))]),
            np.zeros(2, dtype=np.dtype([("x", "f4"), ("n", "i8")], align=True)),
        ):
            p.write_bytes(pickle.dumps(a, protocol=proto))
            got, want = load_pickle(p), pickle.loads(p.read_bytes())
            assert got.dtype == want.dtype and np.array_equal(got, a) and np.shape(got) == np.shape(a)


def test_malicious_pkl_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    marker = tmp_path / "marker.npy"
    p = tmp_path / "kp.pkl"
    p.write_bytes(pickle.dumps([np.zeros((21, 3)), payloads(marker)["numpy.save"]]))
    with pytest.raises(RefusedPickleError, match=rf"kp\.pkl: {REFUSED.format('numpy.save')}"):
        load_pickle(p)
    rc, err = _cli(["fit", str(p), "--out", str(tmp_path / "out")], capsys)
    assert rc == 1 and "eadex fit: error:" in err and "refused to unpickle 'numpy.save'" in err and str(p) in err
    rc, err = _cli(["view", str(p), "--out", str(tmp_path / "v.png")], capsys)
    assert rc == 1 and "refused to unpickle 'numpy.save'" in err
    assert not marker.exists() and not (tmp_path / "out").exists()


def _mano_style(path: Path, evil: Payload | None) -> None:
    """A pickle shaped like the official MANO file: chumpy Ch values, a sparse J_regressor, plain arrays."""
    mod = types.ModuleType("chumpy.ch")

    class Ch:
        pass

    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    mod.Ch = Ch  # type: ignore[attr-defined]
    sys.modules["chumpy"], sys.modules["chumpy.ch"] = types.ModuleType("chumpy"), mod
    try:
        c = Ch()
        c.__dict__.update({"x": np.zeros((778, 3)), "_dirty_vars": set()})
        data: dict[str, Any] = {
            "v_template": c,
            "J_regressor": scipy.sparse.csc_matrix(np.eye(16, 778)),
            "hands_mean": np.zeros(45),
            "bs_style": "lbs",
        }
        if evil is not None:
            data["hands_coeffs"] = evil
        path.write_bytes(pickle.dumps(data, protocol=2))
    finally:
        del sys.modules["chumpy"], sys.modules["chumpy.ch"]


def test_malicious_mano_pickle_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _mano_style(tmp_path / "ok.pkl", None)
    ok = load_mano_pickle(tmp_path / "ok.pkl")  # chumpy stand-in and scipy.sparse still admitted
    assert ok["v_template"].shape == (778, 3) and scipy.sparse.issparse(ok["J_regressor"])

    marker = tmp_path / "marker.npz"
    folder = tmp_path / "mano"
    folder.mkdir()
    # scipy.sparse.save_npz was admitted by the old loader (any scipy.sparse name); os.system by any
    for evil, glob in (
        (Payload(scipy.sparse.save_npz, str(marker), scipy.sparse.csc_matrix(np.eye(2))), "save_npz"),
        (payloads(marker)["posix.system"], "posix.system"),
    ):
        for side in ("RIGHT", "LEFT"):
            _mano_style(folder / f"MANO_{side}.pkl", evil)
        with pytest.raises(RefusedPickleError, match=r"MANO_RIGHT\.pkl: refused to unpickle '[\w.]*" + glob):
            load_mano_pickle(folder / "MANO_RIGHT.pkl")
        kp = tmp_path / "kp.npy"
        np.save(kp, np.zeros((4, 21, 3)))
        rc, err = _cli(["fit", str(kp), "--hand-model", f"mano:{folder}", "--out", str(tmp_path / "o")], capsys)
        assert rc == 1 and "refused to unpickle" in err and glob in err and "scipy.sparse matrices" in err
    assert not marker.exists()


def test_malicious_arctic_mano_npy_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    seq = make_sequence()
    p = write_raw(seq, tmp_path)
    marker = tmp_path / "marker.npy"
    good = p["mano"].read_bytes()
    mano = load_npy(p["mano"]).item()
    mano["right"]["fitting_err"] = payloads(marker)["numpy.save"]
    p["mano"].write_bytes(dump_npy(mano))
    with pytest.raises(ValueError, match=rf"box_use_01\.mano\.npy: {REFUSED.format('numpy.save')}"):
        read_raw(tmp_path, seq.name)
    rc, err = _cli(["retarget", str(p["mano"]), "--hand", "allegro"], capsys)
    assert rc == 1 and "eadex retarget: error:" in err and "refused to unpickle 'numpy.save'" in err
    rc, err = _cli(["smooth", str(tmp_path), seq.name], capsys)
    assert rc == 1 and "eadex smooth: error:" in err and "refused to unpickle 'numpy.save'" in err
    # the object track is read through the same loader: a pickled one is refused too
    p["mano"].write_bytes(good)
    p["object"].write_bytes(dump_npy(np.array([payloads(marker)["io.open"]], dtype=object)))
    with pytest.raises(ValueError, match=rf"box_use_01\.object\.npy: {REFUSED.format('io.open')}"):
        read_raw(tmp_path, seq.name)
    assert not marker.exists()


# --- truncated and corrupt files name the file ------------------------------------------------


def test_truncated_files_name_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    seq = make_sequence()
    p = write_raw(seq, tmp_path)
    obj = p["object"].read_bytes()
    p["object"].write_bytes(obj[:-40])
    with pytest.raises(ValueError, match=r"object\.npy: truncated \.npy: expected 672 bytes .* found 632"):
        read_raw(tmp_path, seq.name)
    p["object"].write_bytes(obj[:5])
    with pytest.raises(ValueError, match=r"object\.npy: not a \.npy file or truncated before its header"):
        read_raw(tmp_path, seq.name)
    p["object"].write_bytes(obj)
    mano = p["mano"].read_bytes()
    p["mano"].write_bytes(mano[: len(mano) // 2])
    with pytest.raises(ValueError, match=r"mano\.npy: truncated or corrupt pickle \(expected a pickled object array"):
        read_raw(tmp_path, seq.name)
    rc, err = _cli(["retarget", str(p["mano"]), "--hand", "allegro"], capsys)
    assert rc == 1 and f"{p['mano']}: truncated or corrupt pickle" in err

    pkl = tmp_path / "kp.pkl"
    pkl.write_bytes(pickle.dumps([np.zeros((21, 3))] * 3)[:-30])
    with pytest.raises(ValueError, match=r"kp\.pkl: truncated or corrupt pickle \(expected a pickled list"):
        load_pickle(pkl, expected="a pickled list of (21, 3) keypoint arrays")
    rc, err = _cli(["fit", str(pkl), "--out", str(tmp_path / "o")], capsys)
    assert rc == 1 and f"{pkl}: truncated or corrupt pickle" in err

    mp = tmp_path / "MANO_RIGHT.pkl"
    _mano_style(mp, None)
    mp.write_bytes(mp.read_bytes()[:1000])
    with pytest.raises(ValueError, match=r"MANO_RIGHT\.pkl: truncated or corrupt pickle \(expected a MANO model"):
        load_mano_pickle(mp)

    npz = _demo().save(tmp_path / "demo.npz")
    npz.write_bytes(npz.read_bytes()[:200])
    with pytest.raises(ValueError, match=r"demo\.npz: not a RetargetedDemo \.npz file"):
        RetargetedDemo.load(npz)

    kp = tmp_path / "kp.npy"
    np.save(kp, np.zeros((10, 21, 3)))
    kp.write_bytes(kp.read_bytes()[:-8])
    rc, err = _cli(["view", str(kp), "--out", str(tmp_path / "v.png")], capsys)
    assert rc == 1 and f"{kp}: truncated .npy" in err


# --- ARCTIC sequences whose arrays differ in length name both keys -----------------------------


def test_mismatched_lengths_name_both_keys(tmp_path: Path, shared: Path) -> None:
    seq = make_sequence(t=12)
    p = write_raw(seq, tmp_path)
    mano = load_npy(p["mano"]).item()

    bad = {"right": dict(mano["right"]), "left": dict(mano["left"])}
    bad["right"]["pose"] = bad["right"]["pose"][:11]
    p["mano"].write_bytes(dump_npy(bad))
    with pytest.raises(ValueError, match=r"mano\.npy\['right'\]: key 'pose' has 11 frames but key 'rot' has 12"):
        read_raw(tmp_path, seq.name)

    bad = {"right": dict(mano["right"]), "left": {k: v if k == "shape" else v[:10] for k, v in mano["left"].items()}}
    p["mano"].write_bytes(dump_npy(bad))
    with pytest.raises(ValueError, match=r"\['right'\] key 'rot' has 12 frames but \['left'\] key 'rot' has 10"):
        read_raw(tmp_path, seq.name)

    p["mano"].write_bytes(dump_npy(mano))
    np.save(p["object"], np.load(p["object"])[:9])
    with pytest.raises(ValueError, match=r"object\.npy: the object track has 9 frames .*key 'rot' has 12"):
        read_raw(tmp_path, seq.name)

    d = load_npy(shared / "data" / "arctic" / "sequences" / "mixer_use_01.npy").item()
    d["world_coord"] = dict(d["world_coord"])
    d["world_coord"]["joints.left"] = d["world_coord"]["joints.left"][:600]
    (tmp_path / "mixer_use_01.npy").write_bytes(dump_npy(d))
    with pytest.raises(
        ValueError, match=r"world_coord: key 'joints.left' has 600 frames but params\['obj_arti'\] has 638"
    ):
        read_processed(tmp_path / "mixer_use_01.npy")


# --- retarget: the object of a raw sequence ----------------------------------------------------


def test_object_from_arctic_name() -> None:
    known = objects.names()
    assert object_from_name("box_use_01", known) == "box"
    assert object_from_name("waffleiron_grab_02", known) == "waffleiron"
    assert object_from_name("mixer_use_01_smooth", known) == "mixer"
    for name in ("ketchup_use_01", "take_01", "fit_01", "box", "01", "builtin_box", "box_01"):
        assert object_from_name(name, known) is None, name


def test_retarget_without_object_infers_or_asks(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from argparse import Namespace

    from eadex.cli.retarget import _human
    from eadex.demo.skeleton import SkeletonHand, model_meta

    seq = dataclasses.replace(make_sequence(t=6, name="box_use_01"), meta=model_meta(SkeletonHand()))  # no object
    write_raw(seq, tmp_path)
    _, obj = _human(Namespace(sequence=str(tmp_path / "box_use_01"), object=None))
    assert obj == "box"  # the old rule said "01"
    _, obj = _human(Namespace(sequence=str(tmp_path / "box_use_01"), object="mixer"))
    assert obj == "mixer"
    write_raw(dataclasses.replace(seq, name="take_01"), tmp_path)
    rc, err = _cli(["retarget", str(tmp_path / "take_01"), "--hand", "allegro"], capsys)
    assert rc == 1 and "cannot infer the object of sequence 'take_01'" in err and "pass --object" in err


# --- the MediaPipe model: offline switch and pinned hash ---------------------------------------


@pytest.fixture
def no_network(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if anything tries to download (a guard, not a stand-in for the loader)."""

    def refuse(*a: Any, **k: Any) -> None:
        raise AssertionError("network access attempted")

    monkeypatch.setattr(urllib.request, "urlopen", refuse)


def test_offline_gives_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], no_network: None
) -> None:
    monkeypatch.delenv(detect.MODEL_ENV, raising=False)
    monkeypatch.setenv("EADEX_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("EADEX_OFFLINE", "1")
    cached = tmp_path / "cache" / "models" / "hand_landmarker.task"
    with pytest.raises(FileNotFoundError) as e:
        detect.resolve_model()
    msg = str(e.value)
    assert "EADEX_OFFLINE=1" in msg and "--model" in msg and "EADEX_HAND_MODEL" in msg and str(cached) in msg
    rc, err = _cli(["detect", "photo.jpg"], capsys)
    assert rc == 1 and "EADEX_OFFLINE" in err and str(cached) in err
    monkeypatch.delenv("EADEX_OFFLINE")
    rc, err = _cli(["detect", "--offline", "photo.jpg"], capsys)
    assert rc == 1 and "--offline" in err and "--model PATH" in err
    assert not cached.exists()


def test_model_hash_is_verified(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    fake = b"not the model" * 1000
    with pytest.raises(ValueError, match=r"fake\.task: SHA-256 .* does not match the pinned"):
        detect.verify_model_bytes(fake, "fake.task")
    detect.verify_model_bytes(fake, "fake.task", hashlib.sha256(fake).hexdigest())

    # a cached file with the wrong hash is refused, naming it
    monkeypatch.delenv(detect.MODEL_ENV, raising=False)
    monkeypatch.setenv("EADEX_CACHE", str(tmp_path / "cache"))
    cached = tmp_path / "cache" / "models" / "hand_landmarker.task"
    cached.parent.mkdir(parents=True)
    cached.write_bytes(fake)
    with pytest.raises(ValueError, match=rf"cached model {cached}: SHA-256"):
        detect.resolve_model(download=False)

    # a "download" (file:// URL, no network) with the wrong hash writes nothing; the right one is stored
    src = tmp_path / "served.task"
    src.write_bytes(fake)
    dest = tmp_path / "dl" / "hand_landmarker.task"
    with pytest.raises(ValueError, match=r"download of file:.*served\.task: SHA-256"):
        detect.download_model(dest, url=src.as_uri())
    assert not dest.parent.exists()  # nothing written, not even the folder
    err = capsys.readouterr().err
    assert f"downloading the MediaPipe hand landmarker model from {src.as_uri()} to {dest}" in err
    assert detect.download_model(dest, url=src.as_uri(), expected=hashlib.sha256(fake).hexdigest()) == dest
    assert dest.read_bytes() == fake
    assert "/float16/1/" in detect.MODEL_URL and "latest" not in detect.MODEL_URL


def test_pinned_hash_is_the_shared_model(shared: Path) -> None:
    model = shared / "models" / "hand_landmarker.task"
    if not model.is_file():
        pytest.skip("hand_landmarker.task not in shared data")
    detect.verify_model_bytes(model.read_bytes(), str(model))


def test_malicious_npz_demo_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A RetargetedDemo .npz whose entry is a pickled object array: refused by the loader and by
    every command that reads a demo file (train --demo, render, eval --demo), nothing runs."""
    import io
    import zipfile

    marker = tmp_path / "pwned"
    good = _demo().save(tmp_path / "good.npz")
    evil = tmp_path / "evil.npz"
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(evil, "w") as zout:
        for item in zin.namelist():
            zout.writestr(item, zin.read(item))
        buf = io.BytesIO()
        np.save(buf, np.array([Payload(os.system, f"touch '{marker}'")], dtype=object), allow_pickle=True)
        zout.writestr("qpos_evil.npy", buf.getvalue())
    with pytest.raises(ValueError, match=r"evil\.npz: not a RetargetedDemo \.npz file"):
        RetargetedDemo.load(evil)
    for argv in (
        ["train", "--hand", "inspire", "--demo", str(evil), "--iterations", "1", "--run-dir", str(tmp_path / "r")],
        ["render", str(evil), "-o", str(tmp_path / "v.mp4")],
        ["eval", "--policy", "zero", "--hand", "inspire", "--demo", str(evil), "--episodes", "1"],
    ):
        rc, err = _cli(argv, capsys)
        assert rc != 0 and "evil.npz" in err, (argv, err)
    assert not marker.exists()
