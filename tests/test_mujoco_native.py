"""The MuJoCo backend's C step and contact reads (``eadex/backends/_mj_native``) against its numpy
path: the same numbers bit for bit, MuJoCo's errors raised instead of ending the process, and
the numpy path whenever the C one is off or cannot be built."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from eadex.backends import _mj_native
from eadex.backends.mujoco_backend import MujocoBackend
from eadex.env import EaDexEnv, load_default_demo

pytestmark = pytest.mark.skipif(_mj_native.load() is None, reason="no C compiler: the backend runs its numpy path")

TASKS = [("allegro", "box"), ("inspire", "mixer"), ("xhand", "waffleiron")]


def _env(hand: str, obj: str, native: bool, n: int = 3) -> EaDexEnv:
    env = EaDexEnv(backend="mujoco", hand=hand, object=obj, demo=load_default_demo(hand, obj), num_envs=n, seed=0)
    assert isinstance(env.sim, MujocoBackend) and env.sim.native
    if not native:
        env.sim._native = None  # the numpy path on the same scene
    return env


@pytest.mark.parametrize(("hand", "obj"), TASKS)
def test_contacts_agree_bit_for_bit(hand: str, obj: str) -> None:
    """On the same MjData, the C contact report equals the numpy one exactly, all columns and the
    reward's two, over a noisy rollout with contacts."""
    env = _env(hand, obj, native=True)
    sim = env.sim
    assert isinstance(sim, MujocoBackend)
    nat = sim._native
    env.reset()
    g = torch.Generator().manual_seed(0)
    touching = 0
    for _ in range(60):
        env.step(torch.rand(3, env.action_dim, generator=g) * 2 - 1)
        for cols in (None, ("object/bottom", "object/top")):
            c = sim.contacts(cols)
            sim._native = None
            ref = sim.contacts(cols)
            sim._native = nat
            assert np.array_equal(c.force, ref.force) and np.array_equal(c.position, ref.position)
            touching += int(np.count_nonzero(np.abs(ref.force).sum(-1)))
    assert touching > 100  # the rollout touched: the comparison saw forces
    env.close()


@pytest.mark.parametrize("assist", [False, True])
def test_rollouts_agree_bit_for_bit(assist: bool) -> None:
    """Two envs of one seed, one on each path, give the same observations, rewards, terminations and
    divergence flags; with object assistance the C path steps one substep per call (first/last)."""
    a, b = _env("allegro", "box", native=True), _env("allegro", "box", native=False)
    if assist:
        a.set_assist_gains(1.0)
        b.set_assist_gains(1.0)
    assert torch.equal(a.reset_staggered(), b.reset_staggered())  # episodes end within the rollout
    g = torch.Generator().manual_seed(1)
    done = 0
    for _ in range(150):
        act = torch.rand(3, a.action_dim, generator=g) * 2 - 1
        ra, rb = a.step(act), b.step(act)
        for x, y in zip(ra[:4], rb[:4], strict=True):
            assert torch.equal(x, y)
        assert torch.equal(ra[4]["diverged"], rb[4]["diverged"])
        done += int((ra[2] | ra[3]).sum())
    assert done > 0  # resets happened on the way
    a.close()
    b.close()


def test_divergence_is_flagged_as_in_numpy() -> None:
    """A state above the velocity limit diverges on both paths, the same envs."""
    sims = [_env("allegro", "box", native=k).sim for k in (True, False)]
    flags = []
    for sim in sims:
        st = sim.get_state()
        st.object_linvel[1] = [5e3, 0.0, 0.0]
        sim.set_state(st)
        flags.append(sim.step())
    assert flags[0].tolist() == flags[1].tolist() == [False, True, False]


def test_a_mujoco_error_is_raised_and_the_process_lives_on() -> None:
    """mju_error inside the C step (here an invalid integrator) raises mujoco.FatalError naming the
    env; with the model mended and the state written again, the env steps on."""
    env = _env("allegro", "box", native=True, n=2)
    sim = env.sim
    assert isinstance(sim, MujocoBackend)
    good = int(sim.model.opt.integrator)
    sim.model.opt.integrator = 9
    with pytest.raises(mujoco.FatalError, match=r"env 0: mj_step: invalid integrator"):
        sim.step()
    sim.model.opt.integrator = good
    sim.set_state(sim.get_state())
    assert not sim.step().any()
    env.close()


def test_off_by_env_var_and_on_a_failed_build(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """EADEX_MJ_NATIVE=0 gives the numpy path; a build that fails warns once, naming the command,
    and gives the numpy path too; a good build is cached and reused."""
    _mj_native.reset()
    try:
        monkeypatch.setenv("EADEX_MJ_NATIVE", "0")
        assert _mj_native.load() is None
        _mj_native.reset()
        monkeypatch.delenv("EADEX_MJ_NATIVE")
        monkeypatch.setenv("EADEX_CACHE", str(tmp_path / "cache"))
        monkeypatch.setenv("CC", "false")
        with pytest.warns(RuntimeWarning, match=r"native reads unavailable, using numpy .*false"):
            assert _mj_native.load() is None
        assert _mj_native.describe().startswith("numpy (") and "false" in _mj_native.describe()
        monkeypatch.delenv("CC")
        path = _mj_native.build(tmp_path / "lib")
        stamp = path.stat().st_mtime_ns
        assert _mj_native.build(tmp_path / "lib") == path and path.stat().st_mtime_ns == stamp
        assert [p.name for p in (tmp_path / "lib").iterdir()] == [path.name]  # no temp file left
    finally:
        _mj_native.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _mj_native.load() is not None
    assert _mj_native.describe().endswith(".so")


def test_info_says_which_path_runs(capsys: pytest.CaptureFixture[str]) -> None:
    """``eadex info`` names the loaded C library (or why the numpy path runs)."""
    from eadex.cli import main

    assert main(["info", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mujoco_native"] == str(_mj_native.load().path)  # type: ignore[union-attr]
