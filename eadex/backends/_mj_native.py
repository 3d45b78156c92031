"""The MuJoCo backend's per-step reads in C (``_mj_native.c``), built on first use and cached.

Why. At one env a control step of :class:`~eadex.backends.mujoco_backend.MujocoBackend` spent more
time in numpy on (1, …) arrays than in ``mj_step``: each numpy call costs 1.7–6.5 µs, and the
contact report alone took ~140 µs of numpy around a ~300 µs physics step (``benchmarks/README.md``,
"The native MuJoCo reads"). The C functions do the same arithmetic on MuJoCo's own structs,
through the ``mjModel``/``mjData`` pointers of the Python bindings (``_address``).

How. The source is compiled with the system's C compiler (``$CC``, else ``cc``) against the
headers and ``libmujoco`` that the installed ``mujoco`` wheel ships, so the structs are those of
the library the bindings loaded. The shared library is cached under
:func:`eadex.paths.cache_dir` ``/mj_native``, named by a SHA-256 of the source, the mujoco version
and the platform, and written atomically (temp file, rename): a later process loads it in
milliseconds. Like TorchInductor's cache, that folder must be as trusted as the installed packages.

When there is no compiler, the build fails, or ``EADEX_MJ_NATIVE=0``, :func:`load` returns None
and the backend keeps its numpy path, which computes the same numbers (they agree bit for bit,
``tests/test_mujoco_native.py``); a failed build warns once, naming the command and its output.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from functools import cache
from pathlib import Path

import mujoco

from eadex.io import chmod_usual, fsync_folder
from eadex.paths import cache_dir

_SOURCE = Path(__file__).with_name("_mj_native.c")
_P = ctypes.c_void_p


def _mujoco_dir() -> Path:
    return Path(mujoco.__file__).resolve().parent


def _library() -> Path:
    """The ``libmujoco`` shared library of the installed wheel."""
    libs = sorted(_mujoco_dir().glob("libmujoco.so*")) + sorted(_mujoco_dir().glob("libmujoco*.dylib"))
    if not libs:
        raise FileNotFoundError(f"no libmujoco shared library in {_mujoco_dir()}")
    return libs[0]


def _key(source: bytes) -> str:
    h = hashlib.sha256(source)
    for part in (mujoco.__version__, platform.machine(), platform.system(), str(_library().name)):
        h.update(b"\0" + part.encode())
    return h.hexdigest()[:24]


def build(folder: Path | None = None) -> Path:
    """Compile ``_mj_native.c`` into ``folder`` (default the cache) unless it is there; returns the
    shared library's path. Raises RuntimeError (with the compiler's output) when the build fails."""
    source = _SOURCE.read_bytes()
    folder = folder if folder is not None else cache_dir() / "mj_native"
    path = folder / f"mj_native_{_key(source)}.so"
    if path.is_file():
        return path
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise RuntimeError("no C compiler (set CC, or install cc/gcc)")
    folder.mkdir(parents=True, exist_ok=True)
    lib = _library()
    fd, tmp = tempfile.mkstemp(prefix=".mj_native_", suffix=".so", dir=folder)
    os.close(fd)
    cmd = [
        cc, "-O2", "-shared", "-fPIC", "-std=c99", f"-I{_mujoco_dir() / 'include'}", str(_SOURCE),
        "-o", tmp, str(lib), f"-Wl,-rpath,{lib.parent}",
    ]  # fmt: skip
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stdout}{done.stderr}")
        chmod_usual(tmp, 0o755)
        os.replace(tmp, path)
        fsync_folder(folder)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return path


class Native:
    """The loaded C functions with their ctypes signatures (see ``_mj_native.c``)."""

    def __init__(self, path: Path) -> None:
        lib = ctypes.CDLL(str(path))  # CDLL releases the GIL during each call
        self.step = lib.eadex_step
        self.step.restype = ctypes.c_int
        i, f = ctypes.c_int, ctypes.c_double
        self.step.argtypes = [_P, _P, _P, _P, _P, _P, _P, _P, i, i, i, f, f]
        self.contacts = lib.eadex_contacts
        self.contacts.restype = ctypes.c_int
        self.contacts.argtypes = [_P, _P, i, _P, _P, i, i, _P, _P, _P]
        self._error = lib.eadex_error
        self._error.restype = ctypes.c_char_p
        self._error.argtypes = []
        self.path = path

    def error(self) -> str:
        """The message of this thread's last failed call (MuJoCo's own error text)."""
        msg: bytes = self._error()
        return msg.decode(errors="replace")


@cache
def _loaded() -> Native | str:
    """The C functions, or why there are none (warned once)."""
    if os.environ.get("EADEX_MJ_NATIVE", "1") == "0":
        return "EADEX_MJ_NATIVE=0"
    try:
        return Native(build())
    except (OSError, RuntimeError, subprocess.SubprocessError) as e:
        warnings.warn(f"MuJoCo backend: native reads unavailable, using numpy ({e})", RuntimeWarning, stacklevel=3)
        return str(e)


def load() -> Native | None:
    """The C functions, built on first use; None (numpy path) when ``EADEX_MJ_NATIVE=0`` or the build
    fails (warned once per process; :func:`reset` forgets the outcome)."""
    got = _loaded()
    return got if isinstance(got, Native) else None


def describe() -> str:
    """The loaded library's path, or ``numpy (<why>)``."""
    got = _loaded()
    return str(got.path) if isinstance(got, Native) else f"numpy ({got})"


def reset() -> None:
    """Forget the outcome of :func:`load` (the next call builds or loads again)."""
    _loaded.cache_clear()
