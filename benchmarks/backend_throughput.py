"""Backend throughput: env control steps per second at several batch sizes, next to raw MuJoCo.

For each backend and ``num_envs`` it times ``backend.step()`` holding the initial pose. On the
MuJoCo backend's own model it also times, in the same run, (a) raw ``mj_step`` over the envs'
MjData in one thread, (b) ``mujoco.rollout`` with 2 threads carrying the state as arrays (the
alternative stepping design). Ratios are backend / raw serial.

    python benchmarks/backend_throughput.py [--envs 1 16 64] [--backends mujoco pybullet sapien]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from eadex.backends import backend_class
from eadex.scene import SceneSpec, make_scene


def _hold(b: object) -> np.ndarray:
    """(N, A) targets holding the current pose of backend ``b``."""
    s = b.get_state()  # type: ignore[attr-defined]
    idx = [b.hand_joint_names.index(n) for n in b.actuated_joint_names]  # type: ignore[attr-defined]
    return s.hand_qpos[:, idx]


def best_of(repeat: int, fn: Callable[..., float], *args: Any) -> float:
    """The best of ``repeat`` runs of a rate measurement (a shared machine only ever slows it)."""
    return max(fn(*args) for _ in range(repeat))


def time_backend(name: str, spec: SceneSpec, num_envs: int, steps: int, repeat: int) -> tuple[float, object]:
    """Control steps/s (envs × steps / s) of backend ``name``; returns it and the backend (open)."""
    b = backend_class(name)(spec, num_envs)
    b.set_joint_targets(_hold(b))
    for _ in range(5):
        b.step()

    def once() -> float:
        t0 = time.perf_counter()
        for _ in range(steps):
            b.step()
        return num_envs * steps / (time.perf_counter() - t0)

    return best_of(repeat, once), b


def time_raw_mujoco(model: mujoco.MjModel, datas: list[mujoco.MjData], substeps: int, steps: int) -> float:
    """Control steps/s of a plain serial ``mj_step`` loop over ``datas``."""
    t0 = time.perf_counter()
    for _ in range(steps):
        for d in datas:
            for _ in range(substeps):
                mujoco.mj_step(model, d)
    return len(datas) * steps / (time.perf_counter() - t0)


def time_rollout(model: mujoco.MjModel, datas: list[mujoco.MjData], substeps: int, steps: int) -> float:
    """Control steps/s of ``mujoco.rollout`` (2 threads), state carried in arrays between calls."""
    from mujoco import rollout

    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    n = len(datas)
    size = mujoco.mj_stateSize(model, spec)
    state = np.zeros((n, size))
    for i, d in enumerate(datas):
        mujoco.mj_getState(model, d, state[i], spec)
    ctrl = np.stack([d.ctrl for d in datas])[:, None, :].repeat(substeps, axis=1)
    nthread = min(2, os.cpu_count() or 1)
    thread_data = [mujoco.MjData(model) for _ in range(nthread)]
    with rollout.Rollout(nthread=nthread) as r:
        r.rollout(model, thread_data, state, ctrl)
        t0 = time.perf_counter()
        for _ in range(steps):
            out, _ = r.rollout(model, thread_data, state, ctrl)
            state = out[:, -1]
        return n * steps / (time.perf_counter() - t0)


def main() -> None:
    """Parse arguments, run, print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hand", default="allegro")
    ap.add_argument("--object", default="box")
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 16, 64])
    ap.add_argument("--steps", type=int, default=200, help="control steps timed per configuration")
    ap.add_argument("--backends", nargs="+", default=["mujoco"])
    ap.add_argument("--repeat", type=int, default=3, help="best of this many timings")
    args = ap.parse_args()
    spec = make_scene(args.hand, args.object)
    print(f"scene {args.hand}+{args.object}, dt={spec.timestep:.5f}, substeps={spec.substeps}, cores={os.cpu_count()}")
    print("env control steps per second (ratio = backend / raw serial mj_step)")
    header = f"{'envs':>5} {'raw mj_step':>12} {'rollout(2t)':>12}"
    header += "".join(f" {n:>10} {'ratio':>6}" for n in args.backends)
    print(header)
    for n in args.envs:
        steps = max(20, args.steps // max(1, n // 4))
        row: dict[str, float] = {}
        raw = roll = float("nan")
        for name in args.backends:
            try:
                sps, b = time_backend(name, spec, n, steps, args.repeat)
            except Exception as e:  # a backend that does not import or build on this machine
                print(f"  {name}: unavailable ({type(e).__name__}: {e})")
                continue
            row[name] = sps
            if name == "mujoco":
                model = b.model  # type: ignore[attr-defined]
                datas = [mujoco.MjData(model) for _ in range(n)]
                for d, src in zip(datas, b._datas):  # type: ignore[attr-defined]
                    d.qpos[:], d.ctrl[:] = src.qpos, src.ctrl
                    mujoco.mj_forward(model, d)
                raw = best_of(args.repeat, time_raw_mujoco, model, datas, spec.substeps, steps)
                roll = best_of(args.repeat, time_rollout, model, datas, spec.substeps, steps)
            b.close()  # type: ignore[attr-defined]
        line = f"{n:>5} {raw:>12.0f} {roll:>12.0f}"
        for name in args.backends:
            v = row.get(name, float("nan"))
            line += f" {v:>10.0f} {v / raw:>6.2f}"
        print(line)


if __name__ == "__main__":
    main()
