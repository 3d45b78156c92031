"""The env's hot path onto a backend: the per-step calls of :class:`~eadex.backends.base.SimBackend`
as float64 torch tensors on the backend's device.

The protocol speaks numpy on the host (what tests, tools and the reset path use). Per control
step :class:`~eadex.env.EaDexEnv` needs only five things — write PD targets, step, read the
state, read link poses, read contacts — and on a device-resident engine (MuJoCo Warp on a GPU)
every one of them must stay on the device. :func:`device_view` gives those five as tensors:

* a backend that implements :class:`TensorBackend` (``mujoco_warp``) is read through its own
  zero-copy ``wp.to_torch`` views (:class:`NativeView`): no host copy, no host synchronisation
  except where a Python branch needs one bool;
* every other backend (MuJoCo, PyBullet, SAPIEN: engines that live on the host) through
  :class:`HostView`: its numpy arrays wrapped with ``torch.from_numpy``, which shares their
  memory (no copy) on the CPU device.

Tensors are float64 (as the protocol's arrays); shapes, units and frames as in
:mod:`eadex.backends.base`. Backend differences stay here: the env sees one interface.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Protocol, runtime_checkable

import numpy as np
import torch
from torch import Tensor

from eadex.backends.base import SimBackend, SimState


@dataclass
class StateTensors:
    """:class:`~eadex.backends.base.SimState` as float64 torch tensors on one device (same fields,
    shapes, units and frames; see there)."""

    hand_qpos: Tensor
    hand_qvel: Tensor
    object_pos: Tensor
    object_quat: Tensor
    object_linvel: Tensor
    object_angvel: Tensor
    object_angle: Tensor
    object_angle_vel: Tensor

    @classmethod
    def from_state(cls, state: SimState, device: torch.device | str = "cpu") -> StateTensors:
        """Tensors of a host state (sharing its memory on the CPU device)."""
        cpu = torch.device(device).type == "cpu"
        out = {}
        for f in fields(cls):
            a = np.asarray(getattr(state, f.name), dtype=np.float64)
            # from_numpy: the same sharing as as_tensor on the CPU at a third of its ~5 µs per call
            out[f.name] = torch.from_numpy(a) if cpu and a.flags.writeable else torch.as_tensor(a, device=device)
        return cls(**out)

    def numpy(self) -> SimState:
        """The host state (float64 copies)."""
        return SimState(
            **{f.name: getattr(self, f.name).detach().to("cpu", torch.float64).numpy().copy() for f in fields(self)}
        )


@runtime_checkable
class TensorBackend(Protocol):
    """What a device-resident backend offers besides :class:`SimBackend`: the step's quantities as
    torch tensors on its ``device`` (any float dtype; :class:`NativeView` casts to float64 there)."""

    device: torch.device

    def state_tensors(self) -> dict[str, Tensor]:
        """``SimState`` field name -> tensor on the device."""
        ...

    def set_joint_target_tensor(self, targets: Tensor, env_ids: Tensor | None = None) -> None:
        """``set_joint_targets`` from a tensor on the device."""
        ...

    def step_tensor(self) -> Tensor:
        """``step`` returning the (N,) bool diverged mask on the device."""
        ...

    def link_pose_tensors(self, names: Sequence[str]) -> tuple[Tensor, Tensor]:
        """``link_poses`` as tensors on the device."""
        ...

    def contact_tensors(self, targets: Sequence[str] | None = None) -> tuple[Tensor, Tensor]:
        """(force, position) of ``contacts(targets)``, (N, B, T, 3), on the device."""
        ...


class DeviceView(Protocol):
    """The per-step interface of a backend, in float64 torch tensors on :attr:`device`."""

    device: torch.device

    def set_joint_targets(self, targets: Tensor) -> None:
        """PD targets (N, A) of every env (``SimBackend.set_joint_targets``)."""
        ...

    def step(self) -> Tensor:
        """One control step; (N,) bool diverged mask (``SimBackend.step``)."""
        ...

    def state(self) -> StateTensors:
        """Current state of every env (``SimBackend.get_state``)."""
        ...

    def link_poses(self, names: tuple[str, ...]) -> tuple[Tensor, Tensor]:
        """World positions (N, K, 3) and wxyz (N, K, 4) of named links (``SimBackend.link_poses``)."""
        ...

    def contacts(self, targets: tuple[str, ...] | None = None) -> tuple[Tensor, Tensor]:
        """``ContactReport.force`` and ``.position`` (N, B, T, 3) (``SimBackend.contacts``; only the
        ``targets`` columns filled when given)."""
        ...


class HostView:
    """:class:`DeviceView` of a host backend: its numpy results wrapped without a copy (CPU)."""

    device = torch.device("cpu")

    def __init__(self, sim: SimBackend) -> None:
        self.sim = sim

    def set_joint_targets(self, targets: Tensor) -> None:
        self.sim.set_joint_targets(targets.detach().cpu().numpy())

    def step(self) -> Tensor:
        return torch.from_numpy(np.asarray(self.sim.step(), dtype=bool))

    def state(self) -> StateTensors:
        return StateTensors.from_state(self.sim.get_state())

    def link_poses(self, names: tuple[str, ...]) -> tuple[Tensor, Tensor]:
        pos, quat = self.sim.link_poses(names)
        return torch.from_numpy(np.asarray(pos, dtype=np.float64)), torch.from_numpy(np.asarray(quat, dtype=np.float64))

    def contacts(self, targets: tuple[str, ...] | None = None) -> tuple[Tensor, Tensor]:
        rep = self.sim.contacts(targets)
        return torch.from_numpy(rep.force), torch.from_numpy(rep.position)


class NativeView:
    """:class:`DeviceView` of a :class:`TensorBackend`: its own device tensors, cast to float64 on
    the device (no host copy)."""

    def __init__(self, sim: TensorBackend) -> None:
        self.sim = sim
        self.device = torch.device(sim.device)

    def set_joint_targets(self, targets: Tensor) -> None:
        self.sim.set_joint_target_tensor(targets)

    def step(self) -> Tensor:
        return self.sim.step_tensor()

    def state(self) -> StateTensors:
        return StateTensors(**{k: v.to(torch.float64) for k, v in self.sim.state_tensors().items()})

    def link_poses(self, names: tuple[str, ...]) -> tuple[Tensor, Tensor]:
        pos, quat = self.sim.link_pose_tensors(names)
        return pos.to(torch.float64), quat.to(torch.float64)

    def contacts(self, targets: tuple[str, ...] | None = None) -> tuple[Tensor, Tensor]:
        force, pos = self.sim.contact_tensors(targets)
        return force.to(torch.float64), pos.to(torch.float64)


def device_view(sim: SimBackend) -> DeviceView:
    """The per-step tensor interface of ``sim`` (module docstring)."""
    return NativeView(sim) if isinstance(sim, TensorBackend) else HostView(sim)
