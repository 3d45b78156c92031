"""Envs split over worker processes: :class:`SubprocBackend` runs one backend of a named kind in
each of ``workers`` child processes, each owning a contiguous share of the envs, behind the same
:class:`~eadex.backends.base.SimBackend` protocol.

Why: PyBullet's ``stepSimulation`` and the queries of its stable PD hold the GIL, so threads
step its clients no faster than one (measured: 8 envs, 2 threads 0.47 s vs serial 0.22–0.57 s for
20 control steps). Processes do: on this 2-core machine the backend steps 64 envs ~1.9× as fast
as in one process (``benchmarks/throughput.py``). MuJoCo needs none of this: ``mj_step``
releases the GIL and its backend steps in a thread pool.

How: every call is sent to the workers owning the envs concerned before any reply is read, so
they compute concurrently, and the replies are joined in env order. Env ``i`` lives in worker
``w`` with ``bounds[w] <= i < bounds[w + 1]`` (``bounds = linspace(0, num_envs, workers + 1)``).
Arguments are validated here, against the whole batch, so errors name the caller's shapes; what
only the inner backend can check (finite values, unit quaternions) is raised there and
re-raised here with its type and message. Each env is the same independent simulation as in one
process, so states, poses and contacts are bit-identical to the in-process backend
(``tests/test_subproc_backend.py``).

The workers are fresh interpreters (``python -m eadex.backends.subproc FD``) talking over a
private socket pair: no fork of a process whose threads (torch's, MuJoCo's pool) may hold locks,
and no re-import of the caller's ``__main__``. Or, for a backend that sets ``FORK_WORKERS``
(PyBullet), on Linux: they are forked from one fresh, single-threaded template process that
built their envs, so that the engine memory they never write exists once
(:mod:`eadex.backends._fork_template`; 64 PyBullet envs: ~0.73 GB in all instead of ~2.1 GB).
Messages are pickles between this process and its own workers, never read from a file. A
worker sees EOF and exits when this process dies.
The scene's URDFs are validated once, here (:func:`eadex.scene.validate_scene`: a bad file fails
in this process, before any worker starts), and each worker trusts those files as they are
(:func:`eadex.scene.trust_validated`). So a PyBullet worker imports no URDF parser, trimesh or
scipy: 118 MB resident with 2 envs, against 172 MB when it parsed the files itself (the SAPIEN
backend builds from the parsed models and still parses them).

One message per control step: PD targets (validated here, against the whole batch) are sent
with the next call to the workers, in its own order, and so with the ``step`` that follows them.
And the reads a caller makes after a step (an env's ``link_poses``, ``contacts``,
``get_state``, with their arguments) are remembered, and the next ``step`` asks each worker for
the same reads of its new state in the same message (``_serve.step_then``), so targets, a step
and the reads after it cost one round trip to the workers instead of one per call. A read that was read
ahead is answered from those replies (concatenated anew at each call) until the state changes
(``step``, ``set_state``, ``map_workers``); any other read is a call as before and is read ahead
from the next step on. The workers run the same calls on the same state, only earlier, so the
values are those of a call made then (``tests/test_subproc_backend.py``). ``coalesce = False``
turns both off (targets are sent when set, nothing is read ahead), for A/B benchmarks
(``benchmarks/worker_messages.py``).

A worker that dies in ``step`` (the engine crashed, e.g. on a blown-up state) is detected and
replaced, not propagated: a fresh worker is built, given back the PD targets and object
assistance last set for its envs, and those envs report diverged, so the env resets them with
``set_state`` like any diverged env (a RuntimeWarning says so; after MAX_RESTARTS restarts, or
when a worker dies in any other call or hangs, every worker is ended and RuntimeError raised).
"""

from __future__ import annotations

import os
import pickle
import socket
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from eadex.backends import _fork_template
from eadex.backends._assist import check_gains, checked_target
from eadex.backends._lifecycle import Lifecycle
from eadex.backends._serve import serve
from eadex.backends.base import (
    AssistGains,
    ContactReport,
    SimState,
    resolve_env_ids,
)
from eadex.scene import FileKey, SceneSpec, validate_scene

#: seconds a reply may take before the worker is declared hung (a control step takes milliseconds)
REPLY_TIMEOUT_S = 600.0
#: workers a backend restarts after they died in ``step`` before it gives up
MAX_RESTARTS = 3


