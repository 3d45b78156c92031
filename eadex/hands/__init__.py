"""Built-in robot hands: ``get(name, side)`` and ``names()``."""

from __future__ import annotations

from collections.abc import Callable

from eadex.hands.config import SIDES, WRIST_JOINTS, HandConfig, Mimic, PDGains, Side

_REGISTRY: dict[str, Callable[[Side], HandConfig]] = {}


def register(name: str) -> Callable[[Callable[[Side], HandConfig]], Callable[[Side], HandConfig]]:
    """Decorator registering ``fn(side) -> HandConfig`` under ``name``."""

    def deco(fn: Callable[[Side], HandConfig]) -> Callable[[Side], HandConfig]:
        _REGISTRY[name] = fn
        return fn

    return deco


def _load_builtin() -> None:
    from eadex.hands import allegro, inspire, xhand  # noqa: F401


def names() -> tuple[str, ...]:
    """Names of the registered hands."""
    _load_builtin()
    return tuple(sorted(_REGISTRY))


def get(name: str, side: Side = "right") -> HandConfig:
    """The :class:`HandConfig` of hand ``name`` on ``side``."""
    _load_builtin()
    if name not in _REGISTRY:
        raise KeyError(f"unknown hand {name!r}; known hands: {sorted(_REGISTRY)}")
    if side not in SIDES:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return _REGISTRY[name](side)


__all__ = ["HandConfig", "Mimic", "PDGains", "Side", "SIDES", "WRIST_JOINTS", "get", "names", "register"]
