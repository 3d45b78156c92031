"""``EaDexEnv``: the batched bimanual task on any backend, with torch tensors at its boundary.

The environment knows the backend only through the :class:`~eadex.backends.SimBackend`
protocol and computes rewards with the pure functions of :mod:`eadex.rewards` from arrays
(state, contacts, demo frame). Vectorised API (``num_envs`` environments, auto-reset)::

    env = EaDexEnv(backend="mujoco", hand="allegro", object="box", num_envs=16)
    obs = env.reset()                                   # (N, obs_dim) float32
    obs, reward, terminated, truncated, info = env.step(actions)   # actions (N, action_dim)

``info["final"]`` holds, for environments that finished this step, their episode statistics
(numpy on the host: ``env_ids``, ``success``, ``final_angle``, ``length``, ``start_frame``,
``return``, ``diverged``) and the observation each ended in (``obs``, (k, obs_dim) float32
tensor); finished envs are reset in the same step unless ``autoreset=False`` (then the caller
resets them). ``info["reward_terms"]`` every reward term (N,) float32; ``info["diverged"]`` (N,)
bool; ``info["pre_reset"]`` the object state (float64), its demo reference and the demo frame
(long) of every env after this step, before any auto-reset (for metrics such as ADD-AUC).
:mod:`eadex.gym_env` offers the Gymnasium interface.

Device. The env computes on its backend's device (:attr:`EaDexEnv.device`, from
:func:`eadex.backends.device_view.device_view`): per control step, actions, PD targets, the
state, link poses, contacts, rewards, observations and termination are torch tensors there,
with no host copy (``cpu`` for MuJoCo, PyBullet and SAPIEN; MuJoCo Warp's device, e.g.
``cuda:0``). Every tensor the env returns or holds (``frame``, ``stats``) lives there.
Host work happens only when an env finishes — its episode statistics are copied out, and the
reset draws its randomisation with the env's numpy generator and writes the new state through
the backend's host API — and for the object assistance (whose law every backend evaluates on
the host). Reductions that branch (any env finished? any non-finite action?) read one bool.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Literal, TypeVar

import numpy as np
import torch
from torch import Tensor

from eadex import backends
from eadex.assist import ObjectAssist
from eadex.backends.base import SimBackend, SimState
from eadex.backends.device_view import StateTensors, device_view
from eadex.demo.retargeted import RetargetedDemo
from eadex.joints import JointLayout
from eadex.placement import Placement
from eadex.reference import DemoReference
from eadex.scene import SceneSpec, make_scene
from eadex.step_math import CONTACT_PARTS, StepMath
from eadex.task import ActionMap, TaskConfig, align_demo, resample_demo

Mode = Literal["train", "replay"]
_F = TypeVar("_F", bound=Callable[..., Any])


def _plain_tensors(fn: _F) -> _F:
    """Run an env method outside inference mode and without autograd, whatever mode the caller is in
    (rsl-rl rolls out under ``torch.inference_mode``, evaluation under ``no_grad``, a Gymnasium
    user under neither): every tensor the env makes and keeps is then an ordinary tensor, so the
    state it updates in place is never an inference tensor, and a compiled step
    (``compile_step``) sees one kind of input and is compiled once."""

    @functools.wraps(fn)
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        with torch.inference_mode(False), torch.no_grad():
            return fn(*args, **kwargs)

    return wrapped  # type: ignore[return-value]


def load_default_demo(hand: str, obj: str) -> RetargetedDemo:
    """The built-in demonstration for (hand, object), built and cached on first use."""
    from eadex.demo import builtin  # type: ignore[attr-defined]

    return builtin.load(hand, obj)


@dataclass
class EpisodeStats:
    """Per-env running episode statistics, (N,) tensors on the env's device.

    Attributes:
        length: control steps so far (long). on_platform: stayed on the platform so far (bool).
        start_frame: demo frame the episode started at (long). ret: return so far (float64).
    """

    length: Tensor
    on_platform: Tensor
    start_frame: Tensor
    ret: Tensor


class EaDexEnv:
    """Bimanual articulated-object manipulation following a retargeted demonstration.

    Args:
        backend: simulator name (``"mujoco"``, ``"pybullet"``, ``"sapien"``, ``"mujoco_warp"``).
        hand: robot hand family. object: articulated object name.
        demo: a :class:`RetargetedDemo` for this hand, or None for the built-in demo.
        num_envs: batch size. seed: seeds the backend and the env's own generator.
        config: :class:`~eadex.task.TaskConfig`. mode: ``"train"`` (actions drive the hands) or
            ``"replay"`` (actions are ignored; the hands follow the reference open-loop).
        torch_threads: sets ``torch.set_num_threads`` (process-wide) unless None; 1 is fastest for
            the env's small reward tensors next to a multi-threaded simulator.
        autoreset: reset finished envs inside :meth:`step` (True) or leave that to the caller.
        compile_step: how the step's tensor math (:meth:`eadex.step_math.StepMath.post_step`)
            runs: False (eager torch); True (``torch.compile``: several times less env overhead
            per step, ~20 s of compilation when the process first builds an env of this shape);
            ``"aot"`` (AOTInductor, :mod:`eadex.step_aot`: the least overhead per call, compiled
            once per graph and kept on disk, ~2 s of export per env). Both need a C++ compiler.
        sim_workers: processes the backend's envs are split over (:func:`eadex.backends.make`);
            None = :func:`eadex.backends.auto_workers` (PyBullet and SAPIEN: one per core from 16
            envs on; MuJoCo steps in threads instead).
    """

    @_plain_tensors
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
        compile_step: bool | Literal["aot"] = False,
        sim_workers: int | None = None,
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
        self.sim: SimBackend = backends.make(backend, self.spec, num_envs, workers=sim_workers)
        self.view = device_view(self.sim)  # the per-step tensor interface (eadex.backends.device_view)
        #: where every per-step tensor lives (the backend's device)
        self.device: torch.device = self.view.device
        self.rng = np.random.default_rng(seed)
        self.sim.seed(seed)

        demo = demo if demo is not None else load_default_demo(hand, object)
        self._check_demo(demo)
        demo = resample_demo(demo, self.spec.control_dt, self.cfg.demo_playback)
        wrist_cols = np.array(
            [[self.sim.actuated_joint_names.index(h.qualify(j)) for j in h.wrist_joints[:3]] for h in self.spec.hands]
        )
        bottom = _mesh_vertices(self.spec.object.part_meshes[0])
        if self.cfg.align_demo_to_platform:
            demo = align_demo(demo, self.spec.platform, bottom, wrist_cols)
        lim = self.sim.actuated_limits
        clipped = np.clip(demo.qpos, lim[:, 0], lim[:, 1])
        if not np.array_equal(clipped, demo.qpos):  # a reference outside the joint limits is unreachable
            demo = replace(demo, qpos=clipped, meta={**demo.meta, "clipped_to_limits": True})
        self.demo = demo
        # an episode ends at the demo's last frame whatever the cap: a longer cap would be a length no
        # episode reaches (the curriculum's decay waits for lengths near it, the reward sums divide by it)
        self.max_episode_steps = int(min(self.cfg.max_episode_steps or demo.num_frames, demo.num_frames - 1))
        if self.max_episode_steps < 1:
            raise ValueError(f"demo {demo.name!r} is too short: {demo.num_frames} frames at {demo.fps} Hz")

        self.action_map = ActionMap.build(self.sim.actuated_joint_names, self.sim.actuated_limits, self.cfg)
        self.action_dim = len(self.sim.actuated_joint_names)
        self.joints = JointLayout.from_spec(self.spec)
        if self.joints.names != tuple(self.sim.hand_joint_names) or self.joints.actuated_names != tuple(
            self.sim.actuated_joint_names
        ):
            raise RuntimeError(f"backend {backend!r} orders joints differently from eadex.joints.JointLayout")
        dev = self.device

        def on(x: Any, dtype: torch.dtype = torch.float64) -> Tensor:
            return torch.as_tensor(np.asarray(x), dtype=dtype, device=dev)

        self._wrist_cols = wrist_cols  # (S, 3) position columns; rotation columns follow them
        self._kp_links = tuple(h.qualify(link) for h in self.spec.hands for link in h.keypoint_links)
        use_kp = demo.keypoints is not None
        if demo.keypoints is not None and demo.keypoints.shape[1] != len(self._kp_links):
            raise ValueError(
                f"demo {demo.name!r}: keypoints has {demo.keypoints.shape[1]} links per frame, the {hand!r} hand "
                f"has {len(self._kp_links)} keypoint links ({self._kp_links[:2]}...); retarget the demo again"
            )
        contact_rows = contact_cols = None
        if demo.contact_pos is not None and demo.contact_links:
            report = self.sim.contacts()
            missing = [n for n in demo.contact_links if n not in report.bodies]
            if missing:
                raise ValueError(f"demo {demo.name!r}: contact links {missing} are not hand collision links")
            contact_rows = on([report.body_index(n) for n in demo.contact_links], torch.long)
            contact_cols = on([report.target_index(t) for t in CONTACT_PARTS], torch.long)
            part = demo.contact_part
            if part is not None and part.size and (part.min() < -1 or part.max() >= len(contact_cols)):
                raise ValueError(f"demo {demo.name!r}: contact_part must be -1 (none), 0 (bottom) or 1 (top)")

        self.set_demo_weights(self.cfg.rewards.w_imi, self.cfg.rewards.w_bc)  # also the step math's (2,) tensor
        n = self.num_envs
        #: (N,) long: each env's current demo frame
        self.frame = torch.zeros(n, dtype=torch.long, device=dev)
        self.stats = EpisodeStats(
            length=torch.zeros(n, dtype=torch.long, device=dev),
            on_platform=torch.ones(n, dtype=torch.bool, device=dev),
            start_frame=torch.zeros(n, dtype=torch.long, device=dev),
            ret=torch.zeros(n, dtype=torch.float64, device=dev),
        )
        #: per-env displacement of the set-up, redrawn at every reset (eadex.placement; host numpy)
        self.placement = Placement.identity(n, demo.object_pos[0])
        self._rows = np.arange(n)
        #: each env's demo reference under its placement, on the device (eadex.reference)
        self.ref = DemoReference(demo, wrist_cols, n, dev, self.cfg.reference_follows_object)
        self.ref.place(self._rows, self.placement)
        p = self.spec.platform
        #: the per-step tensor math after the backend's reads (eadex.step_math)
        self.math = StepMath(
            self.cfg,
            self.ref,
            act_cols=on(self.joints.actuated_index, torch.long),
            wrist_t=on(wrist_cols, torch.long),
            joint_range=on(np.maximum(self.action_map.upper - self.action_map.lower, 1e-3)),
            bottom_points=on(bottom),
            origin=on([*p.center_xy, p.top_z]),
            platform_half=on(np.asarray(p.size[:2]) / 2),
            use_keypoints=use_kp,
            contact_rows=contact_rows,
            contact_cols=contact_cols,
            max_episode_steps=self.max_episode_steps,
        )
        self._last_targets = on(demo.qpos[np.zeros(n, dtype=np.int64)])  # (N, A) PD targets of the last step
        self.obs_dim = int(self._observe(self.view.state()).shape[1])
        self._post_step = self._make_post_step(compile_step)
        self.assist = self._make_assist(full=True) if self.cfg.object_assist else None  # eadex.assist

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

    def _make_post_step(self, kind: bool | str) -> Callable[..., dict[str, Any]]:
        """The step math as ``compile_step`` says (eager, ``torch.compile`` or AOTInductor)."""
        if kind is False:
            return self.math.post_step
        if kind is True:
            return torch.compile(self.math.post_step, dynamic=False)  # type: ignore[return-value]
        if kind == "aot":
            from eadex.step_aot import AotPostStep

            a = torch.zeros((self.num_envs, self.action_dim), dtype=torch.float64, device=self.device)
            diverged = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
            ref_next = self.reference(1)
            kp, contacts = self._reads()
            state = self.view.state()
            example = (state, diverged, kp, contacts, a, self._last_targets, ref_next, self.frame, self.stats.length)
            return AotPostStep(self.math, (*example, self._weights))
        raise ValueError(f"compile_step must be False, True or 'aot', got {kind!r}")

    def _reads(self) -> tuple[Tensor | None, tuple[Tensor, Tensor, Tensor, Tensor] | None]:
        """The backend reads the reward needs beside the state: keypoint link positions (N, K, 3)
        (None unless the imitation reward compares keypoints) and the contact report's object
        columns with the parts' poses (None unless the contact reward reads contacts)."""
        kp = self.view.link_poses(self._kp_links)[0] if self.math.use_keypoints else None
        contacts = None
        if self.math.uses_contacts:  # the reward reads the object columns only
            force, position = self.view.contacts(CONTACT_PARTS)
            contacts = (force, position, *self.view.link_poses(CONTACT_PARTS))
        return kp, contacts

    def set_assist_gains(self, gains: Any) -> None:
        """Object-assistance gains (:meth:`eadex.assist.ObjectAssist.set_gains`): a scale of the full
        gains (scalar or per env; 0 = off), or per-env gains (e.g. a curriculum's)."""
        self.assist = self.assist or self._make_assist(full=False)
        self.assist.set_gains(gains)

    def _make_assist(self, full: bool) -> ObjectAssist:
        """The object assistance, targeting the demo's object state at each env's next frame."""
        return ObjectAssist(self.sim, self.num_envs, lambda: self.object_reference(self.next_frame(1)), full=full)

    @_plain_tensors
    def set_demo_weights(self, w_imi: float, w_bc: float) -> None:
        """Set the current imitation and BC reward weights (the annealer's output)."""
        self.w_imi, self.w_bc = float(w_imi), float(w_bc)
        self._weights = torch.tensor([self.w_imi, self.w_bc], dtype=torch.float64, device=self.device)

    # ------------------------------------------------------------------ demo reference per env
    def _placed(self, rows: np.ndarray) -> Placement:
        pl = self.placement
        return Placement(pl.pivot, pl.offset[rows], pl.yaw[rows])

    def hand_reference(self, frames: np.ndarray | Tensor, rows: np.ndarray | Tensor | None = None) -> Tensor:
        """Actuated joint reference (len(rows), A) at demo ``frames`` for env ``rows`` (all by
        default): the demo's, with each wrist displaced with the object when
        ``TaskConfig.reference_follows_object`` (eadex.placement)."""
        return self.ref.hand(frames, rows)

    def object_reference(
        self, frames: np.ndarray | Tensor, rows: np.ndarray | Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """The demo's object target at ``frames`` for env ``rows`` (all by default), displaced with
        that env's object: position (k, 3) m, wxyz (k, 4), articulation angle (k,) rad."""
        return self.ref.object(frames, rows)

    def keypoint_reference(self, frames: np.ndarray | Tensor) -> Tensor:
        """Demo keypoints (N, K, 3) at ``frames`` (displaced like the wrists, see :meth:`hand_reference`)."""
        return self.ref.keypoint(frames)

    def next_frame(self, offset: int = 1) -> Tensor:
        """(N,) each env's demo frame + ``offset``, clipped to the demo's last frame."""
        return torch.clamp(self.frame + offset, max=self.ref.last_frame)

    def reference(self, offset: int = 0) -> Tensor:
        """Reference actuated joint command (N, A) at frame + offset (clipped to the demo)."""
        return self.ref.hand(self.next_frame(offset))

    # ------------------------------------------------------------------ reset
    def _demo_state(self, frames: np.ndarray, rows: np.ndarray) -> SimState:
        """Simulator state (host) of env ``rows`` with hands at the reference and the (displaced)
        object at demo ``frames``, zero velocities, plus the start-pose randomisation."""
        n = len(frames)
        q_act = _host(self.hand_reference(frames, rows))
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
        j = self.joints.num_joints
        opos, oquat, oang = (_host(x) for x in self.object_reference(frames, rows))
        return SimState(
            hand_qpos=self.joints.expand(q_act),
            hand_qvel=np.zeros((n, j)),
            object_pos=opos,
            object_quat=oquat,
            object_linvel=np.zeros((n, 3)),
            object_angvel=np.zeros((n, 3)),
            object_angle=oang,
            object_angle_vel=np.zeros(n),
        )

    def _reset_envs(self, env_ids: np.ndarray, frames: np.ndarray | None = None) -> None:
        """Reset envs ``env_ids`` (host indices) to demo ``frames`` (drawn if None) under a new placement."""
        if len(env_ids) == 0:
            return
        if frames is not None:
            frames = np.asarray(frames, dtype=np.int64)
        elif self.cfg.random_start:  # the demo's first half (not the cap's, which may be shorter)
            hi = max(1, self.ref.last_frame // 2)
            frames = self.rng.integers(0, hi, size=len(env_ids))
        else:
            frames = np.zeros(len(env_ids), dtype=np.int64)
        cfg = self.cfg
        drawn = Placement.sample(
            self.rng, len(env_ids), self.placement.pivot, cfg.object_xy_range, cfg.object_yaw_range
        )
        self.placement.offset[env_ids] = drawn.offset
        self.placement.yaw[env_ids] = drawn.yaw
        self.ref.place(env_ids, self._placed(env_ids))
        self.sim.set_state(self._demo_state(frames, env_ids), env_ids)
        ids = torch.as_tensor(env_ids, dtype=torch.long, device=self.device)
        ft = torch.as_tensor(frames, dtype=torch.long, device=self.device)
        self._last_targets = self._last_targets.clone()
        self._last_targets[ids] = self.hand_reference(ft, ids)
        self.view.set_joint_targets(self._last_targets)
        self.frame[ids] = ft
        self.stats.start_frame[ids] = ft
        self.stats.length[ids] = 0
        self.stats.on_platform[ids] = True
        self.stats.ret[ids] = 0.0

    @_plain_tensors
    def reset(self, seed: int | None = None) -> Tensor:
        """Reset every environment; returns observations (N, obs_dim)."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.sim.seed(seed)
        self._reset_envs(self._rows)
        return self.observe()

    @_plain_tensors
    def reset_staggered(self) -> Tensor:
        """Reset with env i starting at a random demo frame (seeded), so that the batch's episodes
        are out of phase (like rsl-rl's ``init_at_random_ep_len``); later episodes start at the
        usual frame. Episodes that started mid-demo report ``start_frame > 0`` in ``info["final"]``."""
        frames = self.rng.integers(0, max(1, min(self.max_episode_steps, self.ref.last_frame)), size=self.num_envs)
        self._reset_envs(self._rows, frames)
        return self.observe()

    # ------------------------------------------------------------------ step
    @_plain_tensors
    def step(self, actions: Tensor | np.ndarray) -> tuple[Tensor, Tensor, Tensor, Tensor, dict[str, Any]]:
        """Apply actions (N, action_dim) for one control step; auto-resets finished envs."""
        a = self._check_actions(actions)
        ref_next = self.reference(1)
        if self.mode == "replay":
            targets = ref_next.clone()
            a = self.action_map.actions(targets, ref_next)
        else:
            targets = self.action_map.targets(a, ref_next)
        self._last_targets = targets
        self.view.set_joint_targets(targets)
        if self.assist is not None:
            self.assist.before_step()
        diverged = self.view.step()
        self.frame = self.next_frame(1)
        self.stats.length += 1

        kp, contacts = self._reads()
        state, length = self.view.state(), self.stats.length
        out = self._post_step(state, diverged, kp, contacts, a, targets, ref_next, self.frame, length, self._weights)
        bad, reward, terminated, truncated = out["bad"], out["reward"], out["terminated"], out["truncated"]
        self.stats.ret += reward
        self.stats.on_platform &= out["on"]
        done = terminated | truncated
        pre_reset = {k: out[k] for k in ("object_pos", "object_quat", "object_angle")}
        pre_reset["frame"] = self.frame.clone()
        pre_reset.update({k: out[k] for k in ("ref_object_pos", "ref_object_quat", "ref_object_angle")})
        obs = out["obs"]
        final: dict[str, Any] = {}
        if bool(done.any()):
            idt = torch.nonzero(done).squeeze(1)
            angle = out["object_angle"][idt]
            success = truncated[idt] & self.stats.on_platform[idt] & (angle > self.cfg.success_angle)
            final = {
                "env_ids": _host(idt),
                "success": _host(success),
                "final_angle": _host(angle),
                "length": _host(self.stats.length[idt]),
                "start_frame": _host(self.stats.start_frame[idt]),
                "return": _host(self.stats.ret[idt]),
                "diverged": _host(bad[idt]),
                "obs": obs[idt],
            }
            if self.autoreset:
                self._reset_envs(final["env_ids"])
                obs = self.observe()
        info: dict[str, Any] = {
            "reward_terms": out["terms"],
            "final": final,
            "diverged": bad,
            "pre_reset": pre_reset,
        }
        return obs, out["reward32"], terminated, truncated, info

    def _check_actions(self, actions: Tensor | np.ndarray) -> Tensor:
        """Actions as float64 (N, A) on the env's device; wrong shape, a non-floating dtype or (unless
        ``TaskConfig.nonfinite_actions == "zero"``) a NaN/inf entry is an error."""
        want = f"a float array of shape {(self.num_envs, self.action_dim)} (num_envs, action_dim) in [-1, 1]"
        if not isinstance(actions, Tensor):
            host = np.asarray(actions)
            if host.dtype.kind != "f":
                raise TypeError(f"actions: expected {want}, got dtype {host.dtype}")
            actions = torch.as_tensor(host)
        a = actions
        if not a.dtype.is_floating_point:
            raise TypeError(f"actions: expected {want}, got dtype {a.dtype}")
        if tuple(a.shape) != (self.num_envs, self.action_dim):
            raise ValueError(f"actions: expected {want}, got shape {tuple(a.shape)}")
        a = a.detach().to(device=self.device, dtype=torch.float64)
        if a.is_inference():  # the caller's inference tensor: an ordinary copy (see _plain_tensors)
            a = a.clone()
        bad = ~torch.isfinite(a)
        if bool(bad.any()):
            if self.cfg.nonfinite_actions != "zero":
                rows = torch.nonzero(bad.any(dim=1)).squeeze(1)
                raise ValueError(
                    f"actions: {int(bad.sum())} non-finite entries (NaN/inf) in envs {rows[:8].tolist()}; "
                    "fix the policy, or set TaskConfig(nonfinite_actions='zero') to replace them by 0"
                )
            a = torch.where(bad, torch.zeros_like(a), a)
        return a

    # ------------------------------------------------------------------ checkpoint state
    def state_dict(self) -> dict[str, Any]:
        """Everything that evolves while stepping: simulator state, joint targets, demo frames,
        episode statistics, demo weights and the env's RNG (numpy arrays and plain types).
        :meth:`load_state_dict` of it continues the same rollout."""
        sim = self.sim.get_state()
        return {
            "sim": {f: np.array(getattr(sim, f)) for f in sim.__dataclass_fields__},
            "targets": _host(self._last_targets),
            "frame": _host(self.frame),
            "stats": {k: _host(v) for k, v in vars(self.stats).items()},
            "w_imi": self.w_imi,
            "w_bc": self.w_bc,
            "rng": self.rng.bit_generator.state,
            "placement": {"offset": self.placement.offset.copy(), "yaw": self.placement.yaw.copy()},
        }

    @_plain_tensors
    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` (arrays may be tensors); shapes must match this env."""

        def arr(x: Any) -> np.ndarray:
            return _host(x) if isinstance(x, Tensor) else np.asarray(x)

        def dev(x: Any, dtype: torch.dtype) -> Tensor:
            return torch.tensor(arr(x), device=self.device).to(dtype)  # a copy: the env steps it in place

        frame = arr(state["frame"]).astype(np.int64)
        if frame.shape != (self.num_envs,):
            raise ValueError(f"env state: frame has shape {frame.shape}, this env has {self.num_envs} envs")
        targets = arr(state["targets"]).astype(np.float64)
        self.sim.set_joint_targets(targets, None)
        self.sim.set_state(SimState(**{k: arr(v).astype(np.float64) for k, v in state["sim"].items()}), None)
        self._last_targets = dev(targets, torch.float64)
        self.frame = dev(frame, torch.long)
        st = state["stats"]
        self.stats = EpisodeStats(
            length=dev(st["length"], torch.long),
            on_platform=dev(st["on_platform"], torch.bool),
            start_frame=dev(st["start_frame"], torch.long),
            ret=dev(st["ret"], torch.float64),
        )
        self.set_demo_weights(float(state["w_imi"]), float(state["w_bc"]))
        self.rng.bit_generator.state = state["rng"]
        self.placement.offset[:] = arr(state["placement"]["offset"])
        self.placement.yaw[:] = arr(state["placement"]["yaw"])
        self.ref.place(self._rows, self.placement)

    @_plain_tensors
    def observe(self) -> Tensor:
        """Observations (N, obs_dim) float32 of the current state (what the last step/reset returned)."""
        return self._observe(self.view.state()).to(torch.float32)

    def _observe(self, state: StateTensors) -> Tensor:
        """Observations (N, obs_dim) float64 of ``state`` at the current frames (:meth:`StepMath.observe`)."""
        return self.math.observe(state, self.frame)

    def close(self) -> None:
        """Release the backend."""
        self.sim.close()


def _host(x: Tensor) -> np.ndarray:
    """A tensor's values as a host numpy array (a copy)."""
    return x.detach().cpu().numpy().copy()


def _mesh_vertices(path: object) -> np.ndarray:
    """Convex-hull vertices (V, 3) of a part mesh: its extreme points in any orientation, which is
    all the platform alignment and the on-platform test need."""
    import trimesh

    mesh = trimesh.load(str(path), force="mesh")
    return np.asarray(mesh.convex_hull.vertices, dtype=np.float64)  # type: ignore[attr-defined]
