"""What every backend does alike around its engine: the closed flag and its check, the backend's
own random generator with :meth:`~eadex.backends.base.SimBackend.seed`, and the checks of what
:meth:`~eadex.backends.base.SimBackend.set_state` and ``set_joint_targets`` are given."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from eadex.backends.base import SimState, check_array, checked_state, resolve_env_ids


class Lifecycle:
    """Mixin: ``_check_open()`` raises once ``self._closed`` is set (by the backend's ``close``);
    ``seed`` reseeds ``self._rng``, the backend's own generator (the protocol's ``seed``; none of
    the engines uses randomness in its physics); ``_checked_state`` and ``_checked_targets``
    validate a write before any engine call (all or nothing)."""

    _closed: bool
    _rng: np.random.Generator
    num_envs: int
    hand_joint_names: Sequence[str]
    actuated_joint_names: Sequence[str]
    #: largest deviation from unit norm of an object quaternion ``set_state`` accepts (None: any)
    STATE_QUAT_TOL: float | None = None

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"{type(self).__name__} is closed")

    def seed(self, seed: int) -> None:
        """Reseed the backend's own generator (the engine's physics uses no randomness)."""
        self._check_open()
        self._rng = np.random.default_rng(seed)

    def _checked_state(self, state: SimState, env_ids: np.ndarray | None) -> tuple[np.ndarray, SimState]:
        """The env ids (all by default) and ``state`` checked for them (:func:`checked_state`: shapes
        per field, finite, unit object quaternions within ``STATE_QUAT_TOL``); raises if closed."""
        self._check_open()
        ids = resolve_env_ids(env_ids, self.num_envs)
        st = checked_state(state, len(ids), len(self.hand_joint_names), finite=True, quat_tol=self.STATE_QUAT_TOL)
        return ids, st

    def _checked_targets(self, targets: np.ndarray, env_ids: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """The env ids (all by default) and ``targets`` as finite float64 (len(ids), A) in
        ``actuated_joint_names`` order; raises if closed."""
        self._check_open()
        ids = resolve_env_ids(env_ids, self.num_envs)
        return ids, check_array("targets", targets, (len(ids), len(self.actuated_joint_names)), finite=True)


__all__ = ["Lifecycle"]