#: a read call as the read-ahead keys it: (method, hashable arguments)
_Read = tuple[str, tuple[Any, ...]]


class WorkerDied(RuntimeError):
    """A worker process ended or dropped its connection."""


def _concat_states(parts: Sequence[SimState]) -> SimState:
    """The states of consecutive env blocks as one batch."""
    return SimState(**{k: np.concatenate([getattr(s, k) for s in parts]) for k in vars(parts[0])})


class SubprocBackend(Lifecycle):
    """Backend class ``backend`` (e.g. ``eadex.backends.backend_class("pybullet")``; importable by
    name in the workers) with ``num_envs`` envs split over ``workers`` processes (module
    docstring); ``workers`` is clipped to ``num_envs``. ``kwargs`` go to every worker's
    ``backend(spec, n, **kwargs)``.

    ``fork``: fork the workers from one template process that built their envs, so that the
    engine memory they never write exists once (:mod:`eadex.backends._fork_template`; Linux).
    Default: where the backend class sets ``FORK_WORKERS`` (PyBullet). Where the template finds it
    cannot fork safely, fresh workers are started instead, with a RuntimeWarning."""

    def __init__(
        self,
        backend: type,
        spec: SceneSpec,
        num_envs: int = 1,
        workers: int = 2,
        fork: bool | None = None,
        **kwargs: Any,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.spec = spec
        self.num_envs = int(num_envs)
        self.backend_name = backend.__name__
        k = min(int(workers), self.num_envs)
        self._bounds = np.linspace(0, self.num_envs, k + 1).astype(np.int64)
        self._backend, self._kwargs = backend, kwargs
        self.STATE_QUAT_TOL = getattr(backend, "STATE_QUAT_TOL", None)  # the inner backend's (set_state)
        self._conns: list[Connection] = []
        self._procs: list[Any] = []  # subprocess.Popen, or _fork_template.ForkedWorker
        self._template: subprocess.Popen[bytes] | None = None
        self._template_conn: Connection | None = None
        self._closed = False
        #: per worker: requests sent whose reply is not read yet (more than one only after a call
        #: was interrupted, e.g. by Ctrl-C, while it waited: the next call reads those first)
        self._unread = [0] * k
        # validated here, once: a bad URDF fails in this process, and the workers need no URDF parser
        self._validated: list[FileKey] = validate_scene(spec)
        self.restarts = 0  #: workers restarted after dying in ``step`` (at most MAX_RESTARTS)
        if fork is None:
            fork = bool(getattr(backend, "FORK_WORKERS", False)) and _fork_template.usable()
        try:
            if not (fork and self._fork(k)):
                for w in range(k):
                    self._spawn(w)
            first = [self._built(w) for w in range(k)][0]  # the workers build concurrently
        except BaseException:
            self._kill()
            raise
        self.hand_joint_names: tuple[str, ...] = first["hand_joint_names"]
        self.actuated_joint_names: tuple[str, ...] = first["actuated_joint_names"]
        self.actuated_limits: np.ndarray = first["actuated_limits"]
        self.hand_link_names: tuple[str, ...] = first["hand_link_names"]
        # what a restarted worker is given back: the last PD targets and assistance set per env
        self._targets: np.ndarray | None = None
        self._gains = AssistGains.zeros(self.num_envs)
        self._assist_target = (np.zeros((self.num_envs, 3)), np.zeros((self.num_envs, 4)), np.zeros(self.num_envs))
        self._assist_target_set = np.zeros(self.num_envs, dtype=bool)
        #: targets go with the next call and reads are read ahead with each step (module docstring)
        self.coalesce = True
        self._reads_since_step: list[_Read] = []  # the reads made since the last step, in order
        self._recording = False  # False once the state changed otherwise than by a step
        self._ahead: dict[_Read, list[tuple[bool, Any]]] = {}  # read -> each worker's reply
        self._pending_targets: tuple[np.ndarray, np.ndarray] | None = None  # (ids, targets) not sent yet

    # ------------------------------------------------------------------ workers
    def _spawn(self, w: int) -> None:
        """Start worker ``w`` (appended, or replacing a dead one) and send it what to build."""
        ours, theirs = socket.socketpair()
        try:
            proc = subprocess.Popen(
                [sys.executable, "-m", "eadex.backends.subproc", str(theirs.fileno())],
                pass_fds=(theirs.fileno(),),
                env={**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)},
            )
        finally:
            theirs.close()
        conn = Connection(ours.detach())
        if w == len(self._procs):
            self._conns.append(conn)
            self._procs.append(proc)
        else:
            self._conns[w], self._procs[w] = conn, proc
        n = int(self._bounds[w + 1] - self._bounds[w])
        conn.send((self._backend, self.spec, n, self._kwargs, self._validated))
        self._unread[w] = 1  # its build reply

    def _fork(self, k: int) -> bool:
        """Start the template process and have it fork the ``k`` workers; False (a warning said
        why) where it cannot fork safely, its build error raised."""
        pairs = [socket.socketpair() for _ in range(k + 1)]
        theirs = [b.fileno() for _, b in pairs]
        try:
            proc = subprocess.Popen(
                [sys.executable, *_fork_template.COMMAND, *map(str, theirs)],
                pass_fds=theirs,
                env={
                    **os.environ,
                    **_fork_template.SINGLE_THREADED,
                    "PYTHONPATH": os.pathsep.join(p for p in sys.path if p),
                },
            )
        finally:
            for _, b in pairs:
                b.close()
        ctl, *conns = (Connection(a.detach()) for a, _ in pairs)
        self._template, self._template_conn, self._conns = proc, ctl, conns  # so that _kill ends them
        sizes = np.diff(self._bounds).tolist()
        ctl.send((self._backend, self.spec, sizes, self._kwargs, self._validated))
        ok, value = _await(ctl, proc, f"{self.backend_name} template process", "build")
        if ok:
            self._procs = [_fork_template.ForkedWorker(pid) for pid in value]
            self._unread = [1] * k  # each forked worker's build reply
            return True
        for conn in (ctl, *conns):
            conn.close()
        proc.wait()
        self._template = self._template_conn = None
        self._conns = []
        if not isinstance(value, _fork_template.ForkUnsafe):
            raise value
        warnings.warn(f"{value}: starting fresh workers instead", RuntimeWarning, stacklevel=3)
        return False

    @property
    def template_pid(self) -> int | None:
        """Process id of the template process the workers were forked from (None: fresh workers)."""
        return None if self._template is None else self._template.pid

    @property
    def process_pids(self) -> tuple[int, ...]:
        """Every process this backend runs: its workers and, when they were forked, the template
        process (e.g. to read the memory they hold together)."""
        return (*self.worker_pids, *([] if self._template is None else [self._template.pid]))

    def _built(self, w: int) -> dict[str, Any]:
        """Worker ``w``'s reply to its build: the backend's names and limits (its error re-raised)."""
        ok, value = self._receive(w, "build")
        if not ok:
            raise value
        return value  # type: ignore[no-any-return]

    @property
    def workers(self) -> int:
        """Number of worker processes."""
        return len(self._procs)

    @property
    def worker_pids(self) -> tuple[int, ...]:
        """Process ids of the workers (e.g. to read their memory use)."""
        return tuple(p.pid for p in self._procs)

    def _send(self, w: int, method: str, args: tuple[Any, ...]) -> None:
        try:
            self._conns[w].send((method, args))
        except OSError as e:
            proc = self._procs[w]
            raise WorkerDied(f"{self.backend_name} worker {w} (pid {proc.pid}) is gone (sending {method})") from e
        self._unread[w] += 1

    def _receive(self, w: int, what: str) -> tuple[bool, Any]:
        """Worker ``w``'s reply to its last request: (True, value) or (False, its exception).
        WorkerDied when it ended or dropped the connection, RuntimeError when it hangs."""
        reply = _await(self._conns[w], self._procs[w], f"{self.backend_name} worker {w}", what)
        self._unread[w] -= 1
        return reply

    def _catch_up(self) -> None:
        """Read and drop the replies that an interrupted call (a KeyboardInterrupt while it waited)
        left unread, so that the next call reads its own. What the interrupted call asked for has
        happened in every worker it reached (an interrupted ``step`` stepped them). A worker found
        dead here is left to the call, which finds it so when it sends."""
        for w in range(self.workers):
            while self._unread[w] > 0:
                try:
                    self._receive(w, "a reply an interrupted call left unread")
                except WorkerDied:
                    self._unread[w] = 0

    def _call(self, method: str, per_worker: dict[int, tuple[Any, ...]]) -> list[Any]:
        """Send ``method(*args)`` to each worker in ``per_worker``, then collect the replies in worker
        order. Every reply sent for is read before the first error is raised: calls stay in step."""
        self._check_open()
        self._catch_up()
        self._send_pending_targets()  # before this call, as they were set
        sent: list[int] = []
        error: BaseException | None = None
        try:
            for w, args in per_worker.items():
                try:
                    self._send(w, method, args)
                except WorkerDied:
                    raise
                except Exception as e:  # e.g. arguments that do not pickle: nothing reached worker w
                    error = e
                    break
                sent.append(w)
            replies = [self._receive(w, method) for w in sent]
        except RuntimeError:  # a dead or hung worker outside step: the backend is unusable
            self._kill()
            raise
        for ok, value in replies:
            if not ok and error is None:
                error = value
        if error is not None:
            raise error
        return [value for _, value in replies]

    def _all(self, method: str, *args: Any) -> list[Any]:
        return self._call(method, {w: args for w in range(self.workers)})

    def _split(self, ids: np.ndarray, *batched: Any) -> dict[int, tuple[Any, ...]]:
        """Per worker owning some of ``ids``: its rows of each batched arg (row ``r`` of an array, or
        of anything with ``select``, belongs to env ``ids[r]``), then those envs' local ids."""
        owner = np.searchsorted(self._bounds, ids, side="right") - 1
        calls = {}
        for w in range(self.workers):
            rows = np.flatnonzero(owner == w)
            if len(rows):
                part = tuple(x.select(rows) if hasattr(x, "select") else x[rows] for x in batched)
                calls[w] = (*part, ids[rows] - self._bounds[w])
        return calls

    def _scatter(self, method: str, ids: np.ndarray, *batched: Any) -> None:
        """``method(*rows of each batched arg, local env ids)`` in each worker owning some of ``ids``."""
        self._call(method, self._split(ids, *batched))

    def _send_pending_targets(self) -> None:
        """Send the PD targets set since the last call, if any, on their own. Interrupted (Ctrl-C
        between two workers' sends), they stay pending and go to every worker with the next call:
        setting the same targets again changes nothing on the workers they reached."""
        pending, self._pending_targets = self._pending_targets, None
        if pending is not None:
            try:
                self._scatter("set_joint_targets", *pending)
            except KeyboardInterrupt:
                self._pending_targets = pending
                raise

    def _state_changed(self) -> None:
        """Forget what was read ahead; reads from now on are no longer after a step."""
        self._ahead.clear()
        self._recording = False

    def _read(self, method: str, *args: Any) -> list[Any]:
        """Each worker's reply to the read ``method(*args)`` of the current state: the replies read
        ahead with the last step where there are some, else a call (module docstring)."""
        self._check_open()
        key: _Read = (method, args)
        if self._recording and key not in self._reads_since_step:
            self._reads_since_step.append(key)
        replies = self._ahead.get(key)
        if replies is None:
            return self._all(method, *_wire(args))
        for ok, value in replies:
            if not ok:
                raise value
        return [value for _, value in replies]

    def map_workers(self, fn: Callable[..., Any], *args: Any, sequential: bool = False) -> list[Any]:
        """``fn(inner_backend, *args)`` in every worker (``fn`` importable there by reference, e.g. a
        module-level function), concurrently or, ``sequential``, one worker after another; the
        results in worker order. For diagnostics and benchmarks (it bypasses the protocol)."""
        self._state_changed()  # fn may change the state
        if not sequential:
            return self._all("__map__", fn, *args)
        return [self._call("__map__", {w: (fn, *args)})[0] for w in range(self.workers)]

    # ------------------------------------------------------------------ protocol
    def get_state(self) -> SimState:
        """Current state of every env (copies)."""
        return _concat_states(self._read("get_state"))

    def set_state(self, state: SimState, env_ids: np.ndarray | None = None) -> None:
        """Write ``state`` into ``env_ids`` (all by default); see the inner backend."""
        # the inner backend's own checks, tolerance included, before any worker writes (all or none)
        ids, st = self._checked_state(state, env_ids)
        self._state_changed()
        self._scatter("set_state", ids, st)

    def set_joint_targets(self, targets: np.ndarray, env_ids: np.ndarray | None = None) -> None:
        """PD position targets (N, A) for the actuated joints."""
        ids, t = self._checked_targets(targets, env_ids)
        self._send_pending_targets()  # an earlier call's targets, which these may not cover
        # sent with the next call (module docstring); copies: the caller may reuse its arrays
        self._pending_targets = (ids.copy(), t.copy())
        if not self.coalesce:
            self._send_pending_targets()
        if self._targets is None:
            self._targets = np.full((self.num_envs, t.shape[1]), np.nan)
        self._targets[ids] = t

    def step(self) -> np.ndarray:
        """One control step in every worker at once; (N,) diverged mask. A worker that dies in it
        (e.g. the engine crashed) is restarted, up to MAX_RESTARTS times, and its envs report
        diverged: the caller resets them with ``set_state``, as for any diverged env."""
        self._check_open()
        self._catch_up()
        reads = self._reads_since_step if self.coalesce else []
        self._ahead.clear()
        self._reads_since_step, self._recording = [], True
        wired = [(m, _wire(a)) for m, a in reads]
        before = {} if self._pending_targets is None else self._split(*self._pending_targets)
        k = self.workers
        then = {w for w in range(k) if wired or w in before}  # the workers sent more than the step
        dead: dict[int, WorkerDied] = {}
        for w in range(k):
            first = [("set_joint_targets", before[w])] if w in before else []
            try:
                self._send(w, *(("__step_then__", (first, wired)) if w in then else ("step", ())))
            except WorkerDied as e:
                dead[w] = e
        # sent to every worker (a dead one gets them back from _targets when restarted); a Ctrl-C
        # in the loop leaves them pending for the next call, as _send_pending_targets
        self._pending_targets = None
        out: list[Any] = [None] * k
        error: BaseException | None = None
        for w in range(k):
            if w in dead:
                continue
            try:
                ok, value = self._receive(w, "step")
            except WorkerDied as e:
                dead[w] = e
                continue
            except RuntimeError:  # hung
                self._kill()
                raise
            if ok:
                out[w] = value
            elif error is None:
                error = value
        if reads and not dead and error is None:
            for i, key in enumerate(reads):
                self._ahead[key] = [value[1][i] for value in out]
        out = [value[0] if w in then and value is not None else value for w, value in enumerate(out)]
        for w, died in sorted(dead.items()):
            out[w] = self._restart(w, died)
        if error is not None:
            raise error
        return np.concatenate(out)

    def _restart(self, w: int, died: WorkerDied) -> np.ndarray:
        """Replace dead worker ``w`` by a fresh one holding the targets and assistance last set
        for its envs; (n_w,) True (its envs lost their state)."""
        if self.restarts >= MAX_RESTARTS:
            self._kill()
            raise RuntimeError(f"{died}; {self.restarts} workers were restarted already, giving up") from died
        self.restarts += 1
        self._conns[w].close()
        self._procs[w].kill()  # a no-op when it is gone; ends one that only dropped its connection
        self._procs[w].wait()
        lo, hi = int(self._bounds[w]), int(self._bounds[w + 1])
        try:
            self._spawn(w)
            self._built(w)
            if self._targets is not None:  # the envs whose targets were ever set
                rows = np.flatnonzero(~np.isnan(self._targets[lo:hi, 0]))
                if len(rows):
                    self._call("set_joint_targets", {w: (self._targets[lo:hi][rows], rows)})
            rows = np.flatnonzero(self._assist_target_set[lo:hi])
            if len(rows):
                pos, quat, ang = (x[lo:hi][rows] for x in self._assist_target)
                self._call("set_object_assist_target", {w: (pos, quat, ang, rows)})
            self._call("set_object_assist_gains", {w: (self._gains.select(np.arange(lo, hi)), np.arange(hi - lo))})
        except BaseException:
            self._kill()
            raise
        warnings.warn(
            f"{died}; restarted it ({self.restarts} of at most {MAX_RESTARTS}): envs {lo}..{hi - 1} report diverged",
            RuntimeWarning,
            stacklevel=3,
        )
        return np.ones(hi - lo, dtype=bool)

    def link_poses(self, names: tuple[str, ...] | list[str]) -> tuple[np.ndarray, np.ndarray]:
        """World poses of named links: positions (N, K, 3), wxyz (N, K, 4)."""
        parts = self._read("link_poses", tuple(names))
        return np.concatenate([p for p, _ in parts]), np.concatenate([q for _, q in parts])

    def contacts(self, targets: Sequence[str] | None = None) -> ContactReport:
        """Contact forces of every env (see the inner backend and :class:`ContactReport`)."""
        parts = self._read("contacts", None if targets is None else tuple(targets))
        return ContactReport(
            bodies=parts[0].bodies,
            targets=parts[0].targets,
            force=np.concatenate([r.force for r in parts]),
            position=np.concatenate([r.position for r in parts]),
        )

    def set_object_assist_target(
        self, pos: np.ndarray, quat: np.ndarray, angle: np.ndarray, env_ids: np.ndarray | None = None
    ) -> None:
        """Object-assistance target for ``env_ids`` (see the protocol)."""
        self._check_open()
        ids = resolve_env_ids(env_ids, self.num_envs)
        p3, q4, a = checked_target(pos, quat, angle, len(ids))  # the in-process checks, before any worker writes
        self._scatter("set_object_assist_target", ids, p3, q4, a)
        for kept, new in zip(self._assist_target, (p3, q4, a)):
            kept[ids] = new
        self._assist_target_set[ids] = True

    def set_object_assist_gains(self, gains: AssistGains, env_ids: np.ndarray | None = None) -> None:
        """Object-assistance gains for ``env_ids`` (see the protocol)."""
        self._check_open()
        ids = resolve_env_ids(env_ids, self.num_envs)
        check_gains(gains, len(ids))
        self._scatter("set_object_assist_gains", ids, gains)
        self._gains.put(ids, gains)

    def seed(self, seed: int) -> None:  # the workers' generators, not Lifecycle's own
        """Reseed every worker's backend generator with ``seed``."""
        self._all("seed", int(seed))

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Close every worker's backend and end the workers; further calls raise RuntimeError."""
        if self._closed:
            return
        self._pending_targets = None
        try:
            self._all("close")
        except RuntimeError:
            pass  # a dead worker has nothing left to close
        finally:
            self._closed = True
            self._kill()

    def _kill(self) -> None:
        for conn in self._conns:
            conn.close()
        if self._template_conn is not None:
            self._template_conn.close()  # the template process reaps its workers, then ends
        for proc in [*self._procs, *([] if self._template is None else [self._template])]:
            try:
                proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        self._closed = True

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            try:
                self.close()
            except Exception:  # interpreter shutdown: the workers exit on EOF anyway
                pass


