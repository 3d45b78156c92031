"""``eadex.io.staged_folder`` / ``swap_in``: a folder built aside replaces the old one only whole."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from eadex.io import staged_folder, swap_in


def _tree(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): p.read_text() for p in sorted(folder.rglob("*")) if p.is_file()}


def _leftovers(parent: Path, out: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name != out.name)


def test_new_folder_is_the_staged_one_with_usual_permissions(tmp_path: Path) -> None:
    out = tmp_path / "asset"
    with staged_folder(out) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".asset.")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "a.txt").write_text("a")
        assert swap_in(tmp, out, ["sub/a.txt"]) == out
    assert _tree(out) == {"sub/a.txt": "a"}
    assert _leftovers(tmp_path, out) == []
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~umask  # not mkdtemp's 0700


def test_whole_swap_leaves_nothing_of_the_old_folder(tmp_path: Path) -> None:
    out = tmp_path / "frames"
    out.mkdir()
    for name in ("0.png", "1.png", "2.png"):
        (out / name).write_text("old")
    with staged_folder(out) as tmp:
        (tmp / "0.png").write_text("new")
        swap_in(tmp, out)
    assert _tree(out) == {"0.png": "new"}
    assert _leftovers(tmp_path, out) == []


def test_file_swap_keeps_the_other_files(tmp_path: Path) -> None:
    out = tmp_path / "hand"
    out.mkdir()
    (out / "spec.yaml").write_text("old spec")
    (out / "notes.md").write_text("mine")
    with staged_folder(out) as tmp:
        (tmp / "spec.yaml").write_text("new spec")
        (tmp / "urdf").mkdir()
        (tmp / "urdf" / "left.urdf").write_text("<robot/>")
        swap_in(tmp, out, ["urdf/left.urdf", "spec.yaml"])
    assert _tree(out) == {"notes.md": "mine", "spec.yaml": "new spec", "urdf/left.urdf": "<robot/>"}
    assert _leftovers(tmp_path, out) == []


def test_failure_while_staging_keeps_the_old_folder(tmp_path: Path) -> None:
    out = tmp_path / "asset"
    out.mkdir()
    (out / "meta.json").write_text("old")
    with pytest.raises(RuntimeError, match="build failed"), staged_folder(out) as tmp:
        (tmp / "meta.json").write_text("half")
        raise RuntimeError("build failed")
    assert _tree(out) == {"meta.json": "old"}
    assert _leftovers(tmp_path, out) == []  # the scratch folder is gone


def test_failed_rename_puts_the_old_folder_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "frames"
    out.mkdir()
    (out / "0.png").write_text("old")
    real_replace = os.replace

    def flaky(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if Path(dst) == out and not Path(src).name.endswith(".old"):
            raise OSError("disk full")
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(OSError, match="disk full"), staged_folder(out) as tmp:
        (tmp / "0.png").write_text("new")
        swap_in(tmp, out)
    assert _tree(out) == {"0.png": "old"}
    assert _leftovers(tmp_path, out) == []


def test_atomic_write_syncs_the_file_and_then_its_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from eadex.io import atomic_write_text

    synced: list[bool] = []  # per fsync: was it a folder
    real_fsync = os.fsync

    def spy(fd: int) -> None:
        synced.append(stat.S_ISDIR(os.fstat(fd).st_mode))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", spy)
    atomic_write_text(tmp_path / "a.json", "{}")
    assert synced == [False, True] and (tmp_path / "a.json").read_text() == "{}"
