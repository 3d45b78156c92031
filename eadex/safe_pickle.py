"""Reading pickled data files without running code: the one place EaDex unpickles.

A pickle may name any importable callable, and ``pickle.load`` / ``np.load(allow_pickle=True)``
call it while loading, so a crafted ``.pkl`` or object-array ``.npy`` runs arbitrary code.
:class:`RestrictedUnpickler` resolves only the globals in :data:`ALLOWED_GLOBALS` — numpy arrays
(``_reconstruct`` / ``ndarray`` / ``_frombuffer``, under numpy 1.x ``numpy.core`` and 2.x
``numpy._core`` paths), dtypes, numpy scalars, and the builtin containers and scalars — and
refuses every other global with a :class:`RefusedPickleError` (a ``ValueError``) naming the file
and the global, before anything is called. A pickled dtype state is checked too: the dtype is
built only if it equals, flags, size and layout included, what numpy's constructor makes of its
description. A state that rewrites them is refused: for instance an object dtype whose flags say
it holds no references, with which ``scalar`` would read 8 bytes of the file as an object pointer.
Callers with a wider but still closed set (the MANO loader: chumpy stand-ins, scipy.sparse
matrices) pass an ``extra`` resolver on top of it.

* :func:`load_pickle` — a ``.pkl`` file.
* :func:`load_npy` — a ``.npy`` file: a plain array through ``np.load(allow_pickle=False)``; an
  object array by parsing the ``.npy`` header and unpickling the payload restrictedly.
* :func:`npy_header` — ``(shape, fortran_order, dtype)`` of a ``.npy`` without reading its data.
* :func:`dump_npy` — the bytes ``np.save`` writes for ``obj`` (writing a pickle runs nothing).

Missing files raise ``FileNotFoundError``; truncated or corrupt files raise ``ValueError``
naming the file and what was expected.
"""

from __future__ import annotations

import _compat_pickle
import importlib
import io
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
import numpy.lib.format as npy_format

#: what the default allow-list admits, for error messages
ALLOWED_DESCRIPTION = "only numpy arrays, dicts, lists and scalars are allowed"

#: ``extra(module, name)`` gives the object for a global beyond :data:`ALLOWED_GLOBALS`, or None
ExtraResolver = Callable[[str, str], Any]


class RefusedPickleError(ValueError):
    """A pickle named a global outside the allow-list; nothing it named was called."""


def _numpy_core(sub: str) -> Any:
    """``numpy._core.<sub>`` (numpy 2.x), else ``numpy.core.<sub>`` (numpy 1.x)."""
    for base in ("numpy._core", "numpy.core"):
        try:
            return importlib.import_module(f"{base}.{sub}")
        except ImportError:
            continue
    raise ImportError(f"numpy has neither numpy._core.{sub} nor numpy.core.{sub}")


def _allowed_globals() -> dict[tuple[str, str], Any]:
    multiarray, numeric = _numpy_core("multiarray"), _numpy_core("numeric")
    table: dict[tuple[str, str], Any] = {("numpy", "ndarray"): np.ndarray, ("numpy", "dtype"): np.dtype}
    for base in ("numpy.core", "numpy._core"):  # files written by numpy 1.x and 2.x
        table[(f"{base}.multiarray", "_reconstruct")] = multiarray._reconstruct
        table[(f"{base}.multiarray", "scalar")] = multiarray.scalar
        table[(f"{base}.numeric", "_frombuffer")] = numeric._frombuffer  # protocol-5 array pickles
    for t in (dict, list, tuple, set, frozenset, str, bytes, bytearray, int, float, complex, bool):
        table[("builtins", t.__name__)] = t
    table[("_codecs", "encode")] = _codecs_encode  # bytes in protocol < 3 pickles
    return table


def _codecs_encode(obj: str, encoding: str = "utf-8") -> bytes:
    """What ``_codecs.encode`` does for the ``bytes`` of a protocol < 3 pickle (str → bytes only)."""
    if not isinstance(obj, str) or not isinstance(encoding, str):
        raise TypeError(f"_codecs.encode of {type(obj).__name__} is not a pickled bytes object")
    return obj.encode(encoding)