def _wire(args: tuple[Any, ...]) -> tuple[Any, ...]:
    """A read's arguments as the inner backend takes them (name tuples as lists)."""
    return tuple(list(a) if isinstance(a, tuple) else a for a in args)


def _await(conn: Connection, proc: Any, who: str, what: str) -> tuple[bool, Any]:
    """The reply on ``conn`` of process ``proc``: (True, value) or (False, its exception).
    WorkerDied when it ended or dropped the connection, RuntimeError when it hangs."""
    deadline = time.monotonic() + REPLY_TIMEOUT_S
    while not conn.poll(0.5):
        if proc.poll() is not None:
            code = "unknown: a forked worker" if isinstance(proc, _fork_template.ForkedWorker) else proc.returncode
            raise WorkerDied(f"{who} (pid {proc.pid}) died (exit code {code}) during {what}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"{who} (pid {proc.pid}): no reply to {what} in {REPLY_TIMEOUT_S:.0f} s")
    try:
        message = conn.recv_bytes()
    except (EOFError, OSError) as e:
        raise WorkerDied(f"{who} (pid {proc.pid}) closed its connection during {what}") from e
    try:  # the message was read whole: a reply that fails to unpickle here leaves the stream in step
        ok, value = pickle.loads(message)
    except Exception as e:
        why = f"{type(e).__name__}: {e}"
        error = RuntimeError(f"{who} (pid {proc.pid}): its reply to {what} cannot be unpickled: {why}")
        error.__cause__ = e
        return False, error
    return bool(ok), value


# ---------------------------------------------------------------------- worker side
def worker_footprint(_sim: Any) -> dict[str, Any]:
    """This worker's peak resident memory (MB, ``ru_maxrss``) and the top-level packages it has
    imported (for :meth:`SubprocBackend.map_workers`: tests and benchmarks)."""
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB
    return {"peak_rss_mb": peak, "packages": sorted({m.split(".")[0] for m in sys.modules})}


if __name__ == "__main__":
    serve(Connection(int(sys.argv[1])))
