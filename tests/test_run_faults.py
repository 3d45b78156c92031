"""Runs that survive faults: kill -9 during training and during a checkpoint write, damaged and
malicious checkpoints, resumes that continue the original run, refused run folders, torn metrics."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from eadex import checkpoints
from eadex.checkpoints import CheckpointError, CheckpointStore, load_checkpoint
from eadex.cli import main
from eadex.evaluate import evaluate_run
from eadex.runlog import read_metrics
from eadex.task import hold_demo
from eadex.train import PPOConfig, TrainConfig, Trainer
from eadex.train_config import resumed_run_config

#: metrics that depend on wall-clock time, not on the rollout
_CLOCK = {"wall_time", "fps"}


def _cfg(tmp_path: Path, iterations: int = 4, every: int = 2) -> TrainConfig:
    demo = tmp_path / "hold.npz"
    if not demo.exists():
        hold_demo("inspire", frames=30).save(demo)
    return TrainConfig(
        hand="inspire",
        object="box",
        num_envs=2,
        iterations=iterations,
        seed=3,
        demo_path=str(demo),
        checkpoint_every=every,
        ppo=PPOConfig(num_steps_per_env=8, num_learning_epochs=1, num_mini_batches=1, hidden_dims=(32, 32)),
    )


def _train(cfg: TrainConfig, run: Path, **kw: bool) -> list[dict]:
    tr = Trainer(cfg, run, **kw)
    try:
        return tr.train()
    finally:
        tr.close()


def _rollout_metrics(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in _CLOCK} for r in rows]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[TrainConfig, Path]:
    """A 4-iteration run with checkpoints after iterations 2 and 4."""
    tmp = tmp_path_factory.mktemp("run")
    cfg = _cfg(tmp)
    run = tmp / "run"
    _train(cfg, run)
    return cfg, run


def test_keeps_the_last_k_checkpoints_with_checksums(tmp_path: Path) -> None:
    cfg = replace(_cfg(tmp_path, iterations=5, every=1), keep_checkpoints=2)
    _train(cfg, tmp_path / "run")
    names = sorted(p.name for p in (tmp_path / "run" / "checkpoints").iterdir())
    assert names == ["ckpt_000004.pt", "ckpt_000004.pt.sha256", "ckpt_000005.pt", "ckpt_000005.pt.sha256"]


def test_a_save_after_resuming_past_a_damaged_newer_checkpoint_keeps_itself(tmp_path: Path) -> None:
    """A run resumed from ckpt 20 because ckpt 30 was cut short (no checksum) saves ckpt 21: the
    damaged later file neither counts towards ``keep`` nor pushes out the checkpoint just written."""
    store = CheckpointStore(tmp_path, keep=1)
    store.save({"iteration": 20, "w": 1.0})
    store.path(30).write_bytes(b"cut short")  # its .sha256 was never written
    found = store.newest_valid()
    assert found.path == store.path(20) and [p.name for p, _ in found.skipped] == ["ckpt_000030.pt"]
    store.save({"iteration": 21, "w": 2.0})
    assert [i for i, _ in store.files()] == [21, 30]  # 20 pruned (keep=1 of those up to 21), 30 left
    assert store.newest_valid().state == {"iteration": 21, "w": 2.0}


def test_an_undecodable_checksum_file_is_a_damaged_checkpoint(tmp_path: Path) -> None:
    store = CheckpointStore(tmp_path, keep=3)
    store.save({"iteration": 1})
    store.save({"iteration": 2})
    store.path(2).with_name("ckpt_000002.pt.sha256").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CheckpointError, match="ckpt_000002.pt is damaged"):
        load_checkpoint(store.path(2))
    found = store.newest_valid()
    assert found.path == store.path(1) and [p.name for p, _ in found.skipped] == ["ckpt_000002.pt"]


def test_torch_rng_state_round_trips_and_reads_old_checkpoints(tmp_path: Path) -> None:
    """The checkpointed generator state (CPU, plus every CUDA device's where CUDA is in use)
    survives a save and a ``weights_only`` load; a bare CPU state (older checkpoints) still loads."""
    import torch

    from eadex.checkpoints import set_torch_rng_state, torch_rng_state

    store = CheckpointStore(tmp_path)
    torch.manual_seed(5)
    store.save({"iteration": 1, "rng": torch_rng_state(), "old": torch.get_rng_state()})
    want = torch.rand(4)
    state = store.newest_valid().state
    assert state is not None
    for saved in (state["rng"], state["old"]):
        set_torch_rng_state(saved)
        assert torch.equal(torch.rand(4), want)


def test_resume_continues_the_uninterrupted_run(finished_run: tuple[TrainConfig, Path], tmp_path: Path) -> None:
    cfg, run = finished_run
    full = read_metrics(run)
    assert [m["epoch"] for m in full] == [0, 1, 2, 3]
    # the same run, as if it had died after its checkpoint at iteration 2 (with one epoch more logged)
    cut = tmp_path / "cut"
    shutil.copytree(run, cut)
    for p in (cut / "checkpoints").glob("ckpt_000004.pt*"):
        p.unlink()
    tr = Trainer(cfg, cut, resume=True)
    assert tr.iteration == 2 and "ckpt_000002.pt" in tr.resume_note and "dropped 2 metrics lines" in tr.resume_note
    tr.train()
    tr.close()
    resumed = read_metrics(cut)
    assert [m["epoch"] for m in resumed] == [0, 1, 2, 3]  # no epoch twice, env_steps never goes back
    assert [m["env_steps"] for m in resumed] == sorted(m["env_steps"] for m in resumed)
    assert _rollout_metrics(resumed) == _rollout_metrics(full)  # bit-identical rewards, losses, weights


def test_a_checkpoint_of_another_config_is_refused(finished_run: tuple[TrainConfig, Path], tmp_path: Path) -> None:
    """Its state (same shapes) would load into another object, backend or reward: refused, naming
    the file and the fields; a field a resume may change (the budget) is no mismatch."""
    cfg, run = finished_run
    other = tmp_path / "other"
    shutil.copytree(run, other)
    variants = {
        "object": replace(cfg, object="mixer"),
        "backend": replace(cfg, backend="pybullet"),
        "seed": replace(cfg, seed=99),
        "ppo.learning_rate": replace(cfg, ppo=replace(cfg.ppo, learning_rate=1e-2)),
        "task.rewards.w_task": replace(cfg, task=replace(cfg.task, rewards=replace(cfg.task.rewards, w_task=5.0))),
    }
    for field, changed in variants.items():
        with pytest.raises(
            CheckpointError, match=rf"ckpt_000004\.pt: written by a run with another config \({field}\)"
        ):
            Trainer(changed, other, resume=True)
    tr = Trainer(replace(cfg, iterations=6, checkpoint_every=3), other, resume=True)
    tr.close()
    assert tr.iteration == 4


def test_a_plain_resume_keeps_the_budget_a_resume_extended(
    finished_run: tuple[TrainConfig, Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """... and ``eadex train --resume`` reads the checkpoint it resumes from once, for the config
    and the state both."""
    cfg, run = finished_run
    ext = tmp_path / "ext"
    shutil.copytree(run, ext)
    for p in (ext / "checkpoints").glob("ckpt_000004.pt*"):  # back to iteration 2
        p.unlink()
    tr = Trainer(replace(cfg, iterations=5, checkpoint_every=1), ext, resume=True)  # 2 -> 5
    tr.train()
    tr.close()
    assert json.loads((ext / "config.json").read_text())["iterations"] == 4  # the run as it started
    for p in (ext / "checkpoints").glob("ckpt_000005.pt*"):  # it died after iteration 4 of its 5
        p.unlink()
    assert resumed_run_config(ext).iterations == 5
    reads: list[str] = []
    real_load = checkpoints.load_checkpoint

    def counting_load(path: str | Path) -> dict[str, Any]:
        reads.append(Path(path).name)
        return real_load(path)

    monkeypatch.setattr(checkpoints, "load_checkpoint", counting_load)
    assert main(["train", "--resume", str(ext), "--eval-episodes", "2"]) == 0
    assert [m["epoch"] for m in read_metrics(ext)] == [0, 1, 2, 3, 4]
    assert reads.count("ckpt_000004.pt") == 1, reads


def test_a_checkpoint_field_of_the_wrong_type_names_the_file(
    finished_run: tuple[TrainConfig, Path], tmp_path: Path
) -> None:
    cfg, run = finished_run
    good = load_checkpoint(run / "checkpoints" / "ckpt_000004.pt")
    for name, key, value in (("sim", "env", {**good["env"], "sim": [1, 2]}), ("windows", "success_window", 3)):
        bad = tmp_path / name
        shutil.copytree(run, bad)
        CheckpointStore(bad / "checkpoints").save({**good, key: value})  # a valid checksum
        with pytest.raises(CheckpointError, match=r"ckpt_000004\.pt does not fit this run"):
            Trainer(cfg, bad, resume=True)


def test_damaged_newest_checkpoint_falls_back_to_the_previous(
    finished_run: tuple[TrainConfig, Path], tmp_path: Path
) -> None:
    cfg, run = finished_run
    bad = tmp_path / "bad"
    shutil.copytree(run, bad)
    newest = bad / "checkpoints" / "ckpt_000004.pt"
    with open(newest, "r+b") as f:  # 4 KB of garbage in the middle
        f.seek(newest.stat().st_size // 2)
        f.write(os.urandom(4096))
    with pytest.raises(CheckpointError, match="ckpt_000004.pt is damaged"):
        load_checkpoint(newest)
    tr = Trainer(cfg, bad, resume=True)
    tr.close()
    assert tr.iteration == 2 and "skipped ckpt_000004.pt" in tr.resume_note
    # eval uses the newest valid checkpoint; a damaged file named explicitly is a clear error
    assert evaluate_run(bad, episodes=2, num_envs=2)["episodes"] == 2
    with pytest.raises(CheckpointError, match="ckpt_000004.pt"):
        evaluate_run(bad, episodes=2, num_envs=2, checkpoint=newest)
    newest.write_bytes(newest.read_bytes()[:100])  # truncated
    with pytest.raises(CheckpointError, match="ckpt_000004.pt"):
        load_checkpoint(newest)


def test_malicious_checkpoint_runs_no_code(finished_run: tuple[TrainConfig, Path], tmp_path: Path) -> None:
    import hashlib
    import pickle

    _, run = finished_run
    evil = tmp_path / "evil"
    shutil.copytree(run, evil)
    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self) -> tuple:
            return (os.system, (f"touch {marker}",))

    for it in (2, 4):  # a crafted file with a matching checksum, as an attacker would make it
        p = evil / "checkpoints" / f"ckpt_{it:06d}.pt"
        data = pickle.dumps({"iteration": it, "alg": Payload()})
        p.write_bytes(data)
        p.with_name(p.name + ".sha256").write_text(hashlib.sha256(data).hexdigest())
    with pytest.raises(CheckpointError, match="cannot be loaded safely"):
        load_checkpoint(evil / "checkpoints" / "ckpt_000004.pt")
    assert main(["eval", str(evil), "--episodes", "2", "--num-envs", "2"]) == 1
    assert main(["train", "--resume", str(evil)]) == 1
    assert not marker.exists()


def test_existing_run_folder_is_refused_unless_overwrite(
    finished_run: tuple[TrainConfig, Path], tmp_path: Path
) -> None:
    cfg, run = finished_run
    other = tmp_path / "other"
    shutil.copytree(run, other)
    before = (other / "config.json").read_text()
    with pytest.raises(FileExistsError, match="--resume .* or replace it \\(--overwrite\\)"):
        Trainer(cfg, other)
    assert (other / "config.json").read_text() == before
    _train(replace(cfg, iterations=1, checkpoint_every=1), other, overwrite=True)
    assert [m["epoch"] for m in read_metrics(other)] == [0]
    assert [i for i, _ in CheckpointStore(other / "checkpoints").files()] == [1]


def test_zero_iterations_leaves_no_run(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="iterations must be >= 1"):
        Trainer(_cfg(tmp_path, iterations=0), tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_torn_last_metrics_line_is_skipped_torn_middle_line_names_the_file(tmp_path: Path) -> None:
    (tmp_path / "metrics.jsonl").write_text('{"epoch": 0, "w_imi": 1.0}\n{"epoch": 1, "w_im')
    assert [r["epoch"] for r in read_metrics(tmp_path)] == [0]
    (tmp_path / "metrics.jsonl").write_text('{"epoch": 0, "w_im\n{"epoch": 1}\n')
    with pytest.raises(ValueError, match="metrics.jsonl:1"):
        read_metrics(tmp_path)


# --------------------------------------------------------------------------- kill -9
def _spawn(code: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def test_kill_during_training_then_resume(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, iterations=40, every=2)
    run = tmp_path / "run"
    from eadex.train import to_jsonable

    code = (
        "import json; from eadex.train import Trainer, config_from_json\n"
        f"cfg = config_from_json(json.loads({json.dumps(json.dumps(to_jsonable(cfg)))}))\n"
        f"Trainer(cfg, {str(run)!r}).train()\n"
    )
    proc = _spawn(code)
    store = CheckpointStore(run / "checkpoints")
    deadline = time.time() + 120
    while time.time() < deadline and not any(i >= 4 for i, _ in store.files()):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    killed_at = max(i for i, _ in store.files())
    tr = Trainer(replace(cfg, iterations=killed_at + 2), run, resume=True)
    assert tr.iteration >= killed_at - cfg.checkpoint_every  # at most one checkpoint interval lost
    tr.train()
    tr.close()
    epochs = [m["epoch"] for m in read_metrics(run)]
    assert epochs == list(range(killed_at + 2))


@pytest.mark.parametrize("when", ["checkpoint", "checksum"])
def test_kill_during_a_checkpoint_write_then_resume(tmp_path: Path, when: str) -> None:
    """SIGKILL half-way through writing the 2nd checkpoint (or before its checksum): the resume
    cleans the temp file and continues from the 1st."""
    cfg = _cfg(tmp_path, iterations=3, every=1)
    run = tmp_path / "run"
    from eadex.train import to_jsonable

    code = (
        "import json, os, signal, tempfile; from pathlib import Path\n"
        "import eadex.checkpoints as ck\n"
        "from eadex.train import Trainer, config_from_json\n"
        "real_bytes, real_text = ck.atomic_write_bytes, ck.atomic_write_text\n"
        "def die_mid_write(path, data):\n"
        "    if '000002' not in Path(path).name: return real_bytes(path, data)\n"
        "    fd, tmp = tempfile.mkstemp(prefix=f'.{Path(path).name}.', suffix='.tmp', dir=Path(path).parent)\n"
        "    os.write(fd, data[: len(data) // 2]); os.kill(os.getpid(), signal.SIGKILL)\n"
        "def die_before_checksum(path, text):\n"
        "    if '000002' in Path(path).name: os.kill(os.getpid(), signal.SIGKILL)\n"
        "    return real_text(path, text)\n"
        + ("ck.atomic_write_bytes = die_mid_write\n" if when == "checkpoint" else "")
        + ("ck.atomic_write_text = die_before_checksum\n" if when == "checksum" else "")
        + f"cfg = config_from_json(json.loads({json.dumps(json.dumps(to_jsonable(cfg)))}))\n"
        f"Trainer(cfg, {str(run)!r}).train()\n"
    )
    proc = _spawn(code)
    proc.wait(timeout=180)
    assert proc.returncode == -signal.SIGKILL, proc.stdout.read().decode() if proc.stdout else ""
    folder = run / "checkpoints"
    if when == "checkpoint":
        assert any(p.name.endswith(".tmp") for p in folder.iterdir())
    tr = Trainer(cfg, run, resume=True)
    assert tr.iteration == 1
    assert not any(p.name.endswith(".tmp") for p in folder.iterdir())
    tr.train()
    tr.close()
    assert [m["epoch"] for m in read_metrics(run)] == [0, 1, 2]
