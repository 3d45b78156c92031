"""Typed readers for hand spec files (:mod:`eadex.hands.spec`): every problem is a
:class:`HandSpecError` naming the file, the field and what was expected."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import yaml

SPEC_FILE = "spec.yaml"
_UNQUOTED_SIDE = re.compile(r"(^|[\s\[,])\{side\}", re.M)


class HandSpecError(ValueError):
    """A hand spec that cannot be used: ``path``, the ``field`` at fault and what was expected."""

    def __init__(self, path: Path | str, field_: str, problem: str) -> None:
        self.path, self.field, self.problem = Path(path), field_, problem
        super().__init__(f"{path}: {field_}: {problem}")

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickle by the ``__init__`` arguments (the default passes the message alone, which fails to
        unpickle); ``args`` is restored as it was, since the message holds ``path`` as given."""
        return type(self), (self.path, self.field, self.problem), {**self.__dict__, "args": self.args}


class Fields:
    """Typed readers that raise :class:`HandSpecError` naming the spec file and the field."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, where: str, problem: str) -> HandSpecError:
        return HandSpecError(self.path, where, problem)

    def mapping(self, v: Any, where: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()) -> dict[str, Any]:
        if not isinstance(v, dict):
            raise self.fail(where, f"expected a mapping with keys {list(allowed)}, got {kind(v)}")
        for k in v:
            if not isinstance(k, str) or k not in allowed:
                raise self.fail(f"{where}.{k}" if where else str(k), f"unknown key; expected one of {list(allowed)}")
        for k in required:
            if k not in v:
                raise self.fail(f"{where}.{k}" if where else k, "missing (required)")
        return v

    def table(self, v: Any, where: str, what: str) -> dict[str, Any]:
        """A mapping keyed by names (links or joints)."""
        if not isinstance(v, dict):
            raise self.fail(where, f"expected a mapping {what}, got {kind(v)}")
        for k in v:
            if not isinstance(k, str) or not k:
                raise self.fail(where, f"expected names as keys, got {kind(k)}")
        return v

    def string(self, v: Any, where: str) -> str:
        if not isinstance(v, str) or not v:
            hint = ' (quote names that contain {side}: "{side}_link")' if isinstance(v, dict) else ""
            raise self.fail(where, f"expected a non-empty string, got {kind(v)}{hint}")
        return v

    def number(self, v: Any, where: str, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            hint = ""
            if isinstance(v, str) and parses_as_float(v):
                hint = f" (YAML reads {v!r} as a string: write it with a decimal point, e.g. 1.0e-3)"
            raise self.fail(where, f"expected a number, got {kind(v)}{hint}")
        x = float(v)
        if not math.isfinite(x):
            raise self.fail(where, f"expected a finite number, got {x}")
        if positive and x <= 0:
            raise self.fail(where, f"expected a number > 0, got {x}")
        if nonneg and x < 0:
            raise self.fail(where, f"expected a number >= 0, got {x}")
        return x

    def vector(self, v: Any, n: int, where: str) -> tuple[float, ...]:
        if not isinstance(v, list) or len(v) != n:
            raise self.fail(where, f"expected a list of {n} numbers, got {kind(v)}")
        return tuple(self.number(x, f"{where}[{i}]") for i, x in enumerate(v))

    def strings(self, v: Any, where: str, nonempty: bool = True) -> tuple[str, ...]:
        if not isinstance(v, list) or (nonempty and not v):
            raise self.fail(where, f"expected a {'non-empty ' if nonempty else ''}list of names, got {kind(v)}")
        out = tuple(self.string(x, f"{where}[{i}]") for i, x in enumerate(v))
        dup = sorted({x for x in out if out.count(x) > 1})
        if dup:
            raise self.fail(where, f"names listed twice: {dup}")
        return out

    def boolean(self, v: Any, where: str) -> bool:
        if not isinstance(v, bool):
            raise self.fail(where, f"expected true or false, got {kind(v)}")
        return v

    def choice(self, v: Any, where: str, options: tuple[str, ...]) -> str:
        if v not in options:
            raise self.fail(where, f"expected one of {list(options)}, got {v!r}")
        return str(v)


def kind(v: Any) -> str:
    if v is None:
        return "nothing (null)"
    if isinstance(v, (dict, list)):
        return f"a {type(v).__name__} ({short(v)})"
    return f"{type(v).__name__} {v!r}"


def short(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def parses_as_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def substitute(v: Any, side: str) -> Any:
    """``{side}`` replaced in every string (keys included) of a parsed YAML value."""
    if isinstance(v, str):
        return v.replace("{side}", side)
    if isinstance(v, list):
        return [substitute(x, side) for x in v]
    if isinstance(v, dict):
        return {substitute(k, side): substitute(x, side) for k, x in v.items()}
    return v


class AliasRefused(yaml.YAMLError):
    """An alias (``*name``) in a hand spec: refused, so nothing can expand into a bomb of copies."""

    def __init__(self, name: str, line: int) -> None:
        self.name, self.line = name, line
        super().__init__(f"YAML aliases (*name) are not allowed in hand specs (*{name} on line {line})")


class SpecLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` (plain data, nothing runs) that refuses aliases: ``safe_load`` keeps an
    alias as a shared object, so a few KB of nested ``*x`` lists would expand, in every walk
    over the document, into billions of nodes."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise AliasRefused(str(event.anchor), event.start_mark.line + 1)
        return super().compose_node(parent, index)


def load_yaml(text: str) -> Any:
    """The document in ``text``, read with :class:`SpecLoader` (plain data, aliases refused)."""
    return yaml.load(text, Loader=SpecLoader)


def duplicate_key(text: str) -> tuple[str, int] | None:
    """The first mapping key written twice (safe_load keeps the last silently), with its line."""
    node = yaml.compose(text, Loader=SpecLoader)
    stack = [node] if node is not None else []
    while stack:
        n = stack.pop()
        if isinstance(n, yaml.MappingNode):
            seen: set[str] = set()
            for k, v in n.value:
                if isinstance(k, yaml.ScalarNode):
                    if k.value in seen:
                        return k.value, k.start_mark.line + 1
                    seen.add(k.value)
                stack.append(v)
        elif isinstance(n, yaml.SequenceNode):
            stack.extend(n.value)
    return None


def read_document(path: str | Path) -> dict[str, Any]:
    """The spec file's top-level mapping (:class:`SpecLoader`), duplicate keys and aliases refused."""
    path = Path(path)
    if path.is_dir():
        path = path / SPEC_FILE
    if not path.is_file():
        raise FileNotFoundError(f"hand spec not found: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise HandSpecError(path, "(file)", f"not UTF-8 text ({e})") from None
    try:
        doc = load_yaml(text)
        dup = duplicate_key(text)
    except AliasRefused as e:
        raise HandSpecError(path, "(file)", str(e)) from None
    except RecursionError:
        raise HandSpecError(path, "(file)", "YAML nested too deeply (lists or mappings inside each other)") from None
    except yaml.YAMLError as e:
        hint = ' (quote names that contain {side}: "{side}_link")' if _UNQUOTED_SIDE.search(text) else ""
        raise HandSpecError(path, "(file)", f"not valid YAML{hint}: {e}") from None
    if dup is not None:
        raise HandSpecError(path, dup[0], f"key written twice (line {dup[1]}); each key once")
    if not isinstance(doc, dict):
        raise HandSpecError(path, "(file)", f"expected a mapping of spec fields, got {kind(doc)}")
    return doc
