"""Benchmark helpers and the Ray experiment grid: tiny runs, resume skips finished runs, failures are recorded;
baselines, Wilson intervals and paired differences of the grid summary equal eadex.stats over the results."""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parent.parent / "benchmarks"
sys.path.insert(0, str(BENCH))

import _common as C  # noqa: E402
import compare_grids  # noqa: E402
import cross_sim  # noqa: E402
import eval_noise  # noqa: E402
import grid  # noqa: E402

from eadex.stats import paired_bootstrap, wilson  # noqa: E402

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
    from eadex.train_config import TAU_K_RATIO

    replay = {"reward_con": 0.5, "episode_length": 100.0}
    a = grid.annealing_for(grid.RunSpec("allegro", "box", 0, "anneal", iterations=40), RewardConfig(), replay)
    f = grid.annealing_for(grid.RunSpec("allegro", "box", 0, "fixed", iterations=40), RewardConfig())
    assert a.enabled and not f.enabled and a.e_wait == 10 and a.tau_k == pytest.approx(TAU_K_RATIO * 0.5)
    # long budgets: the Trainer calibrates the thresholds itself
    assert grid.annealing_for(grid.RunSpec("allegro", "box", 0, "anneal", iterations=80), RewardConfig()) is None
    # --tau-k-ratio: τ_k from the task's replay at that ratio, at any budget; its runs have their own keys
    r = grid.RunSpec("allegro", "box", 0, "anneal", iterations=100, tau_k_ratio=1.0)
    assert grid.annealing_for(r, RewardConfig(), replay).tau_k == pytest.approx(0.5)
    assert r.key.endswith("-tau1") and r.key != grid.RunSpec("allegro", "box", 0, "anneal").key
    with pytest.raises(ValueError, match="replay"):
        grid.annealing_for(r, RewardConfig())


def test_demo_weight_zero_is_a_fixed_run_without_demo_reward_terms(tmp_path: Path) -> None:
    """--demo-weight 0: the run's rewards start (and, fixed, stay) at w_imi = w_bc = 0, with a key of its own."""
    r = grid.RunSpec("allegro", "box", 0, "fixed", iterations=100, demo="builtin", demo_weight=0.0)
    assert r.key.endswith("-wdemo0") and r.key != grid.RunSpec("allegro", "box", 0, "fixed").key
    cfg = grid.task_config(r, tmp_path)
    assert cfg.task.rewards.w_imi == cfg.task.rewards.w_bc == 0.0
    ann = grid.annealing_for(r, cfg.task.rewards)
    assert not ann.enabled and ann.w_imi_init == ann.w_bc_init == ann.w_imi_min == ann.w_bc_min == 0.0
    default = grid.task_config(replace(r, demo_weight=None), tmp_path)
    assert default.task.rewards == type(cfg.task.rewards)()
    args = grid.build_parser().parse_args(["--demo-weight", "-1"])
    with pytest.raises(SystemExit, match="--demo-weight must be a finite number >= 0"):
        grid.resolve_args(args)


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


