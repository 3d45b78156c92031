"""SubprocBackend: envs split over worker processes behave exactly like one process.

The identity test drives every protocol method (targets, steps, a state write and assistance
across both workers, link poses, contacts, the divergence mask) on the split backend and on the
in-process backend side by side and asserts bit-equal results: each env is the same independent
simulation, so the in-process backend's contract suite carries over; PyBullet both with workers
forked from a template process (its default) and with fresh ones. The other tests cover what
only the split adds: errors re-raised with the caller's shapes and the workers kept in step, a
dead worker, close, ``make``'s choice of workers, and what forking buys and when it is refused.
"""

from __future__ import annotations

import os
import pickle
import signal
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
from backend_helpers import require_backend, scene

from eadex.backends import ENVS_PER_WORKER, _fork_template, auto_workers, backend_class, make
from eadex.backends.base import AssistGains, SimBackend
from eadex.backends.subproc import SubprocBackend, worker_footprint
from eadex.hands._fields import HandSpecError
from eadex.urdf_model import Defect, URDFError


def _same_run(a: SimBackend, b: SimBackend, steps: int = 24) -> None:
    rng = np.random.default_rng(7)
    lim = a.actuated_limits
    n = a.num_envs
    gains = AssistGains.zeros(n)
    gains.kp[1:3], gains.kv[1:3], gains.limit[1:3] = 200.0, 5.0, 50.0  # env 1 in worker 0, env 2 in worker 1
    for k in range(steps):
        targets = rng.uniform(lim[:, 0], lim[:, 1], size=(n, len(lim)))
        for sim in (a, b):
            sim.set_joint_targets(targets)
        if k == 8:  # a state write and assistance spanning both workers, rows out of env order
            ids = np.array([4, 0, 2])
            state = a.get_state().select(np.array([1, 3, 4]))
            s0 = a.get_state()
            for sim in (a, b):
                sim.set_state(state, ids)
                sim.set_object_assist_target(
                    s0.object_pos[:3] + 0.01, s0.object_quat[:3], s0.object_angle[:3] + 0.2, [1, 2, 3]
                )
                sim.set_object_assist_gains(gains)
        np.testing.assert_array_equal(a.step(), b.step())
    sa, sb = a.get_state(), b.get_state()
    for field in vars(sa):
        np.testing.assert_array_equal(getattr(sa, field), getattr(sb, field), err_msg=field)
    names = ["object/top", a.hand_link_names[5]]
    for x, y in zip(a.link_poses(names), b.link_poses(names)):
        np.testing.assert_array_equal(x, y)
    ca, cb = a.contacts(), b.contacts()
    assert ca.bodies == cb.bodies and ca.targets == cb.targets
    assert np.abs(ca.force).sum() > 0  # the run made contact: the comparison below means something
    np.testing.assert_array_equal(ca.force, cb.force)
    np.testing.assert_array_equal(ca.position, cb.position)


linux_only = pytest.mark.skipif(not _fork_template.usable(), reason="workers are forked on Linux only")


@pytest.mark.parametrize(
    ("name", "fork"), [pytest.param("pybullet", True, marks=linux_only), ("pybullet", False), ("sapien", None)]
)
def test_split_envs_are_bit_identical_to_one_process(name: str, fork: bool | None) -> None:
    require_backend(name)
    spec = scene()
    one = backend_class(name)(spec, 5)
    split = SubprocBackend(backend_class(name), spec, 5, workers=2, fork=fork)  # 2 + 3 envs (two templates)
    try:
        assert split.workers == 2 and split.num_envs == 5
        assert (split.template_pid is not None) == bool(fork)
        assert split.hand_joint_names == one.hand_joint_names
        np.testing.assert_array_equal(split.actuated_limits, one.actuated_limits)
        _same_run(one, split)
    finally:
        one.close()
        split.close()


