"""Atomic file writes: a crash mid-write never leaves a truncated dataset or checkpoint, and a
folder built in a scratch copy replaces an existing one only once it is whole."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[Any]], object], binary: bool = True) -> Path:
    """Call ``write(f)`` on a temp file in the target's folder, fsync, rename over ``path``, then
    fsync the folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb" if binary else "w") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        chmod_usual(tmp, 0o666)
        os.replace(tmp, path)
        fsync_folder(path.parent)  # the rename itself survives a power loss
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def fsync_folder(folder: str | os.PathLike[str]) -> None:
    """``fsync`` a folder, so that a rename into it is on disk (a no-op where folders cannot be
    opened, e.g. on Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def chmod_usual(path: str | os.PathLike[str], mode: int) -> None:
    """``chmod`` to ``mode`` under the process umask (``mkstemp`` / ``mkdtemp`` make 0600 / 0700)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, mode & ~umask)


@contextmanager
def staged_folder(out: str | os.PathLike[str]) -> Iterator[Path]:
    """A scratch folder beside ``out`` as named (a final symlink is not followed: pass the resolved
    path to stage beside its target), on the same file system, so :func:`swap_in` renames; with
    the usual folder permissions; removed on exit, whatever happened (after a :func:`swap_in`
    that moved it to ``out`` there is nothing left to remove)."""
    out = Path(os.path.abspath(out))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        chmod_usual(tmp, 0o777)
        yield tmp
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def swap_in(staged: Path, out: str | os.PathLike[str], files: Iterable[str | os.PathLike[str]] | None = None) -> Path:
    """Put the folder built in ``staged`` (a :func:`staged_folder`) in place of ``out``.

    ``files=None``: ``staged`` becomes the whole of ``out``; an existing ``out`` is renamed aside
    first and removed after (put back if the rename fails), so nothing of it is left and, until
    the swap, it stays as it was. ``files`` (paths relative to both folders): an existing ``out``
    gets each by an atomic rename, in the given order, and keeps its other files. A missing
    ``out`` is ``staged`` renamed either way."""
    out = Path(out)
    if files is not None and out.is_dir():
        for rel in map(Path, files):
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(staged / rel, out / rel)
        return out
    had_old = out.exists() or out.is_symlink()
    old = staged.with_name(staged.name + ".old")
    if had_old:
        os.replace(out, old)
    try:
        os.replace(staged, out)
    except BaseException:
        if had_old:
            os.replace(old, out)
        raise
    if had_old:
        if old.is_dir() and not old.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
        else:
            old.unlink(missing_ok=True)
    return out


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return atomic_write(path, lambda f: f.write(data))


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write(path, lambda f: f.write(text.encode("utf-8")))


def read_json(path: str | os.PathLike[str]) -> Any:
    """The parsed content of the JSON file ``path``: a truncated, corrupt, binary or absurdly nested
    file is a ``ValueError`` naming it ("<path>: not valid JSON (...)"), never a bare
    ``JSONDecodeError``, ``UnicodeDecodeError`` or ``RecursionError``."""
    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{p}: not valid JSON ({e})") from e
    except RecursionError:
        raise ValueError(f"{p}: not valid JSON (nested too deeply)") from None


def finite_floats(value: Any, n: int, field: str) -> np.ndarray:
    """``value`` (read from a file) as ``n`` finite float64 numbers, or a ValueError naming ``field``
    (give it with its file: ``"cam.json: quat_wxyz"``) and what was expected."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        a = np.full(0, np.nan)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{field}: expected {n} finite numbers, got {value!r}")
    return a
