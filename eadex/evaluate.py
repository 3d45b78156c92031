"""Evaluation under one protocol: a trained run's policy, the zero-action baseline and the open-loop
demo replay are measured the same way (same env, seeds, randomised set-ups, episode count).

Every result holds ``success_rate`` with its Wilson 95 % interval ``success_ci95`` [low, high],
``episodes``, the per-episode ``final_angle_deg`` list, and ADD-AUC / ADD-AUC3 against the demo's
object trajectory (displaced with each episode's object placement) over the episode's full demo
horizon (:mod:`eadex.metrics`). Episodes differ through the env's seeded reset randomisation
(object placement, start pose); ``seed`` picks the evaluation's draws. With ``video`` the first
evaluated episode(s) are also filmed as H.264 MP4 (:class:`eadex.recorder.EpisodeRecorder`; it only
watches, so the numbers are those of the same evaluation without video).

Evaluation always runs with the object assistance off (:meth:`TrainConfig.eval_task`), whatever the
run trained with: a run trained under DexMachina's curriculum (virtual object controllers) is
scored on what its hands do alone, as DexMachina evaluates (``object_assist`` false in every result).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from eadex import rsl_rl_compat
from eadex.checkpoints import CheckpointError, CheckpointStore, load_checkpoint
from eadex.env import EaDexEnv, Mode
from eadex.metrics import add_auc, sample_part_points
from eadex.rollout import EpisodeResult, StepHook, rollout, summarize
from eadex.stats import success_summary
from eadex.train_config import TrainConfig, load_run_config
from eadex.vecenv import RslRlVecEnv

#: an object trajectory: bottom-part position (L, 3) m, wxyz (L, 4), articulation angle (L,) rad
Pose3 = tuple[np.ndarray, np.ndarray, np.ndarray]


def load_policy(vec: RslRlVecEnv, ppo_cfg: dict[str, Any], state: dict[str, Any], source: Path) -> Any:
    """The actor of checkpoint ``state`` (read from ``source`` by :func:`read_checkpoint`), built
    for ``vec`` (deterministic forward)."""
    alg = rsl_rl_compat.build_ppo(vec.get_observations(), vec, ppo_cfg, device=vec.device)  # where the env computes
    try:
        return rsl_rl_compat.load_actor(alg, state["alg"])
    except (KeyError, RuntimeError) as e:
        raise CheckpointError(f"checkpoint {source} does not fit this run's policy: {e!r}") from e


def read_checkpoint(run_dir: Path, checkpoint: str | Path | None = None) -> tuple[Path, dict[str, Any]]:
    """The checkpoint to roll out and its state, read once: ``checkpoint`` when given, else the
    run folder's newest one that verifies (damaged newer ones are skipped). Files are verified
    against their checksum and loaded without running pickled code (:mod:`eadex.checkpoints`)."""
    if checkpoint is not None:
        path = Path(checkpoint)
        return path, load_checkpoint(path)
    found = CheckpointStore(run_dir / "checkpoints").newest_valid()
    if found.path is None or found.state is None:
        why = "; ".join(r for _, r in found.skipped) or "no checkpoint files"
        raise FileNotFoundError(f"{run_dir / 'checkpoints'}: no valid checkpoint ({why})")
    return found.path, found.state


#: default evaluation size: distinct episodes per evaluation and envs stepping them
DEFAULT_EPISODES = 50
DEFAULT_EVAL_ENVS = 10
DEFAULT_EVAL_SEED = 12345
#: baseline policies :func:`evaluate_baseline` knows: zero actions, or the open-loop demo replay
BASELINES = ("zero", "replay")


def rollout_episodes(
    env: EaDexEnv,
    act: Any,
    episodes: int,
    compute_add: bool = False,
    max_steps: int | None = None,
    on_step: StepHook | None = None,
    reset: bool = True,
) -> dict[str, Any]:
    """Run ``act(obs) -> actions`` until ``episodes`` episodes have finished (:func:`eadex.rollout.rollout`;
    RolloutBudgetError when ``max_steps`` ends first) and aggregate them (module docstring): success
    rate and Wilson interval, per-episode final angles (deg) and their mean, mean length (control
    steps), diverged count, and with ``compute_add`` the mean ADD-AUC and ADD-AUC3 (and the
    per-episode ADD-AUC3 values, ``add_auc3_episodes``). ``on_step``:
    :func:`~eadex.rollout.rollout`'s per-step hook (e.g. an :class:`~eadex.recorder.EpisodeRecorder`).
    ``reset``: the rollout resets ``env`` first; False when the caller just reset it (as the
    rollout would: the same set-ups), e.g. to draw the start frame."""
    results = rollout(env, act, episodes, max_steps=max_steps, trajectories=compute_add, on_step=on_step, reset=reset)
    s = summarize(results)
    out: dict[str, Any] = {
        **success_summary([r.success for r in results]),
        "final_angle_deg": [float(np.degrees(r.final_angle)) for r in results],
        "final_angle_mean_deg": float(np.degrees(s.final_angle_mean)),
        "episode_length_mean": s.length_mean,
        "diverged": s.diverged,
    }
    if compute_add:
        pts = sample_part_points(env.spec.object)
        adds = [add_auc(env.spec.object, pts, *_sim_and_reference(env, r), horizon=_horizon(env, r)) for r in results]
        out["add_auc"] = float(np.mean([a["add_auc"] for a in adds]))
        out["add_auc3"] = float(np.mean([a["add_auc3"] for a in adds]))
        out["add_auc3_episodes"] = [float(a["add_auc3"]) for a in adds]
    return out


def _horizon(env: EaDexEnv, r: EpisodeResult) -> int:
    """Control steps the episode would have lasted had it not ended early (its demo horizon)."""
    return int(min(env.max_episode_steps, env.demo.num_frames - 1 - r.start_frame))


def _sim_and_reference(env: EaDexEnv, r: EpisodeResult) -> tuple[Pose3, Pose3]:
    """(object pos, quat, angle) of an episode and of its target: the demo displaced with the
    env's object placement where the env reports it, else the demo at the same frames."""
    tr = r.trajectory
    assert tr is not None, "rollout(..., trajectories=True) needed"
    if tr.ref_pos is not None and tr.ref_quat is not None and tr.ref_angle is not None:
        ref = (tr.ref_pos, tr.ref_quat, tr.ref_angle)
    else:
        d, f = env.demo, tr.frame
        ref = (d.object_pos[f], d.object_quat[f], d.object_angle[f])
    return (tr.pos, tr.quat, tr.angle), ref


