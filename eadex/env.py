"""``EaDexEnv``: the batched bimanual task on any backend, with torch tensors at its boundary.

The environment knows the backend only through the :class:`~eadex.backends.SimBackend`
protocol and computes rewards with the pure functions of :mod:`eadex.rewards` from arrays
(state, contacts, demo frame). Vectorised API (``num_envs`` environments, auto-reset)::

    env = EaDexEnv(backend="mujoco", hand="allegro", object="box", num_envs=16)
    obs = env.reset()                                   # (N, obs_dim) float32
    obs, reward, terminated, truncated, info = env.step(actions)   # actions (N, action_dim)

``info["final"]`` holds, for environments that finished this step, their episode statistics
(``env_ids``, ``success``, ``final_angle``, ``length``, ``start_frame``, ``return``,
``diverged``) and the observation each ended in (``obs``, (k, obs_dim) float32); finished envs
are reset in the same step unless ``autoreset=False`` (then the caller resets them).
``info["reward_terms"]`` every reward term (N,); ``info["pre_reset"]`` the object state and demo
frame of every env after this step, before any auto-reset (for metrics such as ADD-AUC).
:mod:`eadex.gym_env` offers the Gymnasium interface.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
import torch

from eadex import backends
from eadex.assist import ObjectAssist
from eadex.backends.base import SimBackend, SimState
from eadex.demo.retargeted import RetargetedDemo
from eadex.joints import JointLayout
from eadex.math3d import rpy_to_quat, transform_points
from eadex.placement import Placement
from eadex.rewards import terms as R
from eadex.scene import SceneSpec, make_scene
from eadex.task import ActionMap, TaskConfig, align_demo, resample_demo

Mode = Literal["train", "replay"]


def load_default_demo(hand: str, obj: str) -> RetargetedDemo:
    """The built-in demonstration for (hand, object), built and cached on first use."""
    from eadex.demo import builtin  # type: ignore[attr-defined]

    return builtin.load(hand, obj)


@dataclass
class EpisodeStats:
    """Per-env running episode statistics (numpy arrays of shape (N,))."""

    length: np.ndarray
    on_platform: np.ndarray
    start_frame: np.ndarray
    ret: np.ndarray


class EaDexEnv:
    """Bimanual articulated-object manipulation following a retargeted demonstration.

    Args:
        backend: simulator name (``"mujoco"``, ``"pybullet"``, ``"sapien"``).
        hand: robot hand family. object: articulated object name.
        demo: a :class:`RetargetedDemo` for this hand, or None for the built-in demo.
        num_envs: batch size. seed: seeds the backend and the env's own generator.
        config: :class:`~eadex.task.TaskConfig`. mode: ``"train"`` (actions drive the hands) or
            ``"replay"`` (actions are ignored; the hands follow the reference open-loop).
        torch_threads: sets ``torch.set_num_threads`` (process-wide) unless None; 1 is fastest for
            the env's small reward tensors next to a multi-threaded simulator.
        autoreset: reset finished envs inside :meth:`step` (True) or leave that to the caller.
    """

    def __init__(
        self,
        backend: str = "mujoco",
        hand: str = "allegro",
        object: str = "box",
        demo: RetargetedDemo | None = None,
        num_envs: int = 1,
        seed: int = 0,
        config: TaskConfig | None = None,
        mode: Mode = "train",
        torch_threads: int | None = 1,
        autoreset: bool = True,
    ) -> None:
        if mode not in ("train", "replay"):
            raise ValueError(f"mode must be 'train' or 'replay', got {mode!r}")
        if torch_threads is not None:
            # the reward math runs on tiny tensors: intra-op threads only fight the simulator's threads
            torch.set_num_threads(torch_threads)
        self.cfg = config or TaskConfig()
        self.backend_name, self.hand, self.object_name, self.mode = backend, hand, object, mode
        self.autoreset = bool(autoreset)
        self.num_envs = int(num_envs)
        self.spec: SceneSpec = make_scene(
            hand, object, timestep=self.cfg.timestep, substeps=self.cfg.substeps, seed=seed
        )
        self.sim: SimBackend = backends.make(backend, self.spec, num_envs)
        self.rng = np.random.default_rng(seed)
        self.sim.seed(seed)

        demo = demo if demo is not None else load_default_demo(hand, object)
        self._check_demo(demo)
        demo = resample_demo(demo, self.spec.control_dt)
        wrist_cols = np.array(
            [[self.sim.actuated_joint_names.index(h.qualify(j)) for j in h.wrist_joints[:3]] for h in self.spec.hands]
        )
        self._bottom_points = _mesh_vertices(self.spec.object.part_meshes[0])
        if self.cfg.align_demo_to_platform:
            demo = align_demo(demo, self.spec.platform, self._bottom_points, wrist_cols)
        lim = self.sim.actuated_limits
        clipped = np.clip(demo.qpos, lim[:, 0], lim[:, 1])
        if not np.array_equal(clipped, demo.qpos):  # a reference outside the joint limits is unreachable
            demo = replace(demo, qpos=clipped, meta={**demo.meta, "clipped_to_limits": True})
        self.demo = demo
        self.max_episode_steps = int(self.cfg.max_episode_steps or (demo.num_frames - 1))
        if self.max_episode_steps < 1:
            raise ValueError(f"demo {demo.name!r} is too short: {demo.num_frames} frames at {demo.fps} Hz")

        self.action_map = ActionMap.build(self.sim.actuated_joint_names, self.sim.actuated_limits, self.cfg)
        self.action_dim = len(self.sim.actuated_joint_names)
        self.joints = JointLayout.from_spec(self.spec)
        if self.joints.names != tuple(self.sim.hand_joint_names) or self.joints.actuated_names != tuple(
            self.sim.actuated_joint_names
        ):
            raise RuntimeError(f"backend {backend!r} orders joints differently from eadex.joints.JointLayout")
        self._wrist_cols = wrist_cols  # (S, 3) position columns; rotation columns follow them
        self._joint_range = torch.as_tensor(np.maximum(self.action_map.upper - self.action_map.lower, 1e-3))
        self._kp_links = tuple(h.qualify(link) for h in self.spec.hands for link in h.keypoint_links)
        self._use_kp = demo.keypoints is not None and demo.keypoints.shape[1] == len(self._kp_links)
        self._contact_rows: np.ndarray | None = None
        if demo.contact_pos is not None and demo.contact_links:
            report = self.sim.contacts()
            missing = [n for n in demo.contact_links if n not in report.bodies]
            if missing:
                raise ValueError(f"demo {demo.name!r}: contact links {missing} are not hand collision links")
            self._contact_rows = np.array([report.body_index(n) for n in demo.contact_links])
            self._contact_cols = np.array([report.target_index(t) for t in ("object/bottom", "object/top")])

        self.w_imi = self.cfg.rewards.w_imi
        self.w_bc = self.cfg.rewards.w_bc
        self.frame = np.zeros(self.num_envs, dtype=np.int64)
        self.stats = EpisodeStats(
            length=np.zeros(self.num_envs, dtype=np.int64),
            on_platform=np.ones(self.num_envs, dtype=bool),
            start_frame=np.zeros(self.num_envs, dtype=np.int64),
            ret=np.zeros(self.num_envs),
        )
        #: per-env displacement of the set-up, redrawn at every reset (eadex.placement)
        self.placement = Placement.identity(self.num_envs, demo.object_pos[0])
        self._rows = np.arange(self.num_envs)
        n, f = self.num_envs, demo.num_frames
        #: each env's demo reference under its placement (see _place_reference), (N, F, ...)
        self._ref_q = np.repeat(demo.qpos[None], n, axis=0)
        self._ref_wrist_quat = np.zeros((n, f, len(self._wrist_cols), 4))
        self._ref_kp = None if demo.keypoints is None else np.repeat(demo.keypoints[None], n, axis=0)
        self._ref_opos = np.zeros((n, f, 3))
        self._ref_oquat = np.zeros((n, f, 4))
        self._place_reference(self._rows)
        self._last_targets = self.demo.qpos[np.zeros(self.num_envs, dtype=np.int64)]
        self.obs_dim = int(self._observe(self.sim.get_state()).shape[1])
        self.assist = ObjectAssist(self) if self.cfg.object_assist else None  # eadex.assist

    # ------------------------------------------------------------------ setup helpers
    def _check_demo(self, demo: RetargetedDemo) -> None:
        a = len(self.sim.actuated_joint_names)
        if demo.hand != self.hand:
            raise ValueError(f"demo {demo.name!r} is retargeted to {demo.hand!r}, but the env's hand is {self.hand!r}")
        if demo.qpos.shape[1] != a:
            raise ValueError(
                f"demo {demo.name!r}: qpos has {demo.qpos.shape[1]} columns, expected {a} "
                f"(actuated joints {self.sim.actuated_joint_names[:3]}...)"
            )

    def set_assist_gains(self, gains: Any) -> None:
        """Object-assistance gains (:meth:`eadex.assist.ObjectAssist.set_gains`): a scale of the full
        gains (scalar or per env; 0 = off), or per-env gains (e.g. a curriculum's)."""
        self.assist = self.assist or ObjectAssist(self, full=False)
        self.assist.set_gains(gains)

    def set_demo_weights(self, w_imi: float, w_bc: float) -> None:
        """Set the current imitation and BC reward weights (the annealer's output)."""
        self.w_imi, self.w_bc = float(w_imi), float(w_bc)

    # ------------------------------------------------------------------ demo reference per env
    def _placed(self, rows: np.ndarray) -> Placement:
        pl = self.placement
        return Placement(pl.pivot, pl.offset[rows], pl.yaw[rows])

    def _place_reference(self, rows: np.ndarray) -> None:
        """Recompute env ``rows``' whole demo reference for their current placement (at reset):
        per step the reference is then a lookup (no rotation maths in the hot path)."""
        pl, d = self._placed(rows), self.demo
        k = len(rows)
        q = np.repeat(d.qpos[None], k, axis=0)
        kp = None if d.keypoints is None else np.repeat(d.keypoints[None], k, axis=0)
        if self.cfg.reference_follows_object:
            for c in self._wrist_cols:
                q[:, :, c] = pl.points(q[:, :, c])
                q[:, :, c + 3] = pl.wrist_rpy(q[:, :, c + 3], d.fps)
            kp = None if kp is None else pl.points(kp)
        self._ref_q[rows] = q
        self._ref_wrist_quat[rows] = np.stack([rpy_to_quat(q[:, :, c + 3]) for c in self._wrist_cols], axis=2)
        if kp is not None and self._ref_kp is not None:
            self._ref_kp[rows] = kp
        self._ref_opos[rows] = pl.points(np.repeat(d.object_pos[None], k, axis=0))
        self._ref_oquat[rows] = pl.quats(np.repeat(d.object_quat[None], k, axis=0))

    def hand_reference(self, frames: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Actuated joint reference (len(rows), A) at demo ``frames`` for env ``rows`` (all by
        default): the demo's, with each wrist displaced with the object when
        ``TaskConfig.reference_follows_object`` (eadex.placement)."""
        return self._ref_q[self._rows if rows is None else rows, frames]

    def object_reference(
        self, frames: np.ndarray, rows: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The demo's object target at ``frames`` for env ``rows`` (all by default), displaced with
        that env's object: position (k, 3) m, wxyz (k, 4), articulation angle (k,) rad."""
        r = self._rows if rows is None else rows
        return self._ref_opos[r, frames], self._ref_oquat[r, frames], self.demo.object_angle[frames]

    def keypoint_reference(self, frames: np.ndarray) -> np.ndarray:
        """Demo keypoints (N, K, 3) at ``frames`` (displaced like the wrists, see :meth:`hand_reference`)."""
        assert self._ref_kp is not None
        return self._ref_kp[self._rows, frames]

    # ------------------------------------------------------------------ state
    def _demo_state(self, frames: np.ndarray, rows: np.ndarray) -> SimState:
        """Simulator state of env ``rows`` with hands at the reference and the (displaced) object
        at demo ``frames``, zero velocities, plus the start-pose randomisation."""
        n = len(frames)
        q_act = self.hand_reference(frames, rows)
        cfg = self.cfg
        if cfg.init_noise > 0 or cfg.init_wrist_pos_noise > 0 or cfg.init_wrist_rot_noise > 0:
            # seeded start-pose randomisation: fingers (rad), wrist position (m) and rotation (rad)
            std = np.where(self.action_map.is_wrist, 0.0, cfg.init_noise)
            for c in self._wrist_cols:
                std[c] = cfg.init_wrist_pos_noise
                std[c + 3] = cfg.init_wrist_rot_noise
            q_act = np.clip(
                q_act + self.rng.normal(0.0, 1.0, q_act.shape) * std, self.action_map.lower, self.action_map.upper
            )
        qpos = self.joints.expand(q_act)
        j = self.joints.num_joints
        opos, oquat, oang = self.object_reference(frames, rows)
        return SimState(
            hand_qpos=qpos,
            hand_qvel=np.zeros((n, j)),
            object_pos=opos,
            object_quat=oquat,
            object_linvel=np.zeros((n, 3)),
            object_angvel=np.zeros((n, 3)),
            object_angle=oang,
            object_angle_vel=np.zeros(n),
        )

    def _reset_envs(self, env_ids: np.ndarray, frames: np.ndarray | None = None) -> None:
        if len(env_ids) == 0:
            return
        if frames is not None:
            frames = np.asarray(frames, dtype=np.int64)
        elif self.cfg.random_start:
            hi = max(1, self.max_episode_steps // 2)
            frames = self.rng.integers(0, hi, size=len(env_ids))
        else:
            frames = np.zeros(len(env_ids), dtype=np.int64)
        cfg = self.cfg
        drawn = Placement.sample(
            self.rng, len(env_ids), self.placement.pivot, cfg.object_xy_range, cfg.object_yaw_range
        )
        self.placement.offset[env_ids] = drawn.offset
        self.placement.yaw[env_ids] = drawn.yaw
        self._place_reference(env_ids)
        self.sim.set_state(self._demo_state(frames, env_ids), env_ids)
        ref = self.hand_reference(frames, env_ids)
        self.sim.set_joint_targets(self._full_targets(env_ids, ref), None)
        self.frame[env_ids] = frames
        self.stats.start_frame[env_ids] = frames
        self.stats.length[env_ids] = 0
        self.stats.on_platform[env_ids] = True
        self.stats.ret[env_ids] = 0.0
        self._last_targets[env_ids] = ref

    def _full_targets(self, env_ids: np.ndarray, new: np.ndarray) -> np.ndarray:
        """Targets for all envs with rows ``env_ids`` replaced by ``new``."""
        t = np.array(self._last_targets, copy=True)
        t[env_ids] = new
        self._last_targets = t
        return t

    def reset(self, seed: int | None = None) -> torch.Tensor:
        """Reset every environment; returns observations (N, obs_dim)."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.sim.seed(seed)
        self._reset_envs(np.arange(self.num_envs))
        return self._to_torch(self._observe(self.sim.get_state()))

    def reset_staggered(self) -> torch.Tensor:
        """Reset with env i starting at a random demo frame (seeded), so that the batch's episodes
        are out of phase (like rsl-rl's ``init_at_random_ep_len``); later episodes start at the
        usual frame. Episodes that started mid-demo report ``start_frame > 0`` in ``info["final"]``."""
        frames = self.rng.integers(0, max(1, self.max_episode_steps), size=self.num_envs)
        self._reset_envs(np.arange(self.num_envs), frames)
        return self._to_torch(self._observe(self.sim.get_state()))

    # ------------------------------------------------------------------ step
    def reference(self, offset: int = 0) -> np.ndarray:
        """Reference actuated joint command (N, A) at frame + offset (clipped to the demo)."""
        return self.hand_reference(np.minimum(self.frame + offset, self.demo.num_frames - 1))

    def step(
        self, actions: torch.Tensor | np.ndarray
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, dict[str, Any]]:
        """Apply actions (N, action_dim) for one control step; auto-resets finished envs."""
        a = self._check_actions(actions)
        ref_next = self.reference(1)
        if self.mode == "replay":
            targets = ref_next.copy()
            a = self.action_map.actions(targets, ref_next)
        else:
            targets = self.action_map.targets(a, ref_next)
        self._last_targets = targets
        self.sim.set_joint_targets(targets)
        if self.assist is not None:
            self.assist.before_step()
        diverged = np.asarray(self.sim.step(), dtype=bool)
        self.frame = np.minimum(self.frame + 1, self.demo.num_frames - 1)
        self.stats.length += 1

        state = self.sim.get_state()
        bad = diverged | ~np.all(np.isfinite(state.hand_qpos), axis=1) | ~np.all(np.isfinite(state.object_pos), axis=1)
        state = _sanitize(state)
        reward, terms = self._reward(state, a, targets, ref_next)
        reward = np.where(bad, 0.0, reward)
        self.stats.ret += reward

        on = self._on_platform(state)
        self.stats.on_platform &= on
        terminated = bad | ~on
        truncated = ~terminated & (
            (self.stats.length >= self.max_episode_steps) | (self.frame >= self.demo.num_frames - 1)
        )
        done = terminated | truncated
        final: dict[str, np.ndarray] = {}
        pre_reset = {
            "object_pos": state.object_pos.copy(),
            "object_quat": state.object_quat.copy(),
            "object_angle": state.object_angle.copy(),
            "frame": self.frame.copy(),
        }
        (pre_reset["ref_object_pos"], pre_reset["ref_object_quat"], pre_reset["ref_object_angle"]) = (
            self.object_reference(self.frame)
        )
        if done.any():
            ids = np.nonzero(done)[0]
            angle = state.object_angle[ids]
            final = {
                "env_ids": ids,
                "success": (truncated[ids] & self.stats.on_platform[ids] & (angle > self.cfg.success_angle)),
                "final_angle": angle,
                "length": self.stats.length[ids].copy(),
                "start_frame": self.stats.start_frame[ids].copy(),
                "return": self.stats.ret[ids].copy(),
                "diverged": bad[ids],
                "obs": self._observe(state)[ids].astype(np.float32),
            }
            if self.autoreset:
                self._reset_envs(ids)
                state = self.sim.get_state()
        obs = self._observe(state)
        info: dict[str, Any] = {
            "reward_terms": {k: torch.as_tensor(v, dtype=torch.float32) for k, v in terms.items()},
            "final": final,
            "diverged": bad,
            "pre_reset": pre_reset,
        }
        return (
            self._to_torch(obs),
            torch.as_tensor(reward, dtype=torch.float32),
            torch.as_tensor(terminated),
            torch.as_tensor(truncated),
            info,
        )

    def _check_actions(self, actions: torch.Tensor | np.ndarray) -> np.ndarray:
        """Actions as float64 (N, A); wrong shape, a non-floating dtype or (unless
        ``TaskConfig.nonfinite_actions == "zero"``) a NaN/inf entry is an error."""
        a = actions.detach().cpu().numpy() if isinstance(actions, torch.Tensor) else np.asarray(actions)
        want = f"a float array of shape {(self.num_envs, self.action_dim)} (num_envs, action_dim) in [-1, 1]"
        if a.dtype.kind != "f":
            raise TypeError(f"actions: expected {want}, got dtype {a.dtype}")
        if a.shape != (self.num_envs, self.action_dim):
            raise ValueError(f"actions: expected {want}, got shape {tuple(a.shape)}")
        a = a.astype(np.float64)
        bad = ~np.isfinite(a)
        if bad.any():
            if self.cfg.nonfinite_actions != "zero":
                rows = np.nonzero(bad.any(axis=1))[0]
                raise ValueError(
                    f"actions: {int(bad.sum())} non-finite entries (NaN/inf) in envs {rows[:8].tolist()}; "
                    "fix the policy, or set TaskConfig(nonfinite_actions='zero') to replace them by 0"
                )
            a = np.where(bad, 0.0, a)
        return a

    # ------------------------------------------------------------------ checkpoint state
    def state_dict(self) -> dict[str, Any]:
        """Everything that evolves while stepping: simulator state, joint targets, demo frames,
        episode statistics, demo weights and the env's RNG (numpy arrays and plain types).
        :meth:`load_state_dict` of it continues the same rollout."""
        sim = self.sim.get_state()
        return {
            "sim": {f: np.array(getattr(sim, f)) for f in sim.__dataclass_fields__},
            "targets": np.array(self._last_targets),
            "frame": self.frame.copy(),
            "stats": {k: np.array(v) for k, v in vars(self.stats).items()},
            "w_imi": self.w_imi,
            "w_bc": self.w_bc,
            "rng": self.rng.bit_generator.state,
            "placement": {"offset": self.placement.offset.copy(), "yaw": self.placement.yaw.copy()},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` (arrays may be tensors); shapes must match this env."""

        def arr(x: Any) -> np.ndarray:
            return x.numpy() if isinstance(x, torch.Tensor) else np.asarray(x)

        frame = arr(state["frame"]).astype(np.int64)
        if frame.shape != (self.num_envs,):
            raise ValueError(f"env state: frame has shape {frame.shape}, this env has {self.num_envs} envs")
        targets = arr(state["targets"]).astype(np.float64)
        self.sim.set_joint_targets(targets, None)
        self.sim.set_state(SimState(**{k: arr(v).astype(np.float64) for k, v in state["sim"].items()}), None)
        self._last_targets = targets
        self.frame = frame
        st = state["stats"]
        self.stats = EpisodeStats(
            length=arr(st["length"]).astype(np.int64),
            on_platform=arr(st["on_platform"]).astype(bool),
            start_frame=arr(st["start_frame"]).astype(np.int64),
            ret=arr(st["ret"]).astype(np.float64),
        )
        self.set_demo_weights(float(state["w_imi"]), float(state["w_bc"]))
        self.rng.bit_generator.state = state["rng"]
        self.placement.offset[:] = arr(state["placement"]["offset"])
        self.placement.yaw[:] = arr(state["placement"]["yaw"])
        self._place_reference(self._rows)

    def observe(self) -> torch.Tensor:
        """Observations (N, obs_dim) of the current state (what the last step/reset returned)."""
        return self._to_torch(self._observe(self.sim.get_state()))

    # ------------------------------------------------------------------ observation / reward
    def _on_platform(self, state: SimState) -> np.ndarray:
        """Object over the platform: the centre of its bottom part's points over the footprint (unless
        ``free_carry``) and its lowest point no more than ``platform_z_tol`` below the platform top."""
        p = self.spec.platform
        pts = transform_points(state.object_pos, state.object_quat, self._bottom_points[None])  # (N, P, 3)
        xy = p.contains_xy((pts[..., :2].min(axis=1) + pts[..., :2].max(axis=1)) / 2) | self.cfg.free_carry
        return xy & (pts[..., 2].min(axis=1) > p.top_z - self.cfg.platform_z_tol)

    def _observe(self, state: SimState) -> np.ndarray:
        q = self.joints.actuated(state.hand_qpos)
        qd = self.joints.actuated(state.hand_qvel)
        ref_next = self.reference(1)
        f1 = np.minimum(self.frame + 1, self.demo.num_frames - 1)
        tpos, _, tang = self.object_reference(f1)
        p = self.spec.platform
        origin = np.array([*p.center_xy, p.top_z])
        obs = np.concatenate(
            [
                q,
                0.1 * qd,
                ref_next - q,
                state.object_pos - origin,
                state.object_quat,
                state.object_angle[:, None],
                0.5 * state.object_linvel,
                0.2 * state.object_angvel,
                0.2 * state.object_angle_vel[:, None],
                tpos - state.object_pos,
                (tang - state.object_angle)[:, None],
                (self.frame / max(1, self.demo.num_frames - 1))[:, None],
            ],
            axis=1,
        )
        return np.clip(obs, -self.cfg.obs_clip, self.cfg.obs_clip)

    def _reward(
        self, state: SimState, actions: np.ndarray, targets: np.ndarray, ref_cmd: np.ndarray
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        rc = self.cfg.rewards
        f = self.frame
        t = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float64)  # noqa: E731
        tpos, tquat, tang = self.object_reference(f)
        r_task = R.task_reward(
            t(state.object_pos),
            t(state.object_quat),
            t(state.object_angle),
            t(tpos),
            t(tquat),
            t(tang),
            rc.beta_pos,
            rc.beta_rot,
            rc.beta_ang,
        )
        q = self.joints.actuated(state.hand_qpos)
        ref_q = self.hand_reference(f)
        wp = np.stack([q[:, c] for c in self._wrist_cols], axis=1)  # (N, S, 3)
        wr = np.stack([q[:, c + 3] for c in self._wrist_cols], axis=1)
        rwp = np.stack([ref_q[:, c] for c in self._wrist_cols], axis=1)
        if self._use_kp and self.demo.keypoints is not None:
            kp, _ = self.sim.link_poses(self._kp_links)
            ref_kp = self.keypoint_reference(f)
            kp_w, wr_w = rc.imi_kp_weight, rc.imi_wrist_weight
        else:
            kp = ref_kp = np.zeros((self.num_envs, 1, 3))
            kp_w, wr_w = 0.0, 1.0
        r_imi = R.imitation_reward(
            t(wp),
            t(rpy_to_quat(wr)),
            t(kp),
            t(rwp),
            t(self._ref_wrist_quat[self._rows, f]),
            t(ref_kp),
            rc.imi_kp_coef,
            rc.imi_wrist_rot_coef,
            rc.imi_wrist_pos_coef,
            kp_w,
            wr_w,
        )
        r_bc = R.bc_reward(t(targets), t(ref_cmd), self._joint_range.double(), rc.bc_coef)
        r_con = self._contact_reward(f)
        r_act = R.action_penalty(t(actions))
        terms = {"task": r_task, "imi": r_imi, "bc": r_bc, "con": r_con, "act": r_act}
        total, _ = R.combine(terms, rc.weights(self.w_imi, self.w_bc))
        return total.numpy(), {k: v.numpy() for k, v in terms.items()}

    def _contact_reward(self, frames: np.ndarray) -> torch.Tensor:
        if self._contact_rows is None or self.demo.contact_pos is None or self.demo.contact_part is None:
            return torch.ones(self.num_envs, dtype=torch.float64)
        rc = self.cfg.rewards
        rep = self.sim.contacts()
        ppos, pquat = self.sim.link_poses(("object/bottom", "object/top"))
        ref_part = torch.as_tensor(self.demo.contact_part[frames], dtype=torch.long)
        sim_pos, sim_has = R.contact_positions_in_part_frame(
            torch.as_tensor(rep.force),
            torch.as_tensor(rep.position),
            self._contact_rows.tolist(),
            self._contact_cols.tolist(),
            torch.as_tensor(ppos),
            torch.as_tensor(pquat),
            ref_part,
            rc.contact_min_force,
        )
        ref_pos = torch.as_tensor(self.demo.contact_pos[frames])
        return R.contact_reward(sim_pos, sim_has, ref_pos, ref_part >= 0, rc.contact_coef, rc.contact_miss_distance)

    @staticmethod
    def _to_torch(x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(x, dtype=torch.float32)

    def close(self) -> None:
        """Release the backend."""
        self.sim.close()


def _mesh_vertices(path: object) -> np.ndarray:
    """Convex-hull vertices (V, 3) of a part mesh: its extreme points in any orientation, which is
    all the platform alignment and the on-platform test need."""
    import trimesh

    mesh = trimesh.load(str(path), force="mesh")
    return np.asarray(mesh.convex_hull.vertices, dtype=np.float64)  # type: ignore[attr-defined]


def _sanitize(state: SimState) -> SimState:
    """Replace non-finite entries by zeros (a unit quaternion for orientation) so rewards stay finite."""
    s = state.copy()
    for name in (
        "hand_qpos",
        "hand_qvel",
        "object_pos",
        "object_linvel",
        "object_angvel",
        "object_angle",
        "object_angle_vel",
    ):
        arr = getattr(s, name)
        arr[~np.isfinite(arr)] = 0.0
    badq = ~np.all(np.isfinite(s.object_quat), axis=1)
    s.object_quat[badq] = np.array([1.0, 0.0, 0.0, 0.0])
    return s
