"""The env's per-step math ahead of time: :meth:`~eadex.step_math.StepMath.post_step` through
AOTInductor, compiled once per graph and kept on disk (``EaDexEnv(compile_step="aot")``).

Why. ``torch.compile`` removes the ~900 eager operator calls of a step but keeps a Python
wrapper (guards, AOTAutograd, output allocation) of ≥ 78 µs per call and recompiles in every
new process (~20 s). At one env that wrapper and Python are most of the step: the real
``post_step`` took 371–385 µs through ``torch.compile`` against 66 µs through AOTInductor's
``loader.run`` on a flat tensor list (``benchmarks/README.md``, "What a 1-env step at ≥ 0.5 ×
raw would take"). This module is that ``loader.run`` path, with what makes it safe to use:

* **Nothing mutable is baked in.** ``torch.export`` copies a tensor that the traced code reads
  from an object into the program as a constant. The demo reference changes in place at every
  reset (:meth:`eadex.reference.DemoReference.place`), so every tensor attribute of the
  :class:`~eadex.step_math.StepMath` and of its reference is an *input* of the exported program
  (re-read at every call), not a constant. What is baked in is structure: shapes, dtypes, the
  task's scalar settings, constant index ranges (slices), which reward inputs exist.
* **The cache key is the program.** The package's file name is a SHA-256 of the exported graph
  (its code, with every placeholder's shape, dtype and stride, without source locations), the
  remaining constants' bytes, torch's version and the build target (below). Any change to the
  math, a setting or a shape is another graph and so another package; an unchanged graph reuses
  the package across processes and checkouts. Export takes ~2 s per env; compiling a new graph
  15–35 s on 2 cores.
* **Fixed layouts.** AOTInductor's code assumes the strides it was compiled for, so every input
  is made contiguous (a no-op for most of the env's tensors) at export and at every call; a
  shape, dtype, device or structure (``None`` keypoints or contacts) other than the exported one
  is an error (the generated code checks none of them itself).
* **The machine is part of the key.** The code is compiled for this CPU's vector ISA
  (``-march=native``) and this process's torch thread count, and on CUDA for the GPU's compute
  capability; all three go into the key, so a cache shared between machines does not hand an
  AVX-512 package to an AVX2 one.

The package is native code (a shared library) that this process loads: the cache folder
(:func:`eadex.paths.aot_step_dir`) must be as trusted as the installed packages, like
TorchInductor's own cache. Packages are written atomically (temp file, rename). Each is ~2.5 MB;
the folder keeps the :data:`MAX_PACKAGES` most recently used (a load marks a package used), and a
new package prunes the rest (:func:`prune`). ``eadex info`` says how many there are.
"""

from __future__ import annotations

import copy
import hashlib
import os
import platform
import tempfile
import warnings
from dataclasses import fields
from pathlib import Path
from typing import Any

import torch
from torch import Tensor
from torch.utils import _pytree as pytree

from eadex.backends.device_view import StateTensors
from eadex.io import chmod_usual, fsync_folder
from eadex.paths import AOT_STEP_GLOB, aot_step_dir
from eadex.step_math import StepMath

_STATE_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(StateTensors))
#: packages the cache folder keeps: the most recently used (~2.5 MB each)
MAX_PACKAGES = 64


def prune(folder: Path, keep: int = MAX_PACKAGES) -> list[Path]:
    """Delete the packages in ``folder`` beyond the ``keep`` most recently used (modification
    time: written or loaded); returns those deleted. A package another process deletes meanwhile
    is skipped."""
    stamped = []
    for p in folder.glob(AOT_STEP_GLOB):
        try:
            stamped.append((p.stat().st_mtime, p))
        except FileNotFoundError:
            continue
    gone = [p for _, p in sorted(stamped, reverse=True)[keep:]]
    for p in gone:
        p.unlink(missing_ok=True)
    return gone


def _tensor_attrs(obj: object) -> tuple[str, ...]:
    """Names of ``obj``'s tensor-valued attributes (what the exported program takes as inputs)."""
    return tuple(k for k, v in vars(obj).items() if isinstance(v, Tensor))


def _attr_tensors(math: StepMath, math_keys: tuple[str, ...], ref_keys: tuple[str, ...]) -> list[Tensor]:
    """The tensor attributes ``math_keys`` of ``math`` and ``ref_keys`` of its reference, as they are now."""
    return [getattr(math, k) for k in math_keys] + [getattr(math.ref, k) for k in ref_keys]