def eval_env(cfg: TrainConfig, num_envs: int, seed: int, mode: Mode = "train") -> EaDexEnv:
    """The env a run is evaluated on: :meth:`TrainConfig.eval_task` (no object assistance, no random
    start) on the run's backend, seeded with ``seed`` (torch's global generator too, as the
    policy's sampling reads it); not reset yet."""
    torch.manual_seed(seed)
    return cfg.make_env(num_envs=num_envs, seed=seed, mode=mode, task=cfg.eval_task())


def _evaluate(
    cfg: TrainConfig,
    policy: str,
    act: Any,
    episodes: int,
    num_envs: int,
    seed: int,
    video: str | Path | None = None,
    video_episodes: int = 1,
) -> dict[str, Any]:
    env = eval_env(cfg, num_envs, seed, "replay" if policy == "replay" else "train")
    rec = None
    try:
        if video is not None:  # film the first episode of envs 0 .. video_episodes - 1
            from eadex.recorder import EpisodeRecorder

            ids = range(max(1, min(video_episodes, env.num_envs, episodes)))
            rec = EpisodeRecorder(env, ids, title=f"{cfg.hand} x {cfg.object} on {cfg.backend}, {policy}")
        if act is None:
            zeros = torch.zeros(env.num_envs, env.action_dim)
            fn: Any = lambda o: zeros  # noqa: E731 - zero actions (replay mode ignores them)
        else:
            fn = act(env)
        if rec is not None:  # the reset the rollout would do (same draws), then the start frame
            env.reset()
            rec.grab(0)
        res = rollout_episodes(env, fn, episodes, compute_add=True, on_step=rec, reset=rec is None)
    finally:
        env.close()
        if rec is not None:
            rec.close()
    res.update({"policy": policy, "backend": cfg.backend, "hand": cfg.hand, "object": cfg.object, "seed": seed})
    res["object_assist"] = env.assist is not None and bool(env.assist.active.any())
    if rec is not None and video is not None:
        res["videos"] = rec.write(video, stem=f"{cfg.hand}-{cfg.object}-{cfg.backend}-{policy}-s{seed}")
    return res


def evaluate_baseline(
    cfg: TrainConfig,
    policy: str = "zero",
    episodes: int = DEFAULT_EPISODES,
    num_envs: int = DEFAULT_EVAL_ENVS,
    seed: int = DEFAULT_EVAL_SEED,
    video: str | Path | None = None,
    video_episodes: int = 1,
) -> dict[str, Any]:
    """The ``"zero"``-action policy or the open-loop demo ``"replay"`` on run config ``cfg``'s task
    (hand, object, backend, demo, task config), evaluated exactly as :func:`evaluate_run` does.
    With residual finger actions (the default) the two are the same policy. ``video`` (a ``.mp4``
    path or a folder): also film the first ``video_episodes`` evaluated episodes as H.264 MP4
    (listed under ``"videos"``; :meth:`eadex.recorder.EpisodeRecorder.write`)."""
    if policy not in BASELINES:
        raise ValueError(f"unknown baseline policy {policy!r}; expected one of {BASELINES}")
    return _evaluate(cfg, policy, None, episodes, num_envs, seed, video, video_episodes)


def evaluate_run(
    run_dir: str | Path,
    backend: str | None = None,
    episodes: int = DEFAULT_EPISODES,
    num_envs: int = DEFAULT_EVAL_ENVS,
    seed: int = DEFAULT_EVAL_SEED,
    checkpoint: str | Path | None = None,
    video: str | Path | None = None,
    video_episodes: int = 1,
    stochastic: bool = False,
) -> dict[str, Any]:
    """A run's policy (its newest valid checkpoint, or ``checkpoint``), optionally on another
    backend, under the evaluation protocol (module docstring); ``video`` as in
    :func:`evaluate_baseline`. The policy is deterministic (the actor's mean action, the reported
    protocol) unless ``stochastic``: then actions are sampled from the actor's Gaussian, as during
    training, with torch's generator seeded by ``seed`` (a diagnostic of how much a result owes to
    the exploration noise; the result's ``"policy"`` is ``"trained-stochastic"``)."""
    run_dir = Path(run_dir)
    cfg = load_run_config(run_dir)
    if backend:
        cfg = replace(cfg, backend=backend)
    ckpt, state = read_checkpoint(run_dir, checkpoint)

    def act(env: EaDexEnv) -> Any:
        vec = RslRlVecEnv(env, env.observe())  # no reset here: the rollout's reset draws the set-ups, as for baselines
        actor = load_policy(vec, cfg.ppo.rsl_rl_cfg(), state, ckpt)
        return lambda o: actor(vec._wrap(o), stochastic_output=stochastic)

    policy = "trained-stochastic" if stochastic else "trained"
    res = _evaluate(cfg, policy, act, episodes, num_envs, seed, video, video_episodes)
    res.update({"run": str(run_dir), "checkpoint": ckpt.name})
    return res