#: (module, name) -> the object a pickle gets for that global; everything else is refused
ALLOWED_GLOBALS: dict[tuple[str, str], Any] = _allowed_globals()


def _py3_name(module: str, name: str) -> tuple[str, str]:
    """Python-2 names in old pickles (``__builtin__.set``, ``copy_reg``) as their Python-3 names."""
    if (module, name) in _compat_pickle.NAME_MAPPING:
        return _compat_pickle.NAME_MAPPING[(module, name)]
    return _compat_pickle.IMPORT_MAPPING.get(module, module), name


class RestrictedUnpickler(pickle._Unpickler):
    """An unpickler that resolves only allow-listed globals; ``where`` names the file in errors.

    ``extra(module, name)`` may admit more globals (return the object, or None to refuse);
    ``allowed`` describes the admitted set in the refusal message. It is the pure-Python
    unpickler, whose ``BUILD`` step can be checked (:meth:`load_build`); the arrays of our files
    are a few large byte strings each, so its speed does not matter here.
    """

    dispatch = dict(pickle._Unpickler.dispatch)  # type: ignore[attr-defined]
    stack: list[Any]  # the pure-Python unpickler's value stack

    def __init__(
        self,
        file: IO[bytes],
        where: str,
        extra: ExtraResolver | None = None,
        allowed: str = ALLOWED_DESCRIPTION,
        encoding: str = "latin1",
    ) -> None:
        super().__init__(file, encoding=encoding)
        self.where, self.extra, self.allowed = where, extra, allowed

    def find_class(self, module: str, name: str) -> Any:
        """The allow-listed object for ``module.name``; :class:`RefusedPickleError` otherwise."""
        key = _py3_name(module, name)
        obj = ALLOWED_GLOBALS.get(key)
        if obj is None and self.extra is not None:
            obj = self.extra(*key)
        if obj is None:
            raise RefusedPickleError(f"{self.where}: refused to unpickle '{key[0]}.{key[1]}' ({self.allowed})")
        return obj

    def persistent_load(self, pid: Any) -> Any:
        """Persistent ids are never data of ours: refuse them."""
        raise RefusedPickleError(f"{self.where}: refused to unpickle a persistent id ({self.allowed})")

    def load_build(self) -> None:
        """``BUILD`` (``obj.__setstate__(state)``), a dtype's state checked first (module docstring)."""
        inst = self.stack[-2]
        if isinstance(inst, np.dtype):
            self._build_dtype(inst, self.stack[-1])
            del self.stack[-1]
            return
        pickle._Unpickler.load_build(self)  # type: ignore[attr-defined]

    dispatch[pickle.BUILD[0]] = load_build  # type: ignore[assignment]

    def _build_dtype(self, inst: np.dtype[Any], state: Any) -> None:
        """Apply ``state`` to a fresh dtype, refusing any that numpy would not build itself."""

        def refuse(why: str) -> RefusedPickleError:
            return RefusedPickleError(f"{self.where}: refused a pickled dtype state {state!r}: {why} ({self.allowed})")

        if not isinstance(state, tuple) or len(state) < 8:
            raise refuse("not numpy's dtype state")
        built: Any = np.dtype(inst, copy=True)  # a refused state must not reach the original
        try:
            built.__setstate__(state)
            usual = _as_numpy_builds(built)
        except Exception as e:
            raise refuse(f"numpy would not build it ({e})") from None
        if usual != built or (built.flags, built.itemsize, built.alignment) != (
            usual.flags,
            usual.itemsize,
            usual.alignment,
        ):
            raise refuse(f"its flags, size or layout are not numpy's for {usual}")
        inst.__setstate__(state)  # type: ignore[attr-defined]


def _as_numpy_builds(d: np.dtype[Any]) -> np.dtype[Any]:
    """The dtype numpy's constructor builds from ``d``'s description (type, byte order, size; the
    fields' types and offsets, or the sub-array's base and shape), which checks what a pickled
    state can skip (object fields that overlap or fall outside the item)."""
    if d.fields is not None:
        names = list(d.names or ())
        fields: dict[str, Any] = dict(d.fields)
        spec: Any = {
            "names": names,
            "formats": [fields[n][0] for n in names],
            "offsets": [fields[n][1] for n in names],
            "titles": [fields[n][2] if len(fields[n]) > 2 else None for n in names],
            "itemsize": d.itemsize,
        }
        return np.dtype(spec, align=d.isalignedstruct)
    if d.subdtype is not None:
        return np.dtype(d.subdtype)
    return np.dtype(d.str)