def test_errors_name_the_callers_shapes_and_keep_workers_in_step() -> None:
    require_backend("pybullet")
    b = SubprocBackend(backend_class("pybullet"), scene(), 3, workers=2)
    try:
        with pytest.raises(ValueError, match=r"targets: expected shape \(3, 44\), got \(2, 44\)"):
            b.set_joint_targets(np.zeros((2, 44)))
        with pytest.raises(KeyError, match="unknown link 'nope'"):  # raised in both workers, re-raised here
            b.link_poses(["nope"])
        before = b.get_state()
        bad = b.get_state()
        bad.hand_qpos += 0.05  # a write that would show in every env
        bad.object_quat[1] *= 1.0 + 1e-4  # off-unit by PyBullet's tolerance only; worker 0 holds env 1
        with pytest.raises(ValueError, match="object_quat"):
            b.set_state(bad)
        after = b.get_state()  # refused before any worker wrote: no env of either worker changed
        for field in vars(before):
            np.testing.assert_array_equal(getattr(after, field), getattr(before, field), err_msg=field)
        with pytest.raises(IndexError):
            b.set_joint_targets(np.zeros((1, 44)), [3])
        assert b.step().shape == (3,)  # every reply was read: the next calls line up
        assert b.get_state().hand_qpos.shape == (3, len(b.hand_joint_names))
    finally:
        b.close()


class _TwoArgError(ValueError):
    """Pickles but fails to unpickle: its ``__init__`` takes two arguments and it has no ``__reduce__``."""

    def __init__(self, field_: str, problem: str) -> None:
        super().__init__(f"{field_}: {problem}")


class _LoadsInWorkersOnly:
    """A reply that unpickles in a worker but fails to in the owner (process ``owner``)."""

    def __init__(self, owner: int) -> None:
        self.owner = owner

    def __reduce__(self) -> tuple[Any, ...]:
        return _load_in_workers_only, (self.owner,)


def _load_in_workers_only(owner: int) -> _LoadsInWorkersOnly:
    if os.getpid() == owner:
        raise ValueError("this reply cannot be unpickled in the owner")
    return _LoadsInWorkersOnly(owner)


def _fail_in_worker_0(sim: SimBackend, how: str, owner: int) -> Any:
    """Worker 0 (1 of 3 envs) fails as ``how`` says; worker 1 replies."""
    if sim.num_envs == 1:
        if how == "spec error":
            raise HandSpecError("spec.yaml", "gains.fingers.kp", "expected a number > 0")
        if how == "unpicklable error":
            raise _TwoArgError("gains.fingers.kp", "expected a number > 0")
        return _LoadsInWorkersOnly(owner)
    return f"reply of the failed call, worker pid {os.getpid()}"


def _pid(_sim: SimBackend) -> int:
    return os.getpid()


@pytest.mark.parametrize(
    ("how", "error", "match"),
    [
        ("spec error", HandSpecError, r"^spec\.yaml: gains\.fingers\.kp: expected a number > 0$"),  # its own type
        ("unpicklable error", RuntimeError, r"^_TwoArgError: gains\.fingers\.kp: expected a number > 0$"),  # its text
        ("unpicklable reply", RuntimeError, r"worker 0 .*cannot be unpickled: ValueError: this reply cannot be"),
    ],
)
def test_a_reply_that_fails_to_unpickle_keeps_workers_in_step(how: str, error: type, match: str) -> None:
    """Worker 0's reply cannot be unpickled in the owner as it stands: it is raised as an error, and
    worker 1's reply to the same call is read, so the next calls read their own replies."""
    require_backend("pybullet")
    b = SubprocBackend(backend_class("pybullet"), scene(), 3, workers=2)
    try:
        with pytest.raises(error, match=match):
            b.map_workers(_fail_in_worker_0, how, os.getpid())
        assert b.map_workers(_pid) == list(b.worker_pids)
        assert b.get_state().hand_qpos.shape == (3, len(b.hand_joint_names))
    finally:
        b.close()


def test_arguments_that_do_not_pickle_for_one_worker_leave_no_reply_unread() -> None:
    require_backend("pybullet")
    b = SubprocBackend(backend_class("pybullet"), scene(), 3, workers=2)
    try:
        with pytest.raises(Exception, match="pickle"):  # worker 0 was sent its call, worker 1 nothing
            b._call("__map__", {0: (worker_footprint,), 1: (lambda sim: 0,)})
        assert b.map_workers(_pid) == list(b.worker_pids)
    finally:
        b.close()


