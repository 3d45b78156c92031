"""Worker processes forked from one template process, so that their engines' untouched memory
exists once (Linux; :class:`~eadex.backends.subproc.SubprocBackend` with ``fork=True``).

Why: a PyBullet DIRECT client costs ~25 MB that it fills when it connects and mostly never writes
again: two 8.5 MB command buffers, Bullet's manifold and collision-algorithm pools (7.5 MB), the
scene's shapes (``benchmarks/README.md``, "PyBullet memory"). PyBullet sets none of them, so 64
fresh clients hold ~1.6 GB. A forked process shares its parent's pages until one of them writes
a page (copy-on-write), so workers forked from a process that has built the clients own only the
pages their stepping writes: measured ~2.3 MB per env instead of ~26 MB.

How: :class:`~eadex.backends.subproc.SubprocBackend` starts this module as a fresh interpreter
(:data:`COMMAND` with the sockets' descriptors, the numerical libraries pinned to one thread so
that it has none to fork; :data:`SINGLE_THREADED`). It builds one template backend per
distinct share size, refuses to fork when it has more than one thread (:class:`ForkUnsafe`:
the owner then starts fresh workers), freezes the garbage collector's view of what it built (so
that a collection in a worker does not write those objects' pages), and forks one worker per
share. Each worker closes what belongs to the others, replies to its build like a fresh worker
and answers calls over its own socket to the owner (:func:`eadex.backends._serve.answer`). Its
envs are byte-for-byte copies of a backend built for its share, so they step bit-identically to
fresh workers (``tests/test_subproc_backend.py``). The template process steps nothing; it reaps
its workers and ends after them, when the owner's connection closes.

A worker that dies is replaced by a fresh (not forked) one (``SubprocBackend._restart``): it
holds its own memory again, which only a crash costs.
"""

from __future__ import annotations

import gc
import os
import signal
import subprocess
import sys
import time
from multiprocessing.connection import Connection
from typing import Any

from eadex.backends._serve import answer, built_reply, picklable
from eadex.scene import trust_validated

#: how the template process is started (``python -c``, not ``-m``: one copy of this module, whose
#: exceptions pickle by their importable name), then the control socket and one per worker
COMMAND = ("-c", "import sys; from eadex.backends._fork_template import main; main(sys.argv[1:])")
#: environment of the template process: numerical libraries single-threaded, so it has no thread to fork
SINGLE_THREADED = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


class ForkUnsafe(RuntimeError):
    """The template process cannot fork safely here (it has other threads)."""


def usable() -> bool:
    """Whether workers can be forked from a template on this platform (Linux: ``fork`` and ``/proc``)."""
    return sys.platform.startswith("linux") and hasattr(os, "fork")


def _threads() -> int:
    """Threads of this process (the kernel's count, which sees threads Python did not start)."""
    return len(os.listdir("/proc/self/task"))


def _gone(pid: int) -> bool:
    """Whether process ``pid`` has ended (absent, or a zombie not yet reaped)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return True
    return state in ("Z", "X")


class ForkedWorker:
    """A worker forked by the template process (so not our child): the part of ``subprocess.Popen``
    that :class:`~eadex.backends.subproc.SubprocBackend` uses. Its exit code is not ours to read:
    ``returncode`` is -1 once it has ended."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None and _gone(self.pid):
            self.returncode = -1
        return self.returncode

    def kill(self) -> None:
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass

    def wait(self, timeout: float | None = None) -> int:
        """Wait until it has ended; ``subprocess.TimeoutExpired`` after ``timeout`` seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(f"forked worker {self.pid}", timeout or 0.0)
            time.sleep(0.01)
        return -1


def _reap(*_: Any) -> None:
    """SIGCHLD: collect every ended worker, so none stays a zombie."""
    while True:
        try:
            pid, _status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


def _run_worker(ctl: Connection, fds: list[int], w: int, sim: Any) -> None:
    """In the forked worker ``w``: drop what belongs to the template and the other workers, then
    serve ``sim`` over socket ``fds[w]`` until the owner closes it. Never returns."""
    code = 1
    try:
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        ctl.close()
        for fd in fds[w + 1 :]:  # the template closed those of earlier workers already
            os.close(fd)
        conn = Connection(fds[w])
        conn.send(built_reply(sim))
        answer(conn, sim)
        code = 0
    finally:
        os._exit(code)


def main(argv: list[str]) -> None:
    """The template process: build, fork one worker per share, reap them, end after the owner."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the owner's to handle
    ctl, fds = Connection(int(argv[0])), [int(a) for a in argv[1:]]
    backend, spec, sizes, kwargs, validated = ctl.recv()
    try:
        trust_validated(validated)
        templates = {n: backend(spec, n, **kwargs) for n in sorted(set(sizes))}
        threads = _threads()
        if threads != 1:
            raise ForkUnsafe(f"the template process has {threads} threads; forking it could copy a held lock")
    except Exception as e:
        ctl.send((False, picklable(e)))
        return
    gc.collect()
    gc.freeze()  # what was built is never scanned again: a collection in a worker writes none of its pages
    signal.signal(signal.SIGCHLD, _reap)
    pids = []
    for w, (fd, n) in enumerate(zip(fds, sizes)):
        pid = os.fork()
        if pid == 0:
            _run_worker(ctl, fds, w, templates[n])
        pids.append(pid)
        os.close(fd)
    ctl.send((True, pids))
    try:
        ctl.recv()  # nothing more is sent: EOF when the owner closes or dies
    except (EOFError, OSError):
        pass
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
    for pid in pids:  # they see EOF too, and end
        try:
            os.waitpid(pid, 0)
        except ChildProcessError:
            pass
