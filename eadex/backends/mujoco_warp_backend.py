"""MuJoCo Warp implementation of :class:`~eadex.backends.base.SimBackend`: one model, ``num_envs``
worlds stepped together by ``mujoco_warp`` on a Warp device (a CUDA GPU, or Warp's CPU device).

Model. The scene is compiled by the MuJoCo backend's own MjSpec builder
(:func:`eadex.backends._mjcf_build.build_scene`: position actuators, mimic joint equalities,
gravity compensation, every coacd piece its own convex mesh geom, discrete integrator, stiff
limits) and then handed to ``mujoco_warp.put_model``; only these options are changed on this
backend's copy of the compiled model, so the physics is MuJoCo's own:

* ``mjDSBL_AUTORESET`` is cleared: ``put_model`` refuses it (MuJoCo Warp never auto-resets a
  world, which is what the flag asks of native MuJoCo), so a diverged world keeps its garbage
  until ``set_state`` as the protocol says.
* ``opt.iterations`` = :data:`SOLVER_ITERATIONS` (native: 100). The cap serves both the Newton
  constraint solver and the discrete integrator's PCG solve of the effective metric. On a GPU
  both loops stop at convergence (CUDA graph conditionals), but on Warp's CPU device
  ``mujoco_warp`` runs every PCG iteration, which made 100 iterations 2-3x slower per step.
  Measured on these scenes: native MuJoCo's Newton solver needs at most 12 iterations (all 9
  hand × object tasks, demo replay and random actions), and the PCG solve gives bit-identical
  accelerations with 5 or 100 iterations; :attr:`MujocoWarpBackend.iteration_cap_hits` counts
  the worlds that reached the cap.
* Contact capacity: :data:`NCONMAX` contacts and :data:`NJMAX` constraint rows per world
  (``mujoco_warp``'s defaults, 48 and 64, overflow on this scene: its 28 resting contacts alone
  need 113 rows, and overflowing rows are dropped, which is how a default-sized run drifted 0.6
  away from native MuJoCo within 21 steps). Native MuJoCo peaks at 46 contacts and 185 rows over
  the 9 tasks (demo replay and random actions). An overflow of either, or of the collision
  buffers, marks the worlds concerned as diverged in ``step`` and warns once. The broadphase and
  narrowphase buffers are one buffer shared by all worlds (``mujoco_warp`` 4.0 raises their flag
  on every world), so one world that floods it marks them all: any world may have lost contacts
  to it. Conservative, by choice: healthy worlds are reset once rather than stepped on without
  their contacts.

State and precision. ``mujoco_warp`` computes in float32, so a state written by ``set_state`` is
read back rounded to float32 (<= 1e-6 here), and trajectories agree with native MuJoCo's to
float32 accuracy, not bit for bit (``tests/contract_tolerances.py``). Everything that stays on
the device is reached as torch tensors through zero-copy ``wp.to_torch`` views: the protocol's
numpy arrays (float64) are one device-to-host copy of those, and
:meth:`MujocoWarpBackend.state_tensors`, :meth:`link_pose_tensors`, :meth:`contact_tensors`,
:meth:`set_joint_target_tensor` and :meth:`step_tensor` give the same quantities as torch tensors
on the device, with no host copy on a GPU. They make this backend a
:class:`~eadex.backends.device_view.TensorBackend`: ``EaDexEnv``'s control step uses only them
(``tests/test_mujoco_warp.py`` disables the host methods and steps), so on a GPU the env's
rewards, observations and termination are computed there too. Free-joint angular velocity is
body-local in MuJoCo and world frame in the protocol; it is converted both ways as in the MuJoCo
backend.

Stepping. ``step`` runs ``spec.substeps`` ``mujoco_warp.step`` calls for all worlds and then
``kinematics`` so that link poses are those of the new state; on a CUDA device the sequence is
captured once into a CUDA graph and replayed. ``contacts`` are the forces solved in the last
substep, at that substep's start state (as the MuJoCo backend reports them), aggregated on the
device. ``set_state`` clears the written worlds' solver warm start, time, applied forces and
overflow flags, keeps their PD targets, and runs ``forward`` (all worlds: ``mujoco_warp`` has no
per-world forward; the trajectories of the other worlds are unaffected, and their contact
reports keep the values of their last step).

Object assistance (``set_object_assist_*``, law in :mod:`eadex.backends._assist`): while some
world has non-zero gains, the substeps run one at a time and, before each, every assisted
world's wrench is computed on the host from its current object state and written into
``qfrc_applied`` (free-joint DoFs: world force at the body origin, couple in the body frame;
hinge DoF: its torque), as in the MuJoCo backend; no CUDA graph is used then.

Divergence (``step`` mask): any non-finite qpos/qvel, ``|qvel| > MAX_QVEL``, ``|qpos| > MAX_QPOS``
(the MuJoCo backend's limits) or a capacity overflow in the step.

Device: ``device=`` (e.g. ``"cpu"``, ``"cuda:0"``), else ``$EADEX_WARP_DEVICE``, else the first
CUDA device when Warp sees one, else ``"cpu"``. On the CPU device kernels compile once (about a
minute on 2 cores, cached by Warp under ``~/.cache/warp``) and a control step costs tens of ms
whatever the world count, so it is for testing; throughput needs a GPU.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

import mujoco
import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp

from eadex.backends._assist import AssistController, AssistMixin
from eadex.backends._lifecycle import Lifecycle
from eadex.backends._mjcf_build import BuiltScene, build_scene
from eadex.backends._warp_torch import ContactViews, contact_cells, quat_rotate, report_arrays
from eadex.backends.base import (
    CONTACT_TARGETS,
    MAX_QPOS,
    MAX_QVEL,
    ContactReport,
    SimState,
    target_columns,
)
from eadex.math3d import quat_conj as np_quat_conj
from eadex.math3d import quat_rotate as np_quat_rotate
from eadex.scene import SceneSpec

#: contacts allocated per world (native MuJoCo peaks at 46 on the 9 tasks)
NCONMAX = 128
#: constraint rows allocated per world (native MuJoCo peaks at 185 on the 9 tasks)
NJMAX = 512
#: cap on Newton (and discrete-integrator PCG) iterations; native MuJoCo needs <= 12 here
SOLVER_ITERATIONS = 20
#: overflow bits after which a world's step dropped constraints or contacts (marked diverged)
CAPACITY_BITS = int(
    mjw.OverflowType.NEFC
    | mjw.OverflowType.NJMAX_NNZ
    | mjw.OverflowType.BROADPHASE
    | mjw.OverflowType.NARROWPHASE
    | mjw.OverflowType.CCD
    | mjw.OverflowType.NVMAX
)
_ITERATION_BITS = int(mjw.OverflowType.ITERATIONS)
DEVICE_ENV = "EADEX_WARP_DEVICE"


def default_device() -> str:
    """``$EADEX_WARP_DEVICE``, else ``"cuda:0"`` when Warp sees a CUDA device, else ``"cpu"``."""
    env = os.environ.get(DEVICE_ENV, "").strip()
    if env:
        return env
    return "cuda:0" if wp.get_cuda_device_count() > 0 else "cpu"


def warp_model(b: BuiltScene, solver_iterations: int = SOLVER_ITERATIONS) -> mujoco.MjModel:
    """The built scene's MjModel with this backend's option changes (module docstring), in place."""
    m = b.model
    m.opt.disableflags &= ~int(getattr(mujoco.mjtDisableBit, "mjDSBL_AUTORESET", 0))
    m.opt.iterations = int(solver_iterations)
    return m


def _np(t: torch.Tensor) -> np.ndarray:
    """A float64 numpy copy of a device tensor."""
    return t.detach().to(device="cpu", dtype=torch.float64).numpy()


class MujocoWarpBackend(Lifecycle, AssistMixin):
    """``num_envs`` worlds of one :class:`SceneSpec` in MuJoCo Warp (see module docstring).

    Args:
        spec, num_envs: as every backend.
        device: Warp device (module docstring).
        nconmax, njmax: contacts and constraint rows allocated per world.
        solver_iterations: ``opt.iterations`` of the Warp model.
        cuda_graph: on a CUDA device, replay ``step`` as a captured CUDA graph.
    """

    #: how far from unit norm a ``set_state`` object quaternion may be (float32 worlds: their own
    #: ``get_state`` quaternions are unit to a few 1e-7)
    STATE_QUAT_TOL = 1e-5

    def __init__(
        self,
        spec: SceneSpec,
        num_envs: int = 1,
        device: str | None = None,
        nconmax: int = NCONMAX,
        njmax: int = NJMAX,
        solver_iterations: int = SOLVER_ITERATIONS,
        cuda_graph: bool = True,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.spec = spec
        self.num_envs = n = int(num_envs)
        self._b: BuiltScene = build_scene(spec)
        self.model: mujoco.MjModel = warp_model(self._b, solver_iterations)
        self.hand_joint_names = self._b.hand_joint_names
        self.actuated_joint_names = self._b.actuated_joint_names
        self.actuated_limits = self._b.actuated_limits.copy()
        self.hand_link_names = self._b.hand_link_names
        self.nconmax, self.njmax = int(nconmax), int(njmax)
        self.wp_device = wp.get_device(device or default_device())
        self.device = torch.device(wp.device_to_torch(self.wp_device))
        self._cuda = self.device.type == "cuda"
        if self._cuda and not torch.cuda.is_available():
            raise RuntimeError(f"Warp device {self.wp_device} is a GPU but this torch build has no CUDA")
        with wp.ScopedDevice(self.wp_device):
            self._m: Any = mjw.put_model(self.model)
            self._m.opt.warn_overflow = 0  # overflows are reported by step() (mask + one warning)
            self._d: Any = mjw.make_data(self.model, nworld=n, nconmax=self.nconmax, njmax=self.njmax)
        d = self._d
        t = wp.to_torch
        self._qpos, self._qvel, self._ctrl = t(d.qpos), t(d.qvel), t(d.ctrl)
        self._xpos, self._xquat = t(d.xpos), t(d.xquat)
        self._qfrc_applied, self._xfrc_applied = t(d.qfrc_applied), t(d.xfrc_applied)
        self._warmstart, self._time, self._overflow = t(d.qacc_warmstart), t(d.time), t(d.overflow)
        self._act = t(d.act) if self.model.na else None
        dev = self.device
        self._views = ContactViews(
            nacon=t(d.nacon),
            worldid=t(d.contact.worldid),
            dim=t(d.contact.dim),
            geom=t(d.contact.geom),
            efc_address=t(d.contact.efc_address),
            frame=t(d.contact.frame),
            pos=t(d.contact.pos),
            efc_force=t(d.efc.force),
            geom_row=torch.as_tensor(self._b.geom_row, device=dev),
            geom_col=torch.as_tensor(self._b.geom_col, device=dev),
        )
        condim = int(self.model.geom_condim.max(initial=1))
        self._max_rows = max(1, 2 * (condim - 1), 2 * (int(self.model.pair_dim.max(initial=1)) - 1))
        self._nbody_rows = len(self.hand_link_names) + 2
        b = self._b
        self._hq = torch.as_tensor(b.hand_qpos_adr, device=dev)
        self._hd = torch.as_tensor(b.hand_dof_adr, device=dev)
        self._aid = torch.as_tensor(b.actuator_ids, device=dev)
        self._qpos_init = torch.as_tensor(b.qpos_init, dtype=torch.float32, device=dev)
        self._ctrl_init = torch.as_tensor(b.ctrl_init, dtype=torch.float32, device=dev)
        self._qpos[:] = self._qpos_init
        self._ctrl[:] = self._ctrl_init
        self._forward()
        self._acc: torch.Tensor | None = None  # contact sums of the current state; None = recompute
        self._acc_keep: tuple[torch.Tensor, torch.Tensor] | None = None  # (world mask, sums) kept over a set_state
        self._graph: Any = None
        self._use_graph = bool(cuda_graph) and self._cuda
        self._steps = 0
        self._warned: set[str] = set()
        self._iter_hits = torch.zeros((), dtype=torch.long, device=self.device)  # see iteration_cap_hits
        self._assist = AssistController(spec, n)
        self._rng = np.random.default_rng(spec.seed)
        self._closed = False

    # ------------------------------------------------------------------ Warp-specific access
    @property
    def iteration_cap_hits(self) -> int:
        """Worlds x control steps in which a solver reached ``solver_iterations`` (not an error;
        counted on the device, read here)."""
        return int(self._iter_hits)

    @property
    def warp_model(self) -> Any:
        """The ``mujoco_warp.Model`` on the device (benchmarks, diagnostics)."""
        self._check_open()
        return self._m

    @property
    def warp_data(self) -> Any:
        """The ``mujoco_warp.Data`` of all worlds (writing to it bypasses the protocol)."""
        self._check_open()
        return self._d

    @property
    def scene_index(self) -> BuiltScene:
        """Index maps of the compiled model (qpos/dof addresses, geom -> contact row/column)."""
        return self._b

    # ------------------------------------------------------------------ helpers

    def _index(self, ids: np.ndarray) -> torch.Tensor:
        """Env ids as an index tensor on the backend's device."""
        return torch.as_tensor(ids, dtype=torch.long, device=self.device)

    @contextlib.contextmanager
    def _on_device(self) -> Iterator[None]:
        """Run Warp work on the backend's device, ordered after the torch writes before it and
        before the torch reads after it (on a GPU torch and Warp use different streams)."""
        if self._cuda:
            torch.cuda.current_stream(self.device).synchronize()
        with wp.ScopedDevice(self.wp_device):
            yield
        if self._cuda:
            wp.synchronize_device(self.wp_device)

    def _forward(self) -> None:
        with self._on_device():
            mjw.forward(self._m, self._d)

    def _f32(self, a: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(a, dtype=torch.float32, device=self.device)

    # ------------------------------------------------------------------ state
    def get_state(self) -> SimState:
        """Current state of every env as float64 numpy copies (object angular velocity in the world frame)."""
        self._check_open()
        return self._b.sim_state(_np(self._qpos), _np(self._qvel))

    def state_tensors(self) -> dict[str, torch.Tensor]:
        """The state of :meth:`get_state` as float32 torch tensors on the device (``SimState`` field
        names; no host copy)."""
        self._check_open()
        b = self._b
        qp, qv = self._qpos, self._qvel
        fq, fd = b.free_qpos_adr, b.free_dof_adr
        quat = qp[:, fq + 3 : fq + 7]
        return {
            "hand_qpos": qp[:, self._hq],
            "hand_qvel": qv[:, self._hd],
            "object_pos": qp[:, fq : fq + 3].clone(),
            "object_quat": quat.clone(),
            "object_linvel": qv[:, fd : fd + 3].clone(),
            "object_angvel": quat_rotate(quat, qv[:, fd + 3 : fd + 6]),
            "object_angle": qp[:, b.hinge_qpos_adr].clone(),
            "object_angle_vel": qv[:, b.hinge_dof_adr].clone(),
        }

    def set_state(self, state: SimState, env_ids: np.ndarray | None = None) -> None:
        """Write ``state`` into ``env_ids`` (all by default), clear their solver history, run ``forward``."""
        ids, st = self._checked_state(state, env_ids)
        idt = self._index(ids)
        k = len(ids)
        if k == 0:
            return
        b = self._b
        fq, fd = b.free_qpos_adr, b.free_dof_adr
        with np.errstate(invalid="ignore", divide="ignore"):
            q = st.object_quat / np.linalg.norm(st.object_quat, axis=-1, keepdims=True)
            local = np_quat_rotate(np_quat_conj(q), st.object_angvel)
        qpos = np.tile(b.qpos_init, (k, 1))
        qvel = np.zeros((k, self.model.nv))
        qpos[:, b.hand_qpos_adr] = st.hand_qpos
        qvel[:, b.hand_dof_adr] = st.hand_qvel
        qpos[:, fq : fq + 3] = st.object_pos
        qpos[:, fq + 3 : fq + 7] = st.object_quat
        qvel[:, fd : fd + 3] = st.object_linvel
        qvel[:, fd + 3 : fd + 6] = local
        qpos[:, b.hinge_qpos_adr] = st.object_angle
        qvel[:, b.hinge_dof_adr] = st.object_angle_vel
        keep = torch.ones(self.num_envs, dtype=torch.bool, device=self.device)
        keep[idt] = False  # the other worlds keep their contact report
        self._acc_keep = (keep, self._current_acc()) if bool(keep.any()) else None
        ctrl = self._ctrl[idt]
        ok = torch.isfinite(ctrl).all(dim=1, keepdim=True)
        self._ctrl[idt] = torch.where(ok, ctrl, self._ctrl_init)
        self._qpos[idt] = self._f32(qpos)
        self._qvel[idt] = self._f32(qvel)
        for a in (self._warmstart, self._qfrc_applied, self._xfrc_applied, self._time, self._overflow, self._act):
            if a is not None:
                a[idt] = 0
        self._forward()
        self._acc = None

    def set_joint_targets(self, targets: np.ndarray, env_ids: np.ndarray | None = None) -> None:
        """PD position targets (N, A) in ``actuated_joint_names`` order; mimic joints follow by equality."""
        ids, t = self._checked_targets(targets, env_ids)
        idt = self._index(ids)
        self._ctrl[idt[:, None], self._aid[None, :]] = self._f32(t)

    def set_joint_target_tensor(self, targets: torch.Tensor, env_ids: torch.Tensor | None = None) -> None:
        """:meth:`set_joint_targets` from a torch tensor (N, A) on any device (no host copy on the
        backend's device; not checked for finiteness)."""
        self._check_open()
        a = len(self.actuated_joint_names)
        rows = torch.arange(self.num_envs, device=self.device) if env_ids is None else env_ids.to(self.device).long()
        if tuple(targets.shape) != (len(rows), a):
            raise ValueError(f"targets: expected shape {(len(rows), a)}, got {tuple(targets.shape)}")
        self._ctrl[rows[:, None], self._aid[None, :]] = targets.to(device=self.device, dtype=torch.float32)

    # ------------------------------------------------------------------ object assistance
    def _release_assist(self, env_ids: np.ndarray) -> None:
        """Clear the engine's applied assistance forces of envs whose assistance was switched off."""
        self._qfrc_applied[torch.as_tensor(env_ids, dtype=torch.long, device=self.device)] = 0.0

    def _apply_assist(self) -> None:
        """Write every assisted world's wrench, from its current state, into ``qfrc_applied``."""
        ids = np.flatnonzero(self._assist.active)
        idt = torch.as_tensor(ids, dtype=torch.long, device=self.device)
        frc = self._b.assist_qfrc(self._assist, ids, _np(self._qpos[idt]), _np(self._qvel[idt]))
        self._qfrc_applied[idt] = self._f32(frc)

    # ------------------------------------------------------------------ stepping
    def _physics(self, nstep: int, kinematics: bool) -> None:
        m, d = self._m, self._d
        for _ in range(nstep):
            mjw.step(m, d)
        if kinematics:
            mjw.kinematics(m, d)

    def _step_all(self) -> None:
        """One control step of every world (a CUDA graph replay after the first step on a GPU)."""
        with self._on_device():
            if self._graph is not None:
                wp.capture_launch(self._graph)
                return
            self._physics(self.spec.substeps, True)
            if self._use_graph:  # modules are loaded now: capture the sequence for the next steps
                try:
                    with wp.ScopedCapture(device=self.wp_device) as cap:
                        self._physics(self.spec.substeps, True)
                    self._graph = cap.graph
                except Exception as e:  # e.g. a driver without graph conditionals
                    self._use_graph = False
                    warnings.warn(f"mujoco_warp: CUDA graph capture failed ({e}); stepping without", stacklevel=3)

    def step(self) -> np.ndarray:
        """One control step of all worlds; return the (N,) diverged mask (module docstring)."""
        return self.step_tensor().cpu().numpy()

    def step_tensor(self) -> torch.Tensor:
        """:meth:`step` with the diverged mask as a bool tensor on the device (no host copy; one
        host synchronisation reads whether any capacity overflowed)."""
        self._check_open()
        self._overflow.zero_()
        if self._assist.active.any():
            n = self.spec.substeps
            for k in range(n):
                self._apply_assist()
                with self._on_device():
                    self._physics(1, k == n - 1)
        else:
            self._step_all()
        self._acc = self._acc_keep = None
        self._steps += 1
        qp, qv = self._qpos, self._qvel
        # amax propagates NaN and a NaN comparison is False: non-finite values fail too
        ok = (qv.abs().amax(dim=1) <= MAX_QVEL) & (qp.abs().amax(dim=1) <= MAX_QPOS)
        flags = self._overflow
        over = (flags & CAPACITY_BITS) != 0
        bad = ~ok | over
        self._iter_hits += ((flags & _ITERATION_BITS) != 0).sum()
        if over.any():
            bits = 0
            for f in flags[over].tolist():
                bits |= int(f)
            self._warn_overflow(bits)
        return bad

    def _warn_overflow(self, bits: int) -> None:
        names = [str(f.name) for f in mjw.OverflowType if f.value and f.value & bits & CAPACITY_BITS == f.value]
        key = ",".join(names)
        if key not in self._warned:
            self._warned.add(key)
            warnings.warn(
                f"mujoco_warp capacity overflow {names} (nconmax={self.nconmax}, njmax={self.njmax} per world): "
                "the worlds concerned (every world, for the shared collision buffers) are reported as diverged; "
                "raise nconmax/njmax",
                RuntimeWarning,
                stacklevel=3,
            )

    # ------------------------------------------------------------------ queries
    def _body_ids(self, names: Sequence[str]) -> torch.Tensor:
        bid = []
        for nm in names:
            if nm not in self._b.body_ids:
                raise KeyError(f"unknown link {nm!r}; known links: {sorted(self._b.body_ids)}")
            bid.append(self._b.body_ids[nm])
        return torch.as_tensor(bid, dtype=torch.long, device=self.device)

    def link_pose_tensors(self, names: Sequence[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`link_poses` as float32 torch tensors on the device."""
        self._check_open()
        ids = self._body_ids(names)
        return self._xpos[:, ids], self._xquat[:, ids]

    def link_poses(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """World poses of hand links / ``object/bottom|top``: positions (N, K, 3), wxyz (N, K, 4)."""
        pos, quat = self.link_pose_tensors(names)
        return _np(pos), _np(quat)

    def _contact_acc(self) -> torch.Tensor:
        """Contact sums of the current contact arrays (``_warp_torch.contact_cells``)."""
        return contact_cells(self._views, self.num_envs, self._nbody_rows, len(CONTACT_TARGETS), self._max_rows)

    def _current_acc(self) -> torch.Tensor:
        """Contact sums of every world's report: its last step's, or for worlds written by
        ``set_state`` since, those of the state written (cached until the next change)."""
        if self._acc is None:
            acc = self._contact_acc()
            if self._acc_keep is not None:
                keep, old = self._acc_keep
                rows = acc.view(self.num_envs, -1, acc.shape[1])
                rows[keep] = old.view(self.num_envs, -1, acc.shape[1])[keep]
            self._acc = acc
        return self._acc

    def contact_tensors(self, targets: Sequence[str] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """(force, position) of :meth:`contacts`, (N, B, T, 3) float64 torch tensors on the device."""
        self._check_open()
        force, pos = report_arrays(self._current_acc(), self.num_envs, self._nbody_rows, len(CONTACT_TARGETS))
        if targets is not None:  # every column is summed anyway (one device pass): zero the others
            keep = torch.zeros(len(CONTACT_TARGETS), 1, dtype=torch.bool, device=self.device)
            keep[sorted(target_columns(targets))] = True
            force, pos = torch.where(keep, force, 0.0), torch.where(keep, pos, 0.0)
        return force, pos

    def contacts(self, targets: Sequence[str] | None = None) -> ContactReport:
        """Summed normal contact forces per (env, row body, target) in the world frame, see
        ContactReport (of the last substep; module docstring); ``targets``: only those columns."""
        force, pos = self.contact_tensors(targets)
        return ContactReport(
            bodies=tuple(self.hand_link_names) + ("object/bottom", "object/top"),
            targets=CONTACT_TARGETS,
            force=_np(force),
            position=_np(pos),
        )

    def contact_counts(self) -> tuple[np.ndarray, np.ndarray]:
        """(contacts (N,), constraint rows (N,)) of each world in the last physics step (capacity checks)."""
        self._check_open()
        v = self._views
        cap = int(v.worldid.shape[0])
        valid = torch.arange(cap, device=self.device) < v.nacon[0].long()
        world = v.worldid.long()[valid]
        ncon = torch.bincount(world[(world >= 0) & (world < self.num_envs)], minlength=self.num_envs)
        return ncon.cpu().numpy(), wp.to_torch(self._d.nefc).cpu().numpy()

    # ------------------------------------------------------------------ lifecycle

    def close(self) -> None:
        """Drop the device model, data and graph; further calls raise RuntimeError."""
        if self._closed:
            return
        self._graph = None
        self._views = None  # type: ignore[assignment]
        self._m = self._d = None
        self._closed = True