@contextmanager
def _split_and_twin(num_envs: int) -> Iterator[tuple[SubprocBackend, SimBackend]]:
    """PyBullet over 2 worker processes, and the same scene in this process; both closed after."""
    require_backend("pybullet")
    b = SubprocBackend(backend_class("pybullet"), scene(), num_envs, workers=2)
    ref = backend_class("pybullet")(scene(), num_envs)
    try:
        yield b, ref
    finally:
        b.close()
        ref.close()


def _assert_same_state(got: Any, want: Any) -> None:
    for field in vars(want):
        np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)


@pytest.mark.parametrize("where", ["step", "get_state"])
def test_a_call_interrupted_while_waiting_leaves_the_next_calls_in_step(
    where: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ctrl-C while the owner waits for the replies (a KeyboardInterrupt in the wait): the call's
    replies stay unread. The next calls read and drop them first, and get their own: here a
    state that equals an uninterrupted twin's after the same steps (the interrupted step ran)."""
    import eadex.backends.subproc as sp

    with _split_and_twin(3) as (b, ref):
        targets = np.tile(b.actuated_limits[:, 1], (3, 1))
        for sim in (b, ref):
            sim.set_joint_targets(targets)
        wait = sp._await

        def interrupted(*args: Any) -> Any:
            monkeypatch.setattr(sp, "_await", wait)  # once
            raise KeyboardInterrupt

        monkeypatch.setattr(sp, "_await", interrupted)
        with pytest.raises(KeyboardInterrupt):
            b.step() if where == "step" else b.get_state()
        if where == "step":
            ref.step()
        for _ in range(2):
            np.testing.assert_array_equal(b.step(), ref.step())
        _assert_same_state(b.get_state(), ref.get_state())


def test_a_step_interrupted_between_two_workers_sends_keeps_their_targets() -> None:
    """Ctrl-C after the step carrying new PD targets reached worker 0 and before worker 1: worker 1
    gets them with the next call. Its envs then match a twin that got the targets and took the
    same steps (worker 1 did not take the interrupted one)."""
    with _split_and_twin(4) as (b, ref):
        targets = np.tile(b.actuated_limits[:, 1], (4, 1))
        for sim in (b, ref):
            sim.set_joint_targets(targets)
        send = b._send

        def interrupted(w: int, method: str, args: tuple[Any, ...]) -> None:
            if w == 1:
                b._send = send  # type: ignore[method-assign]
                raise KeyboardInterrupt
            send(w, method, args)

        b._send = interrupted  # type: ignore[method-assign]
        with pytest.raises(KeyboardInterrupt):
            b.step()
        for _ in range(3):
            b.step()
            ref.step()
        _assert_same_state(b.get_state().select(np.array([2, 3])), ref.get_state().select(np.array([2, 3])))


def test_targets_reach_the_envs_named_when_set_though_the_caller_reuses_its_arrays() -> None:
    """The targets wait for the next call; the caller's env_ids and targets changed in between
    change nothing (an in-process backend applies them at once)."""
    with _split_and_twin(4) as (b, ref):
        for sim in (b, ref):
            ids, targets = np.array([0, 3]), np.tile(sim.actuated_limits[:, 1], (2, 1))
            sim.set_joint_targets(targets, ids)
            ids[:], targets[:] = [1, 2], 0.0
            for _ in range(3):
                sim.step()
        np.testing.assert_array_equal(b.get_state().hand_qpos, ref.get_state().hand_qpos)


def test_spec_and_urdf_errors_survive_pickle() -> None:
    """They are raised in workers and re-raised in the owner with their type, message and fields."""
    spec_error = HandSpecError("./hands/x//spec.yaml", "gains.fingers.kp", "expected a number > 0")
    urdf_error = URDFError("hand.urdf", [Defect("link 'palm'", "no inertial"), Defect("robot", "no root")])
    for e in (spec_error, urdf_error):
        back = pickle.loads(pickle.dumps(e))
        assert type(back) is type(e) and str(back) == str(e) and back.args == e.args
        assert vars(back) == vars(e)
    assert str(spec_error).startswith("./hands/x//spec.yaml: ")  # the path as given, though ``path`` is a Path


def test_worker_that_dies_in_step_is_restarted_with_its_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    require_backend("pybullet")
    import eadex.backends.subproc as subproc

    spec = scene()
    one = backend_class("pybullet")(spec, 3)
    split = SubprocBackend(backend_class("pybullet"), spec, 3, workers=2)  # worker 0: env 0; worker 1: envs 1, 2
    try:
        rng = np.random.default_rng(1)
        lim = one.actuated_limits
        targets = rng.uniform(lim[:, 0], lim[:, 1], size=(3, len(lim)))
        s0 = one.get_state()
        gains = AssistGains.zeros(1)
        gains.kp[:], gains.kv[:], gains.limit[:] = 300.0, 5.0, 50.0
        for sim in (one, split):
            sim.set_joint_targets(targets)
            sim.set_object_assist_target(s0.object_pos[2:] + 0.02, s0.object_quat[2:], s0.object_angle[2:] + 0.3, [2])
            sim.set_object_assist_gains(gains, [2])
            for _ in range(3):
                sim.step()
        os.kill(split.worker_pids[1], signal.SIGKILL)
        split._procs[1].wait()
        with pytest.warns(RuntimeWarning, match=r"worker 1 .* restarted it .* envs 1\.\.2 report diverged"):
            bad = split.step()
        one.step()
        assert bad.tolist() == [False, True, True] and split.restarts == 1
        np.testing.assert_array_equal(split.get_state().hand_qpos[0], one.get_state().hand_qpos[0])  # env 0 untouched
        # the caller resets the diverged envs; the new worker kept their targets and assistance
        reset = one.get_state().select(np.array([1, 2]))
        for sim in (one, split):
            sim.set_state(reset, [1, 2])
            for _ in range(4):
                sim.step()
        sa, sb = one.get_state(), split.get_state()
        for field in vars(sa):
            np.testing.assert_array_equal(getattr(sa, field), getattr(sb, field), err_msg=field)
        monkeypatch.setattr(subproc, "MAX_RESTARTS", 1)
        os.kill(split.worker_pids[0], signal.SIGKILL)
        with pytest.raises(RuntimeError, match="giving up"):
            split.step()
        with pytest.raises(RuntimeError, match="closed"):
            split.get_state()
    finally:
        one.close()
        split.close()


def test_dead_worker_outside_step_raises_and_ends_the_others() -> None:
    require_backend("pybullet")
    b = SubprocBackend(backend_class("pybullet"), scene(), 2, workers=2)
    os.kill(b.worker_pids[0], signal.SIGKILL)
    b._procs[0].wait()
    with pytest.raises(RuntimeError, match=r"worker 0 .* (died|closed|gone)"):
        b.get_state()
    with pytest.raises(RuntimeError, match="closed"):
        b.get_state()
    assert all(p.poll() is not None for p in b._procs)  # the surviving worker was ended too
    b.close()  # a no-op after the failure


@pytest.mark.parametrize("fork", [pytest.param(True, marks=linux_only), False])
def test_close_ends_the_workers(fork: bool) -> None:
    require_backend("pybullet")
    b = SubprocBackend(backend_class("pybullet"), scene(), 2, workers=2, fork=fork)
    template = b._template
    b.close()
    if fork:  # forked workers are the template's children: it reaps them, then ends itself
        assert template is not None and template.returncode == 0
        assert all(p.poll() is not None for p in b._procs)
    else:
        assert [p.returncode for p in b._procs] == [0, 0]
    with pytest.raises(RuntimeError, match="closed"):
        b.step()


def test_make_splits_only_gil_bound_backends() -> None:
    require_backend("pybullet")
    cores = len(os.sched_getaffinity(0))
    assert auto_workers("mujoco", 64) == 1  # mj_step releases the GIL: threads
    assert auto_workers("pybullet", ENVS_PER_WORKER - 1) == 1
    split = max(1, min(cores, 64 // ENVS_PER_WORKER))
    forked = _fork_template.usable() and split > 1  # then one forked worker per ENVS_PER_WORKER envs
    assert auto_workers("pybullet", 64) == (64 // ENVS_PER_WORKER if forked else split)
    assert auto_workers("sapien", 64) == split  # PhysX has threads of its own: fresh workers
    b = make("pybullet", scene(), 2, workers=1)
    try:
        assert type(b).__name__ == "PybulletBackend"
    finally:
        b.close()
    with pytest.raises(ValueError, match="workers"):
        SubprocBackend(backend_class("pybullet"), scene(), 2, workers=0)


def test_env_on_split_backend_gives_the_same_rollout() -> None:
    """Through the whole env layer (rewards, observations, resets): a split backend changes no number."""
    require_backend("pybullet")
    import torch

    from eadex.train_config import TrainConfig

    with pytest.raises(ValueError, match="sim_workers"):
        TrainConfig(sim_workers=-1)
    envs = [TrainConfig(backend="pybullet", num_envs=3, sim_workers=w).make_env() for w in (1, 2)]
    try:
        assert isinstance(envs[1].sim, SubprocBackend) and not isinstance(envs[0].sim, SubprocBackend)
        obs = [e.reset() for e in envs]
        torch.testing.assert_close(obs[0], obs[1], rtol=0, atol=0)
        g = torch.Generator().manual_seed(3)
        for _ in range(6):
            a = torch.rand(3, envs[0].action_dim, generator=g) * 2 - 1
            (o0, r0, *_), (o1, r1, *_) = envs[0].step(a), envs[1].step(a)
            torch.testing.assert_close(o0, o1, rtol=0, atol=0)
            torch.testing.assert_close(r0, r1, rtol=0, atol=0)
    finally:
        for e in envs:
            e.close()


def test_auto_split_keeps_sapien_link_poses_on_one_path() -> None:
    """Every auto worker holds >= ENVS_PER_WORKER envs, so SAPIEN's link poses take the same path
    (batched FK from FK_MIN_ENVS envs on) in a worker as in one process: the same numbers."""
    require_backend("sapien")
    from eadex.backends.sapien_backend import FK_MIN_ENVS

    assert ENVS_PER_WORKER >= FK_MIN_ENVS


def test_pybullet_workers_need_no_urdf_parser_or_scipy() -> None:
    """The owner validates the scene's URDFs, so a PyBullet worker imports neither yourdfpy and
    trimesh nor scipy (nor torch): ~55 MB less resident per worker on this project's machine."""
    require_backend("pybullet")
    b = SubprocBackend(backend_class("pybullet"), scene(), 2, workers=2)
    try:
        for f in b.map_workers(worker_footprint):
            assert not {"yourdfpy", "trimesh", "scipy", "torch"} & set(f["packages"]), f["packages"]
    finally:
        b.close()


def _pss_mb(pids: list[int]) -> float:
    """Summed proportional set size (shared pages divided among the processes that map them), MB."""
    total = 0.0
    for pid in pids:
        with open(f"/proc/{pid}/smaps_rollup") as f:
            total += next(int(line.split()[1]) for line in f if line.startswith("Pss:")) / 1024
    return total


@linux_only
def test_forked_workers_keep_one_copy_of_what_they_never_write() -> None:
    """Four single-env workers: forked from a template they hold together well under the memory of
    four fresh ones (measured ~0.3 of it on this project's machine), after stepping with contacts."""
    require_backend("pybullet")
    use = {}
    for fork in (True, False):
        b = SubprocBackend(backend_class("pybullet"), scene(), 4, workers=4, fork=fork)
        try:
            lim = b.actuated_limits
            for _ in range(10):
                b.set_joint_targets(np.tile(lim.mean(axis=1), (4, 1)))
                b.step()
            b.contacts()
            use[fork] = _pss_mb(list(b.process_pids))
        finally:
            b.close()
    assert use[True] < 0.6 * use[False], use


@linux_only
@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="OpenBLAS starts no second thread on one CPU")
def test_a_template_that_would_fork_threads_starts_fresh_workers(monkeypatch: pytest.MonkeyPatch) -> None:
    """With OpenBLAS allowed two threads the template process has a thread besides its own, so it
    refuses to fork (a forked child could inherit a held lock): fresh workers, with a warning."""
    require_backend("pybullet")
    monkeypatch.setattr(_fork_template, "SINGLE_THREADED", {"OPENBLAS_NUM_THREADS": "2"})
    with pytest.warns(RuntimeWarning, match="threads; forking it could copy a held lock"):
        b = SubprocBackend(backend_class("pybullet"), scene(), 2, workers=2, fork=True)
    try:
        assert b.template_pid is None and b.workers == 2
        b.step()
    finally:
        b.close()


@linux_only
def test_a_build_error_in_the_template_is_raised_with_its_type() -> None:
    require_backend("pybullet")
    with pytest.raises(TypeError, match="bogus"):
        SubprocBackend(backend_class("pybullet"), scene(), 2, workers=2, fork=True, bogus=1)


def test_a_control_step_is_one_message_per_worker_with_the_values_of_calls() -> None:
    """PD targets go with the next call, so with the step after them, and the reads made after a
    step are asked for with the next step (one message per worker per control step); the reads
    are answered from those replies with the values a call gives (bit-identical to one process),
    anew after the caller changed a returned array, and by a call again once ``set_state``
    changed the state; targets set before another call reach the workers before it."""
    require_backend("pybullet")
    spec = scene()
    one = backend_class("pybullet")(spec, 4)
    split = SubprocBackend(backend_class("pybullet"), spec, 4, workers=2)
    sent: list[str] = []
    send = split._send

    def counting_send(w: int, method: str, args: tuple[Any, ...]) -> None:
        sent.append(method)
        send(w, method, args)

    split._send = counting_send  # type: ignore[method-assign]
    names = ("object/top", split.hand_link_names[5])
    rng = np.random.default_rng(5)
    lim = one.actuated_limits

    def reads(sim: SimBackend) -> list[np.ndarray]:
        c = sim.contacts(("object/bottom", "object/top"))
        return [*sim.link_poses(names), c.force, c.position, *vars(sim.get_state()).values()]

    def set_targets(ids: np.ndarray | None = None) -> None:
        targets = rng.uniform(lim[:, 0], lim[:, 1], size=(4 if ids is None else len(ids), len(lim)))
        for sim in (one, split):
            sim.set_joint_targets(targets, ids)
        targets[:] = np.nan  # the caller's array, changed after the call: what was set stays

    try:
        for k in range(6):
            sent.clear()
            set_targets()
            if k == 3:  # two sets before a step, the second for some envs only: both apply, in order
                set_targets(np.array([2, 0]))
            np.testing.assert_array_equal(one.step(), split.step())
            got, want = reads(split), reads(one)
            for x, y in zip(got, want, strict=True):
                np.testing.assert_array_equal(x, y)
            # the first step has nothing to read ahead; from the second on the reads cost no message
            expected = ["__step_then__"] * 2
            if k == 0:
                expected += [m for m in ("contacts", "link_poses", "get_state") for _ in range(2)]
            if k == 3:
                expected = ["set_joint_targets"] * 2 + expected
            assert sent == expected, k
        got[0][:] = np.nan  # a caller's change to a returned array reaches no later read
        np.testing.assert_array_equal(split.link_poses(names)[0], one.link_poses(names)[0])
        state = one.get_state().select(np.array([0, 1]))
        state.object_pos[:, 2] += 0.01
        sent.clear()
        set_targets(np.array([1]))
        for sim in (one, split):
            sim.set_state(state, np.array([3, 2]))
        assert sent == ["set_joint_targets", "set_state"]  # env 1 and envs 2, 3 are worker 0's and 1's
        sent.clear()
        np.testing.assert_array_equal(split.get_state().object_pos, one.get_state().object_pos)
        assert sent == ["get_state"] * 2  # a call: what was read ahead is of the state before the write
        np.testing.assert_array_equal(one.step(), split.step())
        for x, y in zip(reads(split), reads(one), strict=True):
            np.testing.assert_array_equal(x, y)
        split.coalesce = False  # targets sent when set, nothing read ahead: one message per call
        reads(split)
        sent.clear()
        set_targets()
        assert sent == ["set_joint_targets"] * 2
        np.testing.assert_array_equal(one.step(), split.step())
        assert sent == ["set_joint_targets"] * 2 + ["step"] * 2
        for x, y in zip(reads(split), reads(one), strict=True):
            np.testing.assert_array_equal(x, y)
    finally:
        one.close()
        split.close()
