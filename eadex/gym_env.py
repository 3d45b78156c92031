"""EaDex as Gymnasium environments: :class:`EaDexGymEnv` (one env) and :class:`EaDexVectorEnv`
(the batched :class:`~eadex.env.EaDexEnv`, natively: one process, no subprocesses).

Importing this module registers ``EaDex-<Hand>-<Object>-v0`` for every built-in hand × object
(:mod:`eadex.gym_registration`)::

    import gymnasium as gym
    import eadex.gym_env  # noqa: F401  (registers the ids)

    env = gym.make("EaDex-Allegro-Box-v0", seed=0)            # EaDexGymEnv (+ Gymnasium's checks)
    obs, info = env.reset(seed=1)                               # (obs_dim,) float32
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    envs = gym.make_vec("EaDex-Allegro-Box-v0", num_envs=8)    # EaDexVectorEnv

Spaces: actions ``Box(-1, 1, (action_dim,), float32)`` — one value per actuated joint of both
hands, left hand first (:mod:`eadex.task`: wrist residuals in units of 0.04 m / 0.3 rad, fingers
residual or absolute); observations ``Box(-obs_clip, obs_clip, (obs_dim,), float32)``
(``TaskConfig.obs_clip``; joint positions in rad, object position in m relative to the platform
top centre, quaternions wxyz with w >= 0, scaled velocities, phase in [0, 1]: ``eadex.step_math.StepMath.observe``).

Infos (numpy arrays and Python scalars only). A single env's ``step`` info:

* ``"reward_terms"``: ``{name: float}``, every reward term of the step (unweighted);
* ``"diverged"``: bool, the simulator blew up this step (the episode then terminates);
* ``"pre_reset"``: the object state after the step and its demo reference (``object_pos`` (3,) m,
  ``object_quat`` (4,) wxyz, ``object_angle`` rad, ``frame``, ``ref_object_pos``,
  ``ref_object_quat``, ``ref_object_angle``) — ``EaDexEnv``'s ``info["pre_reset"]``;
* ``"final"`` (last step of an episode only): ``success``, ``final_angle`` (rad), ``length``
  (steps), ``start_frame``, ``return``, ``diverged``.

The vector env's info is what ``SyncVectorEnv`` in ``SAME_STEP`` mode would build from those:
each key batched to (num_envs, ...) with a ``"_<key>"`` mask; a finished env's terminal-step info
is under ``"final_info"`` and its final observation under ``"final_obs"`` (an object array of
(obs_dim,) arrays, None for envs that did not finish), masks ``"_final_info"`` / ``"_final_obs"``;
at the top level a finished env has no entries (mask False), as its info is its reset's: ``{}``.

``render_mode`` must be None (use ``eadex render`` for videos).
"""

from __future__ import annotations

from typing import Any, Literal, SupportsFloat

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from eadex import gym_registration  # noqa: F401  (importing it registers the ids)
from eadex.demo.retargeted import RetargetedDemo
from eadex.env import EaDexEnv, Mode
from eadex.task import TaskConfig

__all__ = ["EaDexGymEnv", "EaDexVectorEnv", "action_space", "observation_space"]

#: keys of ``EaDexEnv``'s ``info["final"]`` reported per finished episode (plus ``env_ids``, ``obs``)
FINAL_STATS: dict[str, type] = {
    "success": bool,
    "final_angle": float,
    "length": int,
    "start_frame": int,
    "return": float,
    "diverged": bool,
}


def observation_space(env: EaDexEnv) -> spaces.Box:
    """One env's observations: ``Box(-obs_clip, obs_clip, (obs_dim,), float32)``."""
    clip = float(env.cfg.obs_clip)
    return spaces.Box(-clip, clip, shape=(env.obs_dim,), dtype=np.float32)


def action_space(env: EaDexEnv) -> spaces.Box:
    """One env's actions: ``Box(-1, 1, (action_dim,), float32)``."""
    return spaces.Box(-1.0, 1.0, shape=(env.action_dim,), dtype=np.float32)


def _check_render_mode(render_mode: str | None) -> None:
    if render_mode is not None:
        raise ValueError(
            f"render_mode={render_mode!r}: EaDex Gymnasium envs render nothing (render_mode None only); "
            "record videos with `eadex render`"
        )


def _metadata(env: EaDexEnv) -> dict[str, Any]:
    return {"render_modes": [], "render_fps": 1.0 / env.spec.control_dt}


# ---------------------------------------------------------------------------------- one env
def _numpy_info(info: dict[str, Any]) -> dict[str, Any]:
    """``EaDexEnv``'s step info with tensors as float64 numpy arrays (shared by both envs)."""
    return {
        "reward_terms": {k: _np(v).astype(np.float64) for k, v in info["reward_terms"].items()},
        "diverged": _np(info["diverged"]).astype(bool),
        "pre_reset": {k: _np(v) for k, v in info["pre_reset"].items()},
    }