def _structure(rest: tuple[Any, ...]) -> tuple[int | None, ...]:
    """What each of ``post_step``'s arguments after the state is: -1 a tensor, k a tuple of k tensors,
    None None (the exported program's shape of them)."""
    return tuple(-1 if isinstance(x, Tensor) else None if x is None else len(x) for x in rest)


def _call_leaves(state: StateTensors, rest: tuple[Any, ...]) -> list[Tensor]:
    """One call's own tensors, flat: the state's fields, then the rest's tensors in order."""
    out = [getattr(state, k) for k in _STATE_FIELDS]
    for x in rest:
        if isinstance(x, Tensor):
            out.append(x)
        elif x is not None:
            out.extend(x)
    return out


class _Traced(torch.nn.Module):
    """``math.post_step`` of one flat tensor list: the tensor attributes of ``math`` and ``math.ref``
    (``math_keys``, ``ref_keys``), the state's fields, then the rest's tensors (``structure``)."""

    def __init__(
        self, math: StepMath, math_keys: tuple[str, ...], ref_keys: tuple[str, ...], structure: tuple[int | None, ...]
    ) -> None:
        super().__init__()
        self.math, self.math_keys, self.ref_keys, self.structure = math, math_keys, ref_keys, structure

    def forward(self, *flat: Tensor) -> dict[str, Any]:
        it = iter(flat)
        m, r = copy.copy(self.math), copy.copy(self.math.ref)
        for k in self.math_keys:
            setattr(m, k, next(it))
        for k in self.ref_keys:
            setattr(r, k, next(it))
        m.ref = r
        state = StateTensors(*(next(it) for _ in _STATE_FIELDS))
        rest: list[Any] = []
        for size in self.structure:
            rest.append(next(it) if size == -1 else None if size is None else tuple(next(it) for _ in range(size)))
        return m.post_step(state, *rest)


def _build_target(leaves: list[Tensor]) -> str:
    """What the generated code is specialised for besides the graph: the machine's vector ISA
    (it is compiled with ``-march=native``), the threads its parallel loops were split for, and on
    CUDA the devices' compute capability."""
    from torch._inductor.cpu_vec_isa import pick_vec_isa

    parts = [platform.machine(), str(pick_vec_isa()), f"threads={torch.get_num_threads()}"]
    for d in sorted({t.device for t in leaves if t.device.type == "cuda"}, key=str):
        parts.append(f"{d}:sm{torch.cuda.get_device_capability(d)}")
    return " ".join(parts)


def _graph_key(ep: torch.export.ExportedProgram, leaves: list[Tensor]) -> str:
    """SHA-256 of what the compiled code depends on (module docstring)."""
    h = hashlib.sha256()
    h.update(torch.__version__.encode() + _build_target(leaves).encode())
    code = ep.graph_module.print_readable(print_output=False, include_stride=True, include_device=True)
    # without the source locations (``# File: ...``): another checkout is the same program
    h.update("\n".join(ln for ln in code.splitlines() if not ln.lstrip().startswith("# File:")).encode())
    h.update(repr(ep.call_spec.in_spec).encode() + repr(ep.call_spec.out_spec).encode())
    for t in leaves:
        h.update(f"{tuple(t.shape)}{t.stride()}{t.dtype}{t.device}".encode())
    for name, c in sorted(ep.constants.items()):
        h.update(name.encode())
        if isinstance(c, Tensor):
            h.update(c.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:32]


def export_post_step(math: StepMath, example: tuple[Any, ...]) -> tuple[torch.export.ExportedProgram, str]:
    """``math.post_step`` exported with every tensor attribute of ``math`` and ``math.ref`` as an
    input (module docstring), for the arguments ``example`` of one call; and its cache key. The
    program takes :class:`AotPostStep`'s flat list: those attributes, then the call's tensors."""
    mk, rk = _tensor_attrs(math), _tensor_attrs(math.ref)
    rest = tuple(example[1:])
    leaves = [t.contiguous() for t in _attr_tensors(math, mk, rk) + _call_leaves(example[0], rest)]
    with torch.no_grad():
        ep = torch.export.export(_Traced(math, mk, rk, _structure(rest)), tuple(leaves), strict=False)
    return ep, _graph_key(ep, leaves)


