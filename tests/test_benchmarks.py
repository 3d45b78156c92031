"""Benchmark helpers and the Ray experiment grid: tiny runs, resume skips finished runs, failures are recorded."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"
sys.path.insert(0, str(BENCH))

import _common as C  # noqa: E402
import cross_sim  # noqa: E402
import grid  # noqa: E402

# ---------------------------------------------------------------------------- helpers (no simulator)


def test_markdown_and_csv(tmp_path: Path) -> None:
    rows: list[dict[str, object]] = [{"a": 1.23456, "b": math.nan, "c": "x"}, {"a": 1234.5, "b": None, "c": True}]
    md = C.markdown_table(rows, ["a", "b", "c"], ["A", "B", "C"])
    assert md.splitlines()[0] == "| A | B | C |"
    assert "| 1.235 | – | x |" in md and "| 1234 | – | yes |" in md
    p = C.write_csv(tmp_path / "t.csv", rows)
    assert p.read_text().splitlines()[0] == "a,b,c"
    C.write_json(tmp_path / "t.json", {"x": np.float64(math.inf), "y": np.arange(2), "p": tmp_path})
    assert json.loads((tmp_path / "t.json").read_text()) == {"x": None, "y": [0, 1], "p": str(tmp_path)}


def test_replay_errors_against_demo_and_reference() -> None:
    t = np.linspace(0, 1, 11)
    demo = {"demo_angle": t, "demo_pos": np.zeros((11, 3)), "pos": np.zeros((11, 3))}
    rep = {"mujoco": {**demo, "angle": t.copy()}, "other": {**demo, "angle": t + 0.01}}
    e = cross_sim.replay_errors(rep)
    assert e["mujoco"]["angle_rmse_demo_deg"] == pytest.approx(0.0)
    assert e["other"]["angle_rmse_demo_deg"] == pytest.approx(math.degrees(0.01))
    assert e["other"]["angle_rmse_ref_deg"] == pytest.approx(math.degrees(0.01))


def test_relative_improvement_and_annealing_modes() -> None:
    assert grid.relative_improvement(0.365, 0.235) == pytest.approx(0.553, abs=1e-3)
    assert math.isnan(grid.relative_improvement(0.3, 0.0))
    from eadex.rewards.config import RewardConfig

    replay = {"reward_con": 0.5, "episode_length": 100.0}
    a = grid.annealing_for(grid.RunSpec("allegro", "box", 0, "anneal", iterations=40), RewardConfig(), replay)
    f = grid.annealing_for(grid.RunSpec("allegro", "box", 0, "fixed", iterations=40), RewardConfig())
    assert a.enabled and not f.enabled and a.e_wait == 10 and a.tau_k == pytest.approx(0.3)
    # long budgets: the Trainer calibrates the thresholds itself
    assert grid.annealing_for(grid.RunSpec("allegro", "box", 0, "anneal", iterations=80), RewardConfig()) is None


# ---------------------------------------------------------------------------- the grid through Ray


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'ray>=2.9', the 'sweep' extra)")
    pypath = os.pathsep.join([str(BENCH), str(BENCH.parent)])
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=False,
        runtime_env={"env_vars": {"PYTHONPATH": pypath}},
    )
    yield ray
    ray.shutdown()


def _grid(out: Path, objects: list[str], *extra: str) -> int:
    return grid.main(
        [
            "--hands",
            "allegro",
            "--objects",
            *objects,
            "--seeds",
            "0",
            "--iterations",
            "1",
            "--num-envs",
            "2",
            "--eval-episodes",
            "2",
            "--workers",
            "2",
            "--demo",
            "hold",
            "--out",
            str(out),
            *extra,
        ]
    )


def test_grid_runs_resumes_and_records_failures(tmp_path: Path, ray_local: object) -> None:
    out = tmp_path / "grid"
    res = out / "results"
    # 1) interrupted sweep: only the first of the two runs gets launched
    assert _grid(out, ["box"], "--max-runs", "1") == 0
    first = sorted(res.glob("*.json"))
    assert [p.name for p in first] == ["allegro-box-s0-anneal.json"]
    r1 = json.loads(first[0].read_text())
    assert r1["status"] == "ok" and r1["attempts"] == 1 and r1["eval"]["episodes"] == 2
    mtime = first[0].stat().st_mtime_ns

    # 2) rerun with a broken task added: the finished run is skipped, the rest run, the broken one is recorded
    assert _grid(out, ["box", "nosuchobject"]) == 0
    assert first[0].stat().st_mtime_ns == mtime
    assert json.loads(first[0].read_text())["attempts"] == 1
    fixed = json.loads((res / "allegro-box-s0-fixed.json").read_text())
    assert fixed["status"] == "ok" and fixed["spec"]["mode"] == "fixed"
    bad = json.loads((res / "allegro-nosuchobject-s0-anneal.json").read_text())
    assert bad["status"] == "failed" and "nosuchobject" in bad["error"] and "Traceback" in bad["traceback"]

    # 3) rerun once more: nothing left to do for ok runs (and --skip-failed keeps the failures)
    stamps = {p.name: p.stat().st_mtime_ns for p in res.glob("*.json")}
    assert _grid(out, ["box", "nosuchobject"], "--skip-failed") == 0
    assert {p.name: p.stat().st_mtime_ns for p in res.glob("*.json")} == stamps

    summary = (out / "summary.md").read_text()
    assert "heatmap_anneal.png" in summary and "anneal_vs_fixed.png" in summary
    assert "allegro-nosuchobject-s0-anneal` failed" in summary
    for png in ("heatmap_anneal.png", "anneal_vs_fixed.png", "curves.png"):
        assert (out / png).stat().st_size > 1000


def test_arctic_suite_scores_add_auc3(tmp_path: Path, shared: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The ARCTIC part in-process (no Ray) with a stand-in retargeter: ADD-AUC3 per run and a Table 1 table."""
    from dataclasses import replace

    from eadex.task import hold_demo

    def stand_in(seq: object, hand: str) -> object:  # the object trajectory of the real sequence, hands held
        d = hold_demo(hand, frames=40, fps=30.0)
        s = seq  # ProcessedSequence
        return replace(
            d,
            object_pos=np.asarray(s.obj_trans[:40]),  # type: ignore[attr-defined]
            object_quat=np.asarray(s.obj_quat[:40]),  # type: ignore[attr-defined]
            object_angle=np.asarray(s.obj_arti[:40]),  # type: ignore[attr-defined]
            meta={"source": "arctic"},
        )

    monkeypatch.setattr(grid, "arctic_builder", lambda: (stand_in, ""))
    out = tmp_path / "g"
    args = grid.build_parser().parse_args(
        ["--hands", "allegro", "--objects", "box", "--seeds", "0", "--modes", "anneal", "--iterations", "1",
         "--num-envs", "2", "--eval-episodes", "2", "--arctic", "--arctic-hands", "allegro", "--arctic-seeds", "0",
         "--arctic-sequences", "mixer_use_01", "--demo", "hold", "--out", str(out)]
    )  # fmt: skip
    specs = grid.plan(args)
    arctic = [s for s in specs if s.suite == "arctic"]
    assert [s.key for s in arctic] == ["arctic-mixer_use_01-allegro-mixer-s0-anneal"]
    r = grid.run_one(grid.asdict(arctic[0]), str(out))
    assert r["status"] == "ok", r.get("traceback")
    assert 0.0 <= r["eval"]["add_auc3"] <= 1.0
    md = grid.summarize(out, specs, [], args).read_text()
    assert "ADD-AUC3" in md and "arctic_add_auc.png" in md
    assert "allegro-box-s0-anneal` has no result yet" in md