def _np(t: torch.Tensor) -> np.ndarray:
    """A tensor of the env's device as a host numpy array (the Gymnasium API's edge)."""
    return t.detach().cpu().numpy()


def _row_info(info: dict[str, Any], i: int) -> dict[str, Any]:
    """Env ``i``'s step info (reward terms, diverged, pre_reset) as a single env reports it."""

    def scalar_or_row(v: np.ndarray) -> Any:
        return v[i].item() if v.ndim == 1 else np.array(v[i])

    return {
        "reward_terms": {k: float(v[i]) for k, v in info["reward_terms"].items()},
        "diverged": bool(info["diverged"][i]),
        "pre_reset": {k: scalar_or_row(np.asarray(v)) for k, v in info["pre_reset"].items()},
    }


class EaDexGymEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """One EaDex environment (``EaDexEnv(num_envs=1)``) with the Gymnasium API and no hidden
    auto-reset: after ``terminated or truncated`` the caller calls :meth:`reset` (stepping before
    that raises ``gymnasium.error.ResetNeeded``).

    Args:
        hand, object, backend, demo, config, mode, torch_threads, compile_step: as
            :class:`~eadex.env.EaDexEnv`
            (``demo=None``: the built-in demonstration of hand × object).
        seed: seeds the env at construction: a ``reset()`` without a seed before any seeded
            reset starts from it. None (the default, Gymnasium's convention): the first such
            reset draws the seed from entropy (``self.np_random``), so that the copies
            ``gym.make_vec(..., vectorization_mode="sync")`` builds differ. On SAPIEN a
            ``reset(seed=s)`` after other episodes replays them only approximately (PhysX keeps
            solver history that ``set_state`` cannot clear; measured: first differs at step 12 by
            1.6e-4); a fresh env with the same seed replays exactly on every backend.
        render_mode: must be None.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        hand: str = "allegro",
        object: str = "box",
        backend: str = "mujoco",
        demo: RetargetedDemo | None = None,
        config: TaskConfig | None = None,
        mode: Mode = "train",
        seed: int | None = None,
        torch_threads: int | None = 1,
        render_mode: str | None = None,
        compile_step: bool | Literal["aot"] = False,
    ) -> None:
        _check_render_mode(render_mode)
        self.render_mode = render_mode
        self.eadex_env = EaDexEnv(
            backend=backend,
            hand=hand,
            object=object,
            demo=demo,
            num_envs=1,
            seed=0 if seed is None else int(seed),
            config=config,
            mode=mode,
            torch_threads=torch_threads,
            compile_step=compile_step,
            autoreset=False,
        )
        self.observation_space = observation_space(self.eadex_env)
        self.action_space = action_space(self.eadex_env)
        self.metadata = _metadata(self.eadex_env)
        self._needs_reset = True
        self._unseeded = seed is None
        self._closed = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; ``seed`` reseeds the env (start-pose noise, object placement, the
        simulator). Returns (observation (obs_dim,) float32, ``{}``). No options are taken."""
        super().reset(seed=seed)
        if options:
            raise ValueError(f"EaDexGymEnv.reset takes no options, got {sorted(options)}")
        obs = self.eadex_env.reset(_first_seed(self, seed))
        self._needs_reset = False
        return _np(obs[0]), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """One control step with ``action`` (action_dim,) in [-1, 1]; returns (obs, reward,
        terminated, truncated, info) — the info keys are in the module docstring."""
        if self._needs_reset:
            raise gymnasium.error.ResetNeeded("EaDexGymEnv: call reset() before step() (and after an episode ends)")
        a = np.asarray(action)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action: expected shape {self.action_space.shape}, got {a.shape}")
        obs, reward, term, trunc, info = self.eadex_env.step(a[None])
        terminated, truncated = bool(term[0]), bool(trunc[0])
        out = _row_info(_numpy_info(info), 0)
        if terminated or truncated:
            final = info["final"]
            out["final"] = {k: cast(final[k][0]) for k, cast in FINAL_STATS.items()}
            self._needs_reset = True
        return _np(obs[0]), float(reward[0]), terminated, truncated, out

    def render(self) -> None:
        """Nothing to render (``render_mode`` is None)."""
        return None

    def close(self) -> None:
        """Release the simulator (idempotent)."""
        if not self._closed and hasattr(self, "eadex_env"):
            self.eadex_env.close()
        self._closed = True