class AotPostStep:
    """``math.post_step`` through an AOTInductor package (module docstring); call it as
    :meth:`~eadex.step_math.StepMath.post_step`.

    Args:
        math: the env's step math (its tensors are read at every call).
        example: the arguments of one ``post_step`` call (the structure and shapes every later
            call must have).
        folder: where packages are kept (default :func:`eadex.paths.aot_step_dir`).

    Attributes:
        path: the package file. compiled: whether this call compiled it (False: loaded from disk).
    """

    def __init__(self, math: StepMath, example: tuple[Any, ...], folder: Path | None = None) -> None:
        self.math = math
        self._math_keys, self._ref_keys = _tensor_attrs(math), _tensor_attrs(math.ref)
        state, rest = example[0], tuple(example[1:])
        self._structure = _structure(rest)
        ep, key = export_post_step(math, example)
        self._nconst = len(self._math_keys) + len(self._ref_keys)
        leaves = _attr_tensors(math, self._math_keys, self._ref_keys) + _call_leaves(state, rest)
        self._kinds = [(t.shape, t.dtype, t.device) for t in leaves]  # what the code was compiled for
        if len(leaves) != len(ep.graph_signature.user_inputs):
            raise RuntimeError("AotPostStep: the flat input list does not match the exported program's")
        self._const: list[Tensor] = []  # the math's and reference's tensors, contiguous (_const_leaves)
        folder = folder if folder is not None else aot_step_dir()
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / AOT_STEP_GLOB.replace("*", key)
        try:  # marks it the most recently used, so that no prune takes it before the load below
            os.utime(self.path)
            self.compiled = False
        except FileNotFoundError:
            self.compiled = True
        except PermissionError:  # another user's package in a shared cache: load it as it is
            self.compiled = False
        if self.compiled:
            fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".pt2", dir=folder)
            os.close(fd)
            try:
                with warnings.catch_warnings():  # torch's own use of its deprecated LeafSpec check
                    warnings.filterwarnings("ignore", r".*isinstance\(treespec, LeafSpec\)", FutureWarning)
                    torch._inductor.aoti_compile_and_package(ep, package_path=tmp)
                chmod_usual(tmp, 0o666)  # mkstemp's 0600 would keep the package from other users
                os.replace(tmp, self.path)
                fsync_folder(folder)
            finally:
                if os.path.exists(tmp):
                    os.unlink(tmp)
            prune(folder)
        self._loader = torch._inductor.aoti_load_package(str(self.path)).loader
        # the output dict's layout: unflatten the positions 0..k-1 once, then index at every call
        spec = ep.call_spec.out_spec
        if spec is None:
            raise RuntimeError("AotPostStep: the exported program has no output spec")
        layout = pytree.tree_unflatten(list(range(spec.num_leaves)), spec)
        if not isinstance(layout, dict) or not all(
            isinstance(v, int) or (isinstance(v, dict) and all(isinstance(i, int) for i in v.values()))
            for v in layout.values()
        ):
            raise RuntimeError("AotPostStep: post_step must return a dict of tensors and dicts of tensors")
        self._layout: list[tuple[str, int | list[tuple[str, int]]]] = [
            (k, v if isinstance(v, int) else list(v.items())) for k, v in layout.items()
        ]

    def _const_leaves(self) -> list[Tensor]:
        """The math's and reference's tensors, contiguous. Reused between calls while every attribute
        still holds the same (contiguous) tensor: the reference changes in place, so the tensor seen
        is the live one; a non-contiguous attribute is copied afresh at every call. Rebuilt, they
        are checked against the export."""
        now, const = _attr_tensors(self.math, self._math_keys, self._ref_keys), self._const
        if len(now) == len(const) and all(a is b for a, b in zip(now, const, strict=True)):
            return const
        const = [t.contiguous() for t in now]
        self._check(const, 0)
        self._const = const if all(a is b for a, b in zip(now, const, strict=True)) else []
        return const

    def _check(self, tensors: list[Tensor], first: int) -> None:
        """Each of ``tensors`` (the inputs from position ``first`` on) has the shape, dtype and device
        the program was compiled for: its code assumes them and checks none (AOTInductor's own
        input checks are off by default)."""
        for i, t in enumerate(tensors, start=first):
            if (t.shape, t.dtype, t.device) != self._kinds[i]:
                shape, dtype, device = self._kinds[i]
                raise ValueError(
                    f"AotPostStep: input {i} is {tuple(t.shape)} {t.dtype} on {t.device}, the exported program "
                    f"takes {tuple(shape)} {dtype} on {device}"
                )

    def __call__(self, state: StateTensors, *rest: Any) -> dict[str, Any]:
        if _structure(rest) != self._structure:
            raise ValueError(
                f"AotPostStep: arguments {_structure(rest)} differ from the exported {self._structure} "
                "(keypoints or contacts appeared or vanished)"
            )
        call = [t.contiguous() for t in _call_leaves(state, rest)]
        self._check(call, self._nconst)
        flat = self._loader.run(self._const_leaves() + call)
        return {k: flat[i] if isinstance(i, int) else {kk: flat[j] for kk, j in i} for k, i in self._layout}
