"""The dataclass <-> argparse <-> JSON layer: every config field is a flag with its type, choices
and default in the help; only given flags override; wrong values name the field and what was expected."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, Literal, get_type_hints

import pytest

from eadex import config_args as ca


@dataclass(frozen=True)
class Inner:
    """Inner part.

    Attributes:
        rate: a rate (1/s). mode: how it runs.
        flag: whether it is on.
    """

    rate: float = 0.5
    mode: Literal["fast", "slow"] = "fast"
    flag: bool = False

    def __post_init__(self) -> None:
        if self.rate < 0:
            raise ValueError(f"Inner.rate must be >= 0, got {self.rate}")


@dataclass(frozen=True)
class Outer:
    """Outer config.

    Attributes:
        count / limit: how many, and the cap (None: no cap).
        dims: layer sizes.
        inner: the inner part. extra: an optional part.
    """

    count: int = 3
    limit: float | None = None
    dims: tuple[int, ...] = (8, 8)
    inner: Inner = field(default_factory=Inner)
    extra: Inner | None = None


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="t", exit_on_error=True)
    ca.add_arguments(p, Outer, rename={"inner": "in"})
    return p


def test_only_given_flags_override_nested_by_field_path() -> None:
    p = _parser()
    assert ca.overrides(p.parse_args([])) == {}
    ns = p.parse_args(["--count", "5", "--in.rate", "2e-3", "--in.mode", "slow", "--in.flag", "--dims", "4", "2"])
    over = ca.overrides(ns)
    assert over == {"count": 5, "dims": [4, 2], "inner": {"rate": 0.002, "mode": "slow", "flag": True}}
    cfg = ca.build(Outer, over)
    assert cfg == Outer(count=5, dims=(4, 2), inner=Inner(rate=0.002, mode="slow", flag=True))
    assert ca.build(Outer, ca.overrides(p.parse_args(["--in.flag", "false", "--limit", "none"]))) == Outer()
    assert ca.build(Outer, ca.overrides(p.parse_args(["--limit", "2.5"]))).limit == 2.5
    # the optional nested dataclass has flags too
    assert ca.build(Outer, ca.overrides(p.parse_args(["--extra.rate", "1"]))).extra == Inner(rate=1.0)


def test_help_shows_docs_defaults_and_choices() -> None:
    text = _parser().format_help()
    assert "--count INT" in text and "how many, and the cap (None: no cap). (default: 3)" in text
    assert "--limit FLOAT" in text and "(default: none)" in text
    assert "--in.mode {fast,slow}" in text and "how it runs. (default: fast)" in text
    assert "--in.rate FLOAT" in text and "a rate (1/s). (default: 0.5)" in text
    assert "--dims INT [INT ...]" in text and "(default: 8 8)" in text
    assert "--in.flag [{true,false}]" in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--count", "2.5"], "argument --count: expected an integer, got '2.5'"),
        (["--in.rate", "fast"], "argument --in.rate: expected a number, got 'fast'"),
        (["--in.mode", "medium"], "argument --in.mode: expected one of 'fast', 'slow', got 'medium'"),
        (["--in.flag", "maybe"], "argument --in.flag: expected true or false, got 'maybe'"),
        (["--dims", "a"], "argument --dims: expected an integer, got 'a'"),
        (["--counts", "1"], "unrecognized arguments: --counts"),
    ],
)
def test_bad_flag_values_name_the_flag_and_what_was_expected(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as e:
        _parser().parse_args(argv)
    assert e.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            {"cnt": 1},
            r"cfg: unknown keys \['cnt'\]; expected a subset of \['count', 'dims', 'extra', 'inner', 'limit'\]",
        ),
        ({"count": "3"}, "cfg.count: expected an integer, got '3'"),
        ({"count": True}, "cfg.count: expected an integer, got True"),
        ({"limit": "x"}, "cfg.limit: expected a number or null, got 'x'"),
        ({"dims": 8}, "cfg.dims: expected a list of integers, got 8"),
        ({"dims": [8, "a"]}, r"cfg.dims\[1\]: expected an integer, got 'a'"),
        ({"inner": {"mode": "medium"}}, "cfg.inner.mode: expected one of 'fast', 'slow', got 'medium'"),
        ({"inner": {"rate": -1}}, r"cfg.inner: Inner.rate must be >= 0, got -1.0"),
        ({"inner": 3}, "cfg.inner: expected an object with keys from"),
        ({"count": None}, "cfg.count: expected an integer, got null"),
    ],
)
def test_build_names_the_field_and_what_was_expected(data: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ca.build(Outer, data, "cfg")


def test_build_accepts_json_forms() -> None:
    cfg = ca.build(Outer, {"count": 1, "limit": 2, "dims": [1], "inner": {"rate": 1}, "extra": None})
    assert cfg == Outer(count=1, limit=2.0, dims=(1,), inner=Inner(rate=1.0))
    assert isinstance(cfg.limit, float) and isinstance(cfg.inner.rate, float)


def test_merge_and_flatten() -> None:
    base = {"a": 1, "b": {"c": 2, "d": 3}}
    merged = ca.merge(base, {"b": {"c": 5}, "e": 6})
    assert merged == {"a": 1, "b": {"c": 5, "d": 3}, "e": 6} and base == {"a": 1, "b": {"c": 2, "d": 3}}
    assert ca.flatten(merged) == {"a": 1, "b.c": 5, "b.d": 3, "e": 6}
    assert ca.flag_name("annealing.tau_k", {"annealing": "anneal"}) == "--anneal.tau-k"


def test_field_docs_of_several_entries_per_line() -> None:
    docs = ca.field_docs(Outer)
    assert docs["count"] == docs["limit"] == "how many, and the cap (None: no cap)."
    assert docs["inner"] == "the inner part." and docs["extra"] == "an optional part."
    assert ca.field_docs(Inner) == {"rate": "a rate (1/s).", "mode": "how it runs.", "flag": "whether it is on."}


# --------------------------------------------------------------------------- the real run config
def _leaves(cls: type, prefix: str = "") -> list[tuple[str, Any, Any]]:
    """(field path, type, default) of every non-dataclass field of ``cls``, recursively."""
    out = []
    hints = get_type_hints(cls)
    for f in fields(cls):
        tp, _ = ca._unwrap_optional(hints[f.name])
        if is_dataclass(tp) and isinstance(tp, type):
            out += _leaves(tp, f"{prefix}{f.name}.")
        else:
            out.append((f"{prefix}{f.name}", hints[f.name], ca._default_of(f)))
    return out


#: a valid non-default command-line value for fields whose type alone does not give one
_SPECIAL = {
    "hand": ("inspire", "inspire"),
    "object": ("mixer", "mixer"),
    "backend": ("pybullet", "pybullet"),
    "demo_path": ("demo.npz", "demo.npz"),
    "task.finger_action": ("absolute", "absolute"),
    "task.nonfinite_actions": ("zero", "zero"),
    "ppo.gamma": ("0.5", 0.5),
    "ppo.lam": ("0.5", 0.5),
    "annealing.gamma": ("0.5", 0.5),
    "annealing.w_imi_min": ("0.01", 0.01),
    "annealing.w_bc_min": ("0.01", 0.01),
    "curriculum.schedule": ("uniform", "uniform"),
    "curriculum.fixed_mode": ("uniform", "uniform"),
    "curriculum.uniform_mode": ("slow", "slow"),
    "curriculum.gain_mode": ("kp", "kp"),
}


def _other(path: str, tp: Any, default: Any) -> tuple[list[str], Any]:
    """(command-line values, the parsed value) different from ``default``."""
    if path in _SPECIAL:
        text, value = _SPECIAL[path]
        return [text], value
    inner, _ = ca._unwrap_optional(tp)
    if inner is bool:
        return [str(not default).lower()], not default
    if inner is int:
        v = (default or 0) + 2
        return [str(v)], v
    if inner is float:
        v = round((default or 0.0) * 1.5 + 0.25, 6)
        return [repr(v)], v
    if getattr(inner, "__origin__", None) is Literal:
        v = next(a for a in inner.__args__ if a != default)
        return [str(v)], v
    if getattr(inner, "__origin__", None) is tuple:
        return ["7", "5"], (7, 5)
    if inner is str:
        return ["other"], "other"
    if getattr(inner, "__origin__", None) is dict:  # KEY=VALUE pairs
        value = {"task": 0.7} if path.endswith("rew_thresholds") else {"kp": 0.7, "kv": 0.6, "fr": 0.5}
        return [f"{k}={v}" for k, v in value.items()], value
    raise AssertionError(f"no test value for {path}: {tp}")


def test_every_field_of_the_run_config_is_a_flag() -> None:
    from eadex.cli.train import RENAME, _add_config_flags
    from eadex.train import TrainConfig

    p = argparse.ArgumentParser(prog="eadex train")
    _add_config_flags(p)
    argv, want = [], {}
    for path, tp, default in _leaves(TrainConfig):
        if path in ("logger",):  # its other values need packages that may be missing (tested in test_cli)
            continue
        values, parsed = _other(path, tp, default)
        assert parsed != default, path
        argv += [ca.flag_name(path, RENAME), *values]
        want[path] = parsed
    over = ca.overrides(p.parse_args(argv))
    dicts = {k: v for k, v in want.items() if isinstance(v, dict)}  # flatten() goes into a dict's keys
    assert set(ca.flatten(over)) == (set(want) - set(dicts)) | {f"{k}.{x}" for k, v in dicts.items() for x in v}
    cfg = ca.build(TrainConfig, over, "config")
    for path, value in want.items():
        got: Any = cfg
        for part in path.split("."):
            got = getattr(got, part)
        assert got == value or (isinstance(value, float) and math.isclose(got, value)), path
    assert cfg.annealing is not None and cfg.annealing.enabled is False
    # the legacy spellings still work
    ns = p.parse_args(["--demo", "d.npz", "--time-limit", "30", "--num-envs", "4"])
    assert ca.overrides(ns) == {"demo_path": "d.npz", "time_limit_s": 30.0, "num_envs": 4}


def test_a_literal_with_booleans_reads_like_a_bool_flag_and_takes_its_words() -> None:
    """``Literal[False, True, "aot"]`` (``TrainConfig.compile_step``): a bare flag means True,
    the boolean words read as False/True, the string member by name; anything else is refused,
    on the command line and in JSON (where 1 is not True)."""

    @dataclass(frozen=True)
    class Step:
        """Attributes: kind: how the step runs."""

        kind: Literal[False, True, "aot"] = False

    p = argparse.ArgumentParser(prog="t", exit_on_error=False)
    ca.add_arguments(p, Step)
    read = [
        ca.build(Step, ca.overrides(p.parse_args(a))).kind for a in (["--kind"], ["--kind", "off"], ["--kind", "aot"])
    ]
    assert read == [True, False, "aot"]
    with pytest.raises(argparse.ArgumentError, match="'aot'"):  # the message names every choice
        p.parse_args(["--kind", "jit"])
    with pytest.raises(ValueError, match="kind"):
        ca.build(Step, {"kind": 1})
