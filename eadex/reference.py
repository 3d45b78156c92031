"""Each env's demo reference under its randomised set-up, held on the env's device.

At reset an env draws a :class:`~eadex.placement.Placement`; :meth:`DemoReference.place` then
re-expresses that env's whole demonstration for it once (on the host, numpy: resets are rare), so
that per control step the reference is a lookup of ``(env, frame)`` rows in device tensors — no
rotation maths and no host copy in the hot path.

What is displaced with the object (``follows_object``, ``TaskConfig.reference_follows_object``):
the wrist positions and orientations and the demo keypoints; always the object target (position
and orientation; the articulation angle is the demo's). Finger references and contact targets
(in the parts' frames) are the demo's. Units SI, quaternions wxyz, world frame.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from eadex.demo.retargeted import RetargetedDemo
from eadex.math3d import rpy_to_mat, rpy_to_quat
from eadex.placement import Placement


def _index(x: np.ndarray | Tensor, device: torch.device) -> Tensor:
    """Row/frame indices as a long tensor on ``device``."""
    return torch.as_tensor(x if isinstance(x, Tensor) else np.asarray(x), dtype=torch.long, device=device)


class DemoReference:
    """The placed demo reference of ``num_envs`` envs (module docstring).

    Args:
        demo: the env's (resampled, aligned) demonstration, ``F`` frames.
        wrist_cols: (S, 3) actuated columns of each hand's wrist position; the wrist rotation
            columns follow them (``c + 3``).
        num_envs: ``N``. device: where the tables live. follows_object: see module docstring.

    Attributes (float64 tensors on ``device``, filled by :meth:`place`):
        qpos: (N, F, A) actuated joint reference. wrist_quat: (N, F, S, 4) wxyz of each wrist.
        keypoints: (N, F, K, 3) or None. object_pos: (N, F, 3). object_quat: (N, F, 4).
        object_angle: (F,) rad. contact_pos: (F, C, 3) part-frame targets or None;
        contact_part: (F, C) long, the part index of each target (-1: none) or None.
    """

    def __init__(
        self,
        demo: RetargetedDemo,
        wrist_cols: np.ndarray,
        num_envs: int,
        device: torch.device,
        follows_object: bool,
    ) -> None:
        self.demo, self.wrist_cols, self.device = demo, np.asarray(wrist_cols), device
        self.follows_object = bool(follows_object)
        n, f = int(num_envs), demo.num_frames

        def zeros(*shape: int) -> Tensor:
            return torch.zeros(shape, dtype=torch.float64, device=device)

        self.qpos = zeros(n, f, demo.qpos.shape[1])
        self.wrist_quat = zeros(n, f, len(self.wrist_cols), 4)
        self.keypoints = None if demo.keypoints is None else zeros(n, f, *demo.keypoints.shape[1:])
        self.object_pos = zeros(n, f, 3)
        self.object_quat = zeros(n, f, 4)
        self.object_angle = torch.as_tensor(demo.object_angle, dtype=torch.float64, device=device)
        self.contact_pos = None if demo.contact_pos is None else torch.as_tensor(demo.contact_pos, device=device)
        self.contact_part = (
            None if demo.contact_part is None else torch.as_tensor(demo.contact_part, dtype=torch.long, device=device)
        )
        self.last_frame = f - 1
        self._rows = torch.arange(n, device=device)
        self._wrist_t = torch.as_tensor(self.wrist_cols, dtype=torch.long, device=device)  # (S, 3)
        # the demo's wrist rotations (S, F, 3, 3), the same for every placement: computed once
        self._wrist_mats = rpy_to_mat(np.asarray(demo.qpos)[:, self.wrist_cols + 3].transpose(1, 0, 2))

    def place(self, rows: np.ndarray, placement: Placement) -> None:
        """Recompute env ``rows``' reference for ``placement`` (one row per env of ``rows``)."""
        d, k = self.demo, len(rows)
        if k == 0:
            return
        q = np.repeat(d.qpos[None], k, axis=0)
        kp = None if d.keypoints is None else np.repeat(d.keypoints[None], k, axis=0)
        pos, rot = self.wrist_cols, self.wrist_cols + 3  # (S, 3) columns: every wrist at once
        if self.follows_object:
            q[:, :, pos] = placement.points(q[:, :, pos])
            rpy = q[:, :, rot].transpose(0, 2, 1, 3)  # (k, S, F, 3)
            q[:, :, rot] = placement.wrist_rpy(rpy, d.fps, self._wrist_mats).transpose(0, 2, 1, 3)
            kp = None if kp is None else placement.points(kp)
        r = _index(rows, self.device)

        def put(table: Tensor, value: np.ndarray) -> None:
            table[r] = torch.as_tensor(value, dtype=torch.float64, device=self.device)

        put(self.qpos, q)
        put(self.wrist_quat, rpy_to_quat(q[:, :, rot]))
        if kp is not None and self.keypoints is not None:
            put(self.keypoints, kp)
        put(self.object_pos, placement.points(np.repeat(d.object_pos[None], k, axis=0)))
        put(self.object_quat, placement.quats(np.repeat(d.object_quat[None], k, axis=0)))

    def _r(self, rows: np.ndarray | Tensor | None) -> Tensor:
        return self._rows if rows is None else _index(rows, self.device)

    def hand(self, frames: np.ndarray | Tensor, rows: np.ndarray | Tensor | None = None) -> Tensor:
        """Actuated joint reference (k, A) of env ``rows`` (all by default) at their ``frames``."""
        return self.qpos[self._r(rows), _index(frames, self.device)]

    def object(
        self, frames: np.ndarray | Tensor, rows: np.ndarray | Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """Object target of env ``rows`` at ``frames``: position (k, 3) m, wxyz (k, 4), angle (k,) rad."""
        r, f = self._r(rows), _index(frames, self.device)
        return self.object_pos[r, f], self.object_quat[r, f], self.object_angle[f]

    def keypoint(self, frames: np.ndarray | Tensor, rows: np.ndarray | Tensor | None = None) -> Tensor:
        """Demo keypoints (k, K, 3) at ``frames``; the demo must have keypoints."""
        if self.keypoints is None:
            raise ValueError(f"demo {self.demo.name!r} has no keypoints")
        return self.keypoints[self._r(rows), _index(frames, self.device)]

    def wrist(self, frames: Tensor) -> tuple[Tensor, Tensor]:
        """Every env's wrist reference at its ``frames`` (N,): positions (N, S, 3) m, wxyz (N, S, 4)."""
        f = _index(frames, self.device)
        return self.qpos[self._rows, f][:, self._wrist_t], self.wrist_quat[self._rows, f]
