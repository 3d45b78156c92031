"""How a grid run's task is built (``benchmarks/grid.py``): its demo (built-in, hold, or an ARCTIC
sequence retargeted and cached under ``OUT/demos``), its object (for the ARCTIC suite the real ARCTIC
object imported under ``OUT/objects``), its annealing schedule and object curriculum, its TrainConfig.

The ARCTIC suite (paper Table 1): the Ability hand × ``ketchup_use_01``, ``mixer_use_01``,
``waffleiron_use_01``; its runs let the object be carried off the platform's footprint
(``TaskConfig.free_carry``: the sequences lift and carry it, and DexMachina ends an episode only
when the object falls) and, with ``RunSpec.curriculum``, train under DexMachina's object curriculum
(:func:`eadex.train.curriculum_schedule` for the run's budget); evaluation is always without it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import _common as C
from _grid_results import RunSpec, Spec

from eadex import hands

#: ARCTIC sequences in ``$EADEX_SHARED/data/arctic/sequences`` (object = the name's first word): paper Table 1
ARCTIC_SEQUENCES = ("ketchup_use_01", "mixer_use_01", "waffleiron_use_01")
#: the hand of the paper's Table 1
ARCTIC_HAND = "ability"
#: the ARCTIC suite's ``TaskConfig.demo_playback``: DexMachina's (one ARCTIC frame per 60 Hz control
#: step, twice the recorded speed), whose numbers Table 1 is printed next to
ARCTIC_PLAYBACK = "frame_per_step"
#: ``--quick``: the ARCTIC budget (iterations, envs, eval episodes, clip of the sequences' frames)
ARCTIC_QUICK = (20, 8, 4, "40-100")


def default_arctic_hands() -> list[str]:
    """The Ability hand (Table 1's) when it is built in, else every built-in hand."""
    names = list(hands.names())
    return [ARCTIC_HAND] if ARCTIC_HAND in names else names


def annealing_for(spec: RunSpec, rewards: Any, replay: dict[str, float] | None = None) -> Any:
    """The annealing schedule of a run, or None to let the Trainer calibrate it on the demo replay.

    fixed: disabled (weights never change). anneal: the Trainer's calibrated schedule; with ``--tau-k``,
    ``--tau-k-ratio`` or a budget under 60 epochs it is built here (calibrated from ``replay`` when
    given, at the spec's τ_k ratio; required with one) and, for short budgets, compressed (window
    it/8, wait it/4, cooldown it/8)."""
    from eadex.train import calibrated_annealing, default_annealing
    from eadex.train_config import TAU_K_RATIO

    it = spec.iterations
    if spec.mode == "fixed":
        return replace(default_annealing(rewards, it), enabled=False)
    if spec.tau_k_ratio is not None and replay is None:
        raise ValueError("annealing_for: tau_k_ratio needs the task's replay measurement")
    if spec.tau_k is None and spec.tau_k_ratio is None and it >= 60:
        return None
    ratio = TAU_K_RATIO if spec.tau_k_ratio is None else spec.tau_k_ratio
    ann = calibrated_annealing(rewards, replay, it, ratio) if replay is not None else default_annealing(rewards, it)
    if spec.tau_k is not None:
        ann = replace(ann, tau_k=spec.tau_k)
    if it < 60:
        ann = replace(ann, window=max(2, it // 8), e_wait=max(1, it // 4), cooldown=max(1, it // 8))
    return replace(ann, enabled=True)


def same_run_config(stored: Any, cfg: Any) -> bool:
    """Whether a run folder's config is ``cfg`` (a None annealing matches the Trainer's calibrated
    one; ``sim_workers`` is not compared: how many processes step the envs changes no number,
    ``tests/test_subproc_backend.py``)."""
    if cfg.annealing is None:
        cfg = replace(cfg, annealing=stored.annealing)
    return bool(stored == replace(cfg, sim_workers=stored.sim_workers))


def arctic_builder() -> tuple[Callable[[Any, str], Any] | None, str]:
    """(``retarget(ProcessedSequence, hand) -> RetargetedDemo``, "") or (None, why it is unavailable)."""
    try:
        from eadex.demo.retarget import human_from_processed, retarget_demo
    except ImportError as e:
        return None, f"the retargeting module does not provide human_from_processed/retarget_demo ({e})"

    def build(seq: Any, hand: str) -> Any:
        demo, _ = retarget_demo(human_from_processed(seq), hand)
        return demo

    return build, ""


def arctic_sequence_path(seq: str) -> Path:
    """The processed ARCTIC sequence file (needs EADEX_SHARED)."""
    from eadex.paths import shared_dir

    root = shared_dir()
    if root is None:
        raise FileNotFoundError("EADEX_SHARED is not set: the ARCTIC sequences live in $EADEX_SHARED/data/arctic")
    p = root / "data" / "arctic" / "sequences" / f"{seq}.npy"
    if not p.is_file():
        raise FileNotFoundError(f"ARCTIC sequence {p} not found")
    return p


def demo_path_for(spec: Spec, out: Path) -> Path | None:
    """The demo file of a run (built and cached under OUT/demos), or None for the built-in demo."""
    folder = out / "demos"
    if spec.demo == "builtin":
        return None
    if spec.demo == "hold":
        return C.demo_file(spec.hand, spec.object, "hold", folder)
    if spec.demo.startswith("arctic:"):
        seq = spec.demo.split(":", 1)[1]
        path = folder / f"arctic-{spec.hand}-{seq}.npz"
        if spec.clip is not None:
            return clipped_demo(path if path.is_file() else demo_path_for(replace(spec, clip=None), out), spec.clip)
        if not path.is_file():
            fn, why = arctic_builder()
            if fn is None:
                raise RuntimeError(why)
            from eadex.demo.arctic import read_processed

            demo = fn(read_processed(arctic_sequence_path(seq)), spec.hand)
            if demo.meta.get("source") != "arctic":  # tag the suite's demos (kept: the retargeter's own source)
                demo = replace(demo, meta={**demo.meta, "source": "arctic", "source_detail": demo.meta.get("source")})
            demo.save(path)
        return path
    p = Path(spec.demo)
    if not p.is_file():
        raise FileNotFoundError(f"demo {spec.demo!r} is not builtin, hold, arctic:SEQ or an existing file")
    return p


def parse_clip(clip: str) -> tuple[int, int]:
    """``"START-END"`` -> (START, END), 0 <= START < END - 1."""
    a, sep, b = clip.partition("-")
    try:
        start, end = int(a), int(b)
    except ValueError:
        start, end = -1, -1
    if not sep or start < 0 or end <= start + 1:
        raise ValueError(f"clip {clip!r}: expected START-END, frames with 0 <= START < END - 1")
    return start, end


def clipped_demo(path: Path, clip: str) -> Path:
    """Frames [START, END) of the demo at ``path`` (DexMachina's ``--clip``), cached beside it."""
    from eadex.demo.retargeted import RetargetedDemo

    start, end = parse_clip(clip)
    out = path.with_name(f"{path.stem}-f{start}-{end}.npz")
    if out.is_file():
        return out
    d = RetargetedDemo.load(path)
    if end > d.num_frames:
        raise ValueError(f"clip {clip!r}: {path.name} has {d.num_frames} frames")
    cut = {k: getattr(d, k)[start:end] for k in ("qpos", "object_pos", "object_quat", "object_angle")}
    cut.update(
        {k: getattr(d, k)[start:end] for k in ("keypoints", "contact_pos", "contact_part") if getattr(d, k) is not None}
    )
    replace(d, **cut, meta={**d.meta, "clip": [start, end]}).save(out)
    return out


def env_object(spec: Spec, out: Path) -> str:
    """What the env loads as the object: the built-in asset, or for the ARCTIC suite the real ARCTIC
    object imported (frames kept, so ARCTIC object poses apply) into ``OUT/objects/arctic_<name>``."""
    if spec.suite != "arctic":
        return spec.object
    folder = out / "objects" / f"arctic_{spec.object}"
    if not (folder / "meta.json").is_file():
        from eadex.objects.importer import import_arctic
        from eadex.paths import shared_dir

        root = shared_dir()
        if root is None:
            raise FileNotFoundError("EADEX_SHARED is not set: the ARCTIC objects live in $EADEX_SHARED/data/arctic")
        import_arctic(root / "data" / "arctic" / "objects" / spec.object, folder)
    return str(folder.resolve())


def task_config(spec: Spec, out: Path) -> Any:
    """The TrainConfig of ``spec``'s task (hand, object, backend, demo, action space); for a run
    also its budget and seed."""
    from eadex.rewards.config import RewardConfig
    from eadex.task import TaskConfig
    from eadex.train import TrainConfig, curriculum_schedule

    demo_path = demo_path_for(spec, out)
    weight = getattr(spec, "demo_weight", None)
    task = TaskConfig(
        **({} if weight is None else {"rewards": RewardConfig(w_imi=weight, w_bc=weight)}),
        finger_action=spec.finger_action,
        free_carry=spec.suite == "arctic",  # ARCTIC sequences lift and carry the object
        demo_playback=spec.playback,
    )
    cfg = TrainConfig(
        hand=spec.hand,
        object=env_object(spec, out),
        backend=spec.backend,
        task=task,
        demo_path=str(demo_path) if demo_path else None,
    )
    if isinstance(spec, RunSpec):
        cfg = replace(
            cfg,
            num_envs=spec.num_envs,
            iterations=spec.iterations,
            seed=spec.seed,
            checkpoint_every=max(1, min(10, spec.iterations // 4)),
            curriculum=curriculum_schedule(spec.iterations) if spec.curriculum else None,
        )
    return cfg
