"""A small generic layer between (nested, frozen) dataclasses, argparse flags and JSON (stdlib only).

* :func:`add_arguments` adds one flag per field of a dataclass, recursing into dataclass fields
  with a dotted prefix (``TrainConfig.ppo.learning_rate`` -> ``--ppo.learning-rate``). The flag's
  type, ``choices`` (``Literal`` fields, or given), ``nargs`` (tuples) and help text (the field's
  line of the class docstring's ``Attributes:`` section, then its default) come from the
  dataclass. Flags default to "not given", so :func:`overrides` returns only what the command
  line set, as a nested dict ``{"ppo": {"learning_rate": 1e-4}}``.
* :func:`build` makes the dataclass from such a nested dict (a JSON file, overrides merged onto
  it with :func:`merge`): every value is checked against its field's type, and an unknown key or
  a wrong value is a ``ValueError`` naming the field and what was expected.

Values on the command line: numbers as usual; booleans ``true``/``false`` (also ``1/0``,
``yes/no``, ``on/off``; a bare boolean flag means true); ``none`` for an optional field;
tuples as several values (``--ppo.hidden-dims 64 64``); ``dict[str, X]`` fields as ``KEY=VALUE``
pairs (``--curriculum.rew-thresholds task=0.6 con=0.01``; laid on the dict they change, key by key).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import MISSING, dataclass, fields, is_dataclass
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

#: prefix of the argparse ``dest`` of every flag this module adds (the rest is the field path)
DEST = "cfg:"

_TRUE = ("true", "1", "yes", "on")
_FALSE = ("false", "0", "no", "off")
_NONE = ("none", "null")
_METAVARS: dict[Any, str] = {int: "INT", float: "FLOAT", str: "STR"}
_PLURALS: dict[Any, str] = {int: "integers", float: "numbers", str: "strings", bool: "booleans"}


@dataclass(frozen=True)
class FieldOpts:
    """Per-field customisation for :func:`add_arguments` (keyed by the field's dotted path).

    Attributes:
        flags: the flag names to use instead of the generated one (first is shown), e.g. ``("--demo", "--demo-path")``.
        type: a converter ``str -> value`` replacing the one derived from the field's type.
        choices: allowed values (shown in the help).
        metavar: the value's name in the help.
        help: the help text replacing the docstring's.
        default: the default shown in the help replacing the dataclass default.
    """

    flags: tuple[str, ...] = ()
    type: Callable[[str], Any] | None = None
    choices: Sequence[Any] | None = None
    metavar: str | None = None
    help: str | None = None
    default: str | None = None


# ----------------------------------------------------------------------------- types
def _unwrap_optional(tp: Any) -> tuple[Any, bool]:
    """(the non-None type, whether None is allowed) of ``X | None``; other types unchanged."""
    if get_origin(tp) in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if len(args) < len(get_args(tp)) and len(args) == 1:
            return args[0], True
    return tp, False


def _describe(tp: Any) -> str:
    tp, optional = _unwrap_optional(tp)
    if get_origin(tp) is Literal:
        text = "one of " + ", ".join(repr(a) for a in get_args(tp))
    elif tp is bool:
        text = "true or false"
    elif tp is int:
        text = "an integer"
    elif tp is float:
        text = "a number"
    elif tp is str:
        text = "a string"
    elif get_origin(tp) is tuple:
        args = get_args(tp)
        each = _PLURALS.get(args[0], "values")
        text = f"a list of {each}" if len(args) == 2 and args[1] is Ellipsis else f"a list of {len(args)} values"
    elif get_origin(tp) is dict:
        text = f"an object of {_PLURALS.get(get_args(tp)[1], 'values')} by name"
    elif isinstance(tp, type) and is_dataclass(tp):
        text = f"an object with {tp.__name__}'s fields"
    else:
        text = getattr(tp, "__name__", str(tp))
    return text + (" or null" if optional else "")


def coerce(value: Any, tp: Any, where: str) -> Any:
    """``value`` (from JSON or argparse) as type ``tp``; ``ValueError`` naming ``where`` otherwise.
    Ints are not floats' only form: an int is accepted for a float field, not the reverse."""
    declared = tp
    tp, optional = _unwrap_optional(tp)
    if value is None:
        if optional:
            return None
        raise ValueError(f"{where}: expected {_describe(declared)}, got null")

    def bad() -> ValueError:
        return ValueError(f"{where}: expected {_describe(declared)}, got {value!r}")

    if tp is Any:
        return value
    if is_dataclass(tp) and isinstance(tp, type):
        return build(tp, value, where)
    if get_origin(tp) is Literal:
        if not any(type(a) is type(value) and a == value for a in get_args(tp)):
            raise bad()
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise bad()
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad()
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad()
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise bad()
        return value
    if get_origin(tp) is dict:
        if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
            raise bad()
        return {k: coerce(v, get_args(tp)[1], f"{where}.{k}") for k, v in value.items()}
    if get_origin(tp) is tuple:
        if not isinstance(value, list | tuple):
            raise bad()
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ValueError(f"{where}: expected {len(args)} values, got {len(value)}")
        return tuple(coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    return value


def build(cls: type, data: Any, where: str = "config") -> Any:
    """``cls(**data)`` with every value :func:`coerce` d to its field's type (nested dataclasses
    from nested dicts; missing fields keep their defaults). Unknown keys, wrong types and the
    dataclass's own checks (``__post_init__``) are ``ValueError`` s naming ``where`` and the field."""
    names = {f.name for f in fields(cls) if f.init}
    if not isinstance(data, Mapping):
        raise ValueError(f"{where}: expected an object with keys from {sorted(names)}, got {data!r}")
    unknown = set(data) - names
    if unknown:
        raise ValueError(f"{where}: unknown keys {sorted(unknown)}; expected a subset of {sorted(names)}")
    hints = get_type_hints(cls)
    kw = {k: coerce(v, hints[k], f"{where}.{k}") for k, v in data.items()}
    try:
        return cls(**kw)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: {e}") from e


def merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``over`` laid on top, nested dicts merged key by key (neither is changed)."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dict -> ``{"ppo.learning_rate": 1e-4, ...}``."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


# ----------------------------------------------------------------------------- docstrings
#: ``name:`` or ``name / name:`` / ``name, name:`` (an entry's head in an ``Attributes:`` section)
_ENTRY = re.compile(r"([A-Za-z_]\w*(?:\s*[,/]\s*[A-Za-z_]\w*)*):\s")


def field_docs(cls: type) -> dict[str, str]:
    """Field name -> its text in the class docstring's ``Attributes:`` section (Google style; an
    entry may document several fields, ``a / b: ...`` or ``a, b: ...``, and one line may hold
    several entries, ``a: ... b: ...``, when each name is a field of ``cls``). RST markup removed."""
    known = {f.name for f in fields(cls)}
    doc = (cls.__doc__ or "").expandtabs()
    lines = doc.splitlines()
    try:
        start = next(i for i, ln in enumerate(lines) if ln.strip() == "Attributes:")
    except StopIteration:
        return {}
    body: list[str] = []
    indent: int | None = None
    for ln in lines[start + 1 :]:
        if not ln.strip():
            continue
        lead = len(ln) - len(ln.lstrip())
        indent = lead if indent is None else indent
        if lead < indent:
            break
        body.append(ln.strip())
    text = " ".join(body).replace("``", "")
    out: dict[str, str] = {}
    names: list[str] = []
    pos = 0
    for m in _ENTRY.finditer(text):
        group = [n.strip() for n in re.split(r"[,/]", m.group(1))]
        if not all(n in known for n in group) or (m.start() > 0 and text[m.start() - 1] not in " "):
            continue
        for n in names:
            out[n] = text[pos : m.start()].strip()
        names, pos = group, m.end()
    for n in names:
        out[n] = text[pos:].strip()
    return out


# ----------------------------------------------------------------------------- argparse
def _parse_bool(s: str) -> bool:
    v = s.strip().lower()
    if v in _TRUE:
        return True
    if v in _FALSE:
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {s!r}")


def _scalar_converter(tp: Any) -> Callable[[str], Any]:
    inner, optional = _unwrap_optional(tp)

    def convert(s: str) -> Any:
        if optional and s.strip().lower() in _NONE:
            return None
        try:
            if inner is bool:
                return _parse_bool(s)
            if inner is int:
                return int(s)
            if inner is float:
                return float(s)
            if get_origin(inner) is Literal:
                for a in get_args(inner):
                    if str(a) == s:
                        return a
                v = s.strip().lower()  # e.g. Literal[False, True, "aot"]: the boolean words too
                for b, words in ((True, _TRUE), (False, _FALSE)):
                    if v in words and any(a is b for a in get_args(inner)):
                        return b
                raise ValueError
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {_describe(tp)}, got {s!r}") from None
        return s

    convert.__name__ = _describe(tp)
    return convert


class _PairsAction(argparse.Action):
    """``KEY=VALUE ...`` -> a dict (a ``dict[str, X]`` field)."""

    def __call__(self, parser: Any, namespace: Any, values: Any, option_string: Any = None) -> None:
        setattr(namespace, self.dest, dict(values))


def _pair_converter(tp: Any) -> Callable[[str], tuple[str, Any]]:
    value = _scalar_converter(tp)

    def convert(s: str) -> tuple[str, Any]:
        key, eq, v = s.partition("=")
        if not eq or not key.strip():
            raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {s!r}")
        return key.strip(), value(v)

    convert.__name__ = f"KEY={_describe(tp)}"
    return convert


def _fmt_default(v: Any) -> str:
    if isinstance(v, dict):
        return " ".join(f"{k}={_fmt_default(x)}" for k, x in v.items()) or "{}"
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return "none"
    if isinstance(v, tuple):
        return " ".join(_fmt_default(x) for x in v)
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _default_of(f: dataclasses.Field) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return MISSING


def add_arguments(
    parser: argparse.ArgumentParser,
    cls: type,
    prefix: str = "",
    *,
    path: str = "",
    opts: Mapping[str, FieldOpts] | None = None,
    rename: Mapping[str, str] | None = None,
    exclude: Sequence[str] = (),
    group: Any = None,
) -> None:
    """Add a flag ``--{prefix}{field-name}`` for every field of dataclass ``cls`` to ``parser``,
    each in an argument group per dataclass; nested dataclass fields (also ``X | None``) recurse
    with prefix ``{prefix}{name}.``. ``path`` is the dotted field path of ``cls`` itself;
    ``opts`` (by field path) customise flags; ``rename`` maps a field path to the flag name used
    for it and its sub-fields (``{"annealing": "anneal"}``); ``exclude`` lists field paths to skip."""
    opts = opts or {}
    rename = rename or {}
    hints = get_type_hints(cls)
    docs = field_docs(cls)
    if group is None:
        summary = (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
        flags_hint = f"--{prefix}*" if prefix else "top-level flags"
        group = parser.add_argument_group(f"{cls.__name__} ({flags_hint})", summary.replace("%", "%%"))
    nested: list[tuple[type, str, str]] = []
    for f in fields(cls):
        if not f.init:
            continue
        fpath = f"{path}{f.name}"
        if fpath in exclude:
            continue
        tp, _ = _unwrap_optional(hints[f.name])
        name = rename.get(fpath, f.name)
        if is_dataclass(tp) and isinstance(tp, type):
            nested.append((tp, f"{prefix}{name}.", f"{fpath}."))
            continue
        _add_field(group, f, hints[f.name], f"--{prefix}{name.replace('_', '-')}", fpath, docs, opts.get(fpath))
    for sub, sub_prefix, sub_path in nested:
        add_arguments(parser, sub, sub_prefix, path=sub_path, opts=opts, rename=rename, exclude=exclude)


def _add_field(
    group: Any, f: dataclasses.Field, tp: Any, flag: str, fpath: str, docs: Mapping[str, str], o: FieldOpts | None
) -> None:
    o = o or FieldOpts()
    inner, _ = _unwrap_optional(tp)
    kw: dict[str, Any] = {"dest": DEST + fpath, "default": argparse.SUPPRESS}
    if get_origin(inner) is tuple:
        args = get_args(inner)
        variadic = len(args) == 2 and args[1] is Ellipsis
        kw["nargs"] = "+" if variadic else len(args)
        kw["type"] = _scalar_converter(args[0])
    elif get_origin(inner) is dict:
        kw.update(nargs="+", type=_pair_converter(get_args(inner)[1]), action=_PairsAction, metavar="KEY=VALUE")
    else:
        kw["type"] = _scalar_converter(tp)
        if inner is bool:
            kw["nargs"] = "?"
            kw["const"] = True
            kw["metavar"] = "{true,false}"
        elif get_origin(inner) is Literal:
            kw["choices"] = list(get_args(inner))
            if any(a is True for a in get_args(inner)):  # a bare flag means True, as for a bool
                kw["nargs"] = "?"
                kw["const"] = True
    if o.type is not None:
        kw["type"] = o.type
    if o.choices is not None:
        kw["choices"] = list(o.choices)
    if o.metavar is not None:
        kw["metavar"] = o.metavar
    elif "choices" in kw:
        kw["metavar"] = "{" + ",".join(str(c) for c in kw["choices"]) + "}"
    elif "metavar" not in kw:
        base = _unwrap_optional(get_args(inner)[0] if get_origin(inner) is tuple else inner)[0]
        kw["metavar"] = _METAVARS.get(base, "VALUE")
    default = o.default if o.default is not None else _fmt_default(_default_of(f))
    text = o.help if o.help is not None else docs.get(f.name, "")
    kw["help"] = (f"{text} " if text else "").replace("%", "%%") + f"(default: {default})".replace("%", "%%")
    group.add_argument(*(o.flags or (flag,)), **kw)


def overrides(ns: argparse.Namespace) -> dict[str, Any]:
    """The values of the flags of :func:`add_arguments` given on the command line, as a nested
    dict by field path (tuples from ``nargs`` stay lists until :func:`build`)."""
    out: dict[str, Any] = {}
    for dest, value in vars(ns).items():
        if not dest.startswith(DEST):
            continue
        *parents, leaf = dest[len(DEST) :].split(".")
        node = out
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = list(value) if isinstance(value, tuple) else value
    return out


def flag_name(fpath: str, rename: Mapping[str, str] | None = None) -> str:
    """The generated flag of field path ``fpath`` (``"task.rewards.w_con"`` -> ``--task.rewards.w-con``)."""
    rename = rename or {}
    parts = fpath.split(".")
    shown = [rename.get(".".join(parts[: i + 1]), p) for i, p in enumerate(parts)]
    return "--" + ".".join(shown[:-1] + [shown[-1].replace("_", "-")])


__all__ = [
    "DEST",
    "FieldOpts",
    "add_arguments",
    "build",
    "coerce",
    "field_docs",
    "flag_name",
    "flatten",
    "merge",
    "overrides",
]
