"""The worker side of :class:`~eadex.backends.subproc.SubprocBackend`: build a backend, then
answer the owner's calls over a socket. A fresh worker runs :func:`serve`
(``python -m eadex.backends.subproc FD``); a forked one (:mod:`eadex.backends._fork_template`)
inherits its backend and runs :func:`answer` after :func:`built_reply`."""

from __future__ import annotations

import pickle
import signal
from multiprocessing.connection import Connection
from typing import Any

from eadex.scene import trust_validated


def picklable(e: BaseException) -> BaseException:
    """``e`` if it survives a pickle round trip (so the caller re-raises the same type), else a
    RuntimeError with its text: an exception can pickle yet fail to unpickle (an ``__init__`` of
    several arguments and no ``__reduce__``), which would fail in the caller instead."""
    try:
        pickle.loads(pickle.dumps(e))
        return e
    except Exception:
        return RuntimeError(f"{type(e).__name__}: {e}")


def built_reply(sim: Any) -> tuple[bool, dict[str, Any]]:
    """A worker's reply to its build: the names and limits the owner keeps."""
    names = ("hand_joint_names", "actuated_joint_names", "actuated_limits", "hand_link_names")
    return True, {k: getattr(sim, k) for k in names}


def step_then(
    sim: Any, before: list[tuple[str, tuple[Any, ...]]], reads: list[tuple[str, tuple[Any, ...]]]
) -> tuple[Any, list[tuple[bool, Any]]]:
    """Each call ``(method, args)`` of ``before`` (the PD targets set since the last step), then
    ``sim.step()``, then each read of ``reads`` of the new state: (the step's diverged mask, each
    read's (True, value) or (False, its exception)). A failing call of ``before`` or the step
    fails the whole; a failing read fails alone."""
    for method, args in before:
        getattr(sim, method)(*args)
    diverged = sim.step()
    out: list[tuple[bool, Any]] = []
    for method, args in reads:
        try:
            out.append((True, getattr(sim, method)(*args)))
        except Exception as e:
            out.append((False, picklable(e)))
    return diverged, out


def answer(conn: Connection, sim: Any) -> None:
    """Answer the owner's calls on ``sim`` until ``close`` or EOF (the owner is gone)."""
    while True:
        try:
            method, args = conn.recv()
        except EOFError:  # the owner is gone
            sim.close()
            return
        try:
            if method == "__map__":
                out = args[0](sim, *args[1:])
            elif method == "__step_then__":
                out = step_then(sim, args[0], args[1])
            else:
                out = getattr(sim, method)(*args)
        except Exception as e:
            conn.send((False, picklable(e)))
            continue
        conn.send((True, out))
        if method == "close":
            return


def serve(conn: Connection) -> None:
    """Worker loop: build the backend of the first message (its class, pickled by reference; the
    URDFs the owner validated are trusted as they are), then answer calls until ``close``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the owner's to handle; it closes us (or EOF does)
    backend, spec, n, kwargs, validated = conn.recv()
    try:
        trust_validated(validated)
        sim: Any = backend(spec, n, **kwargs)
    except Exception as e:
        conn.send((False, picklable(e)))
        return
    conn.send(built_reply(sim))
    answer(conn, sim)
