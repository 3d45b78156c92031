"""Raw engine steppers: the bare engine call on a backend's own objects, with the backend's substeps,
for the ``raw`` baselines of ``throughput.py``, ``env_overhead.py`` and ``train_speed.py``.

MuJoCo: ``mj_step`` on copies of the backend's MjData (serial, and chunked over a thread pool
like the backend); PyBullet: ``stepSimulation`` per client; SAPIEN: ``scene.step()`` per scene;
MuJoCo Warp: ``mujoco_warp.step`` on all worlds (a CUDA graph on a GPU). A backend split over
worker processes (``eadex.backends.subproc.SubprocBackend``): each worker steps its own
backend's objects serially, one worker after another (the serial engine time of all envs, as in
one process); the functions the workers run are this module's, imported there by name.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from eadex.cores import usable_cores


def raw_steppers(sim: Any, substeps: int, threaded: bool = True) -> dict[str, Callable[[], None]]:
    """Raw engine step closures for the backend object ``sim`` (empty when its internals are unknown);
    MuJoCo's steps copies of its current MjData, ``threaded`` adds the thread-pool variant."""
    name = type(sim).__name__
    out: dict[str, Callable[[], None]] = {}
    if name == "SubprocBackend":  # each worker steps its own clients serially, one worker after another
        inner = sim.map_workers(worker_raw_engine, substeps)[0]
        if inner is None:
            return out

        def workers_in_turn() -> None:
            sim.map_workers(worker_raw_step, substeps, sequential=True)

        out["raw"] = workers_in_turn
        out["_engine"] = f"{inner}, in each of {sim.workers} worker processes in turn"  # type: ignore[assignment]
        return out
    if name == "MujocoBackend":
        import mujoco

        model = sim.model
        datas = [copy.deepcopy(sim.mj_data(i)) for i in range(sim.num_envs)]

        def serial() -> None:
            for d in datas:
                for _ in range(substeps):
                    mujoco.mj_step(model, d)

        out["raw"] = serial
        nthreads = max(1, min(usable_cores(), len(datas)))
        if nthreads > 1 and threaded:
            pool = ThreadPoolExecutor(nthreads)
            bounds = [len(datas) * i // nthreads for i in range(nthreads + 1)]
            chunks = [datas[bounds[i] : bounds[i + 1]] for i in range(nthreads)]

            def chunk(ds: list[Any]) -> None:
                for d in ds:
                    for _ in range(substeps):
                        mujoco.mj_step(model, d)

            def threaded() -> None:
                list(pool.map(chunk, chunks))

            out["raw_threaded"] = threaded
        out["_engine"] = f"mj_step x{substeps} (serial / {nthreads} threads)"  # type: ignore[assignment]
    elif name == "PybulletBackend":
        import pybullet as p

        clients = list(sim.client_ids)

        def pb() -> None:
            for c in clients:
                for _ in range(substeps):
                    p.stepSimulation(physicsClientId=c)

        out["raw"] = pb
        out["_engine"] = f"stepSimulation x{substeps} per client"  # type: ignore[assignment]
    elif name == "MujocoWarpBackend":
        import mujoco_warp as mjw
        import warp as wp

        m, d, dev = sim.warp_model, sim.warp_data, sim.wp_device

        def warp_steps() -> None:
            for _ in range(substeps):
                mjw.step(m, d)

        graph: list[Any] = []
        if dev.is_cuda:  # like the backend: modules loaded by one eager call, then a captured graph
            with wp.ScopedDevice(dev):
                warp_steps()
                with wp.ScopedCapture(device=dev) as cap:
                    warp_steps()
            graph.append(cap.graph)

        def mjwarp() -> None:
            with wp.ScopedDevice(dev):
                if graph:
                    wp.capture_launch(graph[0])
                else:
                    warp_steps()
            wp.synchronize_device(dev)

        out["raw"] = mjwarp
        how = "CUDA graph" if graph else "eager"
        out["_engine"] = f"mujoco_warp.step x{substeps}, all worlds ({dev}, {how})"  # type: ignore[assignment]
    elif name == "SapienBackend":
        scenes = list(sim.scenes)

        def sp() -> None:
            for s in scenes:
                for _ in range(substeps):
                    s.step()

        out["raw"] = sp
        out["_engine"] = f"scene.step() x{substeps} per scene"  # type: ignore[assignment]
    return out


def steps_own_objects(sim: Any) -> bool:
    """Whether :func:`raw_steppers` steps ``sim``'s own clients / scenes / worlds (PyBullet, SAPIEN,
    MuJoCo Warp, and a backend split over workers), so a caller must save and restore its state
    around raw timing; MuJoCo's raw steps copies of its MjData."""
    return type(sim).__name__ != "MujocoBackend"


def worker_raw_step(inner: Any, substeps: int) -> None:
    """One raw control step of a worker process's own backend ``inner`` (run there by
    ``SubprocBackend.map_workers``): :func:`raw_steppers`' serial loop."""
    raw_steppers(inner, substeps, threaded=False)["raw"]()


def worker_raw_engine(inner: Any, substeps: int) -> str | None:
    """What :func:`worker_raw_step` steps for a worker's backend ``inner`` (None: nothing known)."""
    return raw_steppers(inner, substeps, threaded=False).get("_engine")  # type: ignore[return-value]
