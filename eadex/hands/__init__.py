"""Robot hands: ``resolve(name_or_dir, side)``, ``get(name, side)`` and ``names()``.

A hand is a folder holding a spec (``spec.yaml``, see :mod:`eadex.hands.spec`) and its two
collision-primitive URDFs. The built-in hands are the folders ``assets/hands/<name>/`` (Allegro,
Inspire, XHand and the Ability hand); any other folder made by ``eadex assets import-hand`` works
wherever a hand name does (``EaDexEnv(hand=DIR)``, ``--hand DIR``). :func:`register` adds a hand
built in Python (``fn(side) -> HandConfig``) under a name.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from eadex.hands.config import SIDES, WRIST_JOINTS, HandConfig, Mimic, PDGains, RetargetAlignment, Side
from eadex.hands.spec import SPEC_FILE, HandSpecError, load_hand_spec

_REGISTRY: dict[str, Callable[[Side], HandConfig]] = {}


def register(name: str) -> Callable[[Callable[[Side], HandConfig]], Callable[[Side], HandConfig]]:
    """Decorator registering ``fn(side) -> HandConfig`` under ``name``."""

    def deco(fn: Callable[[Side], HandConfig]) -> Callable[[Side], HandConfig]:
        _REGISTRY[name] = fn
        return fn

    return deco


def builtin_dir() -> Path:
    """The folder holding the built-in hand folders (``assets/hands``)."""
    from eadex.paths import assets_dir

    return assets_dir() / "hands"


def _builtin() -> dict[str, Path]:
    """Built-in hand name -> its folder (every ``assets/hands/<name>/spec.yaml``)."""
    root = builtin_dir()
    return {p.parent.name: p.parent for p in sorted(root.glob(f"*/{SPEC_FILE}"))} if root.is_dir() else {}


def names() -> tuple[str, ...]:
    """Names of the built-in and registered hands, sorted."""
    return tuple(sorted({*_builtin(), *_REGISTRY}))


def is_hand_dir(path: str | Path) -> bool:
    """True when ``path`` is a hand folder (holds ``spec.yaml``) or a spec file itself."""
    p = Path(path)
    return (p / SPEC_FILE).is_file() if p.is_dir() else p.is_file() and p.suffix in (".yaml", ".yml")


def label(name_or_dir: str | Path) -> str:
    """A short name for file names and logs: the hand name, or the folder's name for a hand folder."""
    s = str(name_or_dir)
    if s in names():
        return s
    p = Path(s)
    return p.parent.name if p.is_file() else p.name


def resolve(name_or_dir: str | Path, side: Side = "right") -> HandConfig:
    """The :class:`HandConfig` of a built-in or registered hand name, or of a hand folder / spec file."""
    if side not in SIDES:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    key = str(name_or_dir)
    if key in _REGISTRY:
        return _REGISTRY[key](side)
    builtin = _builtin()
    if key in builtin:
        cfg = load_hand_spec(builtin[key], side)
        if cfg.name != key:
            raise HandSpecError(builtin[key] / SPEC_FILE, "name", f"expected {key!r} (its folder), got {cfg.name!r}")
        return cfg
    if is_hand_dir(key):
        return load_hand_spec(key, side)
    raise KeyError(
        f"unknown hand {key!r}; known hands: {sorted(names())}, or a hand folder holding {SPEC_FILE} "
        "(made by `eadex assets import-hand`)"
    )


def get(name: str, side: Side = "right") -> HandConfig:
    """The :class:`HandConfig` of hand ``name`` on ``side`` (a name or a hand folder: see :func:`resolve`)."""
    return resolve(name, side)


__all__ = [
    "HandConfig",
    "HandSpecError",
    "Mimic",
    "PDGains",
    "RetargetAlignment",
    "Side",
    "SIDES",
    "WRIST_JOINTS",
    "builtin_dir",
    "get",
    "is_hand_dir",
    "label",
    "load_hand_spec",
    "names",
    "register",
    "resolve",
]