# ---------------------------------------------------------------------------------- vector env
def _masked(values: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """``values`` (each (N, ...) array, or a dict of them) zeroed where ``mask`` is False, each
    with its ``"_<key>"`` mask: the layout of Gymnasium's ``VectorEnv._add_info``."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        if isinstance(v, dict):
            out[k] = _masked(v, mask)
        else:
            v = np.asarray(v)
            out[k] = np.where(mask.reshape(-1, *([1] * (v.ndim - 1))), v, np.zeros((), dtype=v.dtype))
        out[f"_{k}"] = mask.copy()
    return out


def _first_seed(env: EaDexGymEnv | EaDexVectorEnv, seed: int | None) -> int | None:
    """The seed ``env.reset`` passes on: ``seed``, or for the first reset of an env built without
    a seed one drawn from its entropy-seeded ``np_random``; None continues the env's generator."""
    if seed is None and env._unseeded:
        seed = int(env.np_random.integers(2**31 - 1))
    env._unseeded = False
    return seed


class EaDexVectorEnv(VectorEnv[np.ndarray, np.ndarray, np.ndarray]):
    """``num_envs`` EaDex environments stepped as one batch (``EaDexEnv(num_envs=N)``, numpy in
    and out), autoreset mode ``AutoresetMode.SAME_STEP``: an env whose episode ends this step is
    reset in the same step; ``step`` returns its new episode's first observation, and its final
    observation and terminal-step info in ``info["final_obs"]`` / ``info["final_info"]`` (module
    docstring).

    Args:
        num_envs: batch size. The other arguments: as :class:`EaDexGymEnv`; ``seed`` seeds the
            whole batch (one generator: env i's start differs from env j's; None: from entropy
            at the first reset, as there).
    """

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        hand: str = "allegro",
        object: str = "box",
        backend: str = "mujoco",
        demo: RetargetedDemo | None = None,
        config: TaskConfig | None = None,
        mode: Mode = "train",
        seed: int | None = None,
        torch_threads: int | None = 1,
        render_mode: str | None = None,
        compile_step: bool | Literal["aot"] = False,
    ) -> None:
        _check_render_mode(render_mode)
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.render_mode = render_mode
        self.num_envs = int(num_envs)
        self.eadex_env = EaDexEnv(
            backend=backend,
            hand=hand,
            object=object,
            demo=demo,
            num_envs=self.num_envs,
            seed=0 if seed is None else int(seed),
            config=config,
            mode=mode,
            torch_threads=torch_threads,
            compile_step=compile_step,
            autoreset=True,
        )
        self.single_observation_space = observation_space(self.eadex_env)
        self.single_action_space = action_space(self.eadex_env)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**_metadata(self.eadex_env), "autoreset_mode": AutoresetMode.SAME_STEP}
        self._needs_reset = True
        self._unseeded = seed is None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env; ``seed`` (an int, not a list) reseeds the batch. Returns
        (observations (num_envs, obs_dim) float32, ``{}``). No options are taken."""
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise TypeError(f"EaDexVectorEnv.reset: seed must be an int or None (one seed for the batch), got {seed!r}")
        seed = None if seed is None else int(seed)  # Gymnasium's seeding takes Python ints only
        super().reset(seed=seed)
        if options:
            raise ValueError(f"EaDexVectorEnv.reset takes no options, got {sorted(options)}")
        obs = self.eadex_env.reset(_first_seed(self, seed))
        self._needs_reset = False
        return _np(obs), {}

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every env with ``actions`` (num_envs, action_dim) in [-1, 1]; returns
        (observations float32, rewards float32, terminated, truncated, info), each batched."""
        if self._needs_reset:
            raise gymnasium.error.ResetNeeded("EaDexVectorEnv: call reset() before step()")
        obs, reward, term, trunc, raw = self.eadex_env.step(np.asarray(actions))
        terminated, truncated = _np(term).copy(), _np(trunc).copy()
        done = terminated | truncated
        step_info = _numpy_info(raw)
        info: dict[str, Any] = {}
        if not done.all():
            info.update(_masked(step_info, ~done))
        if done.any():
            final = raw["final"]
            ids = np.asarray(final["env_ids"])
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i, row in zip(ids, final["obs"]):
                final_obs[i] = _np(row).copy()
            stats = {}
            for k, cast in FINAL_STATS.items():
                col = np.zeros(self.num_envs, dtype=np.dtype(cast))
                col[ids] = final[k]
                stats[k] = col
            info["final_obs"], info["_final_obs"] = final_obs, done.copy()
            info["final_info"] = _masked({**step_info, "final": stats}, done)
            info["_final_info"] = done.copy()
        return _np(obs), _np(reward).copy(), terminated, truncated, info

    def render(self) -> None:
        """Nothing to render (``render_mode`` is None)."""
        return None

    def close_extras(self, **kwargs: Any) -> None:
        """Release the simulator."""
        if hasattr(self, "eadex_env"):
            self.eadex_env.close()