def unpickle(
    file: IO[bytes],
    where: str,
    expected: str,
    extra: ExtraResolver | None = None,
    allowed: str = ALLOWED_DESCRIPTION,
) -> Any:
    """Restricted-unpickle one object from ``file``; corrupt data → ``ValueError`` naming ``where``/``expected``."""
    try:
        return RestrictedUnpickler(file, where, extra, allowed).load()
    except RefusedPickleError:
        raise
    except Exception as e:  # EOFError, UnpicklingError, TypeError, ...: the bytes are not what they claim
        raise ValueError(f"{where}: truncated or corrupt pickle (expected {expected}): {type(e).__name__}: {e}") from e


def _existing(path: str | os.PathLike[str], what: str) -> Path:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} not found: {p}")
    return p


def load_pickle(
    path: str | os.PathLike[str],
    extra: ExtraResolver | None = None,
    allowed: str = ALLOWED_DESCRIPTION,
    expected: str = "a pickle of numpy arrays, dicts, lists or scalars",
) -> Any:
    """Unpickle the ``.pkl`` file ``path`` admitting only allow-listed globals (plus ``extra``)."""
    p = _existing(path, "pickle file")
    with open(p, "rb") as f:
        return unpickle(f, str(p), expected, extra, allowed)


def _read_header(f: IO[bytes], where: str) -> tuple[tuple[int, ...], bool, np.dtype[Any]]:
    try:
        version = npy_format.read_magic(f)
    except ValueError as e:
        raise ValueError(f"{where}: not a .npy file or truncated before its header ({e})") from None
    try:
        if version == (1, 0):
            shape, fortran, dtype = npy_format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, fortran, dtype = npy_format.read_array_header_2_0(f)
        else:  # (3, 0): utf-8 header (non-latin-1 field names); numpy has no public reader for it
            read: Any = getattr(npy_format, "_read_array_header", None)
            if read is None:
                raise ValueError(f"unsupported .npy format version {version}")
            shape, fortran, dtype = read(f, version)
    except (ValueError, SyntaxError, TypeError) as e:
        raise ValueError(f"{where}: corrupt or truncated .npy header (version {version}) ({e})") from None
    return tuple(int(s) for s in shape), bool(fortran), np.dtype(dtype)


def npy_header(path: str | os.PathLike[str]) -> tuple[tuple[int, ...], bool, np.dtype[Any]]:
    """``(shape, fortran_order, dtype)`` of the ``.npy`` file ``path``; its data is not read."""
    p = _existing(path, ".npy file")
    with open(p, "rb") as f:
        return _read_header(f, str(p))


def load_npy(path: str | os.PathLike[str]) -> np.ndarray:
    """The array in the ``.npy`` file ``path``; an object array's payload goes through the restricted unpickler."""
    p = _existing(path, ".npy file")
    where = str(p)
    with open(p, "rb") as f:
        shape, _, dtype = _read_header(f, where)
        if dtype.hasobject:
            arr = unpickle(f, where, f"a pickled {dtype} array of shape {shape} after the .npy header")
            if not isinstance(arr, np.ndarray):
                raise ValueError(f"{where}: the .npy payload is a pickled {type(arr).__name__}, expected an array")
            return arr
        need = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
        have = p.stat().st_size - f.tell()
    if have < need:
        raise ValueError(
            f"{where}: truncated .npy: expected {need} bytes of {dtype} data for shape {shape} "
            f"after the header, found {have}"
        )
    try:
        return np.load(p, allow_pickle=False)
    except (ValueError, OSError, EOFError) as e:
        raise ValueError(f"{where}: corrupt .npy (expected a {dtype} array of shape {shape}): {e}") from e


def dump_npy(obj: Any) -> bytes:
    """The ``.npy`` bytes of ``obj`` (a dict or object array is pickled; read it back with :func:`load_npy`)."""
    buf = io.BytesIO()
    np.save(buf, obj, allow_pickle=True)
    return buf.getvalue()