def _grid(out: Path, objects: list[str], *extra: str, seeds: tuple[str, ...] = ("0",)) -> int:
    return grid.main(
        [
            "--hands",
            "allegro",
            "--objects",
            *objects,
            "--seeds",
            *seeds,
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

    # the replay baseline of every task is recorded beside the runs (the broken task's as a failure)
    base = json.loads((out / "baselines" / "baseline-replay-allegro-box.json").read_text())
    assert base["status"] == "ok" and base["eval"]["policy"] == "replay" and base["eval"]["episodes"] == 2
    assert (
        json.loads((out / "baselines" / "baseline-replay-allegro-nosuchobject.json").read_text())["status"] == "failed"
    )

    # 3) rerun once more: nothing left to do for ok runs (and --skip-failed keeps the failures)
    stamps = {p.name: p.stat().st_mtime_ns for p in [*res.glob("*.json"), *(out / "baselines").glob("*.json")]}
    assert _grid(out, ["box", "nosuchobject"], "--skip-failed") == 0
    assert {p.name: p.stat().st_mtime_ns for p in [*res.glob("*.json"), *(out / "baselines").glob("*.json")]} == stamps

    summary = (out / "summary.md").read_text()
    assert "heatmap_anneal.png" in summary and "anneal_vs_fixed.png" in summary
    assert "allegro-nosuchobject-s0-anneal` failed" in summary
    for png in ("heatmap_anneal.png", "anneal_vs_fixed.png", "curves.png"):
        assert (out / png).stat().st_size > 1000

    # 4) the exploration-noise diagnostic re-evaluates the finished runs, sampled, under the grid's evaluation
    assert eval_noise.main(["--grid", str(out)]) == 0
    noisy = json.loads((out / "stochastic" / "allegro-box-s0-fixed.json").read_text())
    assert noisy["policy"] == "trained-stochastic" and noisy["episodes"] == 2 and noisy["seed"] == fixed["eval"]["seed"]
    assert not (out / "stochastic" / "allegro-nosuchobject-s0-anneal.json").exists()
    table = (out / "stochastic.md").read_text()
    assert "| allegro | box | anneal | 1 | 2 |" in table and "| allegro | box | fixed | 1 | 2 |" in table


def test_same_run_config_ignores_only_the_process_split() -> None:
    from dataclasses import replace

    from eadex.train import TrainConfig

    stored = TrainConfig(hand="allegro", object="box", num_envs=4, seed=0)  # e.g. written with sim_workers=0
    assert grid._grid_tasks.same_run_config(stored, replace(stored, sim_workers=1))
    assert not grid._grid_tasks.same_run_config(stored, replace(stored, seed=1, sim_workers=1))
    assert not grid._grid_tasks.same_run_config(stored, replace(stored, num_envs=8))


def _stand_in(frames: int) -> object:
    """A fast stand-in for the retargeter: the real sequence's object trajectory (first ``frames``
    frames), the hands held still (the real retargeting is tested in test_arctic_pipeline)."""
    from dataclasses import replace

    from eadex.task import hold_demo

    def build(seq: object, hand: str) -> object:
        d = hold_demo(hand, frames=frames, fps=30.0)
        s = seq  # ProcessedSequence
        return replace(
            d,
            object_pos=np.asarray(s.obj_trans[:frames]),  # type: ignore[attr-defined]
            object_quat=np.asarray(s.obj_quat[:frames]),  # type: ignore[attr-defined]
            object_angle=np.asarray(s.obj_arti[:frames]),  # type: ignore[attr-defined]
            meta={"source": "arctic"},
        )

    return build


def test_arctic_suite_scores_add_auc3(tmp_path: Path, shared: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The ARCTIC part in-process (no Ray) with a stand-in retargeter: ADD-AUC3 per run and a Table 1 table."""
    monkeypatch.setattr(grid._grid_tasks, "arctic_builder", lambda: (_stand_in(40), ""))
    out = tmp_path / "g"
    args = grid.build_parser().parse_args(
        ["--hands", "allegro", "--objects", "box", "--seeds", "0", "--modes", "anneal", "--iterations", "1",
         "--num-envs", "2", "--eval-episodes", "2", "--arctic", "--arctic-hands", "allegro", "--arctic-seeds", "0",
         "--arctic-sequences", "mixer_use_01", "--demo", "hold", "--out", str(out)]
    )  # fmt: skip
    specs = grid.plan(args)
    arctic = [s for s in specs if s.suite == "arctic"]
    assert [s.key for s in arctic] == ["arctic-mixer_use_01-allegro-mixer-s0-anneal-curr-perstep"]  # DexMachina's
    r = grid.run_one(grid.asdict(arctic[0]), str(out))
    assert r["status"] == "ok", r.get("traceback")
    assert 0.0 <= r["eval"]["add_auc3"] <= 1.0 and r["eval"]["object_assist"] is False
    assert r["train"]["curriculum"]["kp_first"] == 1000.0
    md = grid.summarize(out, specs, [], args).read_text()
    assert "ADD-AUC3" in md and "arctic_add_auc.png" in md
    assert "allegro-box-s0-anneal` has no result yet" in md


def test_table1_protocol_runs_end_to_end(
    tmp_path: Path, shared: Path, ray_local: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``grid.py --arctic --arctic-only --quick``: the Ability hand on a real ARCTIC sequence and object
    (stand-in retargeting), curriculum only vs curriculum + annealing at the same seed and budget,
    evaluated without the object controllers; the table puts them next to the published numbers."""
    from eadex import hands
    from eadex.train import load_run_config

    if "ability" not in hands.names():
        pytest.skip("the Ability hand is not built in")
    monkeypatch.setattr(grid._grid_tasks, "arctic_builder", lambda: (_stand_in(100), ""))
    out = tmp_path / "t1"
    argv = ["--arctic", "--arctic-only", "--quick", "--arctic-sequences", "mixer_use_01", "--workers", "2"]
    assert grid.main([*argv, "--out", str(out)]) == 0  # the demo is built (and cached) by the driver
    res = {r["spec"]["mode"]: r for r in map(json.loads, map(Path.read_text, (out / "results").glob("*.json")))}
    assert sorted(res) == ["anneal", "fixed"]
    for mode, r in res.items():
        assert r["status"] == "ok", r.get("traceback")
        s = r["spec"]
        assert (s["hand"], s["curriculum"], s["clip"], s["iterations"], s["num_envs"]) == (
            "ability",
            True,
            "40-100",
            20,
            8,
        )
        assert r["budget"]["env_steps"] == 20 * 8 * 32 and r["eval"]["object_assist"] is False
        assert len(r["eval"]["add_auc3_episodes"]) == 4 and 0.0 <= r["eval"]["add_auc3"] <= 1.0
        cfg = load_run_config(out / "runs" / r["key"])
        assert cfg.curriculum is not None and cfg.task.free_carry and cfg.annealing.enabled == (mode == "anneal")
        assert cfg.task.demo_playback == "frame_per_step" and r["key"].endswith("-f40-100-perstep")  # DexMachina's
        kp = [
            m["curr_kp"] for m in map(json.loads, (out / "runs" / r["key"] / "metrics.jsonl").read_text().splitlines())
        ]
        assert kp[0] == 1000.0 and kp[-1] == 0.0  # full gains, off past the hard stop (epoch 16 of 20)
    assert res["anneal"]["train"]["anneal_events"] > 0 and res["fixed"]["train"]["anneal_events"] == 0
    table = _csv_rows(out / "grid_arctic_table.csv")
    assert len(table) == 1 and table[0]["sequence"] == "mixer_use_01@40-100:frame_per_step"
    assert _num(table[0]["published_dexmachina"]) == 28.1 and _num(table[0]["published_paper"]) == 35.14
    for mode in ("anneal", "fixed"):
        assert _num(table[0][f"{mode}_seed_mean"]) == pytest.approx(res[mode]["eval"]["add_auc3"])
        assert _num(table[0][f"{mode}_lo"]) <= _num(table[0][f"{mode}_seed_mean"]) <= _num(table[0][f"{mode}_hi"])
    d = res["anneal"]["eval"]["add_auc3"] - res["fixed"]["eval"]["add_auc3"]
    assert _num(table[0]["mean_diff"]) == pytest.approx(d)
    md = (out / "summary.md").read_text()
    assert "curriculum only (DexMachina's setting)" in md and "curriculum + annealing (the paper's)" in md
    assert "28.1 ± 7.4" in md and "35.1 ± 4.0" in md and "5,120 env steps" in md and "other budget" in md
    assert "object controllers off" in md and (out / "arctic_add_auc.png").stat().st_size > 1000
    assert (out / "arctic_curriculum.png").is_file()


# ---------------------------------------------------------------------------- baselines and statistics


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def _num(x: str) -> float:
    return math.nan if x == "" else float(x)


def _ci(row: dict[str, object]) -> str:
    """How the summary prints a paired difference (pp) and its interval."""
    d = {k: 100 * float(row[k]) for k in ("mean_diff", "ci_low", "ci_high")}  # type: ignore[arg-type]
    return f"{d['mean_diff']:+.1f} [{d['ci_low']:+.1f}, {d['ci_high']:+.1f}]"


def _without_date(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if not line.startswith("Measured on"))


def test_tiny_grid_baseline_wilson_and_paired_table(tmp_path: Path, ray_local: object) -> None:
    """One task, two seeds: the replay baseline is recorded and evaluated exactly like the runs, the
    per-task Wilson interval pools both seeds' episodes, the paired table equals paired_bootstrap over
    the seeds, every run records its budget, and --summary-only redraws the same summary and tables."""
    from eadex.train import load_run_config

    out = tmp_path / "grid"
    args = ("--iterations", "2", "--eval-episodes", "4", "--demo", C.default_demo_kind())
    assert _grid(out, ["box"], *args, seeds=("0", "1")) == 0
    runs = {
        (r["spec"]["seed"], r["spec"]["mode"]): r
        for r in map(json.loads, map(Path.read_text, (out / "results").glob("*.json")))
    }
    assert sorted(runs) == [(0, "anneal"), (0, "fixed"), (1, "anneal"), (1, "fixed")]
    base = json.loads((out / "baselines" / "baseline-replay-allegro-box.json").read_text())
    assert base["status"] == "ok" and base["spec"]["policy"] == "replay"
    for r in runs.values():
        assert r["status"] == "ok", r.get("traceback")
        ev, bev = r["eval"], base["eval"]
        assert ev["episodes"] == bev["episodes"] == 4 and ev["eval_envs"] == bev["eval_envs"]
        assert ev["seed"] == bev["seed"] == grid.EVAL_SEED and ev["backend"] == bev["backend"] == "mujoco"
        assert r["demo"]["sha1"] == base["demo"]["sha1"]
        assert (
            r["budget"]["env_steps"] == 2 * 2 * 32 and r["budget"]["train_wall_min"] > 0 and r["budget"]["cpu_min"] > 0
        )
        assert load_run_config(out / "runs" / r["key"]).task.finger_action == "residual"  # the CPU-budget default
    assert runs[(0, "anneal")]["train"]["env_steps"] == runs[(0, "fixed")]["train"]["env_steps"]

    # per task: both seeds' episodes pooled for the Wilson interval; the baseline beside them
    task = _csv_rows(out / "grid_tasks.csv")[0]
    for mode in ("anneal", "fixed"):
        k = sum(round(4 * runs[(s, mode)]["eval"]["success_rate"]) for s in (0, 1))
        assert int(task[f"{mode}_episodes"]) == 8 and _num(task[f"{mode}_rate"]) == pytest.approx(k / 8)
        assert (_num(task[f"{mode}_ci_low"]), _num(task[f"{mode}_ci_high"])) == pytest.approx(wilson(k, 8))
    assert _num(task["replay_rate"]) == pytest.approx(base["eval"]["success_rate"])
    assert [_num(task["replay_ci_low"]), _num(task["replay_ci_high"])] == pytest.approx(base["eval"]["success_ci95"])

    # the paired table: anneal − fixed per seed, mean and interval = paired_bootstrap over the seeds
    a = [runs[(s, "anneal")]["eval"]["success_rate"] for s in (0, 1)]
    f = [runs[(s, "fixed")]["eval"]["success_rate"] for s in (0, 1)]
    pb = paired_bootstrap(a, f)
    rows = [r for r in _csv_rows(out / "grid_paired.csv") if r["hand"] == "allegro"]
    assert [r["pair"] for r in rows] == ["0", "1"]
    assert [_num(r["diff"]) for r in rows] == pytest.approx([x - y for x, y in zip(a, f)])
    for k in ("mean_diff", "ci_low", "ci_high"):
        assert _num(rows[0][k]) == pytest.approx(pb[k])
    summary = (out / "summary.md").read_text()
    assert _ci(pb) in summary and "2 seeds" in summary and "4 eval episodes" in summary
    assert "agree until the first anneal event in 2 of 2 pairs" in summary and "has no result yet" not in summary

    # --summary-only: the same summary and tables again, from the result JSONs alone
    names = ("summary.md", "grid.csv", "grid_tasks.csv", "grid_paired.csv", "grid_baselines.csv")
    before = {n: (out / n).read_text() for n in names}
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/*.json")}
    for n in names:
        (out / n).unlink()
    assert _grid(out, ["box"], *args, "--summary-only", seeds=("0", "1")) == 0
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/*.json")} == stamps
    after = {n: (out / n).read_text() for n in names}
    assert _without_date(after.pop("summary.md")) == _without_date(before.pop("summary.md"))
    assert after == before


def _fake_result(spec: object, k: int, n: int, env_steps: int) -> dict[str, object]:
    """A finished run/baseline result with k successes of n episodes (no simulator)."""
    lo, hi = wilson(k, n)
    return {
        "key": spec.key,  # type: ignore[attr-defined]
        "spec": grid.asdict(spec),  # type: ignore[call-overload]
        "status": "ok",
        "demo": {"sha1": "d0"},
        "eval": {"success_rate": k / n, "success_ci95": [lo, hi], "episodes": n, "seed": grid.EVAL_SEED},
        "train": {"env_steps": env_steps, "anneal_events": 2, "w_imi": 0.2},
        "budget": {"env_steps": env_steps, "train_wall_min": 1.5, "cpu_min": 2.0},
    }


def test_compare_grids_pairs_the_same_spec_across_two_folders(tmp_path: Path) -> None:
    """B − A per mode and task and over all tasks equals paired_bootstrap over the seeds; a key
    whose budget differs between the folders is left out and named."""
    args = grid.resolve_args(
        grid.build_parser().parse_args(
            ["--hands", "allegro", "inspire", "--objects", "box", "--seeds", "0", "1", "2", "--demo", "hold"]
        )
    )
    specs = grid.plan(args)
    rng = np.random.default_rng(5)
    k = {(f, s.key): int(rng.integers(0, 21)) for f in "ab" for s in specs}
    bad = "inspire-box-s1-fixed"
    for f in "ab":
        for s in specs:
            steps = 640 if (f == "b" and s.key == bad) else 1280
            C.write_json(grid.result_path(tmp_path / f, s), _fake_result(s, k[(f, s.key)], 20, steps))
    assert compare_grids.main([str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    rows = {(r["mode"], r["hand"]): r for r in _csv_rows(tmp_path / "b" / "compare_a.csv")}

    def rates(f: str, mode: str, hands: tuple[str, ...]) -> list[float]:
        keys = [f"{h}-box-s{s}-{mode}" for h in hands for s in (0, 1, 2)]
        return [k[(f, key)] / 20 for key in keys if not (key == bad)]

    for mode, hands in (("anneal", ("allegro",)), ("fixed", ("inspire",)), ("fixed", ("allegro", "inspire"))):
        pb = paired_bootstrap(rates("b", mode, hands), rates("a", mode, hands))
        row = rows[(mode, hands[0] if len(hands) == 1 else "all")]
        assert int(row["pairs"]) == pb["pairs"] and _num(row["mean_diff"]) == pytest.approx(pb["mean_diff"])
        assert (_num(row["ci_low"]), _num(row["ci_high"])) == pytest.approx((pb["ci_low"], pb["ci_high"]))
    assert rows[("fixed", "inspire")]["seeds"] == "0 2"
    assert f"`{bad}` left out: differs in env steps" in (tmp_path / "b" / "compare_a.md").read_text()


def test_summary_statistics_equal_eadex_stats(tmp_path: Path) -> None:
    """Given results (2 tasks × 3 seeds, 20 episodes each), the summary's pooled Wilson intervals,
    seed std and paired differences (per task and over task × seed) are exactly eadex.stats' numbers;
    a pair whose budgets differ is left out and named."""
    out = tmp_path / "g"
    args = grid.resolve_args(
        grid.build_parser().parse_args(
            [
                "--hands",
                "allegro",
                "inspire",
                "--objects",
                "box",
                "--seeds",
                "0",
                "1",
                "2",
                "--demo",
                "hold",
                "--eval-episodes",
                "20",
                "--iterations",
                "10",
                "--num-envs",
                "4",
                "--out",
                str(out),
            ]
        )  # fmt: skip
    )
    specs, baselines = grid.plan(args), grid.plan_baselines(grid.plan(args), args.baselines)
    assert [b.key for b in baselines] == ["baseline-replay-allegro-box", "baseline-replay-inspire-box"]
    rng = np.random.default_rng(3)
    succ = {s.key: int(rng.integers(0, 21)) for s in specs}
    bad = "inspire-box-s2-fixed"  # trained for fewer env steps: not a fair pair
    for s in specs:
        C.write_json(grid.result_path(out, s), _fake_result(s, succ[s.key], 20, 640 if s.key == bad else 1280))
    for b, k in zip(baselines, (7, 12)):
        C.write_json(grid.result_path(out, b), _fake_result(b, k, 20, 0))
    md = grid.summarize(out, specs, [], args, baselines).read_text()

    tasks = {r["hand"]: r for r in _csv_rows(out / "grid_tasks.csv")}
    for hand in ("allegro", "inspire"):
        for mode in ("anneal", "fixed"):
            ks = [succ[f"{hand}-box-s{s}-{mode}"] for s in (0, 1, 2)]
            row = tasks[hand]
            assert int(row[f"{mode}_episodes"]) == 60
            assert (_num(row[f"{mode}_ci_low"]), _num(row[f"{mode}_ci_high"])) == pytest.approx(wilson(sum(ks), 60))
            assert _num(row[f"{mode}_seed_std"]) == pytest.approx(np.std(np.array(ks) / 20, ddof=1))
    assert _num(tasks["inspire"]["replay_rate"]) == pytest.approx(12 / 20)
    k_all = sum(v for key, v in succ.items() if key.endswith("anneal"))
    assert (_num(tasks["all tasks"]["anneal_ci_low"]), _num(tasks["all tasks"]["anneal_ci_high"])) == pytest.approx(
        wilson(k_all, 120)
    )

    def rates(hand: str, mode: str, seeds: tuple[int, ...]) -> list[float]:
        return [succ[f"{hand}-box-s{s}-{mode}"] / 20 for s in seeds]

    expect = {
        "allegro": paired_bootstrap(rates("allegro", "anneal", (0, 1, 2)), rates("allegro", "fixed", (0, 1, 2))),
        "inspire": paired_bootstrap(rates("inspire", "anneal", (0, 1)), rates("inspire", "fixed", (0, 1))),
        "all": paired_bootstrap(
            rates("allegro", "anneal", (0, 1, 2)) + rates("inspire", "anneal", (0, 1)),
            rates("allegro", "fixed", (0, 1, 2)) + rates("inspire", "fixed", (0, 1)),
        ),
    }
    paired = _csv_rows(out / "grid_paired.csv")
    for hand, pb in expect.items():
        rows = [r for r in paired if r["hand"] == hand]
        assert len(rows) == pb["pairs"] and int(rows[0]["pairs"]) == pb["pairs"]
        for k in ("mean_diff", "ci_low", "ci_high"):
            assert _num(rows[0][k]) == pytest.approx(pb[k])
        assert _ci(pb) in md
    assert "`inspire-box-s2-anneal` / `inspire-box-s2-fixed` left out" in md and "env steps (1280 vs 640)" in md
    assert "20 eval episodes × 3 seeds" in md and "3×20 ep." in md


def test_the_all_tasks_row_compares_the_arms_over_the_same_tasks(tmp_path: Path) -> None:
    """Annealing runs on two tasks, fixed runs on one: the 'all tasks' row and the headline pool both
    arms (and the replay baseline) over that one task only, and say so."""
    out = tmp_path / "g"
    argv = ["--hands", "allegro", "inspire", "--objects", "box", "--seeds", "0", "1", "--demo", "hold"]
    argv += ["--eval-episodes", "20", "--iterations", "10", "--num-envs", "4", "--out", str(out)]
    args = grid.resolve_args(grid.build_parser().parse_args(argv))
    specs, baselines = grid.plan(args), grid.plan_baselines(grid.plan(args), args.baselines)
    succ = {"allegro": {"anneal": 5, "fixed": 8}, "inspire": {"anneal": 19}}
    for s in specs:
        k = succ[s.key.split("-")[0]].get(s.key.rsplit("-", 1)[1])
        if k is not None:  # inspire's fixed runs never finished
            C.write_json(grid.result_path(out, s), _fake_result(s, k, 20, 1280))
    for b, k in zip(baselines, (7, 12)):
        C.write_json(grid.result_path(out, b), _fake_result(b, k, 20, 0))
    md = grid.summarize(out, specs, [], args, baselines).read_text()
    row = {r["hand"]: r for r in _csv_rows(out / "grid_tasks.csv")}["all tasks"]
    assert (int(row["anneal_episodes"]), _num(row["anneal_rate"])) == (40, pytest.approx(10 / 40))
    assert (int(row["fixed_episodes"]), _num(row["fixed_rate"])) == (40, pytest.approx(16 / 40))
    assert _num(row["replay_rate"]) == pytest.approx(7 / 20)
    assert row["object"] == "the 1 of 2 tasks with both arms"
    assert "- the 1 task with both arms pooled: annealing **25.0" in md


def test_paper_protocol_sets_absolute_finger_actions(tmp_path: Path) -> None:
    """--paper-protocol: DexMachina's action space in the run config (absolute fingers), 5 seeds and the
    zero-action baseline by default; without it the CPU-budget residual fingers and 3 seeds."""
    from eadex.train import load_run_config

    ap = grid.build_parser()
    cpu = grid.resolve_args(ap.parse_args(["--demo", "hold"]))
    assert cpu.finger_action == "residual" and cpu.seeds == [0, 1, 2] and cpu.baselines == ["replay"]
    out = tmp_path / "paper"
    paper = grid.resolve_args(
        ap.parse_args(["--paper-protocol", "--hands", "allegro", "--objects", "box", "--iterations", "1",
                       "--num-envs", "2", "--eval-episodes", "2", "--demo", "hold", "--out", str(out)])
    )  # fmt: skip
    assert paper.finger_action == "absolute" and paper.seeds == [0, 1, 2, 3, 4]
    assert sorted(paper.baselines) == ["replay", "zero"]
    specs = grid.plan(paper)
    assert len(specs) == 10 and {s.finger_action for s in specs} == {"absolute"}
    assert specs[0].key == "allegro-box-s0-anneal-absolute"  # kept apart from CPU-budget runs in the same folder
    r = grid.run_one(grid.asdict(specs[1]), str(out))
    assert r["status"] == "ok", r.get("traceback")
    assert load_run_config(out / "runs" / specs[1].key).task.finger_action == "absolute"
    assert r["budget"]["env_steps"] == 64 and r["budget"]["iterations"] == 1
    zero = grid.BaselineSpec.for_run(specs[1], "zero")
    b = grid.run_baseline(grid.asdict(zero), str(out))
    assert b["status"] == "ok" and b["eval"]["policy"] == "zero" and b["spec"]["finger_action"] == "absolute"


def test_train_speed_json_rows(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import train_speed

    argv = ["--envs", "2", "--iterations", "3", "--demo", "hold", "--json", "--out", str(tmp_path)]
    assert train_speed.main([*argv, "--update-threads", "1", "2"]) == 0
    rows = [json.loads(ln) for ln in capsys.readouterr().out.splitlines() if ln.strip()]  # nothing but rows
    assert [(r["num_envs"], r["update_threads"]) for r in rows] == [(2, 1), (2, 2)] and rows[0]["backend"] == "mujoco"
    assert rows[0]["ppo_steps_per_s"] > 0 and rows[0]["raw_steps_per_s"] > 0
    lo, hi = rows[0]["ratio_ci_low"], rows[0]["ratio_ci_high"]  # 2 counted iterations: their t-interval,
    assert lo < hi and (lo + hi) / 2 > 0  # centred on their mean ratio; t(0.975, 1) = 12.7 may reach below 0
    assert (tmp_path / "train_speed.md").is_file()


def test_env_overhead_row() -> None:
    import env_overhead

    row = env_overhead.measure("mujoco", steps=5)
    assert row["env_us"] > row["backend_us"] > 0 and row["raw_us"] > 0
    assert row["overhead_us"] == pytest.approx(row["env_us"] - row["backend_us"])


def test_train_curve_points_of_both_arms_share_setups() -> None:
    """Whatever drew from an arm's eval env before (as early terminations do), its next point is the same."""
    import torch
    import train_curve

    from eadex.evaluate import rollout_episodes
    from eadex.train_config import TrainConfig

    cfg, seed = TrainConfig(hand="allegro", object="box"), 10_000  # run_one's eval seed for seed 0
    arms = [cfg.make_env(num_envs=2, seed=seed, task=cfg.eval_task()) for _ in range(2)]
    w = 0.3 * torch.randn(arms[0].observe().shape[1], arms[0].action_dim, generator=torch.Generator().manual_seed(0))
    pol = {1: lambda o: torch.tanh(o @ w), -1: lambda o: -torch.tanh(o @ w)}
    first = train_curve.evaluate_point(arms[0], pol[1], 2, seed)
    rollout_episodes(arms[1], pol[-1], 5)  # the other arm's policy, extra auto-resets: on arm 1 only
    assert [train_curve.evaluate_point(env, pol[1], 2, seed) for env in arms] == [first, first]


@pytest.fixture(scope="module")
def noise_grid(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out, argv = tmp_path_factory.mktemp("noise"), "--objects box --seeds 0 --modes fixed --iterations 1 --num-envs 2"
    args = grid.build_parser().parse_args([*argv.split(), "--eval-episodes", "2", "--demo", "hold", "--out", str(out)])
    (spec,) = [s for s in grid.plan(grid.resolve_args(args)) if s.hand == "allegro"]
    assert grid.run_one(grid.asdict(spec), str(out))["eval"]["eval_envs"] == 2  # not evaluate_run's 10
    return out


def _noisy(out: Path) -> dict[str, object]:
    assert eval_noise.main(["--grid", str(out)]) == 0
    return json.loads((out / "stochastic" / "allegro-box-s0-fixed.json").read_text())


def test_eval_noise_uses_the_grids_eval_envs(noise_grid: Path, tmp_path: Path) -> None:
    from eadex.evaluate import evaluate_run

    noisy = _noisy(out := shutil.copytree(noise_grid, tmp_path / "g"))
    want = evaluate_run(out / "runs" / "allegro-box-s0-fixed", episodes=2, num_envs=2, stochastic=True)
    assert noisy["final_angle_deg"] == want["final_angle_deg"] and noisy["eval_envs"] == 2  # the grid's set-ups


def test_eval_noise_recomputes_a_stale_cache(noise_grid: Path, tmp_path: Path) -> None:
    fresh = _noisy(out := shutil.copytree(noise_grid, tmp_path / "g"))
    cache, res = out / "stochastic" / "allegro-box-s0-fixed.json", out / "results" / "allegro-box-s0-fixed.json"
    stamp = cache.stat().st_mtime_ns
    assert _noisy(out) == fresh and cache.stat().st_mtime_ns == stamp  # fresh: reused as it is
    C.write_json(cache, {"success_rate": 0.125, "episodes": 16, "checkpoint": "ckpt_000040.pt"})  # no source: stale
    assert _noisy(out) == fresh
    r = json.loads(res.read_text())
    r["spec"]["eval_episodes"] = r["eval"]["episodes"] = r["eval"]["eval_envs"] = 3  # the grid reran the key
    C.write_json(res, r)
    assert _noisy(out)["episodes"] == 3
    ckpt = out / "runs" / "allegro-box-s0-fixed" / "checkpoints" / r["eval"]["checkpoint"]
    os.utime(ckpt, ns=(0, ckpt.stat().st_mtime_ns + 10**9))  # ... and wrote a new checkpoint of that name
    assert _noisy(out)["source"]["checkpoint"]["mtime_ns"] == ckpt.stat().st_mtime_ns  # type: ignore[index]
